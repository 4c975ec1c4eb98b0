"""The torque-level tracker: the stack it builds and the bounded error it acts on."""

import math

import numpy as np
import pytest

from ivr_pin.control.torque_tracker import TorqueTracker
from ivr_pin.errors import InputError
from ivr_pin.model import ArmModel

ARM = ArmModel()
Q = np.array([0.3, 0.5, -0.4, 0.8])


def test_a_far_target_asks_for_no_more_than_the_error_limit() -> None:
    tracker = TorqueTracker(ARM, null_space=False, error_limit=0.3)
    here = ARM.frame_position(Q, "end_effector")
    direction = np.array([0.6, 0.0, 0.8])
    near = tracker.step(Q, np.zeros(4), here + 0.3 * direction)
    far = tracker.step(Q, np.zeros(4), here + 30.0 * direction, [5.0, 0, 0], [9.0, 0, 0])
    # the clamped goal is the near one, and the far target's motion is not fed forward
    assert np.allclose(far.task_acceleration, near.task_acceleration, rtol=1e-12)
    stiffness = tracker.controller.gains.stiffness
    assert np.linalg.norm(near.task_acceleration) == pytest.approx(0.3 * stiffness)


def test_the_box_near_the_arm_adds_the_clearance_level_and_a_far_one_does_not() -> None:
    tracker = TorqueTracker(ARM)
    target = ARM.frame_position(Q, "end_effector")
    green = ARM.frame_position(Q, "green")
    alone = tracker.step(Q, np.zeros(4), target)
    assert math.isnan(tracker.last_clearance)
    near = tracker.step(Q, np.zeros(4), target, obstacle=green + np.array([0.0, 0.0, 1.2]))
    assert tracker.last_clearance < 1.0
    assert np.linalg.norm(near.secondary - alone.secondary) > 1.0  # the clearance pushes
    # the end effector's acceleration is the same: the clearance acts in the null space
    assert np.allclose(near.task_acceleration, alone.task_acceleration)
    assert np.linalg.norm(near.secondary_acceleration) < 1e-9
    tracker.step(Q, np.zeros(4), target, obstacle=[np.nan, 0.0, 0.0])
    assert math.isnan(tracker.last_clearance)


def test_a_malformed_tracker_or_target_is_refused() -> None:
    with pytest.raises(InputError, match="osc"):
        TorqueTracker(ARM, "pid")
    with pytest.raises(InputError, match="error_limit"):
        TorqueTracker(ARM, error_limit=0.0)
    with pytest.raises(InputError):
        TorqueTracker(ARM).step(Q, np.zeros(4), [np.nan, 0.0, 0.0])
