"""Worlds with other cameras than the original two: MuJoCo places them as their placements say,
renders each at its size through its lens, and perception reads the arm and the sphere from
any two or more of them."""

from pathlib import Path

import numpy as np
import pytest

from ivr_pin.camera_placement import CameraPlacement
from ivr_pin.errors import InputError
from ivr_pin.scenario import Scenario, load_scenario
from ivr_pin.sim import World
from ivr_pin.sim.lens import Lens
from ivr_pin.trajectories import original_joint_motion
from ivr_pin.vision.perception import Perception
from ivr_pin.vision.undistortion import Undistortion

SCENARIOS = Path(__file__).resolve().parents[2] / "sim" / "scenarios"


def random_cameras(rng: np.random.Generator, count: int) -> tuple[CameraPlacement, ...]:
    """Cameras around the arm, 12-22 m out, 0-15 m up, looking at a point near the arm."""
    cameras = []
    for i in range(count):
        azimuth = rng.uniform(0, 2 * np.pi)
        distance = rng.uniform(12, 22)
        position = (distance * np.cos(azimuth), distance * np.sin(azimuth), rng.uniform(0, 15))
        look_at = tuple(rng.uniform([-1, -1, 3], [1, 1, 6]))
        cameras.append(
            CameraPlacement(
                f"cam{i}",
                position,
                look_at,
                fovy_deg=float(rng.uniform(55, 80)),
                resolution=(int(rng.integers(300, 500)), int(rng.integers(300, 500))),
                radial_distortion=(float(rng.uniform(-0.05, 0.03)),),
            )
        )
    return tuple(cameras)


def test_mujoco_places_every_camera_as_its_placement_says(rng: np.random.Generator) -> None:
    original = Scenario.original()
    cameras = random_cameras(rng, 5)
    with World(Scenario(original.sphere, original.box, cameras), light_sweep=False) as world:
        assert world.camera_names == tuple(c.name for c in cameras)
        models = world.camera_models()
        images = world.render()
        for placement in cameras:
            true, got = placement.model(), models[placement.name]
            np.testing.assert_allclose(got.R, true.R, atol=1e-9)
            np.testing.assert_allclose(got.position, true.position, atol=1e-9)
            np.testing.assert_allclose(got.K, true.K, rtol=1e-9)
            np.testing.assert_array_equal(got.distortion, true.distortion)
            width, height = placement.resolution
            assert images[placement.name].shape == (height, width, 3)
        # a backdrop behind the arm for each camera, facing it
        for placement in cameras:
            backdrop = world.model.geom(f"backdrop-{placement.name}")
            normal = world.data.geom_xmat[backdrop.id].reshape(3, 3)[:, 2]
            towards = np.array(placement.position[:2]) / np.linalg.norm(placement.position[:2])
            np.testing.assert_allclose(normal[:2], towards, atol=1e-9)


def test_a_lens_image_undistorted_is_the_pinhole_render(rng: np.random.Generator) -> None:
    """Render one view through a barrel lens and without it: undistorting the lens's image
    gives the pinhole image back, but for the resampling's blur at edges."""
    original = Scenario.original()
    lens = CameraPlacement("lens", (16.0, -4.0, 6.0), (0.0, 0.0, 5.0), radial_distortion=(-0.06,))
    plain = CameraPlacement("plain", lens.position, lens.look_at)
    q = rng.uniform(-1, 1, 4)
    with World(Scenario(original.sphere, original.box, (lens, plain)), light_sweep=False) as world:
        world.reset(q, 4.0)
        images = world.render()
        camera = world.camera_models()["lens"]
    back = Undistortion(camera).image(images["lens"]).astype(int)
    difference = np.abs(back - images["plain"]).max(axis=2)
    assert np.median(difference) == 0
    assert np.mean(difference > 24) < 0.01  # the edges' resampling blur, in under 1 % of pixels
    # the lens's image itself is not the pinhole's: the test would see a missing warp
    assert np.mean(np.abs(images["lens"].astype(int) - images["plain"]).max(axis=2) > 24) > 0.02


def test_a_render_too_large_for_its_lens_is_refused() -> None:
    wide = CameraPlacement(
        "wide",
        (18.0, 0.0, 5.5),
        (0.0, 0.0, 5.5),
        resolution=(4000, 4000),
        radial_distortion=(-0.1,),
    )
    with pytest.raises(InputError, match="beyond 4096 px"):
        Lens(wide)


@pytest.mark.parametrize("layout", ["three-cameras", "cameras-45"])
@pytest.mark.parametrize("robot", ["coloured", "black"])
def test_perception_follows_the_arm_and_sphere_in_other_layouts(layout: str, robot: str) -> None:
    """3 s of the original joint motion watched by the layout's cameras (one of them through a
    barrel lens): each joint within 0.01 rad RMS, the sphere within 1 cm (median)."""
    scenario = load_scenario(SCENARIOS / f"{layout}.toml")
    motion = original_joint_motion()
    joint_errors, sphere_errors = [], []
    with World(scenario, robot=robot) as world:
        vision = Perception(world.camera_models(), world.arm)
        assert set(vision.cameras) == set(world.camera_names)
        assert not any(c.distorted for c in vision.cameras.values())
        world.reset(motion(0.0), 0.0)
        vision.reset(motion(0.0))
        for frame in range(90):
            world.step(motion(world.t + 1 / 30), 1 / 30)
            estimate = vision.perceive(world.render(), world.t)
            truth = world.truth()
            if frame >= 15:  # the filters' first half second
                joint_errors.append(estimate.q - truth.q)
                sphere_errors.append(np.linalg.norm(estimate.sphere.position - truth.sphere))
        baseline = estimate.sphere_baseline
    rms = np.sqrt(np.mean(np.square(joint_errors), axis=0))
    assert np.all(rms < 0.01), rms
    assert np.median(sphere_errors) < 0.01, np.median(sphere_errors)
    # the report's fusion needs the original two cameras first
    assert np.all(np.isfinite(baseline)) == (layout == "three-cameras" and robot == "coloured")
