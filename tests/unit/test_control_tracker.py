"""Target tracking in a kinematic closed loop: the arm follows each command exactly.

The state is perfect (the estimate is the commanded pose), so these tests measure the controller
alone: tracking of the original sphere, q = 0, a target out of reach, non-finite estimates.
"""

import dataclasses
import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from ivr_pin import ArmModel, InputError
from ivr_pin.control import JointCommand, JointLimits, PIDGains, TargetTracker
from ivr_pin.control.tracker import REFERENCE_LEAD
from ivr_pin.control.variants import null_space_controller
from ivr_pin.drive import DriveProfile, DriveReplica
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.trajectories import original_sphere

DT = 1.0 / 30.0
SHOULDER = np.array([0.0, 0.0, 2.5])  # joints 2 and 3, base frame
REACH = (math.hypot(3.5, 3.0), 6.5)  # nearest and farthest red from the shoulder, |q4| ≤ π/2
SPEED = 5.0  # rad/s, every joint's URDF limit

Target = Callable[[float], tuple[FloatArray, FloatArray]]


def sphere_target() -> Target:
    sphere = original_sphere()

    def target(t: float) -> tuple[FloatArray, FloatArray]:
        return sphere(t), (sphere(t + 1e-4) - sphere(t - 1e-4)) / 2e-4

    return target


@dataclass(frozen=True)
class Run:
    times: FloatArray  # s, the time of each step's estimate
    commands: list[JointCommand]
    errors: FloatArray  # (N,) m: |target - red| at each step's estimate (NaN when refused)
    floors: FloatArray  # (N,) m: the smallest error any pose within the limits can have
    targets: FloatArray  # (N, 3)


def closed_loop(
    tracker: TargetTracker,
    target: Target,
    seconds: float,
    q0: FloatArray | None = None,
    t0: float = 0.0,
    corrupt: Callable[[int, FloatArray], FloatArray] | None = None,
) -> tuple[Run, FloatArray]:
    """Step the tracker every DT for ``seconds``; the arm moves exactly to each command."""
    q = np.zeros(4) if q0 is None else q0
    times, commands, errors, floors, targets = [], [], [], [], []
    for k in range(round(seconds / DT)):
        t = t0 + k * DT
        position, velocity = target(t)
        estimate = q if corrupt is None else corrupt(k, q)
        command = tracker.step(estimate, position, velocity, DT)
        times.append(t)
        commands.append(command)
        errors.append(np.linalg.norm(command.error))
        floors.append(max(0.0, REACH[0] - np.linalg.norm(position - SHOULDER)))
        targets.append(position)
        q = command.q
    run = Run(np.array(times), commands, np.array(errors), np.array(floors), np.array(targets))
    return run, q


def rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(values**2)))


@pytest.fixture(scope="module")
def orbit_runs(arm: ArmModel) -> dict[str, Run]:
    """35 s on the original sphere from q = 0, with the default and with the report's gains."""
    return {
        name: closed_loop(TargetTracker(arm, gains), sphere_target(), 35.0)[0]
        for name, gains in (("default", PIDGains.default()), ("report", PIDGains.report()))
    }


def test_the_default_gains_track_the_original_sphere_wherever_it_is_reachable(
    orbit_runs: dict[str, Run],
) -> None:
    run = orbit_runs["default"]
    settled = run.times >= 5.0
    reachable = settled & (run.floors == 0.0)
    # The sphere's orbit passes closer to the shoulder than |q4| ≤ π/2 lets the red sphere come
    # (4.61 m) for almost half of each period: there the error cannot be smaller than the floor.
    assert 0.4 < np.mean(run.floors[settled] > 0) < 0.5
    assert rms(run.errors[reachable]) < 0.002
    assert np.max(run.errors[reachable]) < 0.01
    # out of reach, the arm stays as close as its limits allow
    assert rms(run.errors[settled] - run.floors[settled]) < 0.002
    assert np.max(run.errors[settled] - run.floors[settled]) < 0.01


