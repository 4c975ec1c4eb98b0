r"""Compiled kernel of the recursive null-space projectors (:mod:`ivr_pin.control.stack_projector`).

The maths are in :mod:`ivr_pin.control.stack_projector`. Each level's projected matrix
:math:`\hat A_k = A_k N_{k-1}` is decomposed by the one-sided Jacobi SVD of
:mod:`ivr_pin.control.projector_kernels` (accurate in the relative sense, so the projectors
remove each row space to rounding), and the step, the projector update and the limits' scaling
are loops over the ``n`` joints; ``limits`` is laid out as in
:mod:`ivr_pin.control.kernel_support`.

Packed inputs: the levels' matrices stacked, ``rows`` ``(M, n)``, and targets, ``targets``
``(M,)``; ``ends`` (``int64``, ``(L,)``) the row after each level's last; ``dampings`` ``(L,)``
each level's :math:`\mu` (the first level's is the damping law's instead).

Output ``out``: ``[dq (n), q + dq dt (n), each level's step as applied (L n), each level's scale
α (L), each level's disturbance (L)]``; the outcome :data:`STACK_OVERFLOW` when the step's
``dq`` or command is not finite.
"""

import math

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.kernel_support import (
    B1_1D,
    F8_1D,
    F8_1D_IN,
    F8_2D,
    F8_2D_IN,
    compiled,
    finite_1d,
    usable_2d,
)
from ivr_pin.control.limit_kernels import integrate, step_bounds_kernel
from ivr_pin.control.projector_kernels import null_projector, right_jacobi
from ivr_pin.control.rate_kernels import damping_squared, resolved_rate
from ivr_pin.joint_vectors import FloatArray

STACK_DONE = 0
"""Every level stepped (each scaled into the bounds as need be)."""
STACK_FIRST_OUTSIDE = 1
"""The first level alone left the step bounds: the step is the resolved-rate step."""
STACK_NOT_FINITE = -1
"""An input held a NaN or an infinity (or a Jacobian entry beyond the usable range)."""
STACK_OVERFLOW = -2
"""The step overflowed: targets, or the way back onto the limits, too large to compute."""

I8_1D_IN = numba.types.Array(numba.int64, 1, "A", readonly=True)


def _unit_levels_py(rows: FloatArray, ends: npt.NDArray[np.int64], out: FloatArray) -> None:
    """``out`` ← ``rows`` with each level's block divided by its Frobenius norm (a zero block
    stays zero): the same row spaces, each level of unit size."""
    n = rows.shape[1]
    start = 0
    for level in range(ends.shape[0]):
        end = ends[level]
        total = 0.0
        for i in range(start, end):
            for j in range(n):
                total += rows[i, j] * rows[i, j]
        inverse = 1.0 / math.sqrt(total) if total > 0.0 else 0.0
        for i in range(start, end):
            for j in range(n):
                out[i, j] = rows[i, j] * inverse
        start = end


unit_levels = compiled(numba.void(F8_2D_IN, I8_1D_IN, F8_2D), _unit_levels_py)
"""``unit_levels(rows, ends, out)``: each level's rows scaled to unit Frobenius norm."""


