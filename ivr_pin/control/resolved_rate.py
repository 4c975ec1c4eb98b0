r"""Resolved-rate step: a task velocity to joint velocities by damped least squares, within limits.

Damped least squares (Wampler; Nakamura and Hanafusa) solves

.. math::  \dot q = \arg\min_{\dot q}\; \lVert J\dot q - v\rVert^2 + \lambda^2 \lVert\dot q\rVert^2
           = J^\top (J J^\top + \lambda^2 I)^{-1} v
           = \sum_i \frac{\sigma_i}{\sigma_i^2 + \lambda^2}\, v_i^\top v \; u_i ,

with :math:`J = \sum_i \sigma_i u_i v_i^\top` the SVD of the ``(3, n)`` position Jacobian (m/rad)
and :math:`v` the task velocity (m/s). Undamped (:math:`\lambda = 0`) it is the pseudo-inverse
solution :math:`J^+ v`, whose gain :math:`1/\sigma_{min}` grows without bound at a singularity;
damped, no direction gains more than :math:`1/(2\lambda)` rad/m. The damping grows only near a
singularity (Chiaverini's singular-value filter, also Maciejewski and Klein):

.. math::  \lambda^2 = \begin{cases} 0 & \sigma_{min} \ge \varepsilon \\
           \lambda_{max}^2 \bigl(1 - (\sigma_{min}/\varepsilon)^2\bigr) & \sigma_{min} < \varepsilon
           \end{cases}

so away from singularities the step *is* the pseudo-inverse step, and at :math:`q = 0` (the arm
stretched straight up: joint 1 turns the end effector about its own position, and nothing moves
it along z, so :math:`\sigma_{min} = 0`) the step is finite, damped by :math:`\lambda_{max}`.

Limits, in this order (the approach of saturation in the null space, Flacco et al. 2012, without
its task scaling):

1. **Position limits.** For the step :math:`q + \dot q\,\Delta t` to stay in
   :math:`[q_{lo}, q_{hi}]`, joint *j* may move at :math:`[(q_{lo,j} - q_j)/\Delta t,\;
   (q_{hi,j} - q_j)/\Delta t]`. The joint that overshoots its interval most is fixed at the
   interval's end (it lands exactly on its limit), its contribution is taken off the task
   velocity, and the others are solved for again; repeated until none overshoots. A joint whose
   range spans a whole turn (joint 1, :math:`\pm\pi`, no end stops) has no position bound: its
   command is wrapped into the range instead.
2. **Velocity limits.** If any :math:`|\dot q_j|` exceeds its URDF limit, the whole
   :math:`\dot q` is scaled down by one factor, so the joint direction, and with it the
   direction of :math:`J\dot q`, is kept. Scaling towards zero cannot leave the position
   intervals of step 1 (they contain zero while q is within its limits).

If the estimate q is itself beyond a limit, the position bound wins over the velocity bound:
the command is brought back onto the limit even if that takes more than one step's speed.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

_TAU = 2.0 * math.pi
# A step counts as saturated (for the PID's anti-windup) when it misses the task velocity by
# more than this fraction of it: a few per cent of damping is normal near a singularity.
_SHORTFALL = 0.05
_SHORTFALL_FLOOR = 1e-6  # m/s: below this a task velocity is as good as met


@dataclass(frozen=True)
class Damping:
    r"""The damping law :math:`\lambda^2(\sigma_{min})` of damped least squares.

    Attributes:
        threshold: :math:`\varepsilon`, m/rad: below this smallest singular value the step is
            damped. The arm's links are metres long, its singular values metres per radian;
            1 m/rad leaves the original orbits undamped.
        max_damping: :math:`\lambda_{max}`, m/rad, the damping at an exact singularity: no
            direction gains more than :math:`1/(2\lambda_{max})` rad per m of task motion.
    """

    threshold: float = 1.0
    max_damping: float = 0.5

    def __post_init__(self) -> None:
        for name in ("threshold", "max_damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise InputError(
                    f"Damping.{name} must be a finite number > 0 (m/rad); got {value!r}"
                )

    def squared(self, sigma_min: float) -> float:
        r""":math:`\lambda^2` (m²/rad²) for the smallest singular value ``sigma_min`` (m/rad)."""
        if sigma_min >= self.threshold:
            return 0.0
        ratio = sigma_min / self.threshold
        return self.max_damping * self.max_damping * (1.0 - ratio * ratio)


def damped_least_squares(
    jacobian: npt.ArrayLike, task_velocity: npt.ArrayLike, damping: Damping | None = None
) -> FloatArray:
    r""":math:`\dot q = \sum_i \sigma_i/(\sigma_i^2 + \lambda^2)\,(u_i^\top v)\,v_i`, by SVD.

    The reference form, for any ``(m, n)`` Jacobian; :class:`ResolvedRate` computes the same
    numbers in closed form for the ``(3, n ≥ 3)`` case.

    Args:
        jacobian: ``(m, n)``, m/rad.
        task_velocity: ``(m,)``, m/s.
        damping: the damping law; ``None`` takes :class:`Damping`'s defaults. Its
            :math:`\sigma_{min}` is the smallest of the ``min(m, n)`` singular values.

    Returns:
        ``(n,)`` joint velocities, rad/s.
    """
    law = Damping() if damping is None else damping
    j = np.asarray(jacobian, dtype=np.float64)
    v = np.asarray(task_velocity, dtype=np.float64)
    if j.ndim != 2 or v.shape != (j.shape[0],):
        raise InputError(
            f"jacobian must be (m, n) and task_velocity (m,); got {j.shape} and {v.shape}"
        )
    u, sigma, vt = np.linalg.svd(j, full_matrices=False)
    lam2 = law.squared(float(sigma[-1])) if sigma.size else 0.0
    denominator = sigma * sigma + lam2
    # λ = 0 only when every σ ≥ ε > 0, so a zero denominator means σ = 0 and a zero gain.
    gain = np.divide(sigma, denominator, out=np.zeros_like(sigma), where=denominator > 0)
    dq: FloatArray = vt.T @ (gain * (u.T @ v))
    return dq


@dataclass(frozen=True)
class JointLimits:
    """Position and velocity limits of each joint.

    Attributes:
        lower: lowest position of each joint, rad.
        upper: highest position, rad.
        velocity: largest speed, rad/s (> 0).
        continuous: whether the joint's range is a whole turn with no end stop (the command is
            wrapped into ``[lower, upper)`` instead of stopped at a limit).
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...]
    continuous: tuple[bool, ...]

    def __post_init__(self) -> None:
        n = len(self.lower)
        for name in ("lower", "upper", "velocity", "continuous"):
            values = getattr(self, name)
            if len(values) != n:
                raise InputError(
                    f"JointLimits.{name} must have one value per joint ({n}); got {values!r}"
                )
        for j in range(n):
            lo, hi, speed = self.lower[j], self.upper[j], self.velocity[j]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(
                    f"joint {j + 1}: limits must be finite with lower < upper; got [{lo}, {hi}]"
                )
            if not (math.isfinite(speed) and speed > 0):
                raise InputError(f"joint {j + 1}: velocity limit must be finite > 0; got {speed}")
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
class RateStep:
    """One resolved-rate step.

    Attributes:
        dq: joint velocities, ``(n,)`` rad/s, within every limit.
        q: the joint position command :math:`q + \\dot q\\,\\Delta t`, ``(n,)`` rad, within the
            position limits (a continuous joint wrapped into its range).
        scale: the uniform velocity scaling applied, in (0, 1]; 1 when no joint was too fast.
        fixed: for each joint, whether it was stopped at a position limit.
        damping: :math:`\\lambda`, m/rad (0 away from singularities).
        sigma_min: the smallest singular value of the (free joints') Jacobian, m/rad.
        saturated: the step misses the task velocity by more than 5 % (limits, scaling or
            damping): the PID should stop integrating into the error.
    """

    dq: FloatArray
    q: FloatArray
    scale: float
    fixed: tuple[bool, ...]
    damping: float
    sigma_min: float
    saturated: bool