def test_the_reports_gains_lag_the_moving_sphere_by_metres(orbit_runs: dict[str, Run]) -> None:
    default, report = orbit_runs["default"], orbit_runs["report"]
    settled = default.times >= 5.0
    reachable = settled & (default.floors == 0.0)
    lag = rms(report.errors[reachable])
    assert lag > 0.5  # about s / Kp = 0.52 m/s / 0.5/s ≈ 1 m behind the sphere
    assert lag > 100 * rms(default.errors[reachable])
    assert rms(report.errors[settled] - report.floors[settled]) > 0.5


def test_every_command_on_the_orbit_respects_the_joint_limits(
    arm: ArmModel, orbit_runs: dict[str, Run]
) -> None:
    for run in orbit_runs.values():
        qs = np.array([c.q for c in run.commands])
        dqs = np.array([c.dq for c in run.commands])
        assert np.all(np.abs(dqs) <= SPEED * (1 + 1e-12))
        assert np.all(qs[:, 1:] >= arm.lower[1:]) and np.all(qs[:, 1:] <= arm.upper[1:])
        assert np.all(np.abs(qs[:, 0]) <= math.pi)


def test_from_q_zero_the_singular_stretched_pose_the_arm_converges(arm: ArmModel) -> None:
    run, _ = closed_loop(TargetTracker(arm), sphere_target(), 3.0)
    first = run.commands[0]
    assert np.isfinite(first.q).all() and first.damping > 0  # damped at the singularity
    assert np.all(np.abs(first.dq) <= SPEED)
    assert not np.allclose(first.q, 0.0)  # it moves out of q = 0 at once
    assert run.errors[0] == pytest.approx(np.linalg.norm([3.0, 0.0, -2.5]))
    assert np.all(np.diff(run.errors[:15]) < 0)  # steadily closer
    assert np.max(run.errors[run.times >= 1.5]) < 0.01


def test_a_target_out_of_reach_stretches_the_arm_without_winding_up_and_tracking_resumes(
    arm: ArmModel,
) -> None:
    tracker = TargetTracker(arm)
    sphere = sphere_target()
    far = np.array([8.0, 3.0, 9.0])  # 10.7 m from the shoulder; the arm reaches 6.5 m

    # tracking the orbit with a small integral, as it would be after a while
    _, q = closed_loop(tracker, sphere, 5.0)
    integral_before = np.linalg.norm(tracker.pid.integral)

    out, q = closed_loop(tracker, lambda t: (far, np.zeros(3)), 5.0, q0=q)
    red = arm.frame_position(q, "red")
    assert np.all(out.errors <= out.errors[0] + 1e-9)  # bounded by where it started
    assert np.linalg.norm(red - SHOULDER) > REACH[1] - 0.1  # stretched out ...
    towards = (red - SHOULDER) @ (far - SHOULDER)
    cosine = towards / np.linalg.norm(red - SHOULDER) / np.linalg.norm(far - SHOULDER)
    assert math.acos(min(1.0, cosine)) < 0.05  # ... towards the target
    assert out.errors[-1] == pytest.approx(np.linalg.norm(far - SHOULDER) - REACH[1], abs=0.1)
    assert all(c.saturated for c in out.commands[5:])
    # 5 s at about 4 m of error would give ∫e of 20 m·s; the integral did not move
    assert np.linalg.norm(tracker.pid.integral) <= integral_before + 1e-12
    assert all(np.isfinite(c.q).all() and np.all(np.abs(c.dq) <= SPEED) for c in out.commands)

    back, _ = closed_loop(tracker, sphere, 3.0, q0=q, t0=10.0)
    assert np.max(back.errors[back.times >= 11.5]) < 0.01
    # the approach is planned at 10 m/s² (no overshoot of the drive's stopping distance)
    assert np.max(back.errors[back.times >= 11.25]) < 0.05


