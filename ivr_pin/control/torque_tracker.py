"""Target tracking at torque level: the task stack of the velocity-level tracker, torques out.

A :class:`TorqueTracker` takes the joints' state (angles and velocities, from encoders or the
cameras) and the targets' estimates at the physics rate and returns joint torques. Its stack is
the velocity-level tracker's (:class:`~ivr_pin.control.tracker.TargetTracker`): (1) the end
effector on the sphere, (2) the whole arm's clearance from the box
(:class:`~ivr_pin.control.box_clearance_task.BoxClearanceTask`), (3) the joints' margins from
their stops (:class:`~ivr_pin.control.joint_margin_task.JointMarginTask`); levels 2 and 3 are
the same velocity-level rows, which the torque-level controller turns into accelerations
(:mod:`ivr_pin.control.operational_space`). The QP controllers
(:mod:`ivr_pin.control.torque_qp`) also take the box's velocity damper
(:class:`~ivr_pin.control.box_clearance_task.BoxClearanceRows`' ``damper``) as hard
inequalities; the operational-space controller has no place for them.

The end effector's position error is limited to :attr:`TorqueTracker.error_limit` before the
task-space PD sees it: a far target (out of reach, or the first frame) then asks for a bounded
acceleration, not a torque that only saturates.
"""

import math

import numpy as np
import numpy.typing as npt

from ivr_pin.control.box_clearance_task import BoxClearanceTask
from ivr_pin.control.inputs import finite_array
from ivr_pin.control.joint_margin_task import JointMarginTask
from ivr_pin.control.limits import JointLimits
from ivr_pin.control.operational_space import (
    OperationalSpaceController,
    OperationalSpaceGains,
    TorqueCommand,
)
from ivr_pin.control.task_level import LinearInequalities, TaskLevel
from ivr_pin.control.torque_qp import TorqueQP
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

TORQUE_CONTROLLERS: tuple[str, ...] = (
    "osc",
    "osc-kinematic",
    "torque-qp-strict",
    "torque-qp-weighted",
)
"""The torque-level controllers by name: operational space with the dynamically consistent
null space (``osc``) and with the kinematic projector :math:`I - J^+J` (``osc-kinematic``,
to compare); the stack as QPs over the joint accelerations within the effort and joint limits
and the box damper (:mod:`ivr_pin.control.torque_qp`), strict (``torque-qp-strict``, one stage
per level) or weighted (``torque-qp-weighted``)."""

_QP_CONTROLLERS = {"torque-qp-strict": True, "torque-qp-weighted": False}


