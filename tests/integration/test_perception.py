"""Perception on rendered frames: occlusions, hidden targets, bad or missing images."""

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.scenario import Scenario
from ivr_pin.sim import World
from ivr_pin.trajectories import WaypointTrajectory, original_joint_motion
from ivr_pin.vision.perception import Perception
from ivr_pin.vision.segmentation import find_blobs


def still(x: float, y: float, z: float) -> WaypointTrajectory:
    return WaypointTrajectory(times=(0.0,), positions=((x, y, z),))


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    with World(light_sweep=False) as world:
        yield world


def perceive_for(world: World, perception: Perception, q: np.ndarray, frames: int = 3):  # type: ignore[no-untyped-def]
    """Place the arm at q and perceive a few frames of it standing still."""
    world.reset(q)
    perception.reset(q + 0.05)
    estimate = None
    for _ in range(frames):
        world.step(q, 1 / 30)
        estimate = perception.perceive(world.render(), world.t)
    return estimate


def test_a_sphere_hidden_behind_another_is_estimated_from_the_rest(world: World) -> None:
    # the arm lying straight away from camera2: red behind green, green partly behind blue
    q = np.array([0.0, -1.2, 0.0, -0.452])
    camera = world.camera_models()["camera2"]
    truth_spheres = world.arm.frame_positions(q)
    green, red = camera.project(truth_spheres["green"]), camera.project(truth_spheres["red"])
    green_radius = camera.K[0, 0] * 0.4 / camera.to_camera(truth_spheres["green"])[2]
    assert np.linalg.norm(green - red) < green_radius  # the premise: red hidden in camera2
    perception = Perception(world.camera_models(), world.arm)
    estimate = perceive_for(world, perception, q)
    assert estimate is not None
    assert ("camera2", "red") in estimate.hidden
    # red seen by camera1 alone, along whose optical axis joint 3 moves it: less precise
    np.testing.assert_allclose(estimate.q[1:], q[1:], atol=0.08)


def test_the_target_sphere_hidden_behind_the_arm_coasts_and_is_flagged() -> None:
    # behind the blue sphere as camera1 sees it, in plain view of camera2
    scenario = Scenario(sphere=still(-2.0, 0.0, 2.5 - 2.0 * 3.0 / 18.0), box=still(3.0, 3.0, 6.0))
    with World(scenario, light_sweep=False) as world:
        perception = Perception(world.camera_models(), world.arm)
        estimate = perceive_for(world, perception, np.zeros(4), frames=4)
    assert estimate is not None
    assert ("camera1", "sphere") in estimate.hidden
    assert ("camera2", "sphere") not in estimate.hidden
    assert estimate.sphere.coasting  # two views are needed to fix it: it is predicted
    np.testing.assert_allclose(estimate.box.position, [3.0, 3.0, 6.0], atol=0.03)


def test_overlapping_targets_are_still_both_estimated() -> None:
    # the sphere just in front of the box as camera1 sees it
    scenario = Scenario(sphere=still(3.0, 1.8, 6.2), box=still(1.5, 2.4, 6.0))
    with World(scenario, light_sweep=False) as world:
        camera = world.camera_models()["camera1"]
        sphere_px = camera.project(np.array([3.0, 1.8, 6.2]))
        box_px = camera.project(np.array([1.5, 2.4, 6.0]))
        assert np.linalg.norm(sphere_px - box_px) < 20  # overlapping in camera1
        perception = Perception(world.camera_models(), world.arm)
        estimate = perceive_for(world, perception, np.zeros(4), frames=5)
    assert estimate is not None
    assert estimate.views["camera1"].merged
    np.testing.assert_allclose(estimate.sphere.position, [3.0, 1.8, 6.2], atol=0.05)
    np.testing.assert_allclose(estimate.box.position, [1.5, 2.4, 6.0], atol=0.15)