def test_a_non_finite_estimate_is_refused_and_the_command_held_without_a_jump(
    arm: ArmModel,
) -> None:
    tracker = TargetTracker(arm)
    lost = range(150, 160)

    def corrupt(k: int, q: FloatArray) -> FloatArray:
        if k in lost:
            bad = q.copy()
            bad[k % 4] = np.nan if k % 2 else np.inf
            return bad
        return q

    run, _ = closed_loop(tracker, sphere_target(), 8.0, corrupt=corrupt)
    held = run.commands[lost[0] - 1]
    for k in lost:
        command = run.commands[k]
        assert command.refused and not command.saturated
        np.testing.assert_array_equal(command.q, held.q)  # the previous command, unchanged
        np.testing.assert_array_equal(command.dq, 0.0)
        assert np.isnan(command.error).all()
    assert tracker.refusals == len(lost)
    after = run.commands[lost[-1] + 1]
    assert not after.refused
    assert np.all(np.abs(after.q - held.q) <= SPEED * DT * (1 + 1e-12))  # no jump
    # the target moved on meanwhile (about 0.17 m); tracking catches up within a second
    resumed = run.times >= run.times[lost[-1]] + 1.0
    assert np.max(run.errors[resumed]) < 0.01


def test_a_non_finite_target_is_refused_too(arm: ArmModel) -> None:
    tracker = TargetTracker(arm)
    q = np.array([0.1, 0.3, 0.4, -0.9])
    first = tracker.step(q, [2.0, 1.0, 6.0], [0.0, 0.0, 0.0], DT)
    for target, velocity in (([np.nan, 1.0, 6.0], [0.0] * 3), ([2.0, 1.0, 6.0], [0, np.inf, 0])):
        refused = tracker.step(first.q, target, velocity, DT)
        assert refused.refused
        np.testing.assert_array_equal(refused.q, first.q)
    assert tracker.refusals == 2


def test_before_any_command_a_refusal_holds_the_estimate_or_asks_for_a_start(
    arm: ArmModel,
) -> None:
    tracker = TargetTracker(arm)
    q = np.array([0.2, 0.1, -0.3, 0.5])
    held = tracker.step(q, [np.nan] * 3, [0.0] * 3, DT)
    assert held.refused
    np.testing.assert_array_equal(held.q, q)

    fresh = TargetTracker(arm)
    with pytest.raises(InputError, match="reset"):
        fresh.step([np.nan] * 4, [2.0, 1.0, 6.0], [0.0] * 3, DT)
    fresh.reset([7.0, 0.1, 2.0, 0.0])  # joints 1 and 3 clipped into their limits
    started = fresh.step([np.nan] * 4, [2.0, 1.0, 6.0], [0.0] * 3, DT)
    np.testing.assert_allclose(started.q, [math.pi, 0.1, math.pi / 2, 0.0])
    assert fresh.refusals == 1


def test_wrong_shapes_and_time_steps_raise_input_error_naming_the_argument(
    arm: ArmModel,
) -> None:
    tracker = TargetTracker(arm)
    q, p, v = np.zeros(4), np.array([2.0, 1.0, 6.0]), np.zeros(3)
    with pytest.raises(InputError, match="q_estimate"):
        tracker.step(np.zeros(3), p, v, DT)
    with pytest.raises(InputError, match="target_position"):
        tracker.step(q, np.zeros(4), v, DT)
    with pytest.raises(InputError, match="target_velocity"):
        tracker.step(q, p, [[0.0, 0.0, 0.0]], DT)
    with pytest.raises(InputError, match="q_estimate"):
        tracker.step("none", p, v, DT)
    for dt in (0.0, -DT, math.nan, math.inf, True):
        with pytest.raises(InputError, match="dt"):
            tracker.step(q, p, v, dt)
    assert tracker.refusals == 0 and tracker.last_command is None


def test_lists_and_arrays_give_the_same_command(arm: ArmModel) -> None:
    q = [0.1, 0.3, 0.4, -0.9]
    from_lists = TargetTracker(arm).step(q, [2.0, 1.0, 6.0], [0.1, 0.0, 0.0], DT)
    from_arrays = TargetTracker(arm).step(
        np.array(q), np.array([2.0, 1.0, 6.0]), np.array([0.1, 0.0, 0.0]), np.float64(DT)
    )
    for field in ("q", "dq", "error", "task_velocity"):
        np.testing.assert_array_equal(getattr(from_lists, field), getattr(from_arrays, field))


