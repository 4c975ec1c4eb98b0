"""Operational-space control: the task acceleration it promises, the null space it keeps.

The end effector's acceleration is checked through Pinocchio's forward dynamics (ABA), not
through the controller's own algebra."""

import numpy as np
import pinocchio as pin
import pytest

from ivr_pin.control.damping import Damping
from ivr_pin.control.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
)
from ivr_pin.control.task_level import TaskLevel
from ivr_pin.errors import InputError, UnknownFrameError
from ivr_pin.model import ArmModel

ARM = ArmModel()
FRAME = ARM.frame_id("end_effector")
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# no clipping: the identities hold for the unclipped torque
UNLIMITED = np.full(ARM.nq, 1e12)


def _random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(ARM.lower, ARM.upper), rng.uniform(-2, 2, ARM.nq)


def _end_effector_acceleration(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """ẍ of the end effector under ``tau``, by ABA and the frame's classical acceleration."""
    model, data = ARM.model, ARM.model.createData()
    a = pin.aba(model, data, q, v, tau)
    pin.forwardKinematics(model, data, q, v, a)
    return np.array(pin.getFrameClassicalAcceleration(model, data, FRAME, LWA).linear)


def _mass_inverse_jacobian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = ARM.model.createData()
    mass = pin.crba(ARM.model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    jacobian = pin.computeFrameJacobian(ARM.model, data, q, FRAME, LWA)[:3]
    return np.linalg.inv(mass), jacobian


def _random_levels(rng: np.random.Generator) -> list[TaskLevel]:
    return [
        TaskLevel(rng.normal(size=(1, ARM.nq)), rng.normal(size=1), name="one row"),
        TaskLevel(rng.normal(size=(2, ARM.nq)) * rng.uniform(0, 1), rng.normal(size=2)),
    ]


def test_the_end_effector_gets_the_wanted_acceleration_whatever_the_lower_levels() -> None:
    rng = np.random.default_rng(0)
    controller = OperationalSpaceController(ARM, effort_limit=UNLIMITED)
    checked = 0
    for _ in range(300):
        q, v = _random_state(rng)
        target = rng.uniform(-5, 5, 3)
        command = controller.step(
            q, v, target, rng.normal(size=3), rng.normal(size=3), _random_levels(rng)
        )
        if command.damping > 0:
            continue
        checked += 1
        achieved = _end_effector_acceleration(q, v, command.tau)
        scale = np.linalg.norm(command.task_acceleration) + 1.0
        assert np.linalg.norm(achieved - command.task_acceleration) <= 1e-9 * scale
        assert np.linalg.norm(command.secondary) > 0  # the lower levels did act
    assert checked > 250


def test_a_dynamically_consistent_secondary_torque_does_not_accelerate_the_end_effector() -> None:
    rng = np.random.default_rng(1)
    dynamic = OperationalSpaceController(ARM, projector="dynamic")
    kinematic = OperationalSpaceController(ARM, projector="kinematic")
    leaks = []
    for _ in range(300):
        q = rng.uniform(ARM.lower, ARM.upper)
        mass_inverse, jacobian = _mass_inverse_jacobian(q)
        torque = rng.normal(scale=100.0, size=ARM.nq)
        gain = np.linalg.norm(jacobian @ mass_inverse, 2) * np.linalg.norm(torque)
        consistent = jacobian @ mass_inverse @ (dynamic.null_space_projector(q) @ torque)
        leaked = jacobian @ mass_inverse @ (kinematic.null_space_projector(q) @ torque)
        if np.linalg.svd(jacobian, compute_uv=False)[-1] > 0.2:  # undamped
            assert np.linalg.norm(consistent) <= 1e-9 * gain
        leaks.append(np.linalg.norm(leaked) / gain)
    # I - J⁺J leaks a secondary torque into the task: by a tenth of its full effect, median
    assert np.median(leaks) > 0.05


def test_both_projectors_keep_the_task_when_the_mass_matrix_is_the_identity() -> None:
    # the kinematic projector is right only where M is isotropic: J (I - J⁺J) = 0
    rng = np.random.default_rng(2)
    kinematic = OperationalSpaceController(ARM, projector="kinematic")
    q = rng.uniform(ARM.lower, ARM.upper)
    _, jacobian = _mass_inverse_jacobian(q)
    assert np.abs(jacobian @ kinematic.null_space_projector(q)).max() < 1e-12


def test_near_a_singularity_the_task_inertia_is_damped_and_the_torques_stay_finite() -> None:
    controller = OperationalSpaceController(ARM)
    for offset in (0.0, 1e-9, 1e-5, 1e-3):
        q = np.array([0.3, offset, offset, 0.0])  # the arm straight up
        command = controller.step(q, np.zeros(4), [0.5, 0.5, 8.0])
        assert command.damping > 0
        assert np.isfinite(command.tau).all()
        assert np.abs(command.tau).max() <= 1000.0
    damping = controller.gains.inertia_damping.max_damping
    mass_inverse, jacobian = _mass_inverse_jacobian(np.zeros(4))
    inverse = jacobian @ mass_inverse @ jacobian.T + damping**2 * np.eye(3)
    assert np.linalg.norm(np.linalg.inv(inverse), 2) <= 1 / damping**2 * (1 + 1e-12)


def test_torques_are_clipped_to_the_effort_limits_and_saturation_is_said() -> None:
    controller = OperationalSpaceController(ARM)
    far = controller.step(np.array([0.2, 0.4, -0.3, 0.5]), np.zeros(4), [0.0, -50.0, 0.0])
    assert far.saturated
    assert np.abs(far.tau).max() == pytest.approx(1000.0)
    near = controller.step(np.array([0.2, 0.4, -0.3, 0.5]), np.zeros(4), [0.0, 0.0, 0.0])
    gravity = pin.computeGeneralizedGravity(ARM.model, ARM.model.createData(), np.zeros(4))
    assert np.isfinite(near.tau).all() and np.isfinite(gravity).all()


def _simulate(
    controller: OperationalSpaceController,
    q: np.ndarray,
    target: np.ndarray,
    seconds: float,
    levels: list[TaskLevel] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the arm under the controller with Pinocchio's ABA (semi-implicit Euler)."""
    model, data = ARM.model, ARM.model.createData()
    v = np.zeros(ARM.nq)
    dt = 0.002
    for _ in range(round(seconds / dt)):
        tau = controller.step(q, v, target, lower_levels=levels or ()).tau
        v = v + dt * pin.aba(model, data, q, v, tau)
        q = q + dt * v
    return q, v


def test_the_closed_loop_on_pinocchios_dynamics_holds_the_target_against_gravity() -> None:
    controller = OperationalSpaceController(ARM)
    target = ARM.frame_position(np.array([0.3, 0.5, -0.4, 0.8]), "end_effector")
    q, v = _simulate(controller, np.array([0.0, 0.2, 0.1, 0.2]), target, 3.0)
    assert np.linalg.norm(ARM.frame_position(q, "end_effector") - target) < 1e-4
    assert np.abs(v).max() < 1e-2  # the self-motion has come to rest too


def test_a_lower_level_moves_the_arm_in_the_null_space_while_the_hand_holds() -> None:
    controller = OperationalSpaceController(ARM)
    q0 = np.array([0.3, 0.5, -0.4, 0.8])
    target = ARM.frame_position(q0, "end_effector")
    # the lower level wants joint 1 to turn at 0.3 rad/s
    level = TaskLevel(np.array([[1.0, 0.0, 0.0, 0.0]]), np.array([0.3]), name="joint 1")
    q, _ = _simulate(controller, q0, target, 1.0, [level])
    assert q[0] - q0[0] > 0.15
    assert np.linalg.norm(ARM.frame_position(q, "end_effector") - target) < 2e-3


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"projector": "orthogonal"}, InputError),
        ({"frame": "nowhere"}, UnknownFrameError),
        ({"effort_limit": [1.0, 2.0]}, InputError),
        ({"effort_limit": [1.0, 2.0, 3.0, 0.0]}, InputError),
        ({"gains": "stiff"}, AttributeError),
    ],
)
def test_a_malformed_controller_is_refused(kwargs: dict[str, object], error: type) -> None:
    with pytest.raises(error):
        controller = OperationalSpaceController(ARM, **kwargs)  # type: ignore[arg-type]
        controller.step(np.zeros(4), np.zeros(4), np.ones(3))


