"""The suite's scenarios do what their files say: checked on the arm's kinematics alone.

Reach from :func:`ivr_pin.workspace.reach_gap`; the arm's poses from numerical inverse
kinematics through Pinocchio (tests/scenario_checks.py): :func:`ik_path` solves each instant
from the pose before, as a tracker that moves as little as it can would, and :func:`ik_family`
finds many poses with the end effector on one point, to see what the spare degree of freedom
allows there; the box against the arm's collision geometry (:class:`ArmBoxClearance`).
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scenario_checks import ik_family, ik_path

from ivr_pin import ArmModel, InputError
from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.resources import data_dir
from ivr_pin.runs.scenario_suite import (
    BOX_SWEEP_START_Q,
    DEFAULT_DURATION_S,
    SuiteScenario,
    scenarios_from_files,
    suite_scenarios,
)
from ivr_pin.runs.tracking_metrics import GIMBAL_LOCK_MARGIN_RAD, gimbal_lock_frames
from ivr_pin.scenario import Scenario, load_scenario
from ivr_pin.workspace import reach_gap

SCENARIOS = data_dir("sim") / "scenarios"
RATE = 30.0  # Hz, the camera rate: the instants a run sees
REACHED = 1e-3  # m: reach_gap's accuracy is about a millimetre


def scenario(name: str) -> Scenario:
    return load_scenario(SCENARIOS / f"{name}.toml")


def entry(name: str) -> SuiteScenario:
    return {s.name: s for s in suite_scenarios()}[name]


def times(duration: float, rate: float = RATE) -> FloatArray:
    return np.arange(0.0, duration, 1.0 / rate)


def sphere_path(name: str, ts: FloatArray) -> FloatArray:
    sphere = scenario(name).sphere
    return np.array([sphere(t) for t in ts])


def runs_of(flags: np.ndarray) -> list[int]:
    """The lengths of each run of True in ``flags``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], flags.astype(int), [0]))))
    return [int(b - a) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def test_the_suite_lists_its_scenarios_in_order_with_what_they_are_for() -> None:
    suite = suite_scenarios()
    names = [s.name for s in suite]
    assert names[:4] == ["box-sweep", "joint-limits", "gimbal-lock", "out-of-reach"]
    optional = {"occlusion-camera1", "occlusion-camera2"}
    assert set(names[4:]) == {n for n in optional if (SCENARIOS / f"{n}.toml").is_file()}
    for s in suite:
        assert s.path.is_file() and s.duration_s > 0 and s.purpose
        load_scenario(s.path)  # valid
    assert [s.within_reach for s in suite[:4]] == [True, True, True, False]
    assert entry("box-sweep").box_near and entry("box-sweep").start_q == BOX_SWEEP_START_Q
    # what the demo runs: 6 scenarios × 4 variants within a few minutes
    assert sum(s.duration_s for s in suite) <= 80.0


def test_a_required_scenario_missing_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"box-sweep\.toml"):
        suite_scenarios(tmp_path)


def test_files_given_by_hand_keep_their_suite_entry_or_get_the_defaults(tmp_path: Path) -> None:
    mine = tmp_path / "mine.toml"
    mine.write_text((SCENARIOS / "within-reach.toml").read_text())
    chosen = scenarios_from_files([SCENARIOS / "gimbal-lock.toml", mine])
    assert chosen[0] == entry("gimbal-lock")
    assert (chosen[1].name, chosen[1].duration_s) == ("mine", DEFAULT_DURATION_S)
    assert chosen[1].within_reach is None and chosen[1].box_near is None
    with pytest.raises(InputError, match=r"no scenario file 'nothere\.toml'"):
        scenarios_from_files(["nothere.toml"])
    with pytest.raises(InputError, match="distinct names"):
        scenarios_from_files([mine, mine])
    with pytest.raises(InputError, match="at least one"):
        scenarios_from_files([])


