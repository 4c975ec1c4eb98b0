"""The ways of spending the arm's spare degree of freedom, by name, for the closed loop.

``none`` tracks the sphere by damped least squares alone (:class:`ResolvedRate`); the others
also keep the green joint away from the box (:class:`~ivr_pin.control.clearance.Clearance`),
by the classical projector (:class:`NullSpaceProjector`), a weighted QP (:class:`WeightedQP`)
or a strict, lexicographic one (:class:`StrictQP`).
"""

from typing import Protocol

import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.hierarchical_qp import PERSISTENT_OSQP, StrictQP, WeightedQP
from ivr_pin.control.limits import JointLimits
from ivr_pin.control.nullspace import NullSpaceProjector
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

VARIANTS: tuple[str, ...] = ("none", "projector", "qp-weighted", "qp-strict")
"""The names :func:`null_space_controller` takes, in the order ``ivr-pin compare`` runs them."""


class NullSpaceResult(Protocol):
    """What a null-space controller's step returns (at least)."""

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
        """The primary's damped-least-squares :math:`\\lambda`, m/rad."""
        ...


class NullSpaceController(Protocol):
    """A primary task velocity and a secondary joint velocity to joint velocities, in limits."""

    def step(
        self,
        jacobian: npt.ArrayLike,
        task_velocity: npt.ArrayLike,
        secondary_velocity: npt.ArrayLike,
        q: npt.ArrayLike,
        dt: float,
    ) -> NullSpaceResult:
        """One step: ``jacobian`` ``(3, n)`` m/rad, ``task_velocity`` ``(3,)`` m/s,
        ``secondary_velocity`` ``(n,)`` rad/s, ``q`` ``(n,)`` rad, ``dt`` s."""
        ...


def null_space_controller(
    variant: str,
    limits: JointLimits,
    damping: Damping | None = None,
    solver: str = PERSISTENT_OSQP,
) -> NullSpaceController | None:
    """The controller of ``variant`` (one of :data:`VARIANTS`); ``None`` for ``"none"``.

    Args:
        variant: ``none``, ``projector``, ``qp-weighted`` or ``qp-strict``.
        limits: the joints' limits.
        damping: the primary's damping law; ``None`` takes :class:`Damping`'s defaults.
        solver: the QPs' solver (:data:`PERSISTENT_OSQP` or a qpsolvers name).

    Raises:
        InputError: an unknown variant (the message lists them) or solver.
    """
    if variant == "none":
        return None
    if variant == "projector":
        return NullSpaceProjector(limits, damping)
    if variant == "qp-weighted":
        return WeightedQP(limits, damping, solver=solver)
    if variant == "qp-strict":
        return StrictQP(limits, damping, solver=solver)
    raise InputError(f"unknown variant {variant!r}; the variants are {', '.join(VARIANTS)}")
