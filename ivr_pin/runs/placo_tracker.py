"""PlaCo's DynamicsSolver as a controller of the torque loop, beside the project's own.

:class:`PlacoTracker` has :class:`~ivr_pin.control.torque_tracker.TorqueTracker`'s ``step``: the
same state, the same target (its error limited in the same way, so both answer the same goal)
in, a :class:`~ivr_pin.control.operational_space.TorqueCommand` out, so that
:func:`~ivr_pin.runs.torque_loop.torque_closed_loop` runs it on the same physics, the same
cameras and the same encoders. Each step is one request to the anchor's server
(:class:`~ivr_pin.runs.placo_anchor.PlacoAnchor`, in its own environment: ``make anchor``).

What PlaCo is given: the end effector's position task (soft, weight 1e4, the project's
stiffness 400 1/s² and critical damping) and a soft posture task towards q = 0 (weight 1, kp 100
1/s²: without it the self-motion is never damped); its torques within the URDF's effort limits.
Not the box: PlaCo's dynamics solver has no distance task to a box in this set-up, so the
clearance is the project's alone and the anchor's runs say so (``last_clearance`` NaN). Its
``TorqueCommand`` has the whole torque as ``task``, no ``secondary`` and NaN for the
secondary-induced acceleration (the posture task is not separable in its one QP).
"""

import math
from types import TracebackType
from typing import Self

import numpy as np
import numpy.typing as npt

from ivr_pin.control.operational_space import TorqueCommand
from ivr_pin.control.torque_tracker import checked_error_limit, limited_goal
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel
from ivr_pin.runs.placo_anchor import PlacoAnchor

PLACO = "placo"
"""The anchor's name among the torque loop's controllers."""


class PlacoTracker:
    """The end effector on a target by PlaCo's DynamicsSolver, through the anchor's pipe.

    Args:
        arm: the robot model (for the end effector's position: the error limit).
        frame: the end-effector frame.
        stiffness: 1/s², the position task's kp (kd = 2√kp).
        error_limit: m, the largest position error the task sees (as the TorqueTracker's).

    Raises:
        AnchorUnavailable: the anchor's environment is missing (``make anchor``).
        InputError: a bad ``error_limit``.
    """

    name = PLACO

    def __init__(
        self,
        arm: ArmModel,
        frame: str = "end_effector",
        stiffness: float = 400.0,
        error_limit: float = 0.3,
    ) -> None:
        self.arm = arm
        self.frame = frame
        self.error_limit = checked_error_limit(error_limit)
        self.anchor = PlacoAnchor(
            urdf=arm.urdf_path, frame=frame, kp=stiffness, posture=np.zeros(arm.nq)
        )
        self.effort_limit: FloatArray = np.array(arm.effort_limit, dtype=np.float64)
        self.last_clearance = math.nan
        """Always NaN: PlaCo is given no box."""
        self.solve_us: list[float] = []
        """Each step's solve time as PlaCo's server measured it, µs."""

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
        """PlaCo's torques for the joints at ``q`` (rad), ``v`` (rad/s) and the target (m, m/s,
        m/s²); the box (``obstacle``) is not given to it.

        Raises:
            ValueError: a wrong shape or a non-finite entry (the anchor's checks).
            AnchorError: the server failed.
        """
        q = np.asarray(q, dtype=np.float64)
        goal, target_velocity, target_acceleration = limited_goal(
            self.arm.frame_position(q, self.frame),
            np.asarray(target, dtype=np.float64),
            target_velocity,
            target_acceleration,
            self.error_limit,
        )
        solution = self.anchor.solve(q, v, goal, target_velocity, target_acceleration)
        self.solve_us.append(solution.solve_s * 1e6)
        tau = np.clip(solution.tau, -self.effort_limit, self.effort_limit)
        n = self.arm.nq
        return TorqueCommand(
            tau=tau,
            task=tau.copy(),
            secondary=np.zeros(n),
            task_acceleration=np.full(3, np.nan),
            secondary_acceleration=np.full(3, np.nan),
            saturated=bool((np.abs(solution.tau) >= self.effort_limit * (1 - 1e-9)).any()),
            damping=0.0,
        )

    def close(self) -> None:
        """Stop the anchor's server."""
        self.anchor.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()
