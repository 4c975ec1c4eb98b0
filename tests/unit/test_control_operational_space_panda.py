"""Operational-space control of a 7-joint arm: example-robot-data's Panda, fingers locked.

The closed loop runs on Pinocchio's forward dynamics (ABA, semi-implicit Euler at 2 ms) with the
model's gravity; no MuJoCo. The hand (``panda_hand_tcp``, the frame the project's Panda code
controls) holds a target while a lower level moves the elbow (``panda_link4``) in the hand's null
space, and the torques stay within the URDF's effort limits (the controller's default).
"""

from collections.abc import Callable
from dataclasses import dataclass

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

from ivr_pin import ArmModel
from ivr_pin.control.operational_space import OperationalSpaceController
from ivr_pin.control.task_level import TaskLevel
from ivr_pin.joint_vectors import FloatArray

_FULL = example_robot_data.load("panda").model
_FINGERS = [_FULL.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
PANDA = ArmModel.from_pinocchio(pin.buildReducedModel(_FULL, _FINGERS, pin.neutral(_FULL)))
HAND, ELBOW = "panda_hand_tcp", "panda_link4"
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # rad, the "ready" pose
DT = 0.002  # s

Levels = Callable[[FloatArray], list[TaskLevel]]


@dataclass
class Run:
    """What a closed-loop run did."""

    q: FloatArray
    v: FloatArray
    worst_error: float  # m, the hand's largest distance from the target after the first step
    saturated_steps: int
    steps: int
    peak_effort: float  # the largest |τ| / effort limit, before clipping
    peak_speed: float  # the largest |q̇| / velocity limit
    inside_limits: bool  # q stayed within the position limits throughout


def _simulate(
    controller: OperationalSpaceController,
    q: FloatArray,
    target: FloatArray,
    seconds: float,
    levels: Levels | None = None,
) -> Run:
    """Integrate the Panda under the controller by Pinocchio's ABA (semi-implicit Euler)."""
    model, data = PANDA.model, PANDA.model.createData()
    v = np.zeros(PANDA.nq)
    steps, worst, saturated, effort, speed, inside = round(seconds / DT), 0.0, 0, 0.0, 0.0, True
    for _ in range(steps):
        command = controller.step(q, v, target, lower_levels=levels(q) if levels else ())
        assert (np.abs(command.tau) <= controller.effort_limit).all()
        saturated += command.saturated
        raw = command.task + command.secondary
        effort = max(effort, float((np.abs(raw) / controller.effort_limit).max()))
        v = v + DT * pin.aba(model, data, q, v, command.tau)
        q = q + DT * v
        worst = max(worst, float(np.linalg.norm(PANDA.frame_position(q, HAND) - target)))
        speed = max(speed, float((np.abs(v) / PANDA.velocity_limit).max()))
        inside = inside and bool(((q > PANDA.lower) & (q < PANDA.upper)).all())
    return Run(q, v, worst, saturated, steps, effort, speed, inside)


def _hand_acceleration(q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
    """ẍ of the hand under ``tau``, by ABA and the frame's classical acceleration."""
    model, data = PANDA.model, PANDA.model.createData()
    a = pin.aba(model, data, q, v, tau)
    pin.forwardKinematics(model, data, q, v, a)
    return np.array(
        pin.getFrameClassicalAcceleration(model, data, PANDA.frame_id(HAND), LWA).linear
    )


def test_the_panda_is_seven_joints_and_the_controller_takes_its_urdf_effort_limits() -> None:
    assert PANDA.nq == 7
    controller = OperationalSpaceController(PANDA, HAND)
    np.testing.assert_array_equal(controller.effort_limit, [87.0] * 4 + [12.0] * 3)
    np.testing.assert_array_equal(controller.effort_limit, PANDA.effort_limit)
    assert np.linalg.norm(PANDA.model.gravity.linear - [0.0, 0.0, -9.81]) < 1e-12
    command = controller.step(READY, np.zeros(7), PANDA.frame_position(READY, HAND))
    assert command.tau.shape == command.task.shape == command.secondary.shape == (7,)
    assert command.task_acceleration.shape == command.secondary_acceleration.shape == (3,)
    # at rest on the target the torque is the gravity compensation
    gravity = pin.computeGeneralizedGravity(PANDA.model, PANDA.model.createData(), READY)
    np.testing.assert_allclose(command.tau, gravity, atol=1e-9)


def test_the_hand_reaches_and_holds_a_nearby_target_against_gravity() -> None:
    controller = OperationalSpaceController(PANDA, HAND)
    target = PANDA.frame_position(READY + 0.2 * np.array([1, 1, -1, 1, 1, -1, 1]), HAND)
    start_error = np.linalg.norm(PANDA.frame_position(READY, HAND) - target)
    assert start_error > 0.04  # m
    run = _simulate(controller, READY.copy(), target, 3.0)
    assert np.linalg.norm(PANDA.frame_position(run.q, HAND) - target) < 1e-4  # m
    assert np.abs(run.v).max() < 1e-3  # rad/s: the self-motion has come to rest too
    assert run.saturated_steps <= run.steps // 100 and run.peak_effort < 1.5
    assert run.inside_limits and run.peak_speed < 1.0  # of the velocity limits


def _joint_one(q: FloatArray) -> list[TaskLevel]:
    """Joint 1 should turn at 0.3 rad/s."""
    return [TaskLevel(np.eye(7)[:1], np.array([0.3]), name="joint 1")]


def _elbow_sideways(q: FloatArray) -> list[TaskLevel]:
    """The elbow should move along y (out of the ready pose's plane) at 5 cm/s."""
    return [TaskLevel(PANDA.frame_jacobian(q, ELBOW)[1:2], np.array([0.05]), name="elbow y")]


@pytest.mark.parametrize("levels", [_joint_one, _elbow_sideways], ids=["joint 1", "elbow y"])
def test_a_lower_level_moves_the_elbow_while_the_hand_holds(levels: Levels) -> None:
    controller = OperationalSpaceController(PANDA, HAND)
    target = PANDA.frame_position(READY, HAND)
    start_elbow = PANDA.frame_position(READY, ELBOW)
    run = _simulate(controller, READY.copy(), target, 2.0, levels)
    moved = float(np.linalg.norm(PANDA.frame_position(run.q, ELBOW) - start_elbow))
    assert moved > 0.05, f"the elbow moved {moved:.3f} m"  # m
    assert np.abs(run.q - READY).max() > 0.1  # rad
    assert run.worst_error < 2e-3, f"the hand strayed {run.worst_error:.2e} m"
    assert run.saturated_steps <= run.steps // 100 and run.peak_effort < 1.5
    assert run.inside_limits and run.peak_speed < 1.0  # of the velocity limits


def test_only_the_dynamically_consistent_projector_keeps_the_secondary_torque_off_the_hand() -> (
    None
):
    rng = np.random.default_rng(7)
    controllers = {
        kind: OperationalSpaceController(PANDA, HAND, projector=kind)
        for kind in ("dynamic", "kinematic")
    }
    leaks: dict[str, list[float]] = {"dynamic": [], "kinematic": []}
    for _ in range(400):
        q = rng.uniform(PANDA.lower, PANDA.upper)
        v = rng.uniform(-0.5, 0.5, 7) * PANDA.velocity_limit
        levels = [
            TaskLevel(PANDA.frame_jacobian(q, ELBOW), rng.normal(scale=0.2, size=3), name="elbow"),
            TaskLevel(rng.normal(size=(2, 7)), rng.normal(size=2), name="two rows"),
        ]
        target = PANDA.frame_position(q, HAND) + rng.normal(scale=0.05, size=3)
        jacobian = PANDA.frame_jacobian(q, HAND)
        # the largest hand acceleration a unit torque can cause, 1/(kg m)
        gain = float(np.linalg.norm(jacobian @ np.linalg.inv(PANDA.mass_matrix(q)), 2))
        for kind, controller in controllers.items():
            command = controller.step(q, v, target, lower_levels=levels)
            if command.damping > 0:
                continue
            assert np.linalg.norm(command.secondary) > 0
            # the secondary torque's effect on the hand, by ABA (linear in τ: the drift cancels)
            effect = _hand_acceleration(
                q, v, command.task + command.secondary
            ) - _hand_acceleration(q, v, command.task)
            scale = gain * float(np.linalg.norm(command.secondary))
            np.testing.assert_allclose(
                command.secondary_acceleration, effect, atol=1e-9 * (scale + 1.0)
            )
            leaks[kind].append(float(np.linalg.norm(command.secondary_acceleration)) / scale)
    assert len(leaks["dynamic"]) >= 360 and len(leaks["kinematic"]) >= 360
    assert max(leaks["dynamic"]) <= 1e-9
    # I - J⁺J lets the secondary torque accelerate the hand: by a good fraction of its effect
    assert np.median(leaks["kinematic"]) > 0.1 and min(leaks["kinematic"]) > 1e-3
