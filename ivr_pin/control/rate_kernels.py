r"""Compiled kernels of the resolved-rate step (:mod:`ivr_pin.control.resolved_rate`).

The maths, and the order in which the limits apply, are in that module's docstring; this one
computes them in closed forms for a ``(3, n)`` Jacobian, in machine code through numba
(:mod:`ivr_pin.control.kernel_support`). ``limits`` is laid out as there.
"""

import math

import numba
import numpy as np

from ivr_pin.control.kernel_support import B1_1D, F8_1D, F8_1D_IN, F8_2D_IN, compiled
from ivr_pin.joint_vectors import FloatArray

_TAU = 2.0 * math.pi
# A step counts as saturated (for the PID's anti-windup) when it misses the task velocity by
# more than this fraction of it: a few per cent of damping is normal near a singularity.
SHORTFALL = 0.05
SHORTFALL_FLOOR = 1e-6  # m/s: below this a task velocity is as good as met

_V3 = numba.types.UniTuple(numba.float64, 3)  # type: ignore[no-untyped-call]


def _damping_squared_py(sigma_min: float, threshold: float, max_damping: float) -> float:
    if sigma_min >= threshold:
        return 0.0
    ratio = sigma_min / threshold
    return max_damping * max_damping * (1.0 - ratio * ratio)


damping_squared = compiled(
    numba.float64(numba.float64, numba.float64, numba.float64), _damping_squared_py
)
"""``damping_squared(sigma_min, threshold, max_damping)``: :meth:`Damping.squared
<ivr_pin.control.damping.Damping.squared>`'s law, compiled, for other kernels to call."""


def _smallest_eigenvalue_py(
    a00: float, a01: float, a02: float, a11: float, a12: float, a22: float
) -> float:
    """Smallest eigenvalue (≥ 0) of a symmetric positive semi-definite 3 × 3 matrix: the
    trigonometric solution of the characteristic cubic (Smith 1961), accurate to rounding
    relative to the largest eigenvalue, which is all the damping law needs."""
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


smallest_eigenvalue = compiled(numba.float64(*(numba.float64,) * 6), _smallest_eigenvalue_py)


