"""The distance from a point to the end effector's reach."""

import math

import numpy as np
import pytest

from ivr_pin import ArmModel
from ivr_pin.errors import InputError
from ivr_pin.workspace import reach_gap

SHOULDER = np.array([0.0, 0.0, 2.5])  # the blue joint, base frame
NEAREST = math.hypot(3.5, 3.0)  # the elbow folds at most a right angle: |q4| ≤ π/2
FARTHEST = 6.5


def test_the_reach_is_a_shell_about_the_shoulder(arm: ArmModel, rng: np.random.Generator) -> None:
    # along rays from the shoulder into the upper half-space (where links 2 and 3 can point)
    directions = rng.normal(size=(20, 3))
    directions[:, 2] = np.abs(directions[:, 2]) + 0.3
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = rng.uniform(2.0, 8.0, size=20)
    points = SHOULDER + directions * radii[:, None]
    expected = np.maximum(NEAREST - radii, 0.0) + np.maximum(radii - FARTHEST, 0.0)
    np.testing.assert_allclose(reach_gap(arm, points), expected, atol=2e-3)


def test_every_pose_the_arm_takes_is_within_reach(arm: ArmModel, rng: np.random.Generator) -> None:
    qs = rng.uniform(arm.lower, arm.upper, size=(20, arm.nq))
    points = np.array([arm.frame_position(q, "red") for q in qs])
    assert np.all(reach_gap(arm, points) < 1e-6)


def test_bad_points_are_refused(arm: ArmModel) -> None:
    with pytest.raises(InputError, match="points"):
        reach_gap(arm, [[0.0, 1.0]])
    with pytest.raises(InputError, match="points"):
        reach_gap(arm, [0.0, math.nan, 1.0])