def test_a_joint_command_is_frozen(arm: ArmModel) -> None:
    command = TargetTracker(arm).step(np.zeros(4), [2.0, 1.0, 6.0], [0.0] * 3, DT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        command.q = np.ones(4)  # type: ignore[misc]
    assert command.q.shape == (4,) and command.dq.shape == (4,)
    assert command.error.shape == (3,) and command.task_velocity.shape == (3,)


def test_control_never_imports_mujoco() -> None:
    code = "import sys, ivr_pin.control; assert 'mujoco' not in sys.modules, 'mujoco'"
    subprocess.run([sys.executable, "-c", code], check=True)


def random_reference_cases(
    arm: ArmModel, count: int, seed: int
) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """``count`` (estimate, reference, target) triples: the estimate at least 0.3 rad inside the
    limits, the reference within 0.05 rad of it, the target 0.2-1 m from the end effector."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(count):
        q = rng.uniform(arm.lower + 0.3, arm.upper - 0.3)
        reference = q + rng.uniform(-0.05, 0.05, 4)
        direction = rng.normal(size=3)
        reach = rng.uniform(0.2, 1.0) * direction / np.linalg.norm(direction)
        target = arm.frame_position(q, "red") + reach
        cases.append((q, reference, target))
    return cases


@pytest.mark.parametrize("variant", ["none", "projector", "qp-strict"])
def test_a_command_is_solved_at_the_estimate_and_built_on_the_drives_reference(
    arm: ArmModel, variant: str
) -> None:
    limits = JointLimits.from_arm(arm)
    for q, reference, target in random_reference_cases(arm, 40, seed=3):
        plain = TargetTracker(arm, null_space=null_space_controller(variant, limits))
        built = TargetTracker(arm, null_space=null_space_controller(variant, limits))
        alone = plain.step(q, target, np.zeros(3), DT)
        on_reference = built.step(q, target, np.zeros(3), DT, q_reference=reference)
        # the same error and velocities (no limit near either pose), integrated from elsewhere
        np.testing.assert_array_equal(on_reference.error, alone.error)
        np.testing.assert_allclose(on_reference.dq, alone.dq, rtol=0, atol=1e-9)
        np.testing.assert_allclose(alone.q, q + alone.dq * DT, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            on_reference.q, reference + on_reference.dq * DT, rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("variant", ["none", "qp-strict"])
def test_a_command_built_on_a_reference_at_a_limit_stays_within_it(
    arm: ArmModel, variant: str
) -> None:
    limits = JointLimits.from_arm(arm)
    rng = np.random.default_rng(5)
    for _ in range(40):
        q = rng.uniform(arm.lower + 0.1, arm.upper - 0.1)
        # the reference on a random joint's stop, the target pulling that way hard
        reference = q.copy()
        joint = int(rng.integers(4))
        side = arm.upper if rng.random() < 0.5 else arm.lower
        reference[joint] = side[joint]
        nudged = q.copy()
        nudged[joint] += 0.5 * np.sign(side[joint] - q[joint])
        target = arm.frame_position(nudged, "red")
        tracker = TargetTracker(arm, null_space=null_space_controller(variant, limits))
        command = tracker.step(q, target, np.zeros(3), DT, q_reference=reference)
        assert np.all(command.q >= arm.lower - 1e-12) and np.all(command.q <= arm.upper + 1e-12)


def test_a_non_finite_reference_builds_on_the_estimate_and_a_wrong_one_raises(
    arm: ArmModel,
) -> None:
    q, target = np.array([0.1, 0.3, 0.4, -0.9]), np.array([2.0, 1.0, 6.0])
    alone = TargetTracker(arm).step(q, target, np.zeros(3), DT)
    for reference in (np.full(4, np.nan), [0.1, math.inf, 0.4, -0.9]):
        command = TargetTracker(arm).step(q, target, np.zeros(3), DT, q_reference=reference)
        np.testing.assert_array_equal(command.q, alone.q)
    for wrong in (np.zeros(3), "none", [[0.0] * 4]):
        with pytest.raises(InputError, match="q_reference"):
            TargetTracker(arm).step(q, target, np.zeros(3), DT, q_reference=wrong)


def test_behind_a_lagging_servo_commands_built_on_its_reference_track_closer(
    arm: ArmModel,
) -> None:
    """The arm follows the drive's reference through a first-order lag (a position servo's):
    built on the seen arm, each command falls short of the velocity it was solved for."""
    profile = DriveProfile(np.full(4, 4.0), np.full(4, 30.0), 0.002, arm.lower, arm.upper)
    lag_s = 0.08
    target = sphere_target()
    errors = {}
    for on_reference in (False, True):  # reachable poses only
        tracker = TargetTracker(arm)
        drive = DriveReplica(profile, np.zeros(4))
        q = np.zeros(4)
        command = None
        error = []
        for k in range(round(20.0 / DT)):
            position, velocity = target(k * DT)
            reference: FloatArray | None = (
                drive.position if on_reference and command is not None else None
            )
            command = tracker.step(q, position, velocity, DT, q_reference=reference)
            if k * DT >= 5.0 and np.linalg.norm(position - SHOULDER) >= REACH[0]:
                error.append(np.linalg.norm(command.error))
            # the drive's reference over the frame, the arm a lag behind it
            for _ in range(round(DT / profile.timestep)):
                drive.follow(command.q, profile.timestep)
                q = q + (drive.position - q) * profile.timestep / lag_s
        errors[on_reference] = rms(np.array(error))
    assert errors[True] < 0.5 * errors[False], errors


def test_a_reference_far_ahead_of_the_estimate_is_taken_no_further_than_the_lead(
    arm: ArmModel,
) -> None:
    """A servo that cannot follow its reference (its effort saturated) is not fed more: the
    command is built at most REFERENCE_LEAD ahead of the estimate, per joint."""
    rng = np.random.default_rng(11)
    for _ in range(40):
        q = rng.uniform(arm.lower + 0.5, arm.upper - 0.5)
        reference = q + rng.choice([-1.0, 1.0], 4) * rng.uniform(0.2, 0.4, 4)
        target = arm.frame_position(q, "red") + rng.normal(scale=0.3, size=3)
        command = TargetTracker(arm).step(q, target, np.zeros(3), DT, q_reference=reference)
        base = q + np.sign(reference - q) * REFERENCE_LEAD
        np.testing.assert_allclose(command.q, base + command.dq * DT, rtol=0, atol=1e-12)


def test_the_targets_acceleration_fed_forward_takes_the_turn_out_of_the_error(
    arm: ArmModel,
) -> None:
    """A 1 m circle at 1.5 m/s within reach, the state perfect: fed only the target's velocity
    the command aims along the tangent and misses the turn by ½ a Δt² a frame (4.1 mm RMS of
    steady error, most of it across the path, with these gains); fed its acceleration too, the
    error is about half that (2.2 mm: what is left is the joints' own curvature over a step,
    p(q + q̇Δt) − p(q) − J q̇Δt). A non-finite acceleration is taken as zero, a wrong shape
    refused."""
    centre, radius, omega = np.array([3.4, 0.0, 6.8]), 1.0, 1.5

    def motion(t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        c, s = math.cos(omega * t), math.sin(omega * t)
        position = centre + radius * np.array([0.0, s, c])
        velocity = radius * omega * np.array([0.0, c, -s])
        return position, velocity, -(omega**2) * (position - centre)

    errors = {}
    for fed in (False, True):
        tracker = TargetTracker(arm)
        q, steady = np.array([0.0, 0.3, -0.4, 0.9]), []
        tracker.reset(q)
        for k in range(300):
            position, velocity, acceleration = motion(k * DT)
            command = tracker.step(
                q, position, velocity, DT, target_acceleration=acceleration if fed else None
            )
            q = command.q
            if k >= 150:
                steady.append(np.linalg.norm(command.error))
        errors[fed] = rms(np.array(steady))
    assert 0.0035 < errors[False] < 0.005, errors
    assert errors[True] < errors[False] / 1.7, errors
    tracker = TargetTracker(arm)
    tracker.reset(np.zeros(4))
    position, velocity, _ = motion(0.0)
    plain = tracker.step(np.zeros(4), position, velocity, DT)
    tracker.reset(np.zeros(4))
    nan = tracker.step(np.zeros(4), position, velocity, DT, target_acceleration=[np.nan] * 3)
    np.testing.assert_array_equal(plain.q, nan.q)
    with pytest.raises(InputError, match="target_acceleration"):
        tracker.step(np.zeros(4), position, velocity, DT, target_acceleration=[1.0, 2.0])
