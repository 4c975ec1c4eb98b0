"""The World's torque drive and the arm's encoders, on MuJoCo's physics."""

import numpy as np
import pinocchio as pin
import pytest

from ivr_pin.control.operational_space import OperationalSpaceController
from ivr_pin.errors import InputError, SimulationError
from ivr_pin.sim import JointEncoders, World


@pytest.fixture(scope="module")
def world() -> World:
    return World(actuation="torque", light_sweep=False)


def test_with_no_torque_the_arm_falls_as_pinocchios_forward_dynamics_say(world: World) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(world.arm.lower * 0.8, world.arm.upper * 0.8)
        world.reset(q)
        world.apply_torque(np.zeros(4))
        expected = pin.aba(
            world.arm.model, world.arm.model.createData(), q, np.zeros(4), np.zeros(4)
        )
        # one semi-implicit step from rest: v = h qdd (no gravity compensation in this drive)
        assert np.allclose(world.joint_velocity, world.timestep * expected, rtol=1e-9, atol=1e-12)


def test_the_gravity_torque_holds_the_arm_still(world: World) -> None:
    q = np.array([0.4, 0.9, -0.6, 0.7])
    world.reset(q)
    gravity = world.arm.gravity_torque(q)
    assert np.abs(gravity).max() > 50  # there is weight to carry
    world.apply_torque(gravity, steps=200)
    assert np.abs(world.joint_position - q).max() < 1e-9
    assert world.torque_steps == 200 and world.saturated_torque_steps == 0


def test_torques_beyond_the_effort_limit_are_clipped_and_counted(world: World) -> None:
    world.reset(np.zeros(4))
    world.apply_torque([5000.0, 0.0, 0.0, 0.0], steps=3)
    assert world.saturated_torque_steps == 3
    # joint 1 (about z) carries no weight: its acceleration is the clipped torque's
    inertia = world.arm.mass_matrix(np.zeros(4))[0, 0]
    assert world.joint_velocity[0] == pytest.approx(3 * world.timestep * 1000.0 / inertia, rel=1e-6)
    world.reset(np.zeros(4))
    assert world.saturated_torque_steps == 0


def test_the_operational_space_controller_holds_a_target_on_mujocos_physics(world: World) -> None:
    world.reset(np.array([0.0, 0.2, 0.1, 0.2]))
    controller = OperationalSpaceController(world.arm)
    target = world.arm.frame_position(np.array([0.3, 0.5, -0.4, 0.8]), "end_effector")
    encoders = JointEncoders(world)
    for _ in range(1000):
        reading = encoders.read()
        world.apply_torque(controller.step(reading.q, reading.v, target).tau)
    reached = world.arm.frame_position(world.truth().q, "end_effector")
    assert np.linalg.norm(reached - target) < 1e-4
    assert world.saturated_torque_steps < 100


def test_the_drives_refuse_each_others_commands(world: World) -> None:
    with pytest.raises(SimulationError, match="apply_torque"):
        world.step(np.zeros(4), 0.1)
    with World(light_sweep=False) as servo, pytest.raises(SimulationError, match="torque-driven"):
        servo.apply_torque(np.zeros(4))
    with pytest.raises(InputError, match="actuation"):
        World(actuation="hydraulic")


@pytest.mark.parametrize(
    ("tau", "steps"),
    [(np.zeros(3), 1), ([0.0, np.nan, 0.0, 0.0], 1), (np.zeros(4), 0), (np.zeros(4), 1.5)],
)
def test_malformed_torques_are_refused(world: World, tau: object, steps: object) -> None:
    with pytest.raises(InputError):
        world.apply_torque(tau, steps)  # type: ignore[arg-type]


def test_encoders_read_the_truth_with_seeded_noise_in_counts(world: World) -> None:
    q = np.array([0.1, -0.2, 0.3, -0.4])
    world.reset(q)
    assert np.array_equal(JointEncoders(world).read().q, q)
    resolution = 2 * np.pi / 2**12
    noisy = [JointEncoders(world, 1e-3, 1e-2, resolution, seed=7).read() for _ in range(2)]
    assert np.array_equal(noisy[0].q, noisy[1].q) and np.array_equal(noisy[0].v, noisy[1].v)
    counts = noisy[0].q / resolution
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert np.abs(noisy[0].q - q).max() < 5e-3 + resolution
    other = JointEncoders(world, 1e-3, 1e-2, 0.0, seed=8).read()
    assert not np.array_equal(other.v, noisy[0].v)
    with pytest.raises(InputError, match="resolution"):
        JointEncoders(world, resolution=-1.0)