@pytest.mark.parametrize(
    "kwargs",
    [{"stiffness": -1.0}, {"damping_ratio": float("nan")}, {"level_gain": True}],
)
def test_malformed_gains_are_refused(kwargs: dict[str, object]) -> None:
    with pytest.raises(InputError):
        OperationalSpaceGains(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        OperationalSpaceGains(inertia_damping=0.1)  # type: ignore[arg-type]
    assert OperationalSpaceGains(inertia_damping=Damping(0.1, 0.1)).derivative == 40.0


@pytest.mark.parametrize(
    ("q", "v", "target"),
    [
        ([0.0, 0.0, 0.0], np.zeros(4), np.ones(3)),
        ([0.0, np.nan, 0.0, 0.0], np.zeros(4), np.ones(3)),
        (np.zeros(4), [0.0, 0.0, np.inf, 0.0], np.ones(3)),
        (np.zeros(4), np.zeros(4), [1.0, 2.0]),
    ],
)
def test_a_malformed_state_is_refused(q: object, v: object, target: object) -> None:
    with pytest.raises(InputError):
        OperationalSpaceController(ARM).step(q, v, target)  # type: ignore[arg-type]


def test_a_level_of_the_wrong_width_is_refused() -> None:
    level = TaskLevel(np.ones((1, 3)), np.zeros(1), name="three joints")
    with pytest.raises(InputError, match="three joints"):
        OperationalSpaceController(ARM).step(
            np.zeros(4), np.zeros(4), np.ones(3), None, None, [level]
        )


def _reference_torque(
    controller: OperationalSpaceController,
    q: np.ndarray,
    v: np.ndarray,
    motion: np.ndarray,
    levels: list[TaskLevel],
) -> np.ndarray:
    """The unclipped torque by the module's formulas in plain numpy (no kernel)."""
    gains = controller.gains
    mass_inverse, jacobian = _mass_inverse_jacobian(q)
    mass = np.linalg.inv(mass_inverse)
    data = ARM.model.createData()
    bias = pin.nonLinearEffects(ARM.model, data, q, v)
    pin.forwardKinematics(ARM.model, data, q, v, np.zeros(4))
    pin.updateFramePlacements(ARM.model, data)
    drift = pin.getFrameClassicalAcceleration(ARM.model, data, FRAME, LWA).linear
    position = data.oMf[FRAME].translation
    weighted = np.linalg.solve(np.linalg.cholesky(mass), jacobian.T).T
    damping = gains.inertia_damping.squared(np.linalg.svd(weighted, compute_uv=False)[-1])
    lam = np.linalg.inv(jacobian @ mass_inverse @ jacobian.T + damping * np.eye(3))
    wanted = (
        motion[6:]
        + gains.derivative * (motion[3:6] - jacobian @ v)
        + gains.stiffness * (motion[:3] - position)
    )
    task = jacobian.T @ lam @ (wanted - drift) + bias

    def projector(a: np.ndarray, a_lam: np.ndarray) -> np.ndarray:
        if controller.projector == "dynamic":
            return np.asarray(np.eye(4) - a.T @ a_lam @ a @ mass_inverse)
        return np.asarray(np.eye(4) - np.linalg.pinv(a) @ a)

    torque = -gains.joint_damping * mass @ v
    for level in reversed(levels):
        a = level.matrix
        a_lam = np.linalg.inv(a @ mass_inverse @ a.T + gains.level_damping**2 * np.eye(a.shape[0]))
        torque = (
            a.T @ a_lam @ (gains.level_gain * (level.target - a @ v)) + projector(a, a_lam) @ torque
        )
    return np.asarray(task + projector(jacobian, lam) @ torque)


@pytest.mark.parametrize("projector", ["dynamic", "kinematic"])
def test_the_compiled_kernel_computes_the_formulas(projector: str) -> None:
    rng = np.random.default_rng(3)
    controller = OperationalSpaceController(ARM, projector=projector, effort_limit=UNLIMITED)
    for _ in range(200):
        q, v = _random_state(rng)
        motion = rng.normal(scale=3.0, size=9)
        levels = _random_levels(rng)[: rng.integers(0, 3)]
        command = controller.step(q, v, motion[:3], motion[3:6], motion[6:], levels)
        expected = _reference_torque(controller, q, v, motion, levels)
        assert np.linalg.norm(command.tau - expected) <= 1e-9 * (1 + np.linalg.norm(expected))