def test_a_black_or_blank_frame_keeps_the_last_estimate(world: World) -> None:
    q = np.array([0.3, 0.4, -0.2, 0.5])
    perception = Perception(world.camera_models(), world.arm)
    good = perceive_for(world, perception, q)
    assert good is not None
    images = world.render()
    for fill in (0, 255):
        blank = {"camera1": np.full_like(images["camera1"], fill), "camera2": images["camera2"]}
        estimate = perception.perceive(blank, world.t + 1 / 30)
        assert {("camera1", name) for name in ("yellow", "blue", "green", "red")} <= set(
            estimate.hidden
        )
        # camera2 alone still constrains the arm: no jump
        assert np.abs(estimate.q - good.q).max() < 0.05
        assert np.all(np.isfinite(estimate.q))
    both_black = {name: np.zeros_like(image) for name, image in images.items()}
    estimate = perception.perceive(both_black, world.t + 2 / 30)
    np.testing.assert_array_equal(estimate.q, perception.perceive(both_black, world.t + 3 / 30).q)
    assert estimate.sphere.coasting and estimate.box.coasting


def test_a_dropped_frame_is_a_view_that_shows_nothing(world: World) -> None:
    q = np.array([0.3, 0.4, -0.2, 0.5])
    perception = Perception(world.camera_models(), world.arm)
    good = perceive_for(world, perception, q)
    assert good is not None and good.dropped == ()
    images = world.render()
    estimate = perception.perceive({"camera1": None, "camera2": images["camera2"]}, world.t + 0.03)
    assert estimate.dropped == ("camera1",)
    assert {name for camera, name in estimate.hidden if camera == "camera1"} == {
        "yellow", "blue", "green", "red", "sphere", "box"
    }  # fmt: skip
    assert np.abs(estimate.q - good.q).max() < 0.05  # camera2 alone: no jump
    assert estimate.sphere.coasting  # one view cannot place it
    # both dropped: the estimate holds and the targets coast; frames back: all seen again
    estimate = perception.perceive(dict.fromkeys(images), world.t + 0.06)
    assert estimate.dropped == ("camera1", "camera2") and np.all(np.isfinite(estimate.q))
    back = perception.perceive(world.render(), world.t + 0.1)
    assert back.dropped == () and not back.sphere.coasting
    assert np.abs(back.q - q).max() < 0.02


@pytest.mark.parametrize("robot", ["coloured", "black"])
def test_a_stale_frame_is_left_out_as_a_dropped_one(robot: str) -> None:
    """A frame taken three frames before, delivered as new: fused with the fresh view it would
    show the arm and the targets where they were; it is left out instead, and said so."""
    q = np.array([0.3, 0.4, -0.2, 0.5])
    with World(light_sweep=False, robot=robot) as world:
        world.reset(q, t=3.0)
        old = world.render()
        world.step(q + 0.1, 0.1)
        fresh = world.render()
        stale_seen, dropped_seen = (Perception(world.camera_models(), world.arm) for _ in "ab")
        for perception in (stale_seen, dropped_seen):
            perception.reset(q)
        late = stale_seen.perceive(
            {"camera1": old["camera1"], "camera2": fresh["camera2"]},
            world.t,
            taken={"camera1": world.t - 0.1},
        )
        gone = dropped_seen.perceive({"camera1": None, "camera2": fresh["camera2"]}, world.t)
    assert late.stale == ("camera1",) and late.dropped == () and gone.stale == ()
    np.testing.assert_array_equal(late.q, gone.q)
    np.testing.assert_array_equal(late.sphere.position, gone.sphere.position)
    # within half a frame a frame is fresh
    assert (
        stale_seen.perceive(fresh, world.t + 1 / 30, taken={"camera1": world.t + 0.02}).stale == ()
    )


def test_a_frame_from_the_future_or_without_a_time_is_refused(world: World) -> None:
    perception = Perception(world.camera_models(), world.arm)
    images = world.render()
    with pytest.raises(InputError, match="after the estimate's time"):
        perception.perceive(images, world.t, taken={"camera1": world.t + 1.0})
    with pytest.raises(InputError, match="finite time"):
        perception.perceive(images, world.t, taken={"camera1": math.nan})