def _dls_free_py(
    jacobian: FloatArray,
    fixed: np.ndarray,
    vx: float,
    vy: float,
    vz: float,
    threshold: float,
    max_damping: float,
    dq: FloatArray,
) -> float:
    r"""DLS of ``v`` on the columns of the joints not ``fixed``: writes their ``dq``, returns
    :math:`\lambda^2`. Three or more columns: :math:`J^\top(JJ^\top + \lambda^2 I)^{-1}v` by the
    adjugate of the 3 × 3; one or two: :math:`(J^\top J + \lambda^2 I)^{-1}J^\top v`, the same
    numbers (:math:`JJ^\top` is singular there whatever the pose)."""
    n = jacobian.shape[1]
    free = 0
    for j in range(n):
        if not fixed[j]:
            free += 1
    if free == 0:
        return 0.0
    if free >= 3:
        a00 = a01 = a02 = a11 = a12 = a22 = 0.0
        for j in range(n):
            if not fixed[j]:
                x, y, z = jacobian[0, j], jacobian[1, j], jacobian[2, j]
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
        # σ_min² = det / (σ_1² σ_2²) ≥ 4 det / trace²: when that bound clears ε², the step is
        # undamped and the eigenvalue is not needed (most steps away from singularities)
        if 4.0 * det > threshold * threshold * trace * trace:
            lam2 = 0.0
            c11 = a00 * a22 - a02 * a02
            c12 = a01 * a02 - a00 * a12
            c22 = a00 * a11 - a01 * a01
            inv_det = 1.0 / det
            x0 = (c00 * vx + c01 * vy + c02 * vz) * inv_det
            x1 = (c01 * vx + c11 * vy + c12 * vz) * inv_det
            x2 = (c02 * vx + c12 * vy + c22 * vz) * inv_det
        else:
            # The eigenvalue is accurate to rounding of the largest only: where J is (nearly)
            # singular with large entries it can come out ≥ ε² and leave a singular step
            # undamped. σ_min² ≤ 3 det / (sum of the principal 2 × 2 minors), as σ₁²σ₂² is the
            # largest of the three products of eigenvalues they sum; det = 0 is then σ_min = 0.
            minors = c00 + (a00 * a22 - a02 * a02) + (a00 * a11 - a01 * a01)
            bound = 3.0 * det / minors if minors > 0.0 else 0.0
            smallest = min(smallest_eigenvalue(a00, a01, a02, a11, a12, a22), max(bound, 0.0))
            sigma = math.sqrt(smallest)
            lam2 = damping_squared(sigma, threshold, max_damping)
            # (J Jᵀ + λ²I) x = v by L D Lᵀ: near a singularity the adjugate's cofactors cancel
            # (to nothing, or below zero, once σ_max ≫ λ: NaN steps), the factorisation of a
            # positive definite matrix does not. No pivot is below the smallest eigenvalue,
            # σ_min² + λ² > 0 (λ = λ_max where σ_min = 0): that floor only removes rounding.
            floor = smallest + lam2
            d0 = max(a00 + lam2, floor)
            l10, l20 = a01 / d0, a02 / d0
            d1 = max(a11 + lam2 - l10 * a01, floor)
            l21 = (a12 - l20 * a01) / d1
            d2 = max(a22 + lam2 - l20 * a02 - l21 * l21 * d1, floor)
            y1 = vy - l10 * vx
            x2 = (vz - l20 * vx - l21 * y1) / d2
            x1 = y1 / d1 - l21 * x2
            x0 = vx / d0 - l10 * x1 - l20 * x2
        for j in range(n):
            if not fixed[j]:
                dq[j] = jacobian[0, j] * x0 + jacobian[1, j] * x1 + jacobian[2, j] * x2
        return lam2
    # one or two free columns a, b: the k × k normal equations
    a = -1
    b = -1
    for j in range(n):
        if not fixed[j]:
            if a < 0:
                a = j
            else:
                b = j
    ax, ay, az = jacobian[0, a], jacobian[1, a], jacobian[2, a]
    gaa = ax * ax + ay * ay + az * az
    ra = ax * vx + ay * vy + az * vz
    if b < 0:
        lam2 = damping_squared(math.sqrt(gaa), threshold, max_damping)
        dq[a] = ra / (gaa + lam2)  # gaa + λ² > 0: a zero column is damped by λ_max
        return lam2
    bx, by, bz = jacobian[0, b], jacobian[1, b], jacobian[2, b]
    gbb = bx * bx + by * by + bz * bz
    gab = ax * bx + ay * by + az * bz
    rb = bx * vx + by * vy + bz * vz
    half_trace = 0.5 * (gaa + gbb)
    gap = 0.5 * (gaa - gbb)
    smallest = max(half_trace - math.sqrt(gap * gap + gab * gab), 0.0)
    lam2 = damping_squared(math.sqrt(smallest), threshold, max_damping)
    maa, mbb = gaa + lam2, gbb + lam2
    # the determinant is at least (smallest + λ²)² > 0 but can cancel to 0 when gaa, gbb ≫ λ²
    s2 = smallest + lam2
    inv_det = 1.0 / max(maa * mbb - gab * gab, s2 * s2)
    dq[a] = (mbb * ra - gab * rb) * inv_det
    dq[b] = (maa * rb - gab * ra) * inv_det
    return lam2


_dls_free = compiled(
    numba.float64(
        F8_2D_IN, B1_1D, numba.float64, numba.float64, numba.float64, numba.float64,
        numba.float64, F8_1D,
    ),
    _dls_free_py,
)  # fmt: skip