def test_box_sweep_the_sphere_is_within_reach_and_the_box_sweeps_through_the_arm(
    arm: ArmModel,
) -> None:
    duration = entry("box-sweep").duration_s
    ts = times(duration)
    spheres = sphere_path("box-sweep", ts)
    box = scenario("box-sweep").box
    boxes = np.array([box(t) for t in ts])
    assert reach_gap(arm, spheres[::6]).max() < REACHED
    # never near the sphere: the end effector on it needs no way past the box
    assert np.linalg.norm(spheres - boxes, axis=1).min() > 2.0
    clearance = ArmBoxClearance(arm)
    path = ik_path(arm, spheres, BOX_SWEEP_START_Q)
    distances = np.array(
        [clearance.evaluate(q, box).distance for q, box in zip(path, boxes, strict=True)]
    )
    # tracking the sphere alone, the arm is where the box passes: it goes through the links
    assert distances.min() < 0.0
    assert np.count_nonzero(distances < 0.0) > RATE * 2  # more than 2 s of the run
    # ... and there is a way around at every instant: a pose on the sphere well clear of it
    for k in range(0, len(ts), 10):
        family = ik_family(arm, spheres[k], starts=30, seed=k)
        assert len(family) >= 5
        best = max(clearance.evaluate(q, boxes[k]).distance for q in family)
        assert best > 1.0, f"t = {ts[k]:.2f} s: the best pose is {best:.3f} m from the box"


def test_joint_limits_drives_joint_4_and_joint_1_into_their_limits(arm: ArmModel) -> None:
    duration = entry("joint-limits").duration_s
    ts = times(duration)
    spheres = sphere_path("joint-limits", ts)
    # nearest the hole in the reach halfway between waypoints (every 0.2 s)
    midway = sphere_path("joint-limits", np.arange(0.1, duration, 0.2))
    assert reach_gap(arm, midway).max() < REACHED
    path = ik_path(arm, spheres)
    settled = ts >= 1.0
    # the elbow folded to its limit all along
    assert np.all(math.pi / 2 - np.abs(path[settled, 3]) < 0.01)
    # joint 1 at +π for a while, first from about 14 s
    at_limit = path[:, 0] >= arm.upper[0] - 1e-3
    assert np.count_nonzero(at_limit) > 2.0 * RATE
    assert 12.0 < ts[np.argmax(at_limit)] < 16.0
    assert max(runs_of(at_limit)) >= RATE  # held there for a second at least
    far = ArmBoxClearance(arm)
    box = scenario("joint-limits").box(0.0)
    assert min(far.evaluate(q, box).distance for q in path[::15]) > 6.0


def test_gimbal_lock_takes_q2_through_pi_over_2_and_back(arm: ArmModel) -> None:
    duration = 20.0  # two periods, though the suite runs 12 s: the lock comes every 10 s
    ts = times(duration)
    spheres = sphere_path("gimbal-lock", ts)
    assert reach_gap(arm, spheres[::6]).max() < REACHED
    path = ik_path(arm, spheres)
    q2 = np.abs(path[:, 1])
    for start in (5.0, 15.0):  # around t = 7.5 s and 17.5 s
        window = (ts >= start) & (ts < start + 5.0)
        assert math.pi / 2 - q2[window].max() < 0.04
    between = (ts >= 1.0) & ((ts % 10.0) < 2.5)  # around the top, t = 2.5 s
    assert q2[between].min() < 0.85
    near = gimbal_lock_frames(path[ts < entry("gimbal-lock").duration_s])
    assert near > 1.0 * RATE  # over a second within GIMBAL_LOCK_MARGIN_RAD in the suite's run
    assert pytest.approx(0.1) == GIMBAL_LOCK_MARGIN_RAD
    # at the lowest point every pose that reaches the sphere has the upper arm near horizontal
    family = ik_family(arm, scenario("gimbal-lock").sphere(7.5), starts=80)
    assert len(family) >= 10
    assert np.all(math.pi / 2 - np.abs(family[:, 1]) < 0.3)


def test_out_of_reach_leaves_the_reach_for_an_interval_and_returns(arm: ArmModel) -> None:
    ts = times(20.0, rate=5.0)
    gaps = reach_gap(arm, sphere_path("out-of-reach", ts))
    out = gaps > REACHED
    assert gaps.max() > 1.0
    assert 0.35 < np.count_nonzero(out) / len(ts) < 0.5
    assert max(runs_of(out)) >= 20  # 4 s at 5 Hz
    assert max(runs_of(~out)) >= 20  # and back within reach as long
    # within the suite's run, out of reach after the approach too (scored)
    scored = (ts >= 5.0) & (ts < entry("out-of-reach").duration_s)
    assert np.any(out & scored)