@pytest.mark.parametrize(
    ("images", "message"),
    [
        ({"camera1": np.zeros((8, 8, 3), np.uint8)}, r"no image from camera\(s\) \['camera2'\]"),
        (
            {"camera1": np.zeros((8, 8, 3), np.float64), "camera2": np.zeros((8, 8, 3), np.uint8)},
            "uint8",
        ),
        (
            {"camera1": np.zeros((8, 8), np.uint8), "camera2": np.zeros((8, 8, 3), np.uint8)},
            "H, W, 3",
        ),
    ],
    ids=["missing camera", "wrong dtype", "wrong shape"],
)
def test_bad_images_are_refused(world: World, images: dict[str, np.ndarray], message: str) -> None:
    perception = Perception(world.camera_models(), world.arm)
    with pytest.raises(InputError, match=message):
        perception.perceive(images, 0.0)


def test_perception_needs_two_cameras(world: World) -> None:
    cameras = world.camera_models()
    with pytest.raises(InputError, match="at least two cameras"):
        Perception({"camera1": cameras["camera1"]}, world.arm)


def test_what_is_kept_from_frame_to_frame_changes_no_estimate() -> None:
    """Regions and sphere blobs that repeat the last frame's keep their blobs and centres: the
    estimates are the ones perception makes when it forgets them before every frame."""
    motion = original_joint_motion()
    with World() as world:  # the light sweeping: the pixels change, the hue classes do not
        world.reset(motion(0.0))
        frames = []
        for _ in range(24):
            world.step(motion(world.t + 1 / 30), 1 / 30)
            frames.append((world.t, world.render()))
        keeping = Perception(world.camera_models(), world.arm)
        forgetting = Perception(world.camera_models(), world.arm, reuse_last_frame=False)
    for perception in (keeping, forgetting):
        perception.reset(motion(0.0))
    kept = 0
    for t, images in frames:
        before = keeping.sphere_observations
        a, b = keeping.perceive(images, t), forgetting.perceive(images, t)
        kept += sum(
            observation.centroid is before[name][sphere].centroid
            for name, seen in keeping.sphere_observations.items()
            if name in before
            for sphere, observation in seen.items()
            if observation.centroid is not None
        )
        # the still spheres (yellow, blue) are also carried between their searches; a fresh
        # look can place them differently when the arm passes by, but they tell the joint fit
        # nothing: q moves only within the fit's stopping tolerance
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-5)
        assert np.array_equal(a.sphere.position, b.sphere.position)
        assert np.array_equal(a.box.position, b.box.position)
        moving = {(n, o) for n, o in a.hidden if o not in ("yellow", "blue")}
        assert moving == {(n, o) for n, o in b.hidden if o not in ("yellow", "blue")}
        for name in keeping.cameras:
            for centre in ("sphere_centre", "box_centre"):
                here, there = getattr(a.views[name], centre), getattr(b.views[name], centre)
                assert (here is None) == (there is None)
                assert here is None or np.array_equal(here, there)
    assert kept > 20  # the yellow sphere at least, in both cameras: the test is not vacuous


def test_without_regions_of_interest_every_frame_is_searched_whole(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """``regions_of_interest=False`` (the vision benchmark's baseline) gives every find_blobs
    call the whole frame; the default searches rectangles once both targets are found."""
    searched: list[object] = []

    def recording(image: np.ndarray, *args: Any, **kwargs: Any) -> Any:
        searched.append(kwargs.get("regions"))
        return find_blobs(image, *args, **kwargs)

    monkeypatch.setattr("ivr_pin.vision.perception.find_blobs", recording)
    motion = original_joint_motion()
    with World() as world:
        world.reset(motion(0.0))
        frames = []
        for _ in range(8):
            world.step(motion(world.t + 1 / 30), 1 / 30)
            frames.append((world.t, world.render()))
        cameras = world.camera_models()
    for regions_of_interest in (True, False):
        perception = Perception(cameras, regions_of_interest=regions_of_interest)
        perception.reset(motion(0.0))
        searched.clear()
        for t, images in frames:
            perception.perceive(images, t)
        whole = [regions is None for regions in searched]
        assert all(whole) if not regions_of_interest else not all(whole)