def _stack_step_py(
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    dampings: FloatArray,
    q: FloatArray,
    limits: FloatArray,
    band: FloatArray,
    dt: float,
    threshold: float,
    max_damping: float,
    rank_tolerance: float,
    out: FloatArray,
    fixed: npt.NDArray[np.bool_],
) -> tuple[int, float, float]:
    """The projector stack's step into ``out``; returns ``(outcome, σ_min, λ²)`` of the first
    level (outcomes :data:`STACK_DONE`, :data:`STACK_FIRST_OUTSIDE`, :data:`STACK_NOT_FINITE`)."""
    n = rows.shape[1]
    levels = ends.shape[0]
    if not (usable_2d(rows) and finite_1d(targets) and finite_1d(dampings) and finite_1d(q)):
        return STACK_NOT_FINITE, math.nan, math.nan
    lower = np.empty(n)
    upper = np.empty(n)
    step_bounds_kernel(limits, q, dt, lower, upper)
    band_lower = np.empty(n)
    band_upper = np.empty(n)
    step_bounds_kernel(band, q, dt, band_lower, band_upper)
    dq = out[:n]
    steps = out[2 * n : 2 * n + levels * n]
    scales = out[2 * n + levels * n : 2 * n + levels * n + levels]
    disturbance = out[2 * n + levels * n + levels : 2 * n + levels * n + 2 * levels]
    for j in range(n):
        dq[j] = 0.0
    for k in range(levels * n):
        steps[k] = 0.0
    for k in range(levels):
        scales[k] = 0.0
        disturbance[k] = 0.0
    projector = np.eye(n)
    unit = np.empty((rows.shape[0], n))
    unit_levels(rows, ends, unit)
    sigma_min = math.nan
    lam2_first = 0.0
    start = 0
    for level in range(levels):
        end = ends[level]
        m = end - start
        if m <= 0:
            start = end
            continue
        if start > 0:
            # N_{k-1} from one SVD of every row above, stacked, each level scaled to unit size:
            # accurate to rounding however nearly dependent the levels are (updating N level by
            # level compounds the error of each nearly dependent direction), and each level's
            # rows judged against their own size, not another level's
            null_projector(unit[:start], rank_tolerance, projector)
        a = rows[start:end]
        projected = np.empty((m, n))
        for i in range(m):
            for c in range(n):
                total_ic = 0.0
                for j in range(n):
                    total_ic += a[i, j] * projector[j, c]
                projected[i, c] = total_ic
        residual = np.empty(m)
        scale = 0.0
        for i in range(m):
            total_i = targets[start + i]
            for j in range(n):
                total_i -= a[i, j] * dq[j]
            residual[i] = total_i
            for j in range(n):
                scale += a[i, j] * a[i, j]
        # the SVD by the n columns (ÂV = B, b_i = σ_i u_i): a level's rows may be many (the
        # clearance has one per geometry), its columns are the joints
        b = np.empty((m, n))
        v = np.empty((n, n))
        sigma = np.empty(n)
        right_jacobi(projected, b, v, sigma)
        if level == 0:
            if n >= m:
                # the m largest of the n σ are the singular values (the rest are 0)
                ordered = np.sort(sigma)
                sigma_min = ordered[n - m]
            else:
                sigma_min = 0.0  # fewer joints than task rows: some task direction has σ = 0
            lam2 = damping_squared(sigma_min, threshold, max_damping)
            lam2_first = lam2
        else:
            lam2 = dampings[level] * dampings[level]
        # a σ of the projected rows this far below the rows' own size is rounding: no direction
        floor = max(rank_tolerance * math.sqrt(scale), 1e-300)
        raw = np.zeros(n)
        for i in range(n):
            s2 = sigma[i] * sigma[i]
            # below the floor a lower level's direction is rounding, which would leak into the
            # levels above; the first level has none above, and its damping bounds the gain
            if sigma[i] <= floor and (lam2 == 0.0 or level > 0):
                continue
            if s2 + lam2 == 0.0:
                continue
            br = 0.0
            for r in range(m):
                br += b[r, i] * residual[r]
            gain = br / (s2 + lam2)
            for j in range(n):
                raw[j] += gain * v[j, i]
        step = steps[level * n : (level + 1) * n]
        if start == 0:
            for r in range(n):
                step[r] = raw[r]
        else:
            # through N_{k-1} once more: the SVD's vectors stray from its range by rounding,
            # which the gain 1/σ would otherwise carry into the levels above
            for r in range(n):
                total_r = 0.0
                for c in range(n):
                    total_r += projector[r, c] * raw[c]
                step[r] = total_r
        if level == 0:
            for j in range(n):
                if not lower[j] <= step[j] <= upper[j]:
                    if m == 3:
                        resolved_rate(
                            a, (targets[0], targets[1], targets[2]), q, dt, limits, threshold,
                            max_damping, out, fixed,
                        )  # fmt: skip
                        # resolved_rate wrote [q + dq dt, dq]: put them in [dq, q + dq dt]
                        for c in range(n):
                            command = out[c]
                            out[c] = out[n + c]
                            out[n + c] = command
                        for c in range(n):
                            steps[c] = out[c]
                        scales[0] = 1.0
                        if not finite_1d(out[: 2 * n]):
                            return STACK_OVERFLOW, sigma_min, lam2_first
                        return STACK_FIRST_OUTSIDE, sigma_min, lam2_first
                    break
        # the largest α in [0, 1] that keeps dq + α·step in every interval; a lower level also
        # in the band's, where the levels above left the joint in it (else no further out). A
        # component of rounding's size (a joint the step does not move) is left to the clamp
        # below: against a bound with no room it would make α = 0 and drop the whole level
        size = 0.0
        for j in range(n):
            size = max(size, abs(step[j]))
        negligible = 1e-12 * size
        alpha = 1.0
        for j in range(n):
            s = step[j]
            if abs(s) <= negligible:
                continue
            high = upper[j]
            low = lower[j]
            if level > 0:
                high = max(min(high, band_upper[j]), dq[j])
                low = min(max(low, band_lower[j]), dq[j])
            if s > 0.0:
                room = high - dq[j]
                if s * alpha > room:
                    alpha = room / s
            elif s < 0.0:
                room = low - dq[j]
                if s * alpha < room:
                    alpha = room / s
        alpha = max(alpha, 0.0)
        scales[level] = alpha
        for j in range(n):
            step[j] *= alpha
            # the clamp only removes the rounding of the limiting joint's sum
            dq[j] = min(upper[j], max(lower[j], dq[j] + step[j]))
        start = end
    # each level's task velocity as the levels below changed it: A_k (dq - dq_{<=k})
    below = np.zeros(n)
    for level in range(levels - 1, -1, -1):
        end = ends[level]
        first = ends[level - 1] if level > 0 else 0
        worst = 0.0
        for i in range(first, end):
            change = 0.0
            for j in range(n):
                change += rows[i, j] * below[j]
            worst += change * change
        disturbance[level] = math.sqrt(worst)
        for j in range(n):
            below[j] += steps[level * n + j]
    integrate(q, dq, limits, dt, out[n : 2 * n])
    if not finite_1d(out[: 2 * n]):
        return STACK_OVERFLOW, sigma_min, lam2_first
    return STACK_DONE, sigma_min, lam2_first


_RESULT = numba.types.Tuple((numba.int64, numba.float64, numba.float64))  # type: ignore[no-untyped-call]
stack_step = compiled(
    _RESULT(
        F8_2D_IN,
        F8_1D_IN,
        I8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_2D_IN,
        F8_2D_IN,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        F8_1D,
        B1_1D,
    ),
    _stack_step_py,
)
