r"""A task stack of any length by recursive null-space projectors, within the joint limits.

For levels :math:`(A_k, b_k)`, :math:`k = 1 \dots L` (:class:`~ivr_pin.control.task_level.
TaskLevel`), the recursive formulation (Siciliano and Slotine 1991) takes each level's step in
what the levels above leave:

.. math::  \dot q_0 = 0,\quad N_0 = I,\qquad
           \hat A_k = A_k N_{k-1},\qquad
           \dot q_k = \dot q_{k-1} + \alpha_k\,\hat A_k^{\#}\,(b_k - A_k\dot q_{k-1}),\qquad
           N_k = N_{k-1} - \hat A_k^+\hat A_k ,

- :math:`\hat A^\# = \hat A^\top(\hat A\hat A^\top + \mu_k^2 I)^{-1}`, damped least squares:
  for the first level with :class:`~ivr_pin.control.damping.Damping`'s law
  :math:`\lambda^2(\sigma_{min}(A_1))` (zero away from singularities), for the others with the
  level's own constant :math:`\mu_k` (``TaskLevel.damping``; 0 makes it the pseudo-inverse);
- :math:`N_k` the orthogonal projector onto the null space of :math:`A_1 \dots A_k` stacked,
  computed for each level from one SVD of the rows above, each level's block scaled to unit
  Frobenius norm (singular values below ``rank_tolerance`` × the largest count as zero), rather
  than updated level by level as :math:`N_{k-1} - \hat A_k^+\hat A_k`: the update compounds
  the error of every nearly dependent direction (the tests found lower levels moving higher ones
  by 1e-6 to 1e-4 that way), the SVD does not, and the scaling judges each level's rows against
  their own size. Each step is projected through :math:`N_{k-1}` once more, since the SVD's
  vectors stray from its range by rounding that the gain :math:`1/\sigma` would carry upwards;
  singular values of :math:`\hat A_k` below ``rank_tolerance`` × :math:`\lVert A_k\rVert_F`
  are no direction at all for a lower level.

**Hierarchy.** Level :math:`k`'s step lies in the range of :math:`\hat A_k^\top = N_{k-1}A_k^\top`,
inside the null space of every level above, so :math:`A_i\,(\dot q_k - \dot q_{k-1}) = 0` for
:math:`i < k`: a lower level never changes a higher level's task velocity (to rounding), whatever
its damping or scale. Each step reports that as ``disturbance``: level :math:`k`'s task velocity
as the levels below it changed it, :math:`\lVert A_k(\dot q_L - \dot q_k)\rVert` (0 to rounding
here; the QPs report the same figure). Without bounds in play, and with :math:`\mu_k` and
:math:`\rho` alike, this is the strict QP's answer
(:class:`~ivr_pin.control.stack_qp.StrictStackQP`).

**Limits.** The step must keep each joint in its step interval
(:mod:`ivr_pin.control.limits`). The first level's step, if inside every interval, is taken
whole (:math:`\alpha_1 = 1`); each lower level's is then scaled down by the largest
:math:`\alpha_k \in [0, 1]` that keeps the sum inside (the joint that would leave first stops on
its bound). Scaling keeps each step in its null space, so the levels above are untouched: a lower
level gives way, never a higher one. A lower level also keeps to ``lower_level_limits`` (the
joints' margin band) wherever the levels above left the joint inside them, and may not take it
further into the band where they did not (as in :mod:`ivr_pin.control.stack_qp`). If the first
level alone leaves an interval, the step
falls back to :class:`~ivr_pin.control.resolved_rate.ResolvedRate`'s (for a 3-row first level:
the joints at their limits fixed and the velocity scaled) with no lower level, flagged
``fallback``; for a first level of other size its step is scaled like the others. Hard
inequalities (the arm's damper against the box) need a QP: the projector takes the clearance as
a task only.

One compiled kernel does it all (:mod:`ivr_pin.control.stack_projector_kernels`).
"""

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import float_array, require_finite, time_step
from ivr_pin.control.limits import JointLimits, limits_array
from ivr_pin.control.stack_packing import StackPacking
from ivr_pin.control.stack_projector_kernels import (
    STACK_FIRST_OUTSIDE,
    STACK_NOT_FINITE,
    STACK_OVERFLOW,
    stack_step,
)
from ivr_pin.control.task_level import LinearInequalities, TaskLevel, check_stack
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

DEFAULT_RANK_TOLERANCE = 1e-10
"""Singular values of a projected level below this fraction of its rows' size count as zero."""