def _resolved_rate_py(
    jacobian: FloatArray,
    v: tuple[float, float, float],
    q: FloatArray,
    dt: float,
    limits: FloatArray,
    threshold: float,
    max_damping: float,
    out: FloatArray,
    fixed: np.ndarray,
) -> tuple[float, float, bool]:
    """The whole step; see :func:`resolved_rate`."""
    n = q.shape[0]
    vx, vy, vz = v
    dq = out[n : 2 * n]
    for j in range(n):
        fixed[j] = False
    lam2 = _dls_free(jacobian, fixed, vx, vy, vz, threshold, max_damping, dq)

    # 1. position limits: fix the worst overshoot on its limit, re-solve the rest, repeat
    clip = False
    any_fixed = False
    rest_x, rest_y, rest_z = vx, vy, vz
    for _ in range(n):
        worst = -1
        overshoot = 0.0
        limit = 0.0
        for j in range(n):
            if fixed[j] or limits[3, j] != 0.0:
                continue
            reached = q[j] + dq[j] * dt
            if reached - limits[1, j] > overshoot:
                worst, overshoot, limit = j, reached - limits[1, j], limits[1, j]
            elif limits[0, j] - reached > overshoot:
                worst, overshoot, limit = j, limits[0, j] - reached, limits[0, j]
        if worst < 0:
            break
        clip = True
        any_fixed = True
        fixed[worst] = True
        rate = (limit - q[worst]) / dt
        dq[worst] = rate
        rest_x -= jacobian[0, worst] * rate
        rest_y -= jacobian[1, worst] * rate
        rest_z -= jacobian[2, worst] * rate
        if not fixed.all():
            lam2 = _dls_free(jacobian, fixed, rest_x, rest_y, rest_z, threshold, max_damping, dq)

    # 2. velocity limits: one factor for every joint keeps the direction
    peak = 0.0
    for j in range(n):
        peak = max(peak, abs(dq[j]) / limits[2, j])
    scale = 1.0
    if peak > 1.0:
        scale = 1.0 / peak
        for j in range(n):
            # the clamp only removes the rounding of the fastest joint's scaled speed
            speed = limits[2, j]
            dq[j] = min(speed, max(-speed, dq[j] * scale))
        clip = True

    for j in range(n):
        lo, hi = limits[0, j], limits[1, j]
        command = q[j] + dq[j] * dt
        if limits[3, j] != 0.0:
            if not lo <= command < hi:
                # math.remainder (which numba lacks): the nearest turn, ties to even
                offset = command - 0.5 * (lo + hi)
                command += -_TAU * np.rint(offset / _TAU)
        elif clip:
            # rounding at a limit, or an estimate beyond its limit brought back onto it
            # (the position bound wins over the velocity bound)
            if command > hi:
                command = hi
                dq[j] = (hi - q[j]) / dt
            elif command < lo:
                command = lo
                dq[j] = (lo - q[j]) / dt
        out[j] = command

    saturated = False
    if lam2 > 0.0 or scale < 1.0 or any_fixed:
        # only a damped, scaled or limited step can miss the task velocity
        mx, my, mz = -vx, -vy, -vz
        for j in range(n):
            mx += jacobian[0, j] * dq[j]
            my += jacobian[1, j] * dq[j]
            mz += jacobian[2, j] * dq[j]
        miss = math.sqrt(mx * mx + my * my + mz * mz)
        wanted = math.sqrt(vx * vx + vy * vy + vz * vz)
        saturated = miss > SHORTFALL * wanted + SHORTFALL_FLOOR
    return scale, math.sqrt(lam2), saturated


_RESULT = numba.types.Tuple((numba.float64, numba.float64, numba.boolean))  # type: ignore[no-untyped-call]
resolved_rate = compiled(
    _RESULT(
        F8_2D_IN, _V3, F8_1D_IN, numba.float64, F8_2D_IN, numba.float64, numba.float64,
        F8_1D, B1_1D,
    ),
    _resolved_rate_py,
)  # fmt: skip
"""``resolved_rate(jacobian, v, q, dt, limits, threshold, max_damping, out, fixed)``:
one resolved-rate step, unchecked (the inputs must be finite, of the shapes below).

Args:
    jacobian: ``(3, n)`` position Jacobian at ``q``, m/rad (any strides).
    v: the task velocity, 3 floats, m/s.
    q: ``(n,)`` joints now, rad.
    dt: the step, s (> 0).
    limits: ``(4, n)``, as in this module's docstring.
    threshold, max_damping: the damping law's ε and λ_max, m/rad.
    out: at least ``2n`` floats; receives the command ``q + q̇ Δt`` in ``out[:n]`` (rad) and
        ``q̇`` in ``out[n:2n]`` (rad/s).
    fixed: ``(n,)`` booleans; receives which joints were stopped at a position limit.

Returns:
    ``(scale, damping λ, saturated)`` as in :class:`~ivr_pin.control.resolved_rate.RateStep`.
"""
