"""The joint fit told the commands and the drive: its prediction is where the drive has gone;
and a pose on joint 1's seam read on the track's side."""

import math

import numpy as np
import pytest
from test_joint_state import CAMERAS, angle_error, observe

from ivr_pin import ArmModel
from ivr_pin.drive import DriveProfile, DriveReplica
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.vision.joint_state import JointStateEstimator
from ivr_pin.vision.link_angles import pose_from_links


@pytest.fixture(scope="module")
def drive(arm: ArmModel) -> DriveProfile:
    # the World's drive: 0.97 of the URDF's speeds, accelerations from the effort limits
    return DriveProfile(
        0.97 * arm.velocity_limit, np.array([5.5, 5.6, 5.7, 53.0]), 0.002, arm.lower, arm.upper
    )


def fast_commands(start: np.ndarray, frames: int) -> list[np.ndarray]:
    """A controller's commands far ahead of what the drive can do: 3 rad/s from rest at once."""
    rate = np.array([3.0, -2.0, 2.5, 3.0])
    return [start + rate * min(k, 12) / 30 for k in range(1, frames + 1)]


def test_with_nothing_seen_the_estimate_is_the_drives_reference(
    arm: ArmModel, drive: DriveProfile
) -> None:
    """Every moving sphere hidden and commands the drive cannot keep up with: the estimate is
    the drive's reference replayed from the commands (which lags them by up to 0.5 rad here),
    not the commands; without the drive it is the commands."""
    start = np.array([-1.2, 0.4, -0.6, -0.9])
    hidden = {name: {s: None for s in JOINT_SPHERES} for name in CAMERAS}
    replica = DriveReplica(drive, start)
    told = JointStateEstimator(arm, CAMERAS, drive=drive)
    untold = JointStateEstimator(arm, CAMERAS)
    lag = 0.0
    for estimator in (told, untold):
        estimator.reset(start)
        estimator.update(observe(arm, start), t=0.0)
    for k, command in enumerate(fast_commands(start, 20), start=1):
        reference = replica.follow(command, 1 / 30)
        lag = max(lag, float(np.max(np.abs(command - reference))))
        np.testing.assert_allclose(
            told.update(hidden, t=k / 30, q_command=command).q, reference, atol=1e-12
        )
        np.testing.assert_allclose(
            untold.update(hidden, t=k / 30, q_command=command).q,
            np.clip(command, arm.lower, arm.upper),
            atol=1e-12,
        )
    assert lag > 0.3


def test_two_pixels_and_the_drive_hold_four_joints_the_commands_outrun(
    arm: ArmModel, drive: DriveProfile
) -> None:
    """Green seen by camera2 alone and red hidden in both views while the arm is driven hard
    (the drive 0.5 rad behind the commands): with the drive the fit stays on the arm; taking
    the commands for the arm it follows them, 0.7 rad off."""
    rng = np.random.default_rng(3)
    hidden = (("camera1", "green"), ("camera1", "red"), ("camera2", "red"))
    start = np.array([0.9, 0.6, -0.3, -1.3])
    worst = {}
    for with_drive in (True, False):
        estimator = JointStateEstimator(arm, CAMERAS, drive=drive if with_drive else None)
        estimator.reset(start)
        replica = DriveReplica(drive, start)
        worst[with_drive] = 0.0
        for k, command in enumerate(fast_commands(start, 20), start=1):
            q = replica.follow(command, 1 / 30)  # the arm rides on its drive's reference
            fit = estimator.update(observe(arm, q, rng, 0.3, hidden), t=k / 30, q_command=command)
            worst[with_drive] = max(worst[with_drive], float(np.abs(angle_error(fit.q, q)).max()))
    assert worst[True] < 0.03  # measured 0.018 (0.3 px of noise on two pixels)
    assert worst[False] > 0.3  # measured 0.74


def test_a_pose_on_the_seam_is_read_on_the_tracks_side(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    """Joint 1 at its stop at ±π (or sunk 1e-3 rad past it, as MuJoCo's soft stops let it):
    atan2 reads the link directions as the seam's other side, and the twin nearer the hint is
    then the mirror pose, π away. The closed form takes the reading on the hint's side."""
    for _ in range(200):
        side = rng.choice([-1.0, 1.0])
        q = rng.uniform(arm.lower, arm.upper)
        q[0] = side * (math.pi + rng.uniform(-1e-3, 1e-3))
        q[3] = rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 1.4)  # joint 1 shows through red
        positions = arm.frame_positions(q)
        v = positions["green"] - positions["blue"]
        w = positions["red"] - positions["green"]
        hint = q[0] - side * rng.uniform(0.0, 0.5)  # the track, approaching the stop
        pose = pose_from_links(v, w, hint)
        assert pose is not None
        np.testing.assert_allclose(pose, q, atol=1e-9)
