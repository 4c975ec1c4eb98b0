"""The soak's random targets are what it says, and a short soak judges itself correctly."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import ArmModel, InputError
from ivr_pin.runs.cli import main
from ivr_pin.runs.loop import CAMERA_RATE
from ivr_pin.runs.soak import (
    ELEVATION_DEG,
    HOLD_S,
    MOVE_S,
    REACH_M,
    SHOULDER,
    random_targets,
    run_soak,
)
from ivr_pin.runs.track import run_tracking
from ivr_pin.scenario import Scenario
from ivr_pin.trajectories import WaypointTrajectory
from ivr_pin.workspace import reach_gap


def test_the_random_targets_hold_within_reach_and_the_box_keeps_near(arm: ArmModel) -> None:
    scenario = random_targets(60.0, seed=3)
    period = HOLD_S + MOVE_S
    holds = np.array([scenario.sphere(k * period + 0.5 * HOLD_S) for k in range(13)])
    for k, point in enumerate(holds):  # still for the whole hold
        for t in np.linspace(k * period, k * period + HOLD_S, 5):
            np.testing.assert_allclose(scenario.sphere(t), point, atol=1e-12)
    offset = holds - np.array(SHOULDER)
    distance = np.linalg.norm(offset, axis=1)
    elevation = np.degrees(np.arcsin(offset[:, 2] / distance))
    assert np.all((REACH_M[0] <= distance) & (distance <= REACH_M[1]))
    assert np.all((ELEVATION_DEG[0] <= elevation) & (elevation <= ELEVATION_DEG[1]))
    assert reach_gap(arm, holds).max() < 1e-6
    boxes = np.array([scenario.box(k * period + 0.5 * HOLD_S) for k in range(13)])
    apart = np.linalg.norm(boxes - holds, axis=1)
    assert np.all(apart <= 3.0 + 1e-9) and np.all(boxes[:, 2] >= 0.5)
    assert np.all((apart >= 1.5 - 1e-9) | (boxes[:, 2] == 0.5))  # unless lifted off the floor
    again, other = random_targets(60.0, seed=3), random_targets(60.0, seed=4)
    assert again.sphere(7.0).tolist() == scenario.sphere(7.0).tolist()
    assert not np.allclose(other.sphere(7.0), scenario.sphere(7.0))


def test_the_strict_qp_reaches_a_hold_past_the_box_without_swinging_past_it() -> None:
    # seed 0's first hop takes the sphere 4.8 m, past the box: before the PID planned its
    # approach at the drives' deceleration, the strict QP came too fast to stop and swung
    # past the sphere by up to 5 m for seconds (the hold missed, its p95 error 1.8 m)
    # (with the QPs' steps within the drive's acceleration but no braking for joint 1's stop,
    # joint 1 hit it at 3.8 rad/s and the arm swung 4.7 m off, arriving 2.3 s late)
    report = run_soak(0.2, seed=0, variant="qp-strict")
    assert report.holds == 1 and report.missed_holds == ()
    assert report.settled_p95_m < 0.1  # 0.054: the approach's last centimetres at 7 s
    arrived = report.error_m[round(6.5 * CAMERA_RATE) : round(9.0 * CAMERA_RATE)]
    assert arrived.max() < 0.2  # within 1.5 s of the sphere's arrival, and no swing after


def test_the_strict_qp_follows_a_hop_with_the_box_without_entering_it() -> None:
    # seed 0's hop at 524 s, replayed from the arm's pose then: the sphere goes 5.2 m in 1 s
    # with the box, which ends 1.7 m under it; commands that outran the drives' acceleration
    # (reversing at 5 rad/s on joints that change speed by 0.18 rad/s a frame) were followed a
    # joint at a time, off their direction: the arm entered the box (0.23 m deep, 4 frames),
    # swung 2.3 m off and missed that hold in the soak
    times = (0.0, 2.0, 3.0, 7.0)
    sphere = ((2.401, 1.052, 6.874),) * 2 + ((-2.232, 3.156, 5.934),) * 2
    box = ((2.06, -0.375, 7.704),) * 2 + ((-2.731, 3.217, 4.305),) * 2
    scenario = Scenario(WaypointTrajectory(times, sphere), WaypointTrajectory(times, box))
    log = run_tracking(
        7.0, scenario=scenario, q0=np.array([1.307, -0.212, 0.404, 1.341]), variant="qp-strict"
    )
    assert log.arm_box_clearance.min() > 0.05
    held = log.t >= 5.0  # the second half of the hold, as the soak judges it
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert np.median(error[held]) < 0.02 and error[held].max() < 0.05


def test_a_sphere_beside_the_box_in_one_view_keeps_its_depth_from_that_view() -> None:
    # seed 0's hop at 394 s, replayed: the sphere stops 2 m from the box, whose image touches
    # the sphere's in camera2, while the end effector cuts its outline in camera1. With
    # camera2's view left out, camera1 alone had no depth and the estimate ran 0.9 m along its
    # ray, the arm after it (the soak missed that hold); camera2's pixel, from the sphere's arc
    # beside the box, is now fused at 1 px
    times = (0.0, 2.0, 3.0, 7.0)
    sphere = ((0.362, -2.777, 7.41),) * 2 + ((-3.369, -3.24, 5.587),) * 2
    box = ((0.318, -2.531, 9.116),) * 2 + ((-2.725, -5.18, 5.859),) * 2
    scenario = Scenario(WaypointTrajectory(times, sphere), WaypointTrajectory(times, box))
    log = run_tracking(
        7.0, scenario=scenario, q0=np.array([1.798, 0.498, -0.588, -1.037]), variant="qp-strict"
    )
    held = log.t >= 4.0
    estimate = np.linalg.norm(log.sphere_estimated - log.sphere_true, axis=1)
    assert estimate[held].max() < 0.05
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert np.median(error[log.t >= 5.0]) < 0.02


def test_a_short_soak_runs_clean_and_judges_itself(tmp_path: Path) -> None:
    report = run_soak(0.2, seed=2)  # 12 s: one hold judged, 7-9 s
    assert report.frames == 360 and report.non_finite_commands == 0 and report.refused_steps == 0
    assert report.joint_limit_violations == 0 and report.limit_overshoot_rad <= 1e-3
    assert report.holds == 1 and report.missed_holds == () and report.longest_miss_streak == 0
    assert report.settled_frames == 60  # the second half of the hold after the first move
    assert report.settled_p95_m < 0.05 and report.failures == ()
    assert len(report.rss_mb) >= 2 and all(mb > 50 for _, mb in report.rss_mb)
    # each check fails on its own, and tracking misses short of divergence do not
    broken = [
        dataclasses.replace(report, non_finite_commands=1),
        dataclasses.replace(report, rss_growth_mb=80.0),
        dataclasses.replace(report, longest_miss_streak=3, missed_holds=(5.0, 10.0, 15.0)),
        dataclasses.replace(report, holds=0),
    ]
    assert [len(one.failures) for one in broken] == [1] * 4
    assert dataclasses.replace(report, longest_miss_streak=2, settled_p95_m=1.0).failures == ()
    with pytest.raises(InputError, match="minutes"):
        run_soak(0.0)


def test_the_soak_command_writes_its_verdict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 6 s: too short to judge, which is a failure (exit status 1), said so
    assert main(["soak", "--minutes", "0.1", "--seed", "2", "--out", str(tmp_path)]) == 1
    printed = capsys.readouterr().out
    assert "FAILED: no hold judged" in printed and "RSS" in printed
    written = json.loads((tmp_path / "soak.json").read_text())
    assert written["passed"] is False and written["frames"] == 180 and "error_m" not in written
    assert written["non_finite_commands"] == 0 and len(written["failures"]) == 1
    assert (tmp_path / "soak.png").stat().st_size > 10_000
    with pytest.raises(SystemExit):
        main(["soak", "--minutes", "-1"])


@pytest.mark.xfail(
    strict=True,
    reason="a still sphere that the arm hides from camera2 is fixed by camera1 alone: its depth "
    "drifts along camera1's ray (6.3 cm in 3 s at 17 m: the outline's radius, 11.3 px, holds "
    "depth to about 0.3 %, and the link cutting the outline moves the circle's centre by "
    "0.25 px); seed 0's soak missed its hold at 130 s this way once (docs/design.md)",
)
def test_a_still_sphere_the_arm_hides_from_one_camera_keeps_its_depth() -> None:
    # seed 0's hold at 130 s, replayed open loop: the arm moves onto the sphere, which the
    # green sphere and its links then hide from camera2
    from ivr_pin.sim import World
    from ivr_pin.vision.perception import Perception

    sphere, box = (0.943, 4.173, 5.785), (0.0, 5.295, 4.756)
    scenario = Scenario(
        WaypointTrajectory((0.0, 9.0), (sphere, sphere)), WaypointTrajectory((0.0, 9.0), (box, box))
    )
    start, end = np.array([0.196, -0.456, 0.373, -1.02]), np.array([0.028, -0.353, 0.216, -1.185])
    errors = []
    with World(scenario) as world:
        world.reset(start)
        perception = Perception(world.camera_models(), world.arm, drive=world.drive)
        perception.reset(start)
        for k in range(120):
            q = start + min(1.0, max(0.0, (k - 15) / 30)) * (end - start)
            estimate = perception.perceive(world.render(), world.t, q if k else None)
            errors.append(float(np.linalg.norm(estimate.sphere.position - world.truth().sphere)))
            world.step(q, 1 / CAMERA_RATE)
    assert max(errors[:15]) < 0.01  # two views: a fix
    assert max(errors[45:]) < 0.02  # camera1 alone, the arm still over the sphere