class TorqueTracker:
    """The end effector on a target, the arm clear of the box and off its stops, by torques.

    Args:
        arm: the robot model.
        controller: one of :data:`TORQUE_CONTROLLERS`.
        gains: the operational-space gains; ``None`` takes their defaults.
        frame: the end-effector frame.
        limits: the joint limits the margins keep from; ``None`` takes the arm's.
        null_space: whether to have the lower levels (clearance, margins) at all; without,
            only the self-motion is damped.
        clearance: the clearance task; ``None`` takes :class:`BoxClearanceTask`'s defaults.
        margins: the margins task; ``None`` takes :class:`JointMarginTask`'s defaults.
        error_limit: m, the largest position error the PD sees.

    Raises:
        InputError: an unknown controller, a bad ``error_limit``.
    """

    def __init__(
        self,
        arm: ArmModel,
        controller: str = "osc",
        gains: OperationalSpaceGains | None = None,
        *,
        frame: str = "end_effector",
        limits: JointLimits | None = None,
        null_space: bool = True,
        clearance: BoxClearanceTask | None = None,
        margins: JointMarginTask | None = None,
        error_limit: float = 0.3,
    ) -> None:
        if controller not in TORQUE_CONTROLLERS:
            raise InputError(
                f"unknown torque controller {controller!r}; the controllers are "
                f"{', '.join(TORQUE_CONTROLLERS)}"
            )
        self.arm = arm
        self.name = controller
        self.limits = JointLimits.from_arm(arm) if limits is None else limits
        self.controller: OperationalSpaceController | TorqueQP
        if controller in _QP_CONTROLLERS:
            self.controller = TorqueQP(
                arm, frame, gains, strict=_QP_CONTROLLERS[controller], limits=self.limits
            )
        else:
            projector = "kinematic" if controller == "osc-kinematic" else "dynamic"
            self.controller = OperationalSpaceController(arm, frame, gains, projector)
        self.clearance = (
            (BoxClearanceTask(arm) if clearance is None else clearance) if null_space else None
        )
        self.margins = (
            (JointMarginTask(self.limits) if margins is None else margins) if null_space else None
        )
        self.error_limit = checked_error_limit(error_limit)
        self.last_clearance = math.nan
        """The arm's clearance from the box's estimate at the last step, m (NaN: no box)."""

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
        obstacle: npt.ArrayLike | None = None,
        obstacle_velocity: npt.ArrayLike | None = None,
    ) -> TorqueCommand:
        """The torques for the joints at ``q`` (rad), ``v`` (rad/s) and the target (m, m/s,
        m/s²; base frame), the box's estimate at ``obstacle`` (m) moving at
        ``obstacle_velocity`` (m/s); a non-finite or missing box leaves the clearance out.

        Raises:
            InputError: a wrong shape or non-finite joints or target.
        """
        n = self.arm.nq
        q = finite_array(q, (n,), "q")
        position = self.arm.frame_position(q, self.controller.frame)
        goal, target_velocity, target_acceleration = limited_goal(
            position,
            finite_array(target, (3,), "target"),
            target_velocity,
            target_acceleration,
            self.error_limit,
        )
        levels: list[TaskLevel] = []
        damper: LinearInequalities | None = None
        self.last_clearance = math.nan
        if self.clearance is not None and obstacle is not None:
            centre = np.asarray(obstacle, dtype=np.float64)
            if centre.shape == (3,) and np.isfinite(centre).all():
                speed = None if obstacle_velocity is None else np.asarray(obstacle_velocity)
                if speed is not None and not np.isfinite(speed).all():
                    speed = None
                rows = self.clearance.rows(q, centre, speed)
                self.last_clearance = rows.distance
                levels.append(rows.level)
                damper = rows.damper
        if self.margins is not None:
            levels.append(self.margins.level(q))
        if isinstance(self.controller, TorqueQP):
            return self.controller.step(
                q, v, goal, target_velocity, target_acceleration, levels, damper
            )
        return self.controller.step(q, v, goal, target_velocity, target_acceleration, levels)

    @property
    def frame(self) -> str:
        """The end-effector frame."""
        return self.controller.frame

    @property
    def solver_failures(self) -> int:
        """The QP controller's failed steps (:attr:`TorqueQP.solver_failures
        <ivr_pin.control.torque_qp.TorqueQP.solver_failures>`); 0 for the operational-space
        controller, which has no solver."""
        return self.controller.solver_failures if isinstance(self.controller, TorqueQP) else 0

    @property
    def effort_limit(self) -> FloatArray:
        """(n,) N m, the torques' bounds."""
        return self.controller.effort_limit


def checked_error_limit(error_limit: object) -> float:
    """``error_limit`` (m) as a float.

    Raises:
        InputError: not a finite number > 0.
    """
    if isinstance(error_limit, bool) or not (
        isinstance(error_limit, int | float) and 0 < error_limit < math.inf
    ):
        raise InputError(f"error_limit must be a finite number > 0 (m); got {error_limit!r}")
    return float(error_limit)


def limited_goal(
    position: FloatArray,
    target: FloatArray,
    target_velocity: npt.ArrayLike | None,
    target_acceleration: npt.ArrayLike | None,
    error_limit: float,
) -> tuple[FloatArray, npt.ArrayLike | None, npt.ArrayLike | None]:
    """The goal a torque-level controller is given for the frame at ``position`` (m): the
    target, or, farther than ``error_limit`` (m), the point that far towards it, whose motion
    is then not fed forward (it is no longer the moving target). Returns the goal and the
    velocity and acceleration to feed forward (``None``: none)."""
    error = target - position
    distance = float(np.linalg.norm(error))
    if distance <= error_limit:
        return target, target_velocity, target_acceleration
    return position + error * (error_limit / distance), None, None