class ResolvedRate:
    """Damped-least-squares resolved-rate steps within joint position and velocity limits.

    The maths and the order in which the limits are applied are in this module's docstring.

    Args:
        limits: the joints' limits (``JointLimits.from_arm(arm)`` for a URDF's).
        damping: the damping law; ``None`` takes :class:`Damping`'s defaults.
    """

    def __init__(self, limits: JointLimits, damping: Damping | None = None) -> None:
        self.limits = limits
        self.damping = Damping() if damping is None else damping
        self.nq = len(limits.lower)
        self._bounded = tuple(j for j in range(self.nq) if not limits.continuous[j])
        self._wrapped = tuple(j for j in range(self.nq) if limits.continuous[j])
        self._lowest_speed = min(limits.velocity)
        self._uniform_speed = max(limits.velocity) == self._lowest_speed
        self._inverse_speed = tuple(1.0 / speed for speed in limits.velocity)
        self._position_bounds = tuple((j, limits.lower[j], limits.upper[j]) for j in self._bounded)
        self._wrap_ranges = tuple((j, limits.lower[j], limits.upper[j]) for j in self._wrapped)
        self._none_fixed = (False,) * self.nq

    def step(
        self, jacobian: npt.ArrayLike, task_velocity: npt.ArrayLike, q: npt.ArrayLike, dt: float
    ) -> RateStep:
        """The joint velocities realising ``task_velocity`` at ``q`` for a step of ``dt``.

        Args:
            jacobian: ``(3, n)`` position Jacobian at ``q``, m/rad.
            task_velocity: ``(3,)`` m/s.
            q: ``(n,)`` rad, the joints now.
            dt: the step, s (> 0).
        """
        j = _checked_array(jacobian, (3, self.nq), "jacobian")
        v = _checked_array(task_velocity, (3,), "task_velocity")
        qs = _checked_array(q, (self.nq,), "q")
        if isinstance(dt, bool) or not (
            isinstance(dt, int | float) and math.isfinite(dt) and dt > 0
        ):
            raise InputError(f"dt must be a finite time step > 0 s; got {dt!r}")
        columns = j.T.tolist()
        dq, q_cmd, scale, fixed, lam, saturated = self.solve(columns, v.tolist(), qs.tolist(), dt)
        free = [column for column, held in zip(columns, fixed, strict=True) if not held]
        sigma = float(np.linalg.svd(np.array(free).T, compute_uv=False)[-1]) if free else 0.0
        return RateStep(
            dq=np.array(dq),
            q=np.array(q_cmd),
            scale=scale,
            fixed=fixed,
            damping=lam,
            sigma_min=sigma,
            saturated=saturated,
        )

    def within_limits(self, q: Sequence[float]) -> list[float]:
        """``q`` (n floats, rad) clipped into the position limits, continuous joints wrapped."""
        limits = self.limits
        q = list(q)
        for j in self._bounded:
            q[j] = min(limits.upper[j], max(limits.lower[j], q[j]))
        for j in self._wrapped:
            centre = 0.5 * (limits.lower[j] + limits.upper[j])
            q[j] = centre + math.remainder(q[j] - centre, _TAU)
        return q

    def solve(
        self,
        columns: list[list[float]],
        v: Sequence[float],
        q: Sequence[float],
        dt: float,
    ) -> tuple[list[float], list[float], float, tuple[bool, ...], float, bool]:
        """:meth:`step` in Python floats, unchecked: the controller's hot path.

        Args:
            columns: the Jacobian's ``n`` columns, each ``[x, y, z]`` (``J.T.tolist()``).
            v: the task velocity (3 floats), m/s.
            q: the joints now (n floats), rad.
            dt: the step, s.

        Returns:
            ``(dq, q_command, scale, fixed, damping, saturated)`` as in
            :class:`RateStep`, in lists and floats.
        """
        dq, lam2 = _dls(columns, v, self.damping)
        q_cmd = [a + rate * dt for a, rate in zip(q, dq, strict=True)]

        # 1. position limits; most steps stay well inside them and skip the re-solves
        fixed = self._none_fixed
        clip = False
        for j, lo, hi in self._position_bounds:
            if not lo <= q_cmd[j] <= hi:
                dq, lam2, fixed = self._fix_at_limits(columns, v, q, dt, dq, lam2)
                clip = True
                break

        # 2. velocity limits: one factor for every joint keeps the direction
        scale = 1.0
        # below the lowest limit no joint is too fast: two C calls instead of a loop
        fastest = max(max(dq), -min(dq))
        if fastest > self._lowest_speed:
            if self._uniform_speed:
                peak = fastest / self._lowest_speed
            else:
                peak = max([abs(r) * w for r, w in zip(dq, self._inverse_speed, strict=True)])
            if peak > 1.0:
                scale = 1.0 / peak
                # the clamp only removes the rounding of the fastest joint's scaled speed
                dq = [
                    min(speed, max(-speed, rate * scale))
                    for rate, speed in zip(dq, self.limits.velocity, strict=True)
                ]
                clip = True

        if clip:
            q_cmd = [a + rate * dt for a, rate in zip(q, dq, strict=True)]
            for j, lo, hi in self._position_bounds:
                # rounding at a limit, or an estimate beyond its limit brought back onto it
                # (the position bound wins over the velocity bound)
                if q_cmd[j] > hi:
                    q_cmd[j] = hi
                    dq[j] = (hi - q[j]) / dt
                elif q_cmd[j] < lo:
                    q_cmd[j] = lo
                    dq[j] = (lo - q[j]) / dt
        for j, lo, hi in self._wrap_ranges:
            if not lo <= q_cmd[j] < hi:
                centre = 0.5 * (lo + hi)
                q_cmd[j] = centre + math.remainder(q_cmd[j] - centre, _TAU)

        saturated = False
        if lam2 > 0.0 or scale < 1.0 or fixed is not self._none_fixed:
            # only a damped, scaled or limited step can miss the task velocity
            mx, my, mz = -v[0], -v[1], -v[2]
            for (x, y, z), rate in zip(columns, dq, strict=True):
                mx += x * rate
                my += y * rate
                mz += z * rate
            miss = math.sqrt(mx * mx + my * my + mz * mz)
            wanted = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            saturated = miss > _SHORTFALL * wanted + _SHORTFALL_FLOOR
        return dq, q_cmd, scale, fixed, math.sqrt(lam2), saturated

    def _fix_at_limits(
        self,
        columns: list[list[float]],
        v: Sequence[float],
        q: Sequence[float],
        dt: float,
        dq: list[float],
        lam2: float,
    ) -> tuple[list[float], float, tuple[bool, ...]]:
        """Fix the joint that overshoots its step interval most on its limit, re-solve the rest;
        until none overshoots (at most once per joint)."""
        dq = list(dq)
        fixed = [False] * self.nq
        free = list(range(self.nq))
        rest_x, rest_y, rest_z = v[0], v[1], v[2]
        while free:
            # the overshoot in radians orders the joints as in rad/s (times dt), without a division
            worst, overshoot, limit = -1, 0.0, 0.0
            for j, lo, hi in self._position_bounds:
                if not fixed[j]:
                    reached = q[j] + dq[j] * dt
                    if reached - hi > overshoot:
                        worst, overshoot, limit = j, reached - hi, hi
                    elif lo - reached > overshoot:
                        worst, overshoot, limit = j, lo - reached, lo
            if worst < 0:
                break
            fixed[worst] = True
            free.remove(worst)
            rate = dq[worst] = (limit - q[worst]) / dt
            x, y, z = columns[worst]
            rest_x -= x * rate
            rest_y -= y * rate
            rest_z -= z * rate
            if free:
                solved, lam2 = _dls(
                    [columns[j] for j in free], (rest_x, rest_y, rest_z), self.damping
                )
                for j, value in zip(free, solved, strict=True):
                    dq[j] = value
        return dq, lam2, tuple(fixed)


