"""The acceleration window: the QP stacks' steps stay within a·Δt of the last one, the limits
win where the two do not meet, and the damper's rows stay feasible when zero is out of reach."""

import dataclasses

import numpy as np
import pytest
from stack_cases import DT

from ivr_pin import ArmModel, InputError
from ivr_pin.control import (
    JointLimits,
    LinearInequalities,
    StackProjector,
    StrictStackQP,
    TaskLevel,
    WeightedStackQP,
    step_bounds,
)
from ivr_pin.control.limit_kernels import step_bounds_kernel
from ivr_pin.control.limits import limits_array, window_from
from ivr_pin.control.variants import null_space_controller

ACCELERATION = (5.5, 5.6, 5.7, 53.0)
"""rad/s²: the World's drive (0.7 of each effort limit over the joint's largest inertia)."""


def windowed(arm: ArmModel) -> JointLimits:
    return dataclasses.replace(JointLimits.from_arm(arm), acceleration=ACCELERATION)


def stopping_speed(room: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """rad/s: the fastest a joint may head for a stop ``room`` rad away and still stop on it,
    braking at ``acceleration`` in steps of DT (the drive's discrete v_stop)."""
    half = 0.5 * acceleration * DT
    speed: np.ndarray = np.sqrt(2 * acceleration * np.maximum(room, 0.0) + half * half) - half
    return speed


def test_the_window_narrows_the_interval_and_the_limits_win_where_they_do_not_meet(
    arm: ArmModel,
) -> None:
    limits = windowed(arm)
    rng = np.random.default_rng(3)
    array = limits_array(limits).copy()
    acceleration = np.array(ACCELERATION)
    reach = acceleration * DT
    for _ in range(500):
        q = rng.uniform(arm.lower - 0.05, arm.upper + 0.05)
        centre = rng.uniform(-6.0, 6.0, 4)
        window_from(array, centre)
        plain = step_bounds(JointLimits.from_arm(arm), q, DT)
        lower, upper = np.empty(4), np.empty(4)
        step_bounds_kernel(array, q, DT, lower, upper)
        assert (lower <= upper).all()
        # never outside the position and velocity interval
        assert (lower >= plain.lower - 1e-12).all() and (upper <= plain.upper + 1e-12).all()
        # no faster towards a stop than the drive can brake for it within the room left
        braked_upper = np.maximum(
            plain.lower, np.minimum(plain.upper, stopping_speed(arm.upper - q, acceleration))
        )
        braked_lower = np.minimum(
            braked_upper,
            np.maximum(plain.lower, -stopping_speed(q - arm.lower, acceleration)),
        )
        assert (upper <= braked_upper + 1e-12).all() and (lower >= braked_lower - 1e-12).all()
        meets = (centre - reach <= braked_upper) & (centre + reach >= braked_lower)
        # where the window meets that interval: their intersection
        np.testing.assert_allclose(lower[meets], np.maximum(braked_lower, centre - reach)[meets])
        np.testing.assert_allclose(upper[meets], np.minimum(braked_upper, centre + reach)[meets])
        # where it does not: the end of the interval nearest the window, alone
        above = centre - reach > braked_upper
        np.testing.assert_allclose(lower[above], braked_upper[above])
        np.testing.assert_allclose(upper[above], braked_upper[above])
        below = centre + reach < braked_lower
        np.testing.assert_allclose(upper[below], braked_lower[below])
    # the limits without acceleration: no window whatever the centre row holds
    plain_array = limits_array(JointLimits.from_arm(arm)).copy()
    window_from(plain_array, np.full(4, 4.0))
    q = np.zeros(4)
    lower, upper = np.empty(4), np.empty(4)
    step_bounds_kernel(plain_array, q, DT, lower, upper)
    np.testing.assert_allclose(upper, arm.velocity_limit)


def test_a_joint_heading_for_its_stop_is_slowed_in_time_to_stop_on_it(arm: ArmModel) -> None:
    # joint 1 from 1.5 rad below its +π stop at 3 rad/s: a stack that steps at the drive's
    # acceleration brakes from where braking still stops it, and never passes the stop
    controller = StrictStackQP(windowed(arm))
    q = np.array([np.pi - 1.5, 0.3, 0.2, 0.4])
    controller._recentre(np.array([3.0, 0.0, 0.0, 0.0]))
    level = TaskLevel(np.eye(4)[:1], np.array([4.85]))  # joint 1 as fast as it may go
    speeds = []
    for _ in range(60):
        step = controller.step([level], q, DT)
        assert step.solved
        # the drive, at its acceleration, could still stop on the limit from here
        room = np.pi - (q[0] + step.dq[0] * DT)
        assert step.dq[0] <= stopping_speed(np.array([room]), np.array(ACCELERATION[:1]))[0] + 0.2
        speeds.append(step.dq[0])
        q = step.q
    assert q[0] <= np.pi + 1e-9 and np.pi - q[0] < 0.05  # stopped on it
    assert max(speeds) > 3.0 and abs(speeds[-1]) < 0.2  # it went fast, and braked


@pytest.mark.parametrize("kind", [StrictStackQP, WeightedStackQP])
def test_a_qp_stack_changes_its_velocity_by_at_most_a_dt_a_step(
    arm: ArmModel, kind: type[StrictStackQP] | type[WeightedStackQP]
) -> None:
    limits = windowed(arm)
    reach = np.array(ACCELERATION) * DT
    rng = np.random.default_rng(4)
    controller = kind(limits)
    q = np.array([0.3, 0.5, -0.4, 0.7])
    previous = np.zeros(4)
    changed = 0.0
    for _ in range(150):
        # targets that jump about: without the window the velocity would follow them at once
        v = rng.uniform(-3.0, 3.0, 3)
        levels = [
            TaskLevel(arm.frame_jacobian(q, "red"), v),
            TaskLevel(np.eye(4), rng.uniform(-1, 1, 4), 0.1),
        ]
        step = controller.step(levels, q, DT)
        assert step.solved
        bounds = step_bounds(JointLimits.from_arm(arm), q, DT)
        assert bounds.violation(step.dq) <= 1e-9
        change = np.abs(step.dq - previous)
        # within the window, or as close as the position limits let it be
        assert (change <= reach + 1e-9).all() or bounds.violation(previous) > 0.0
        changed = max(changed, float((change / reach).max()))
        previous = step.dq.copy()
        q = step.q
    assert changed > 0.9  # the window was reached: the test could fail
    # reset: at rest again, the next step starts from zero velocity
    controller.reset()
    levels = [TaskLevel(arm.frame_jacobian(q, "red"), np.array([3.0, 0.0, 0.0]))]
    assert (np.abs(controller.step(levels, q, DT).dq) <= reach + 1e-9).all()


def test_without_acceleration_and_in_the_projector_there_is_no_window(arm: ArmModel) -> None:
    q = np.array([0.3, 0.5, -0.4, 0.7])
    levels = [TaskLevel(arm.frame_jacobian(q, "red"), np.array([6.0, -3.0, 3.0]))]
    reach = np.array(ACCELERATION) * DT
    for controller in (StrictStackQP(JointLimits.from_arm(arm)), StackProjector(windowed(arm))):
        step = controller.step(levels, q, DT)
        assert np.abs(step.dq[:3]).max() > 3 * reach[0]  # beyond one step's a·Δt
    windowed_step = StrictStackQP(windowed(arm)).step(levels, q, DT)
    assert (np.abs(windowed_step.dq) <= reach + 1e-9).all()


def test_rows_that_contradict_are_relaxed_to_the_slowest_velocity_of_a_window_without_zero(
    arm: ArmModel,
) -> None:
    # moving at 3 rad/s on joint 1: the window [3 - 0.18, 3 + 0.18] holds no zero, and rows
    # q̇₁ ≤ 1 and -q̇₁ ≤ -4 can hold neither alone nor together
    q = np.array([0.3, 0.5, -0.4, 0.7])
    levels = [TaskLevel(arm.frame_jacobian(q, "red"), np.array([0.5, -0.2, 0.1]))]
    rows = LinearInequalities(np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]]), np.array([1.0, -4.0]))
    for kind in (WeightedStackQP, StrictStackQP):
        controller = kind(windowed(arm))
        controller._recentre(np.array([3.0, 0.0, 0.0, 0.0]))
        step = controller.step(levels, q, DT, rows)
        assert step.solved and step.relaxed >= 1, step.status
        assert controller.solver_failures == 0
        # the slowest joint-1 velocity the window allows
        assert step.dq[0] == pytest.approx(3.0 - ACCELERATION[0] * DT, abs=1e-7)


def test_the_loop_s_controllers_get_the_drive_s_acceleration(arm: ArmModel) -> None:
    controller = null_space_controller("qp-strict", windowed(arm))
    assert isinstance(controller, StrictStackQP)
    assert controller.limits.acceleration == ACCELERATION
    band = controller.lower_level_limits
    assert band is not None and band.acceleration == ACCELERATION


@pytest.mark.parametrize("bad", [(1.0, 1.0, 1.0), (1.0, 0.0, 1.0, 1.0), (1.0, np.inf, 1, 1)])
def test_bad_accelerations_are_refused(arm: ArmModel, bad: tuple[float, ...]) -> None:
    with pytest.raises(InputError, match="acceleration"):
        dataclasses.replace(JointLimits.from_arm(arm), acceleration=bad)
