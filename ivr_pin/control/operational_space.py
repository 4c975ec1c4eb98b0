r"""Operational-space control (Khatib): joint torques that give the end effector a wanted
acceleration, and lower levels in its dynamically consistent null space.

With the equations of motion :math:`M(q)\ddot q + h(q, \dot q) = \tau` (:math:`h` the Coriolis,
centrifugal and gravity torques) and the end effector's :math:`\ddot x = J\ddot q + \dot J\dot q`,
the torque

.. math::
    \tau = J^T\Lambda\,(\ddot x_d - \dot J\dot q) + h + P\,\tau_0,
    \qquad \Lambda = (J M^{-1} J^T)^{-1},
    \qquad \ddot x_d = a_t + K_d(v_t - J\dot q) + K_p(x_t - x),

gives :math:`\ddot x = \ddot x_d` whatever the secondary torque :math:`\tau_0`, as long as
:math:`J M^{-1} P = 0`. The *dynamically consistent* projector does that:

.. math::
    P = N^T = I - J^T\bar J^T, \qquad \bar J = M^{-1}J^T\Lambda, \qquad N = I - \bar J J

(:math:`J M^{-1} N^T = J M^{-1} - J M^{-1} J^T \Lambda J M^{-1} = 0`). The kinematic
projector :math:`I - J^+J` of velocity-level control, the report's :math:`\tau = \tau_1 +
N\tau_2`, does not: with :math:`M \ne I` a secondary torque projected that way accelerates the
end effector (:attr:`TorqueCommand.secondary_acceleration` measures by how much).
:data:`PROJECTORS` names both; the kinematic one is there to be compared.

The secondary torque comes from the lower levels of a task stack, the same
:class:`~ivr_pin.control.task_level.TaskLevel` objects the velocity-level controllers solve
(the arm's clearance from the box, the joints' margins): level :math:`k` wants
:math:`A_k\dot q = b_k`, which becomes the acceleration :math:`a_k = k_v(b_k - A_k\dot q)` and the
torque :math:`\tau_k = A_k^T\Lambda_k a_k`, :math:`\Lambda_k = (A_k M^{-1}A_k^T + \mu^2 I)^{-1}`
(damped: a task switching on scales its rows by an activation :math:`w`, and undamped its torque
would not depend on :math:`w`). Each level is nested in the null space of the one above,
:math:`\tau_0 = \tau_2 + P_2(\tau_3 + P_3(\dots))`, and a last level damps the joints'
velocities, :math:`-M\,d\,\dot q`, so that the self-motion the end effector leaves free comes to
rest. Only the first level is kept exact; the lower levels disturb each other little, not
nothing.

Near a singularity :math:`\Lambda` grows without bound; it is damped by the law of
:class:`~ivr_pin.control.damping.Damping` applied to the smallest singular value of
:math:`JL^{-T}` (:math:`M = LL^T`, so :math:`JM^{-1}J^T = (JL^{-T})(JL^{-T})^T`):
:math:`\Lambda = (JM^{-1}J^T + \lambda^2 I)^{-1}`, finite (:math:`\lVert\Lambda\rVert \le
1/\lambda_{max}^2` at the singularity). Away from one :math:`\lambda = 0` and the projector is
exact to rounding; with :math:`\lambda > 0` the end effector's acceleration is that of the
damped solution and the projector leaks by :math:`\lambda^2\Lambda`.

The torques are clipped to the joints' effort limits (:attr:`TorqueCommand.saturated`).
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import finite_array, float_array, require_finite
from ivr_pin.control.kernel_support import finite_1d
from ivr_pin.control.operational_space_kernels import (
    osc_torque,
    spd_inverse,
    task_projector,
    weighted_gram,
)
from ivr_pin.control.task_level import TaskLevel, check_stack
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

PROJECTORS: tuple[str, ...] = ("dynamic", "kinematic")
"""The secondary torques' projectors: ``dynamic`` (:math:`N^T`, dynamically consistent) and
``kinematic`` (:math:`I - J^+J`, to compare)."""

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class OperationalSpaceGains:
    r"""The operational-space controller's gains.

    Attributes:
        stiffness: :math:`K_p`, 1/s², the end effector's task-space stiffness per unit mass
            (the task's natural frequency is :math:`\sqrt{K_p}` rad/s).
        damping_ratio: :math:`\zeta`: :math:`K_d = 2\zeta\sqrt{K_p}` 1/s.
        level_gain: :math:`k_v`, 1/s: a lower level's velocity wish :math:`b_k` becomes the
            acceleration :math:`k_v(b_k - A_k\dot q)`.
        level_damping: :math:`\mu > 0`, 1/√kg, the lower levels' damping of :math:`\Lambda_k`.
        joint_damping: :math:`d`, 1/s, the last level's damping of the self-motion.
        inertia_damping: the damping law of :math:`\Lambda` on the smallest singular value
            of :math:`JL^{-T}` (1/√kg; on the bundled arm it ranges 0–0.4 over the workspace,
            median 0.28).
    """

    stiffness: float = 400.0
    damping_ratio: float = 1.0
    level_gain: float = 20.0
    level_damping: float = 0.05
    joint_damping: float = 10.0
    inertia_damping: Damping = field(default_factory=lambda: Damping(0.05, 0.05))

    def __post_init__(self) -> None:
        for name in ("stiffness", "damping_ratio", "level_gain", "level_damping", "joint_damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value >= 0
            ):
                raise InputError(
                    f"OperationalSpaceGains.{name} must be a finite number >= 0; got {value!r}"
                )
        if self.level_damping == 0:
            # a lower level's rows may all be zero (a task switched off): Lambda_k needs mu > 0
            raise InputError("OperationalSpaceGains.level_damping must be > 0")
        if not isinstance(self.inertia_damping, Damping):
            raise InputError(
                "OperationalSpaceGains.inertia_damping must be a Damping; got "
                f"{type(self.inertia_damping).__name__}"
            )

    @property
    def derivative(self) -> float:
        r""":math:`K_d = 2\zeta\sqrt{K_p}`, 1/s."""
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness)

    def packed(self) -> FloatArray:
        """The gains as the compiled kernels take them
        (:mod:`ivr_pin.control.operational_space_kernels`): :math:`K_p`, :math:`K_d`,
        :math:`k_v`, :math:`\\mu^2`, :math:`d`, and the inertia damping's threshold and
        :math:`\\lambda_{max}`."""
        return np.array(
            [
                self.stiffness,
                self.derivative,
                self.level_gain,
                self.level_damping * self.level_damping,
                self.joint_damping,
                self.inertia_damping.threshold,
                self.inertia_damping.max_damping,
            ]
        )


@dataclass(frozen=True, eq=False)
class TorqueCommand:
    r"""One step of a torque-level controller.

    Attributes:
        tau: ``(n,)`` N m, the joint torques to apply, within the effort limits.
        task: ``(n,)`` N m, the first level's torque :math:`J^T\Lambda(\ddot x_d - \dot J\dot q)
            + h` (compensation included).
        secondary: ``(n,)`` N m, the lower levels' torque as projected, :math:`P\tau_0`.
        task_acceleration: ``(3,)`` m/s², :math:`\ddot x_d`, the end effector's acceleration
            wanted.
        secondary_acceleration: ``(3,)`` m/s², :math:`JM^{-1}P\tau_0`: the end-effector
            acceleration the secondary torque causes (zero to rounding for the dynamically
            consistent projector away from singularities).
        saturated: whether a torque was clipped to its effort limit.
        damping: :math:`\lambda^2` of :math:`\Lambda`, 1/kg (0 away from singularities).
    """

    tau: FloatArray
    task: FloatArray
    secondary: FloatArray
    task_acceleration: FloatArray
    secondary_acceleration: FloatArray
    saturated: bool
    damping: float


class OperationalSpaceController:
    """Operational-space control of one frame's position, lower levels in its null space.

    Args:
        arm: the robot's model (any fixed-base Pinocchio model: :class:`ArmModel`).
        frame: the controlled frame (its origin's position).
        gains: ``None`` takes :class:`OperationalSpaceGains`' defaults.
        projector: one of :data:`PROJECTORS`.
        effort_limit: ``(n,)`` N m, the torques' bounds; ``None`` takes the URDF's.

    Raises:
        InputError: an unknown projector, effort limits that are not finite and > 0 per joint.
        UnknownFrameError: ``frame`` is not a frame of the model.
    """

    def __init__(
        self,
        arm: ArmModel,
        frame: str = "end_effector",
        gains: OperationalSpaceGains | None = None,
        projector: str = "dynamic",
        effort_limit: npt.ArrayLike | None = None,
    ) -> None:
        if projector not in PROJECTORS:
            raise InputError(
                f"unknown projector {projector!r}; the projectors are {', '.join(PROJECTORS)}"
            )
        self.arm = arm
        self.frame = frame
        self._frame_id = arm.frame_id(frame)
        self.gains = OperationalSpaceGains() if gains is None else gains
        self.projector = projector
        n = arm.nq
        limit = np.array(arm.effort_limit if effort_limit is None else effort_limit, dtype=float)
        if limit.shape != (n,) or not (np.isfinite(limit).all() and (limit > 0).all()):
            raise InputError(f"effort_limit must be {n} finite numbers > 0 (N m); got {limit!r}")
        self.effort_limit: FloatArray = limit
        # pinocchio's own workspace: a controller may run beside other users of the arm's
        self._data = arm.model.createData()
        self._zero3 = np.zeros(3)
        self._motion = np.empty(9)
        self._gains = self.gains.packed()
        self._no_rows = np.zeros((0, n))
        self._no_target = np.zeros(0)
        self._no_levels = np.zeros(0)

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
        lower_levels: Sequence[TaskLevel] = (),
    ) -> TorqueCommand:
        """The torques for the state ``q`` (rad), ``v`` (rad/s) and the target.

        Args:
            q, v: ``(n,)`` the joints' angles and velocities.
            target: ``(3,)`` m, the frame's wanted position (root frame).
            target_velocity, target_acceleration: ``(3,)`` m/s and m/s², the target's motion
                (feedforward); ``None``: zero.
            lower_levels: velocity-level tasks below the end effector, highest first.

        Raises:
            InputError: a wrong shape or a non-finite entry; a level with the wrong number of
                columns.
        """
        n = self.arm.nq
        q = float_array(q, (n,), "q")
        v = float_array(v, (n,), "v")
        motion = self._motion
        motion[:3] = float_array(target, (3,), "target")
        motion[3:6] = self._optional(target_velocity, "target_velocity")
        motion[6:] = self._optional(target_acceleration, "target_acceleration")
        if not finite_1d(q):
            self._refuse(q, v, motion)
        if lower_levels:
            check_stack(lower_levels, n)
            matrix = np.vstack([level.matrix for level in lower_levels])
            wanted = np.concatenate([level.target for level in lower_levels])
            rows = np.array([level.rows for level in lower_levels], dtype=np.float64)
        else:
            matrix, wanted, rows = self._no_rows, self._no_target, self._no_levels
        mass, bias, position, jacobian, drift = frame_dynamics(
            self.arm.model, self._data, self._frame_id, q, v
        )
        out = np.empty(3 * n + 8)
        osc_torque(
            mass,
            bias,
            jacobian,
            drift,
            position,
            motion,
            v,
            self._gains,
            matrix,
            wanted,
            rows,
            self.projector == "dynamic",
            self.effort_limit,
            out,
        )
        if out[0] != out[0]:  # NaN: the kernel found v or the target's motion not finite
            self._refuse(q, v, motion)
        return TorqueCommand(
            tau=out[:n],
            task=out[n : 2 * n],
            secondary=out[2 * n : 3 * n],
            task_acceleration=out[3 * n : 3 * n + 3],
            secondary_acceleration=out[3 * n + 3 : 3 * n + 6],
            saturated=bool(out[3 * n + 7] > 0.0),
            damping=float(out[3 * n + 6]),
        )

    def null_space_projector(self, q: npt.ArrayLike) -> FloatArray:
        """The secondary torques' projector :math:`P` at ``q`` (rad), ``(n, n)``: this
        controller's kind, with the same damping of :math:`\\Lambda` as :meth:`step`."""
        n = self.arm.nq
        q = finite_array(q, (n,), "q")
        model, data, frame = self.arm.model, self._data, self._frame_id
        mass = np.triu(pin.crba(model, data, q))
        mass = mass + np.triu(mass, 1).T
        jacobian = pin.computeFrameJacobian(model, data, q, frame, _LOCAL_WORLD_ALIGNED)[:3]
        weighted = np.linalg.solve(np.linalg.cholesky(mass), jacobian.T).T  # J L^{-T}
        damping = self.gains.inertia_damping.squared(
            float(np.linalg.svd(weighted, compute_uv=False)[-1])
        )
        mass_inverse = np.empty((n, n))
        spd_inverse(mass, mass_inverse)
        gram = np.empty((3, 3))
        weighted_gram(jacobian, mass_inverse, damping, gram)
        lam = np.empty((3, 3))
        spd_inverse(gram, lam)
        projector = np.empty((n, n))
        task_projector(jacobian, lam, mass_inverse, self.projector == "dynamic", projector)
        return projector

    def _optional(self, value: npt.ArrayLike | None, name: str) -> FloatArray:
        return self._zero3 if value is None else float_array(value, (3,), name)

    def _refuse(self, q: FloatArray, v: FloatArray, motion: FloatArray) -> None:
        """Raise :class:`InputError` naming the first input that is not finite."""
        for name, values in (
            ("q", q),
            ("v", v),
            ("target", motion[:3]),
            ("target_velocity", motion[3:6]),
            ("target_acceleration", motion[6:]),
        ):
            require_finite(values, name)


def frame_dynamics(
    model: pin.Model, data: pin.Data, frame: int, q: FloatArray, v: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    r"""The terms a torque-level step needs at ``(q, v)`` for the frame of index ``frame``:
    :math:`M` as the transpose of ``crba``'s upper triangle (read from its *lower* triangle:
    some Pinocchio versions fill one triangle only), :math:`h`, the frame's position ``(3,)``
    m, linear Jacobian ``(3, n)`` and drift :math:`\dot J\dot q` ``(3,)`` m/s², all views
    into ``data``.

    One ``computeAllTerms`` pass gives M, h, the joints' Jacobians and placements and their
    velocities and accelerations at zero joint acceleration (RNEA's forward pass), whence
    :math:`\dot J\dot q` by ``getFrameClassicalAcceleration``: the same numbers as separate
    ``crba``, ``nonLinearEffects`` and ``forwardKinematics(q, v, 0)`` calls, to 2e-13."""
    pin.computeAllTerms(model, data, q, v)
    position = pin.updateFramePlacement(model, data, frame).translation
    jacobian = pin.getFrameJacobian(model, data, frame, _LOCAL_WORLD_ALIGNED)[:3]
    drift = pin.getFrameClassicalAcceleration(model, data, frame, _LOCAL_WORLD_ALIGNED).linear
    return data.M.T, data.nle, position, jacobian, drift
