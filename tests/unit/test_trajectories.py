"""Target trajectories: the original formulas, scenario files, waypoints, and every bad input."""

import math
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.scenario import load_scenario
from ivr_pin.trajectories import (
    AxisMotion,
    PeriodicTrajectory,
    Sinusoid,
    WaypointTrajectory,
    original_box,
    original_joint_motion,
    original_sphere,
)

ORIGINAL_TOML = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "original.toml"
FLOOR_TO_BASE = 0.5  # m: the arm's base frame (joint 1) sits this high above the floor


def random_times(rng: np.random.Generator, n: int = 300) -> FloatArray:
    times = rng.uniform(-200.0, 200.0, size=n)
    # the quarter periods, where a sin/cos swap or a sign slip shows most
    times[:6] = [0.0, 7.5, 15.0, 22.5, 30.0, -7.5]
    return times


# --- the original world -------------------------------------------------------------------------


def test_original_sphere_is_the_ellipse_of_the_original_world(rng: np.random.Generator) -> None:
    sphere = original_sphere()
    for t in random_times(rng):
        s = math.sin(2 * math.pi * t / 30)
        c = math.cos(2 * math.pi * t / 30)
        np.testing.assert_allclose(sphere(t), [0.5 + 2.5 * c, 2.5 * s, 6.5 + s], atol=1e-12)
        # the world file has the sphere at z = 7 + sin(πt/15) above the floor
        assert sphere(t)[2] + FLOOR_TO_BASE == pytest.approx(7.0 + s, abs=1e-12)
    np.testing.assert_allclose(sphere(0.0), [3.0, 0.0, 6.5], atol=1e-15)
    np.testing.assert_allclose(sphere(7.5), [0.5, 2.5, 7.5], atol=1e-15)


def test_original_box_is_the_ellipse_of_the_original_world(rng: np.random.Generator) -> None:
    box = original_box()
    for t in random_times(rng):
        s = math.sin(2 * math.pi * t / 30)
        c = math.cos(2 * math.pi * t / 30)
        np.testing.assert_allclose(box(t), [2 + 2 * c, 2.5 + 1.5 * s, 7.0], atol=1e-12)
        assert box(t)[2] + FLOOR_TO_BASE == 7.5
    np.testing.assert_allclose(box(15.0), [0.0, 2.5, 7.0], atol=1e-15)


@pytest.mark.parametrize("move_joint1", [False, True])
def test_original_joint_motion(move_joint1: bool, rng: np.random.Generator) -> None:
    motion = original_joint_motion(move_joint1=move_joint1)
    for t in random_times(rng):
        expected = [
            math.pi * math.sin(math.pi * t / 15) if move_joint1 else 0.0,
            math.pi / 2 * math.sin(math.pi * t / 15),
            math.pi / 2 * math.sin(math.pi * t / 18),
            math.pi / 2 * math.sin(math.pi * t / 20),
        ]
        q = motion(t)
        assert q.shape == (4,)
        np.testing.assert_allclose(q, expected, atol=1e-12)
    assert original_joint_motion()(12.3)[0] == 0.0


# --- scenario files -----------------------------------------------------------------------------


# --- waypoints ----------------------------------------------------------------------------------

TIMES = (1.0, 3.0, 4.0, 8.0)
POINTS = ((0.0, 0.0, 5.0), (2.0, 0.0, 5.0), (2.0, 1.0, 6.0), (-1.0, 3.0, 4.0))


def test_waypoints_are_reached_exactly_and_held_outside() -> None:
    path = WaypointTrajectory(TIMES, POINTS)
    for t, p in zip(TIMES, POINTS, strict=True):
        np.testing.assert_array_equal(path(t), p)
    for t in (-1e6, 0.0, 0.999):
        np.testing.assert_array_equal(path(t), POINTS[0])
    for t in (8.001, 100.0, 1e9):
        np.testing.assert_array_equal(path(t), POINTS[-1])


def test_waypoints_interpolate_linearly(rng: np.random.Generator) -> None:
    path = WaypointTrajectory(TIMES, POINTS)
    for i in range(len(TIMES) - 1):
        (t0, t1), (p0, p1) = TIMES[i : i + 2], np.array(POINTS[i : i + 2])
        np.testing.assert_allclose(path((t0 + t1) / 2), (p0 + p1) / 2, atol=1e-15)
        for w in rng.uniform(0, 1, 20):
            np.testing.assert_allclose(path(t0 + w * (t1 - t0)), p0 + w * (p1 - p0), atol=1e-12)


def test_waypoints_are_continuous(rng: np.random.Generator) -> None:
    times = np.cumsum(rng.uniform(0.1, 2.0, 30))
    points = rng.uniform(-5, 5, (30, 3))
    path = WaypointTrajectory(tuple(times), tuple(map(tuple, points)))
    speed = np.max(np.linalg.norm(np.diff(points, axis=0), axis=1) / np.diff(times))
    h = 1e-7
    for t, p in zip(times, points, strict=True):
        for side in (t - h, t + h):
            assert np.linalg.norm(path(side) - p) <= speed * h * (1 + 1e-6) + 1e-12


