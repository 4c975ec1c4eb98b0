r"""Margins from the joints' end stops, as a task level: the arm kept observable and off its stops.

For joint :math:`j` with limits :math:`[q_{lo}, q_{hi}]` and a margin :math:`m_j` (rad), let
:math:`\delta_j = \min(q_j - q_{lo}, q_{hi} - q_j)` be how far it is from the nearer stop and
:math:`s_j = +1` if that is the lower one, :math:`-1` if the upper. Within its margin the joint
should move away at a rate proportional to how far inside it is:

.. math::  w_j\,\dot q_j = w_j\,s_j\,k\,(m_j - \delta_j), \qquad w_j = w(\delta_j/m_j) ,

one row :math:`w_j e_j^\top` per joint, :math:`w(s) = 1 - 3s^2 + 2s^3` for :math:`s < 1` and 0
after, the :math:`C^1` activation of :func:`~ivr_pin.control.clearance.activation` (1 at the
stop, 0 from the margin on), :math:`k` a
gain (1/s). A joint outside its margin gives a zero row: it asks for nothing. A continuous joint
(no end stops) never does.

For the bundled arm the margins matter twice over: joint 2's stops at :math:`\pm\pi/2` are also
where the arm is hardest to see (with :math:`|q_2| = \pi/2` joints 1 and 3 turn about the same
axis, and the cameras cannot tell them apart), so its margin is the widest
(:data:`DEFAULT_MARGINS`); joint 1's stops at :math:`\pm\pi` are where a command would have to
turn the arm the whole way round.
"""

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ivr_pin.control.limits import JointLimits
from ivr_pin.control.task_level import TaskLevel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import as_joint_vector

DEFAULT_MARGINS = (0.5, 0.35, 0.15, 0.15)
"""rad, the bundled arm's margins: joint 1 from ±π, joint 2 from ±π/2 (observability),
joints 3 and 4 from ±π/2."""
DEFAULT_MARGIN = 0.15
"""rad, the margin of a joint of another arm (beyond the four of :data:`DEFAULT_MARGINS`)."""


class JointMarginTask:
    r"""Each joint kept a margin from its end stops (maths in the module docstring).

    Args:
        limits: the joints' limits.
        margins: :math:`m_j > 0`, rad, one per joint; ``None`` takes :data:`DEFAULT_MARGINS`
            (then :data:`DEFAULT_MARGIN` for any joint beyond the fourth).
        gain: :math:`k`, 1/s. Kept low: near the gimbal lock a small :math:`|q_2|` velocity
            is a fast counter-rotation of joints 1 and 3, which can run a joint into its stop
            (docs/design.md, "Joints seen through occlusion").
        damping: the level's damping :math:`\mu` (rad/rad).

    Raises:
        InputError: a margin count that is not one per joint, or a bad number.
    """

    def __init__(
        self,
        limits: JointLimits,
        margins: Sequence[float] | None = None,
        *,
        gain: float = 1.0,
        damping: float = 0.05,
    ) -> None:
        n = len(limits.lower)
        if margins is None:
            margins = (*DEFAULT_MARGINS, *(DEFAULT_MARGIN,) * max(0, n - 4))[:n]
        values = tuple(margins)
        if len(values) != n:
            raise InputError(f"margins must be one per joint ({n}); got {len(values)}")
        for name, value in (*((f"margins[{j}]", v) for j, v in enumerate(values)), ("gain", gain),
                            ("damping", damping)):  # fmt: skip
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise InputError(f"{name} must be a finite number > 0; got {value!r}")
        self.limits = limits
        self.margins = np.array(values, dtype=np.float64)
        self.gain = float(gain)
        self.damping = float(damping)
        self.nq = n
        self._lower = tuple(float(x) for x in limits.lower)
        self._upper = tuple(float(x) for x in limits.upper)
        self._margins = tuple(float(x) for x in values)
        self._bounded = tuple(not c for c in limits.continuous)

    def band(self) -> JointLimits:
        """The joints' limits narrowed by their margins (continuous joints as they are): the
        limits a stack controller's lower levels keep to (``lower_level_limits``), so that no
        lower level drives a joint into the band this task pushes it out of."""
        lower = tuple(
            lo + m if bounded else lo
            for lo, m, bounded in zip(self._lower, self._margins, self._bounded, strict=True)
        )
        upper = tuple(
            hi - m if bounded else hi
            for hi, m, bounded in zip(self._upper, self._margins, self._bounded, strict=True)
        )
        return JointLimits(
            lower, upper, self.limits.velocity, self.limits.continuous, self.limits.acceleration
        )

    def level(self, q: npt.ArrayLike) -> TaskLevel:
        """The task level at ``q`` (``(n,)`` rad): ``n`` rows, zero outside the margins.

        Raises:
            InputError: a wrong shape, a NaN or an infinity.
        """
        qs = as_joint_vector(q, self.nq)
        n = self.nq
        matrix = np.zeros((n, n))
        target = np.zeros(n)
        gain = self.gain
        # plain floats: for a handful of joints a loop is cheaper than numpy's calls
        for j, (value, lower, upper, margin, bounded) in enumerate(
            zip(qs.tolist(), self._lower, self._upper, self._margins, self._bounded, strict=True)
        ):
            if not bounded:
                continue
            below = value - lower
            above = upper - value
            nearer = max(min(below, above), 0.0)
            if nearer >= margin:
                continue
            s = nearer / margin
            weight = 1.0 - s * s * (3.0 - 2.0 * s)
            matrix[j, j] = weight
            target[j] = weight * (gain if below <= above else -gain) * (margin - nearer)
        return TaskLevel(matrix, target, self.damping, "joint margins")