@dataclass(frozen=True, eq=False)
class ProjectorStackStep:
    r"""One step of the projector stack.

    Attributes:
        dq: joint velocities :math:`\dot q_L`, ``(n,)`` rad/s, within every step bound.
        q: the joint position command :math:`q + \dot q\,\Delta t`, ``(n,)`` rad, within the
            position limits (continuous joints wrapped).
        steps: ``(L, n)`` rad/s, each level's step as applied, :math:`\dot q_k - \dot q_{k-1}`.
        scales: ``(L,)``, each level's :math:`\alpha_k \in [0, 1]`.
        disturbance: ``(L,)``, :math:`\lVert A_k(\dot q_L - \dot q_k)\rVert` in each level's
            units: how much the levels below changed it (0 to rounding).
        damping: the first level's :math:`\lambda` (0 away from singularities).
        sigma_min: the first level's smallest singular value.
        fallback: the first level alone broke a bound: ResolvedRate's step, no lower level.
        solved: always True (the projector cannot fail); for the stack controllers' protocol.
    """

    dq: FloatArray
    q: FloatArray
    steps: FloatArray
    scales: FloatArray
    disturbance: FloatArray
    damping: float
    sigma_min: float
    fallback: bool
    solved: bool = True


class StackProjector:
    """A task stack by recursive null-space projectors, within joint limits.

    The maths and the handling of limits are in this module's docstring.

    Args:
        limits: the joints' limits; their acceleration, if any, is not used (no acceleration
            window, :mod:`ivr_pin.control.limits`: a level is scaled as a whole into the
            interval, and a window narrow beside the level's step scales it to little).
        damping: the first level's damping law; ``None`` takes :class:`Damping`'s defaults.
        rank_tolerance: relative size below which a projected singular value counts as zero.
        lower_level_limits: limits the levels below the first keep to where the levels above
            them kept to them (the joints' margin band, :meth:`JointMarginTask.band
            <ivr_pin.control.joint_margin_task.JointMarginTask.band>`); ``None``: ``limits``.
    """

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None = None,
        *,
        rank_tolerance: float = DEFAULT_RANK_TOLERANCE,
        lower_level_limits: JointLimits | None = None,
    ) -> None:
        if isinstance(rank_tolerance, bool) or not (
            isinstance(rank_tolerance, int | float) and 0.0 <= rank_tolerance < 1.0
        ):
            raise InputError(f"rank_tolerance must be a number in [0, 1); got {rank_tolerance!r}")
        self.limits = limits
        self.damping = Damping() if damping is None else damping
        self.nq = len(limits.lower)
        self.rank_tolerance = float(rank_tolerance)
        self.fallbacks = 0
        """How many steps fell back to ResolvedRate's limited first level."""
        # no acceleration window: a level's step is scaled as a whole into the step interval,
        # and a window, narrow beside the velocities a level asks for, scaled the end effector's
        # step down whenever the null space had moved the step before (box-sweep: 6.0 -> 33 mm)
        self._limits = limits_array(dataclasses.replace(limits, acceleration=None))
        self.lower_level_limits = lower_level_limits
        self._band = (
            self._limits
            if lower_level_limits is None
            else limits_array(dataclasses.replace(lower_level_limits, acceleration=None))
        )
        self._fixed = np.zeros(self.nq, dtype=bool)
        self._packing = StackPacking(self.nq)

    def reset(self) -> None:
        """Nothing to forget: a step depends on its inputs alone."""

    def step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None = None,
    ) -> ProjectorStackStep:
        """One step.

        Args:
            levels: the stack, highest priority first (at least one level, ``n`` columns each).
            q: ``(n,)`` rad, the joints now.
            dt: the step, s (> 0).
            inequalities: not used: the projector has no hard inequalities (module docstring);
                accepted so that the three formulations take the same arguments.

        Raises:
            InputError: a wrong shape or type, a NaN or an infinity, a bad ``dt``, or targets
                so large that the step overflows.
        """
        del inequalities
        n = self.nq
        check_stack(levels, n)
        qs = float_array(q, (n,), "q")
        dt = time_step(dt)
        rows, targets, ends, dampings = self._packing.pack(levels)
        count = len(levels)
        out = np.empty(2 * n + count * n + 2 * count)
        status, sigma_min, lam2 = stack_step(
            rows, targets, ends, dampings, qs, self._limits, self._band, dt, self.damping.threshold,
            self.damping.max_damping, self.rank_tolerance, out, self._fixed,
        )  # fmt: skip
        if status == STACK_NOT_FINITE:
            require_finite(qs, "q")
            raise InputError(
                f"the stack's rows hold an entry too large to square (beyond 1e150): {rows!r}"
            )
        if status == STACK_OVERFLOW:
            raise InputError(
                f"the step overflows: the targets {targets!r} or the way back onto the limits "
                f"from q {qs!r} within dt {dt!r} s are too large to compute"
            )
        fallback = status == STACK_FIRST_OUTSIDE
        self.fallbacks += fallback
        base = 2 * n + count * n
        return ProjectorStackStep(
            out[:n],
            out[n : 2 * n],
            out[2 * n : base].reshape(count, n),
            out[base : base + count],
            out[base + count : base + 2 * count],
            float(lam2) ** 0.5,
            float(sigma_min),
            fallback,
        )
