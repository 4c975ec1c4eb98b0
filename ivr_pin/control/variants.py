"""The ways of spending the arm's spare degrees of freedom, by name, for the closed loop.

``none`` tracks the sphere by damped least squares alone (:class:`ResolvedRate`); the others solve
the task stack the tracker builds (:class:`~ivr_pin.control.tracker.TargetTracker`: the end
effector, the whole arm's clearance from the box, the joints' margins from their stops), by
recursive projectors (:class:`~ivr_pin.control.stack_projector.StackProjector`), one weighted QP
(:class:`~ivr_pin.control.stack_qp.WeightedStackQP`) or one strict QP per level
(:class:`~ivr_pin.control.stack_qp.StrictStackQP`); the QPs also keep the clearance damper as a
hard constraint.
"""

from collections.abc import Sequence
from typing import Protocol

import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.joint_margin_task import JointMarginTask
from ivr_pin.control.limits import JointLimits
from ivr_pin.control.stack_projector import StackProjector
from ivr_pin.control.stack_qp import DEFAULT_SOLVER, StrictStackQP, WeightedStackQP
from ivr_pin.control.task_level import LinearInequalities, TaskLevel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

VARIANTS: tuple[str, ...] = ("none", "projector", "qp-weighted", "qp-strict")
"""The names :func:`null_space_controller` takes, in the order ``ivr-pin compare`` runs them."""


class NullSpaceResult(Protocol):
    """What a stack controller's step returns (at least)."""

    @property
    def dq(self) -> FloatArray:
        """Joint velocities, ``(n,)`` rad/s, within every limit."""
        ...

    @property
    def q(self) -> FloatArray:
        """The joint position command :math:`q + \\dot q\\,\\Delta t`, ``(n,)`` rad."""
        ...

    @property
    def damping(self) -> float:
        """The first level's damped-least-squares :math:`\\lambda`."""
        ...

    @property
    def disturbance(self) -> FloatArray:
        """``(L,)``: each level's task velocity as the levels below changed it (NaN: not
        measured)."""
        ...

    @property
    def solved(self) -> bool:
        """False when the step is a safe command after a failed solve."""
        ...


class NullSpaceController(Protocol):
    """A task stack to joint velocities, within the joint limits."""

    def step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None = None,
    ) -> NullSpaceResult:
        """One step: ``levels`` highest first, ``q`` ``(n,)`` rad, ``dt`` s; ``inequalities``
        hard where the formulation can hold them."""
        ...

    def reset(self) -> None:
        """Forget the motion: the arm at rest (the acceleration window's centre, where the
        controller keeps one)."""
        ...


def null_space_controller(
    variant: str,
    limits: JointLimits,
    damping: Damping | None = None,
    solver: str = DEFAULT_SOLVER,
) -> NullSpaceController | None:
    """The controller of ``variant`` (one of :data:`VARIANTS`); ``None`` for ``"none"``.

    Args:
        variant: ``none``, ``projector``, ``qp-weighted`` or ``qp-strict``.
        limits: the joints' limits.
        damping: the first level's damping law; ``None`` takes :class:`Damping`'s defaults.
        solver: the QPs' solver (a name in
            :data:`~ivr_pin.control.stage_solvers.STAGE_SOLVERS`).

    Raises:
        InputError: an unknown variant (the message lists them) or solver.
    """
    if variant == "none":
        return None
    # the lower levels keep out of the joints' margin band (the weighted QP, one solve for every
    # level, cannot tell them from the first and has the band only as the margin level)
    band = JointMarginTask(limits).band()
    if variant == "projector":
        return StackProjector(limits, damping, lower_level_limits=band)
    if variant == "qp-weighted":
        return WeightedStackQP(limits, damping, solver=solver, measure_disturbance=True)
    if variant == "qp-strict":
        return StrictStackQP(limits, damping, solver=solver, lower_level_limits=band)
    raise InputError(f"unknown variant {variant!r}; the variants are {', '.join(VARIANTS)}")
