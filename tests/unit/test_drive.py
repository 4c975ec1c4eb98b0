"""The drive's trajectory generator and its replica: limits kept, commands replayed exactly."""

import numpy as np
import pytest

from ivr_pin.drive import DriveProfile, DriveReplica, JointReference
from ivr_pin.errors import InputError

VELOCITY = np.array([4.85, 4.85, 4.85, 4.85])
ACCELERATION = np.array([5.5, 5.6, 5.7, 53.0])
LOWER = np.array([-np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2])
UPPER = -LOWER
PROFILE = DriveProfile(VELOCITY, ACCELERATION, 0.002, LOWER, UPPER)


def command_stream(rng: np.random.Generator, frames: int) -> np.ndarray:
    """Commands a tracker might send at 30 Hz: towards random goals at up to the speed limit,
    often pressed against (and clipped to) the position limits."""
    commands, command = [], np.zeros(4)
    for k in range(frames):
        if k % 20 == 0:
            goal = rng.uniform(1.3 * LOWER, 1.3 * UPPER)  # a third of them past a limit
        command = np.clip(command + np.clip(goal - command, -0.16, 0.16), LOWER, UPPER)
        commands.append(command)
    return np.array(commands)


def test_the_reference_brakes_to_a_stop_on_the_position_limits() -> None:
    """A target moving at 2 rad/s from one limit onto the other and stopping there: with the
    limits the reference stops on it; without them it rides on past by about v²/2a (0.36 rad
    on the heavy joints), which is what they are for."""
    dt, frames = 0.002, 4000
    overshoot = {}
    for limited in (True, False):
        reference = JointReference(
            VELOCITY, ACCELERATION, *((LOWER, UPPER) if limited else (None, None))
        )
        reference.reset(LOWER)
        target, peak = LOWER.copy(), LOWER.copy()
        for _ in range(frames):
            moved = np.clip(target + 2.0 * dt, LOWER, UPPER)
            velocity = (moved - target) / dt
            target = moved
            position = reference.advance(target, velocity, dt)
            peak = np.maximum(peak, position)
            assert np.all(np.abs(reference.velocity) <= VELOCITY + 1e-12)
            assert np.all(np.abs(reference.acceleration) <= ACCELERATION + 1e-9)
        overshoot[limited] = peak - UPPER
        np.testing.assert_allclose(reference.position, UPPER, atol=1e-9)  # it gets there
    assert np.all(overshoot[True] <= 0)
    assert np.all(overshoot[False][:3] > 0.3)


def test_the_replica_replays_a_reference_fed_step_by_step(rng: np.random.Generator) -> None:
    """The replica, told each command once a frame, is the reference a drive advances every
    physics step along the interpolated command (as the World's servos do), to the bit; and
    the reference never leaves the position limits."""
    commands = command_stream(rng, 600)
    start = np.zeros(4)
    replica = DriveReplica(PROFILE, start)
    drive = JointReference(VELOCITY, ACCELERATION, LOWER, UPPER)
    drive.reset(start)
    previous, now, h = start, 0.0, PROFILE.timestep
    for frame, command in enumerate(commands, start=1):
        steps = round((frame / 30 - now) / h)  # 16 or 17
        for k in range(1, steps + 1):
            drive.advance(
                previous + (command - previous) * k / steps, (command - previous) / (steps * h), h
            )
        now += steps * h
        previous = command
        position = replica.follow(command, steps * h)
        np.testing.assert_array_equal(position, drive.position)
        np.testing.assert_array_equal(replica.velocity, drive.velocity)
        assert np.all(position >= LOWER) and np.all(position <= UPPER)
    replica.reset(np.ones(4))
    np.testing.assert_array_equal(replica.position, np.ones(4))
    np.testing.assert_array_equal(replica.velocity, np.zeros(4))
    np.testing.assert_array_equal(replica.follow(np.ones(4), 1 / 30), np.ones(4))  # at rest


@pytest.mark.parametrize(
    ("arguments", "match"),
    [
        ((-VELOCITY, ACCELERATION, 0.002, LOWER, UPPER), "velocity_limit"),
        ((VELOCITY, ACCELERATION[:3], 0.002, LOWER, UPPER), "one entry per joint"),
        ((VELOCITY, ACCELERATION, 0.0, LOWER, UPPER), "timestep"),
        ((VELOCITY, ACCELERATION, 0.002, UPPER, LOWER), "must not exceed"),
        ((VELOCITY, ACCELERATION, 0.002, LOWER, UPPER * np.nan), "upper must be finite"),
    ],
)
def test_bad_profiles_are_refused(arguments: tuple[object, ...], match: str) -> None:
    with pytest.raises(InputError, match=match):
        DriveProfile(*arguments)  # type: ignore[arg-type]


def test_bad_commands_are_refused() -> None:
    replica = DriveReplica(PROFILE, np.zeros(4))
    with pytest.raises(InputError, match="command"):
        replica.follow(np.zeros(3), 1 / 30)
    with pytest.raises(InputError, match="command"):
        replica.follow([0.0, np.nan, 0.0, 0.0], 1 / 30)
    with pytest.raises(InputError, match="interval"):
        replica.follow(np.zeros(4), float("inf"))
    with pytest.raises(InputError, match="position"):
        replica.reset(np.zeros(5))


def test_a_reference_riding_a_moving_target_is_on_it_not_a_step_ahead(
    rng: np.random.Generator,
) -> None:
    """A target moving at a steady velocity within the limits, the reference started on it
    at that velocity: after every step the reference is where the target is, to rounding.
    (Closing on the target's end-of-step position, it rode a whole step, u·dt, ahead.)"""
    for _ in range(20):
        velocity = rng.uniform(-0.8, 0.8, 4) * VELOCITY
        start = rng.uniform(-0.5, 0.5, 4)
        reference = JointReference(VELOCITY, ACCELERATION)
        reference.reset(start)
        reference.velocity = velocity.copy()
        for k in range(1, 200):
            position = reference.advance(start + velocity * (k * 0.002), velocity, 0.002)
            np.testing.assert_allclose(position, start + velocity * (k * 0.002), atol=1e-12)
        np.testing.assert_allclose(reference.velocity, velocity, atol=1e-12)
