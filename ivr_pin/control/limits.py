r"""The joint-velocity interval of a step: position limits over the step and velocity limits.

For a step of :math:`\Delta t` from :math:`q` to stay within :math:`[q_{lo}, q_{hi}]` without any
joint moving faster than :math:`\bar v`, joint *j*'s velocity must lie in

.. math::  \max\bigl(-\bar v_j,\ (q_{lo,j} - q_j)/\Delta t\bigr) \;\le\; \dot q_j \;\le\;
           \min\bigl(\bar v_j,\ (q_{hi,j} - q_j)/\Delta t\bigr)

(rad/s). The interval contains zero while :math:`q` is within its limits. A continuous joint (a
whole turn, no end stops) has only its velocity bound. If :math:`q` is beyond a limit by more than
one step's travel :math:`\bar v_j\,\Delta t`, the interval would be empty; the position bound wins,
as in :class:`~ivr_pin.control.resolved_rate.ResolvedRate`: the interval is the single velocity
that brings the joint back onto its limit in one step, even though it is faster than
:math:`\bar v_j`.

Every controller of this package that takes joint limits (the null-space projector, both QPs)
keeps its joint velocities inside these intervals.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.inputs import finite_array, time_step
from ivr_pin.control.nullspace_kernels import step_bounds_kernel
from ivr_pin.control.resolved_rate import JointLimits
from ivr_pin.joint_vectors import FloatArray


@dataclass(frozen=True, eq=False)
class StepBounds:
    """The joint-velocity interval of one step.

    Attributes:
        lower: ``(n,)`` rad/s, the lowest velocity of each joint.
        upper: ``(n,)`` rad/s, the highest (``lower <= upper``).
    """

    lower: FloatArray
    upper: FloatArray

    def violation(self, dq: npt.ArrayLike) -> float:
        """How far ``dq`` (``(n,)`` rad/s) is outside the interval at worst, rad/s (0 inside)."""
        rates = np.asarray(dq, dtype=np.float64)
        return float(max(0.0, (self.lower - rates).max(), (rates - self.upper).max()))


def limits_array(limits: JointLimits) -> FloatArray:
    """The ``(4, n)`` layout the kernels read: lower, upper (rad), velocity (rad/s), continuous
    (1.0 or 0.0). Read-only."""
    array = np.array(
        [limits.lower, limits.upper, limits.velocity, [float(c) for c in limits.continuous]],
        dtype=np.float64,
    )
    array.flags.writeable = False
    return array


def step_bounds(limits: JointLimits, q: npt.ArrayLike, dt: float) -> StepBounds:
    """The joint-velocity interval for a step of ``dt`` (s) from ``q`` (``(n,)`` rad).

    Raises:
        InputError: ``q`` is not a finite ``(n,)`` array, or ``dt`` not a finite number > 0.
    """
    n = len(limits.lower)
    qs = finite_array(q, (n,), "q")
    lower = np.empty(n)
    upper = np.empty(n)
    step_bounds_kernel(limits_array(limits), qs, time_step(dt), lower, upper)
    return StepBounds(lower=lower, upper=upper)
