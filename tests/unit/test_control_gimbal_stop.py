"""Joint 2 kept off its stops, which are the gimbal lock: the stall a soak found there is left."""

import dataclasses
import math

import numpy as np

from ivr_pin import ArmModel
from ivr_pin.control import JointLimits, TargetTracker
from ivr_pin.control.reach_detour import DetourParameters
from ivr_pin.control.variants import null_space_controller
from ivr_pin.runs.loop import GIMBAL_STOP_MARGIN_RAD, stack_limits

ACCELERATION = (5.49, 5.63, 5.69, 52.9)
"""rad/s², the World drive's."""
# seed 0's soak at 157 s (strict QP): the arm on joint 2's −π/2 stop, 0.24 m short of the sphere
STALLED = np.array([1.8195, -1.5708, -0.5509, 1.351])
SPHERE = np.array([-2.859, -2.941, 5.191])
BOX = np.array([-1.387, -2.99, 4.231])


def error_after(
    arm: ArmModel, limits: JointLimits, steps: int = 90, detour: DetourParameters | None = None
) -> float:
    """The end effector's distance from the sphere after ``steps`` strict-QP steps (3 s), the
    commands fed back as the joints (kinematic: no drive, no vision)."""
    tracker = TargetTracker(
        arm, null_space=null_space_controller("qp-strict", limits), limits=limits, detour=detour
    )
    tracker.reset(STALLED)
    q = STALLED
    for _ in range(steps):
        command = tracker.step(q, SPHERE, np.zeros(3), 1 / 30, obstacle=BOX)
        q = command.q
    return float(np.linalg.norm(arm.frame_position(q, "red") - SPHERE))


def test_on_joint_2_s_stop_the_strict_qp_stalls_and_off_it_reaches_the_sphere(
    arm: ArmModel,
) -> None:
    urdf = JointLimits.from_arm(arm)
    on_the_stop = dataclasses.replace(urdf, acceleration=ACCELERATION)
    never = DetourParameters(stall_error=math.inf)
    # the stall: the answer is zero, 0.24 m short (left only by a detour, below)
    assert error_after(arm, on_the_stop, detour=never) > 0.2
    assert error_after(arm, stack_limits(urdf, ACCELERATION), detour=never) < 0.01


def test_on_joint_2_s_stop_the_stall_is_left_by_a_detour(arm: ArmModel) -> None:
    on_the_stop = dataclasses.replace(JointLimits.from_arm(arm), acceleration=ACCELERATION)
    assert error_after(arm, on_the_stop) < 0.01


def test_the_loop_s_limits_narrow_joint_2_only_and_carry_the_acceleration(arm: ArmModel) -> None:
    urdf = JointLimits.from_arm(arm)
    limits = stack_limits(urdf, ACCELERATION)
    assert limits.acceleration == ACCELERATION
    np.testing.assert_allclose(
        np.subtract(limits.lower, urdf.lower), [0, GIMBAL_STOP_MARGIN_RAD, 0, 0]
    )
    np.testing.assert_allclose(
        np.subtract(urdf.upper, limits.upper), [0, GIMBAL_STOP_MARGIN_RAD, 0, 0]
    )