def _dls(
    columns: list[list[float]], v: Sequence[float], damping: Damping
) -> tuple[list[float], float]:
    """DLS for the columns given: ``(dq, λ²)``; closed form for 3 or more columns."""
    if len(columns) < 3:
        # J Jᵀ is singular here whatever the pose; the SVD form is exact for any shape.
        j = np.array(columns, dtype=np.float64).T
        smallest = float(np.linalg.svd(j, compute_uv=False)[-1])
        dq = damped_least_squares(j, np.array(v, dtype=np.float64), damping)
        return dq.tolist(), damping.squared(smallest)

    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for x, y, z in columns:
        a00 += x * x
        a01 += x * y
        a02 += x * z
        a11 += y * y
        a12 += y * z
        a22 += z * z
    # (J Jᵀ + λ²I)⁻¹ v by the adjugate (symmetric, as the matrix is), first undamped
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    trace = a00 + a11 + a22
    threshold = damping.threshold
    # σ_min² = det / (σ_1² σ_2²) ≥ 4 det / trace²: when that bound clears ε², the step is
    # undamped and the eigenvalue is not needed (most steps away from singularities)
    if 4.0 * det > threshold * threshold * trace * trace:
        lam2 = 0.0
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
    else:
        lam2 = damping.squared(math.sqrt(_smallest_eigenvalue(a00, a01, a02, a11, a12, a22)))
        m00, m11, m22 = a00 + lam2, a11 + lam2, a22 + lam2
        c00 = m11 * m22 - a12 * a12
        c01 = a02 * a12 - a01 * m22
        c02 = a01 * a12 - a02 * m11
        c11 = m00 * m22 - a02 * a02
        c12 = a01 * a02 - m00 * a12
        c22 = m00 * m11 - a01 * a01
        det = m00 * c00 + a01 * c01 + a02 * c02
    inv_det = 1.0 / det
    v0, v1, v2 = v[0], v[1], v[2]
    x0 = (c00 * v0 + c01 * v1 + c02 * v2) * inv_det
    x1 = (c01 * v0 + c11 * v1 + c12 * v2) * inv_det
    x2 = (c02 * v0 + c12 * v1 + c22 * v2) * inv_det
    return [x * x0 + y * x1 + z * x2 for x, y, z in columns], lam2


