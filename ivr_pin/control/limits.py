r"""Joint limits and the joint-velocity interval of a step within them.

:class:`JointLimits` holds each joint's position limits :math:`[q_{lo}, q_{hi}]` (rad), velocity
limit :math:`\bar v` (rad/s) and whether it is continuous (a whole turn, no end stops).

For a step of :math:`\Delta t` from :math:`q` to stay within :math:`[q_{lo}, q_{hi}]` without any
joint moving faster than :math:`\bar v`, joint *j*'s velocity must lie in

.. math::  \max\bigl(-\bar v_j,\ (q_{lo,j} - q_j)/\Delta t\bigr) \;\le\; \dot q_j \;\le\;
           \min\bigl(\bar v_j,\ (q_{hi,j} - q_j)/\Delta t\bigr)

(rad/s), :func:`step_bounds`. The interval contains zero while :math:`q` is within its limits. A
continuous joint has only its velocity bound. If :math:`q` is beyond a limit by more than one
step's travel :math:`\bar v_j\,\Delta t`, the interval would be empty; the position bound wins,
as in :class:`~ivr_pin.control.resolved_rate.ResolvedRate`: the interval is the single velocity
that brings the joint back onto its limit in one step, even though it is faster than
:math:`\bar v_j`.

**The acceleration window.** A drive changes a joint's velocity by at most
:math:`a_j\,\Delta t` in a step (its trajectory generator, :mod:`ivr_pin.drive`). A command
beyond that is not followed as solved: each joint lags by its own share, so the arm's motion
leaves the direction the controller chose for it (on a soak, an arm within 0.26 m of the sphere
was thrown 3 m off by commands reversing at 5 rad/s that the joints, at 5.5 rad/s², followed a
tenth of). With :attr:`JointLimits.acceleration` the interval is narrowed to the velocities
within :math:`a_j\,\Delta t` of the drive's velocity now, :math:`\dot q^{-}_j` (the stack
controllers take their own last command's):

.. math::  \dot q_j \in \bigl[\dot q^{-}_j - a_j\Delta t,\ \dot q^{-}_j + a_j\Delta t\bigr]
           \cap \bigl[\dot q_{lo,j},\ \dot q_{hi,j}\bigr] ,

and where the two do not meet (a limit the joint cannot brake for within the step), the end of
the position and velocity interval nearest the window: the limits win.

Every controller of this package that takes joint limits (the null-space projector, both QPs)
keeps its joint velocities inside these intervals; the compiled kernels read the limits in the
layout of :func:`limits_array` (:mod:`ivr_pin.control.limit_kernels`).
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.inputs import finite_array, time_step
from ivr_pin.control.limit_kernels import step_bounds_kernel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

_TAU = 2.0 * math.pi


@dataclass(frozen=True)
class JointLimits:
    """Position, velocity and (optionally) acceleration limits of each joint.

    Attributes:
        lower: lowest position of each joint, rad.
        upper: highest position, rad.
        velocity: largest speed, rad/s (> 0).
        continuous: whether the joint's range is a whole turn with no end stop (the command is
            wrapped into ``[lower, upper)`` instead of stopped at a limit).
        acceleration: the drive's acceleration limit of each joint, rad/s² (> 0), or ``None``
            (the step interval then has no acceleration window: see the module docstring).
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    continuous: tuple[bool, ...]
    acceleration: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        n = 0
        for name in ("lower", "upper", "velocity", "continuous", "acceleration"):
            values = getattr(self, name)
            if name == "acceleration" and values is None:
                continue
            if isinstance(values, str) or not isinstance(values, Sequence | np.ndarray):
                raise InputError(
                    f"JointLimits.{name} must be a sequence, one value per joint; got {values!r}"
                )
            n = len(values) if name == "lower" else n
            if len(values) != n:
                raise InputError(
                    f"JointLimits.{name} must have one value per joint ({n}); got {values!r}"
                )
            kinds = (bool, np.bool_) if name == "continuous" else (int, float, np.number)
            if not all(isinstance(x, kinds) for x in values) or (
                name != "continuous" and any(isinstance(x, bool | np.bool_) for x in values)
            ):
                what = "booleans" if name == "continuous" else "numbers"
                raise InputError(f"JointLimits.{name} must be {what}; got {values!r}")
        for j in range(n):
            lo, hi, speed = self.lower[j], self.upper[j], self.velocity[j]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(
                    f"joint {j + 1}: limits must be finite with lower < upper; got [{lo}, {hi}]"
                )
            if not (math.isfinite(speed) and speed > 0):
                raise InputError(f"joint {j + 1}: velocity limit must be finite > 0; got {speed}")
            if self.acceleration is not None and not (
                math.isfinite(self.acceleration[j]) and self.acceleration[j] > 0
            ):
                raise InputError(
                    f"joint {j + 1}: acceleration limit must be finite > 0; got "
                    f"{self.acceleration[j]}"
                )
            if self.continuous[j] and not hi - lo >= _TAU - 1e-9:
                raise InputError(
                    f"joint {j + 1}: a continuous joint needs a range of a whole turn; got "
                    f"[{lo}, {hi}]"
                )

    @classmethod
    def from_arm(cls, arm: ArmModel) -> "JointLimits":
        """The URDF's limits. Every joint has end stops, joint 1 too: its range is a whole
        turn, [−π, π], but a revolute joint cannot pass from +π to −π (the simulator stops it
        there as a real drive would), so commanding it across would swing the arm the long way
        round. (Estimation may still treat q₁ as an angle on a circle.)"""
        lower = tuple(float(x) for x in arm.lower)
        return cls(
            lower=lower,
            upper=tuple(float(x) for x in arm.upper),
            velocity=tuple(float(x) for x in arm.velocity_limit),
            continuous=(False,) * len(lower),
        )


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
    """The ``(6, n)`` layout the kernels read: lower, upper (rad), velocity (rad/s), continuous
    (1.0 or 0.0), acceleration (rad/s²; 0.0 without one) and the acceleration window's centre
    (rad/s; 0.0 here, the arm at rest: a controller keeps its own copy and writes its last
    velocity there, :func:`window_from`). Read-only."""
    n = len(limits.lower)
    acceleration = (0.0,) * n if limits.acceleration is None else limits.acceleration
    array = np.array(
        [
            limits.lower,
            limits.upper,
            limits.velocity,
            [float(c) for c in limits.continuous],
            acceleration,
            (0.0,) * n,
        ],
        dtype=np.float64,
    )
    array.flags.writeable = False
    return array


def window_from(array: FloatArray, velocity: npt.ArrayLike) -> None:
    """Centre the acceleration window of a writable :func:`limits_array` copy on ``velocity``
    (``(n,)`` rad/s, the drive's velocity now); a non-finite entry centres it on 0."""
    centre = np.asarray(velocity, dtype=np.float64)
    array[5] = np.where(np.isfinite(centre), centre, 0.0)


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
