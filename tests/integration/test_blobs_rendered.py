"""Blobs in rendered images: every joint sphere found at its projected centre."""

from collections.abc import Iterator

import mujoco
import numpy as np
import pytest

from blob_checks import same_blob
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.sim import World
from ivr_pin.vision.segmentation import find_blobs
from ivr_pin.vision.sphere_observation import observe_spheres, sphere_centre
from segmentation import geom_ids, object_geoms

RADII = {"yellow": 0.7, "blue": 0.6, "green": 0.4, "red": 0.3}


@pytest.fixture(scope="module")
def segmenter() -> Iterator[tuple[World, mujoco.Renderer]]:
    with World(image_noise_std=3.0, seed=7) as world:
        renderer = mujoco.Renderer(world.model, 800, 800)
        renderer.enable_segmentation_rendering()
        try:
            yield world, renderer
        finally:
            renderer.close()


def test_rendered_joint_spheres_are_found_at_their_projected_centres(
    segmenter: tuple[World, mujoco.Renderer], rng: np.random.Generator
) -> None:
    """Random poses over the whole light sweep (t in 0..40 s), image noise σ = 3.

    A sphere counts as unoccluded when it shows at least 97 % of the pixels it has when drawn
    alone (the links leaving it hide a thin rim) and does not touch the image border. The
    yellow sphere is always half inside the base: it is checked at its expected radius.
    """
    world, renderer = segmenter
    geoms = {n: g for n, g in object_geoms(world.model).items() if n in JOINT_SPHERES}
    times = [0.0, 20.0, 40.0, *rng.uniform(0, 40, 7)]  # darkest, brightest, darkest again
    errors: dict[str, list[float]] = {name: [] for name in JOINT_SPHERES}
    for t in times:
        world.reset(rng.uniform(world.arm.lower, world.arm.upper), t=float(t))
        truth = world.truth()
        images = world.render()
        for name, camera in world.camera_models().items():
            seen = geom_ids(renderer, world, name)
            blobs = find_blobs(images[name], JOINT_SPHERES)
            # the coarse search finds what a search of every row finds
            every_row = find_blobs(images[name], JOINT_SPHERES, regions=[(0, 0, 800, 800)])
            for sphere in JOINT_SPHERES:
                assert len(blobs[sphere]) == len(every_row[sphere])
                assert all(map(same_blob, blobs[sphere], every_row[sphere]))
            expected = {
                sphere: camera.K[0, 0] * RADII[sphere] / camera.to_camera(centre)[2]
                for sphere, centre in truth.joint_spheres.items()
            }
            observed = observe_spheres(blobs, expected)
            for sphere, geom in geoms.items():
                alone = geom_ids(renderer, world, name, only=geom) == geom
                border = alone[[0, -1]].any() or alone[:, [0, -1]].any()
                visible = (seen == geom).sum()
                if border or alone.sum() < 20:
                    continue
                if sphere != "yellow" and visible < 0.97 * alone.sum():
                    continue
                observation = observed[sphere]
                assert observation.visible and observation.centroid is not None, (t, sphere)
                projected = camera.project(truth.joint_spheres[sphere])
                errors[sphere].append(float(np.linalg.norm(observation.centroid - projected)))
                if sphere != "yellow":  # without the expected radius too
                    free = sphere_centre(blobs[sphere][0])
                    errors[sphere].append(float(np.linalg.norm(free - projected)))
    counted = sum(len(e) for name, e in errors.items() if name != "yellow")
    assert counted >= 40, errors  # not vacuous
    worst = {name: max(e) for name, e in errors.items() if e}
    assert all(error <= 0.5 for error in worst.values()), worst
    assert np.median(np.concatenate([e for e in errors.values() if e])) < 0.15