def _smallest_eigenvalue(
    a00: float, a01: float, a02: float, a11: float, a12: float, a22: float
) -> float:
    """Smallest eigenvalue (≥ 0) of a symmetric positive semi-definite 3 × 3 matrix.

    The trigonometric solution of the characteristic cubic (Smith 1961): accurate to about
    1e-16 of the largest eigenvalue, which is all the damping law needs.
    """
    off = a01 * a01 + a02 * a02 + a12 * a12
    mean = (a00 + a11 + a22) / 3.0
    d0, d1, d2 = a00 - mean, a11 - mean, a22 - mean
    p2 = (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0
    if p2 <= 0.0:
        return max(mean, 0.0)
    p = math.sqrt(p2)
    # det((A - mean I) / p) / 2, clamped into acos's domain against rounding
    half_det = (
        d0 * (d1 * d2 - a12 * a12) - a01 * (a01 * d2 - a12 * a02) + a02 * (a01 * a12 - d1 * a02)
    ) / (2.0 * p2 * p)
    half_det = min(1.0, max(-1.0, half_det))
    smallest = mean + 2.0 * p * math.cos(math.acos(half_det) / 3.0 + _TAU / 3.0)
    return max(smallest, 0.0)


def _checked_array(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a float array of shape {shape}; got {value!r}") from None
    if array.shape != shape:
        raise InputError(f"{name} must have shape {shape}; got an array of shape {array.shape}")
    if not np.isfinite(array).all():
        raise InputError(f"{name} must be finite; got {array!r}")
    return array