def test_a_loop_wraps_around(rng: np.random.Generator) -> None:
    closed = (*POINTS, POINTS[0])
    times = (*TIMES, 10.0)
    path = WaypointTrajectory(times, closed, loop=True)
    span = times[-1] - times[0]
    for t in rng.uniform(times[0], times[-1], 50):
        for k in (-3, -1, 1, 2, 50):
            np.testing.assert_allclose(path(t + k * span), path(t), atol=1e-11)
    # the end of the loop is its start, and a closed loop is continuous there
    np.testing.assert_array_equal(path(times[-1]), POINTS[0])
    np.testing.assert_allclose(path(times[-1] - 1e-9), POINTS[0], atol=1e-8)
    np.testing.assert_allclose(path(times[0] + 1e-9), POINTS[0], atol=1e-8)
    np.testing.assert_allclose(path(0.0), path(9.0), atol=1e-15)  # before t0 wraps too


def test_an_open_loop_jumps_back_to_the_start() -> None:
    path = WaypointTrajectory(TIMES, POINTS, loop=True)
    np.testing.assert_allclose(path(8.0 - 1e-9), POINTS[-1], atol=1e-8)
    np.testing.assert_array_equal(path(8.0), POINTS[0])
    np.testing.assert_array_equal(path(1.0 + 7.0 * 3), POINTS[0])
    # just before the start is just before the end, even where the wrap rounds to the end
    from_zero = WaypointTrajectory((0.0, 7.0), POINTS[:2], loop=True)
    np.testing.assert_array_equal(from_zero(-1e-300), POINTS[1])
    np.testing.assert_allclose(from_zero(-1e-9), POINTS[1], atol=1e-8)


@pytest.mark.parametrize("loop", [False, True])
def test_a_single_waypoint_is_a_fixed_position(loop: bool) -> None:
    path = WaypointTrajectory((2.0,), ((1.0, 2.0, 3.0),), loop=loop)
    for t in (-5.0, 2.0, 7.0):
        np.testing.assert_array_equal(path(t), [1.0, 2.0, 3.0])
    assert path.sample([0.0, 1.0, 2.0]).shape == (3, 3)


# --- sample() -----------------------------------------------------------------------------------


def test_sample_equals_pointwise_calls(rng: np.random.Generator) -> None:
    times = random_times(rng, 200)
    loaded = load_scenario(ORIGINAL_TOML).sphere
    assert isinstance(loaded, PeriodicTrajectory)
    for path in (original_sphere(), original_box(), loaded):
        samples = path.sample(times)
        assert samples.shape == (200, 3)
        for t, p in zip(times, samples, strict=True):
            np.testing.assert_allclose(p, path(t), rtol=0, atol=1e-12)
    for waypoints in (WaypointTrajectory(TIMES, POINTS), WaypointTrajectory(TIMES, POINTS, True)):
        ts = rng.uniform(-10, 30, 200)
        np.testing.assert_array_equal(waypoints.sample(ts), [waypoints(t) for t in ts])
    motion = original_joint_motion(move_joint1=True)
    np.testing.assert_allclose(motion.sample(times), [motion(t) for t in times], rtol=0, atol=1e-12)
    assert original_sphere().sample(3.0).shape == (1, 3)
    assert original_sphere().sample([]).shape == (0, 3)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1.0", None, True])
def test_a_bad_time_is_refused(bad: object) -> None:
    for path in (original_sphere(), WaypointTrajectory(TIMES, POINTS), original_joint_motion()):
        with pytest.raises(InputError, match="t must be a finite time"):
            path(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [[0.0, math.nan], [[1.0, 2.0]], ["a"], [-math.inf]])
def test_bad_sample_times_are_refused(bad: object) -> None:
    for path in (original_sphere(), WaypointTrajectory(TIMES, POINTS), original_joint_motion()):
        with pytest.raises(InputError, match="times must"):
            path.sample(bad)  # type: ignore[arg-type]


# --- the dataclasses themselves -----------------------------------------------------------------


def test_trajectories_are_hashable_values() -> None:
    assert hash(original_sphere()) == hash(original_sphere())
    a = WaypointTrajectory((0, 1), ([0, 0, 0], [1, 2, 3]))  # type: ignore[arg-type]
    b = WaypointTrajectory((0.0, 1.0), ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0)))
    assert a == b and hash(a) == hash(b)
    assert a.positions == ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0))
    assert AxisMotion(1.0, [Sinusoid(1.0, 2.0)]).terms == (Sinusoid(1.0, 2.0),)  # type: ignore[arg-type]
    assert PeriodicTrajectory(AxisMotion(), AxisMotion(), AxisMotion())(1.0).tolist() == [0, 0, 0]


# --- malformed scenario files -------------------------------------------------------------------


# (TOML text, the key path the message must name, a piece of the value it must show)
