"""Telling the orange sphere from the box over a rendered run of the original motion."""

import math
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np
import numpy.typing as npt
import pytest

from ivr_pin.sim import World
from ivr_pin.trajectories import original_joint_motion
from ivr_pin.vision.blob import Blob
from ivr_pin.vision.segmentation import find_blobs
from ivr_pin.vision.targets import (
    TargetObservation,
    classify_targets,
)

Image = npt.NDArray[np.uint8]
ORANGE = np.array([1.0, 0.5, 0.0])


def orange(image: Image) -> list[Blob]:
    return find_blobs(image, ["orange"])["orange"]


SECONDS = 30.0


RATE = 5.0  # Hz: two views each of SECONDS * RATE + 1 frames


BOX_HALF_SIZE = np.array([0.2, 0.2, 0.4])


@dataclass(frozen=True)
class View:
    """One camera's view in the run: the classifications and what the truth says."""

    seen: TargetObservation  # shape alone
    tracked: TargetObservation  # with a tracker-like prediction (truth + 2 px noise)
    shown: dict[str, int]  # pixels each target shows (segmentation render)
    sphere_px: npt.NDArray[np.float64]  # the true centres' projections
    box_px: npt.NDArray[np.float64]
    radius_px: float  # the sphere's image radius
    box_area_px: float  # the box's silhouette area if nothing hid it


@pytest.fixture(scope="module")
def run() -> list[View]:
    """30 s of the original motion, both targets moving, light sweeping, both cameras at 5 Hz,
    no image noise (the blob tests add it)."""
    views = []
    motion = original_joint_motion()
    rng = np.random.default_rng(5)
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * BOX_HALF_SIZE
    with World() as world:  # no image noise here: drawing it would slow the test down
        renderer = mujoco.Renderer(world.model, *world.resolutions["camera1"][::-1])
        renderer.enable_segmentation_rendering()
        geoms = {name: world.model.geom(name).id for name in ("sphere", "box")}
        try:
            world.reset(motion(0.0), 0.0)
            for k in range(int(SECONDS * RATE) + 1):
                if k:
                    world.step(motion(k / RATE), 1 / RATE)
                truth = world.truth()
                images = world.render()
                for name, camera in world.camera_models().items():
                    renderer.update_scene(world.data, camera=name)
                    ids = renderer.render()
                    geom = np.where(ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), ids[..., 0], -1)
                    sphere_px, box_px = camera.project(truth.sphere), camera.project(truth.box)
                    radius = float(camera.K[0, 0] * 0.4 / camera.to_camera(truth.sphere)[2])
                    hull = cv2.convexHull(camera.project(truth.box + corners).astype(np.float32))
                    blobs = orange(images[name])
                    prediction = {
                        "sphere": sphere_px + rng.normal(0, 2, 2),
                        "box": box_px + rng.normal(0, 2, 2),
                    }
                    views.append(
                        View(
                            seen=classify_targets(blobs),
                            tracked=classify_targets(blobs, prediction, {"sphere": radius}),
                            shown={obj: int((geom == g).sum()) for obj, g in geoms.items()},
                            sphere_px=sphere_px,
                            box_px=box_px,
                            radius_px=radius,
                            box_area_px=float(cv2.contourArea(hull)),
                        )
                    )
        finally:
            renderer.close()
    return views


def correct(seen: TargetObservation, view: View) -> bool:
    """Both targets found, each estimate nearer its own target's projection than the other's."""
    if seen.sphere_centre is None or seen.box_centre is None:
        return False
    sphere, box_ = view.sphere_px, view.box_px
    right = np.linalg.norm(seen.sphere_centre - sphere) + np.linalg.norm(seen.box_centre - box_)
    wrong = np.linalg.norm(seen.sphere_centre - box_) + np.linalg.norm(seen.box_centre - sphere)
    return bool(right < wrong)


def test_over_the_standard_run_the_sphere_is_the_sphere(run: list[View]) -> None:
    both = [view for view in run if min(view.shown.values()) > 0]
    assert len(both) >= 280  # of 302 views: the targets are nearly always both in sight
    for name in ("seen", "tracked"):
        right = sum(correct(getattr(view, name), view) for view in both)
        assert right >= 0.99 * len(both), f"{name}: {right} of {len(both)}"
    assert any(view.seen.merged for view in both)  # the run has overlaps: that path is used


def test_over_the_standard_run_unoccluded_targets_are_where_projected(run: list[View]) -> None:
    """Separate, whole targets: sphere within 0.5 px; the box's silhouette centroid within 1 px.

    The box's silhouette shows its bottom face and a side in perspective, so its centroid is
    off the image of the box's centre by 0.27 px typically, 0.66 px at most over the run.
    """
    sphere_errors, box_errors = [], []
    for view in run:
        seen = view.seen
        if seen.merged or seen.sphere_centre is None or seen.box_centre is None:
            continue
        if view.shown["sphere"] >= 0.97 * math.pi * view.radius_px**2:
            sphere_errors.append(np.linalg.norm(seen.sphere_centre - view.sphere_px))
        if view.shown["box"] >= 0.97 * view.box_area_px:
            box_errors.append(np.linalg.norm(seen.box_centre - view.box_px))
    assert len(sphere_errors) >= 200 and len(box_errors) >= 200
    assert max(sphere_errors) < 0.5 and np.median(sphere_errors) < 0.15
    assert max(box_errors) < 1.0 and np.median(box_errors) < 0.4
