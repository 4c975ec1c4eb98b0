r"""The classical null-space projector: a primary task exactly, a secondary one in what is left.

For a primary task velocity :math:`v_1` (m/s) with Jacobian :math:`J` (``(m, n)``, m/rad; the end
effector's ``(3, n)`` position Jacobian here) and a secondary joint velocity :math:`\dot q_0`
(rad/s, e.g. :class:`~ivr_pin.control.clearance.Clearance`'s), the step is

.. math::  \dot q = J^\#_\lambda\, v_1 + \alpha\,(I - J^+ J)\,\dot q_0 ,

- :math:`J^\#_\lambda = J^\top (J J^\top + \lambda^2 I)^{-1}`, damped least squares with
  :class:`~ivr_pin.control.damping.Damping`'s law :math:`\lambda^2(\sigma_{min})`: zero
  away from singularities, so there the primary is the pseudo-inverse solution, and finite at one;
- :math:`N = I - J^+ J` with the *undamped* pseudo-inverse: an exact orthogonal projector onto
  the null space of :math:`J`, so :math:`J N = 0` and the secondary motion leaves the primary
  task unchanged to first order (:math:`J N \dot q_0 = 0`) wherever the arm is. (A damped inverse
  in :math:`N` would let the secondary leak into the primary near singularities.) Singular
  values below ``rank_tolerance`` × :math:`\sigma_{max}` count as zero: their directions belong
  to the null space.

Both come from one SVD of :math:`J` by one-sided Jacobi (:mod:`ivr_pin.control.projector_kernels`,
compiled), for any number of joints.

Limits: the step must keep every joint in its step interval :math:`[\dot q_{lo}, \dot q_{hi}]`
(position limits over the step and velocity limits, :mod:`ivr_pin.control.limits`):

1. If the primary :math:`J^\#_\lambda v_1` is inside every interval, the secondary term is
   scaled down, by the largest :math:`\alpha \in [0, 1]` that keeps
   :math:`J^\#_\lambda v_1 + \alpha N \dot q_0` inside them (the joint that would leave its
   interval first stops on its bound). Scaling keeps the secondary in the null space, so the
   primary is untouched: the secondary gives way, never the primary.
2. Otherwise the primary alone breaks a bound, and the step falls back to
   :class:`~ivr_pin.control.resolved_rate.ResolvedRate`'s step (its compiled kernel, run by the
   projector's own): the damped least-squares primary with the joints at their limits fixed and
   the velocity scaled, with no secondary term (:math:`\alpha = 0`); the step is flagged
   ``fallback`` and counted.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import float_array, refuse_unusable, require_finite, time_step
from ivr_pin.control.limits import JointLimits, limits_array
from ivr_pin.control.projector_kernels import (
    STEP_NOT_FINITE,
    STEP_PRIMARY_OUTSIDE,
    projector_matrix,
    projector_step,
)
from ivr_pin.control.resolved_rate import ResolvedRate
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

DEFAULT_RANK_TOLERANCE = 1e-12
"""Singular values below this fraction of the largest count as zero in :math:`J^+`."""


def nullspace_projector(
    jacobian: npt.ArrayLike, rank_tolerance: float = DEFAULT_RANK_TOLERANCE
) -> FloatArray:
    r""":math:`N = I - J^+ J`, ``(n, n)``: the orthogonal projector onto the null space of the
    ``(m, n)`` ``jacobian`` (undamped pseudo-inverse; singular values below ``rank_tolerance`` ×
    :math:`\sigma_{max}` count as zero).

    Raises:
        InputError: ``jacobian`` is not a finite 2-D array.
    """
    j = np.asarray(jacobian, dtype=np.float64)
    if j.ndim != 2:
        raise InputError(f"jacobian must be an (m, n) array; got shape {j.shape}")
    require_finite(j, "jacobian")
    out = np.empty((j.shape[1], j.shape[1]))
    projector_matrix(j, _tolerance(rank_tolerance), out)
    return out


@dataclass(frozen=True, eq=False)
class NullSpaceStep:
    r"""One null-space projector step.

    Attributes:
        dq: joint velocities :math:`\dot q`, ``(n,)`` rad/s, within every step bound.
        q: the joint position command :math:`q + \dot q\,\Delta t`, ``(n,)`` rad, within the
            position limits (continuous joints wrapped).
        primary: :math:`J^\#_\lambda v_1`, ``(n,)`` rad/s, the damped-least-squares primary before
            any limit.
        secondary: the secondary term as applied, :math:`\alpha N \dot q_0`, ``(n,)`` rad/s (zero
            on a fallback).
        secondary_scale: :math:`\alpha \in [0, 1]`; 1 when no bound held the secondary back.
        damping: :math:`\lambda`, m/rad (0 away from singularities).
        sigma_min: the smallest singular value of :math:`J`, m/rad.
        fallback: the primary alone broke a bound: ``dq`` and ``q`` are ResolvedRate's limited
            primary.
    """

    dq: FloatArray
    q: FloatArray
    primary: FloatArray
    secondary: FloatArray
    secondary_scale: float
    damping: float
    sigma_min: float
    fallback: bool


class NullSpaceProjector:
    """Primary task by damped least squares, secondary in the null space, within joint limits.

    The maths and the handling of limits are in this module's docstring.

    Args:
        limits: the joints' limits (``JointLimits.from_arm(arm)`` for a model's own).
        damping: the primary's damping law; ``None`` takes :class:`Damping`'s defaults.
        task_dimension: rows :math:`m` of the primary's Jacobian (3 for a point; ResolvedRate's
            fallback needs 3).
        rank_tolerance: singular values below this fraction of the largest count as zero in the
            projector.
    """

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None = None,
        *,
        task_dimension: int = 3,
        rank_tolerance: float = DEFAULT_RANK_TOLERANCE,
    ) -> None:
        if task_dimension != 3:
            raise InputError(
                f"task_dimension must be 3 (a point task, as ResolvedRate's fallback needs); got "
                f"{task_dimension!r}"
            )
        self.limits = limits
        self.damping = Damping() if damping is None else damping
        self.nq = len(limits.lower)
        self.rank_tolerance = _tolerance(rank_tolerance)
        self.rate = ResolvedRate(limits, self.damping)
        self.fallbacks = 0
        """How many steps fell back to ResolvedRate's limited primary."""
        self._limits = limits_array(limits)
        self._j_shape = (task_dimension, self.nq)
        self._v_shape = (task_dimension,)
        self._q_shape = (self.nq,)
        self._out_size = 4 * self.nq
        self._threshold = self.damping.threshold
        self._max_damping = self.damping.max_damping

    def step(
        self,
        jacobian: npt.ArrayLike,
        task_velocity: npt.ArrayLike,
        secondary_velocity: npt.ArrayLike,
        q: npt.ArrayLike,
        dt: float,
    ) -> NullSpaceStep:
        """One step.

        Args:
            jacobian: the primary's ``(3, n)`` Jacobian at ``q``, m/rad.
            task_velocity: :math:`v_1`, ``(3,)`` m/s.
            secondary_velocity: :math:`\\dot q_0`, ``(n,)`` rad/s.
            q: ``(n,)`` rad, the joints now.
            dt: the step, s (> 0).

        Raises:
            InputError: a wrong shape or type, a NaN or an infinity, a ``dt`` that is not a
                finite number > 0.
        """
        j = float_array(jacobian, self._j_shape, "jacobian")
        v = float_array(task_velocity, self._v_shape, "task_velocity")
        dq0 = float_array(secondary_velocity, self._q_shape, "secondary_velocity")
        qs = float_array(q, self._q_shape, "q")
        dt = time_step(dt)
        n = self.nq
        out = np.empty(self._out_size)
        status, sigma_min, lam2, alpha = projector_step(
            j, v, dq0, qs, self._limits, dt, self._threshold, self._max_damping,
            self.rank_tolerance, out, self.rate.fixed,
        )  # fmt: skip
        if status == STEP_NOT_FINITE:
            refuse_unusable(j, v, dq0, qs)
        if status == STEP_PRIMARY_OUTSIDE:
            # the kernel has taken ResolvedRate's step: the command in out[:n], the velocities
            # in out[n:2n], the joints it stopped at a limit in self.rate.fixed
            self.fallbacks += 1
            return NullSpaceStep(
                out[n : 2 * n],  # dq
                out[:n],  # q
                out[2 * n : 3 * n],  # primary
                out[3 * n : 4 * n],  # secondary
                0.0,  # secondary_scale
                lam2**0.5,  # damping
                sigma_min,
                True,  # fallback
            )
        # the fields in their order, positionally: the hot path's cheapest call of __init__
        return NullSpaceStep(
            out[:n],  # dq
            out[n : 2 * n],  # q
            out[2 * n : 3 * n],  # primary
            out[3 * n : 4 * n],  # secondary
            alpha,  # secondary_scale
            lam2**0.5,  # damping
            sigma_min,
            False,  # fallback
        )


def _tolerance(rank_tolerance: float) -> float:
    if isinstance(rank_tolerance, bool) or not (
        isinstance(rank_tolerance, int | float) and 0.0 <= rank_tolerance < 1.0
    ):
        raise InputError(f"rank_tolerance must be a number in [0, 1); got {rank_tolerance!r}")
    return float(rank_tolerance)
