r"""Compiled kernels of the null-space projector: the Jacobian's SVD, the projector, the step.

The maths of the step are in :mod:`ivr_pin.control.nullspace`; this module computes them in
machine code through numba (:mod:`ivr_pin.control.kernel_support`). The SVD is also the one the
active-set QP method (:mod:`ivr_pin.control.qp_kernels`) solves its subproblems with.

**SVD by one-sided Jacobi (Hestenes 1958).** For the ``(m, n)`` Jacobian :math:`J`, plane
rotations :math:`W` (``m × m``, orthogonal) are applied to the columns of :math:`B = J^\top`
(``n × m``) until they are mutually orthogonal: then :math:`B W = \tilde V \Sigma` with
:math:`\tilde V` orthonormal, so :math:`J = W \Sigma \tilde V^\top` is an SVD, with left singular
vectors the columns :math:`w_i` of :math:`W`, singular values :math:`\sigma_i = \lVert b_i\rVert`
and :math:`b_i = \sigma_i \tilde v_i` the rotated columns. Every quantity needed follows without
dividing by a small :math:`\sigma` more than once:

.. math::  J^\#_\lambda v = \sum_i \frac{w_i^\top v}{\sigma_i^2 + \lambda^2}\, b_i ,\qquad
           (I - J^+J)\,x = x - \sum_{\sigma_i > \tau} \frac{b_i^\top x}{\sigma_i^2}\, b_i .

Jacobi is accurate to rounding in the *relative* sense (Demmel and Veselić 1992), so the
projector removes :math:`J`'s row space to rounding (relative to :math:`\lVert J\rVert`) even
near a singularity, where forming :math:`J J^\top` first would square the condition number.

``limits`` is laid out as in :mod:`ivr_pin.control.kernel_support`.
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
from ivr_pin.control.rate_kernels import damping_squared, resolved_rate
from ivr_pin.joint_vectors import FloatArray

# Jacobi stops rotating a pair whose cosine is below this: orthogonal to rounding.
_ORTHOGONAL = 1e-15
_MAX_SWEEPS = 60  # a bound on the sweeps; Jacobi converges quadratically

# projector_step's outcomes
STEP_DONE = 0
STEP_PRIMARY_OUTSIDE = 1
STEP_NOT_FINITE = -1


def _jacobi_svd_py(jacobian: FloatArray, b: FloatArray, w: FloatArray, sigma: FloatArray) -> None:
    """One-sided Jacobi: ``b`` ``(n, m)`` ← JᵀW with orthogonal columns, ``w`` ``(m, m)`` ← W,
    ``sigma`` ``(m,)`` ← the columns' norms (the singular values, unsorted)."""
    m, n = jacobian.shape
    for i in range(m):
        for j in range(n):
            b[j, i] = jacobian[i, j]
        for k in range(m):
            w[i, k] = 1.0 if i == k else 0.0
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(m - 1):
            for k in range(i + 1, m):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for j in range(n):
                    alpha += b[j, i] * b[j, i]
                    beta += b[j, k] * b[j, k]
                    gamma += b[j, i] * b[j, k]
                if gamma == 0.0 or abs(gamma) <= _ORTHOGONAL * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for j in range(n):
                    bi = b[j, i]
                    bk = b[j, k]
                    b[j, i] = c * bi - s * bk
                    b[j, k] = s * bi + c * bk
                for j in range(m):
                    wi = w[j, i]
                    wk = w[j, k]
                    w[j, i] = c * wi - s * wk
                    w[j, k] = s * wi + c * wk
        if not rotated:
            break
    for i in range(m):
        total = 0.0
        for j in range(n):
            total += b[j, i] * b[j, i]
        sigma[i] = math.sqrt(total)


jacobi_svd = compiled(numba.void(F8_2D_IN, F8_2D, F8_2D, F8_1D), _jacobi_svd_py)


def _smallest_py(sigma: FloatArray) -> float:
    smallest: float = sigma[0]
    for value in sigma[1:]:
        smallest = min(smallest, value)
    return smallest


smallest = compiled(numba.float64(F8_1D), _smallest_py)


def _rank_floor_py(sigma: FloatArray, rank_tolerance: float) -> float:
    largest = 0.0
    for value in sigma:
        largest = max(largest, value)
    # an all-zero Jacobian has no row space: every σ is below any positive floor
    return max(rank_tolerance * largest, 1e-300)


rank_floor = compiled(numba.float64(F8_1D, numba.float64), _rank_floor_py)


def _projector_matrix_py(jacobian: FloatArray, rank_tolerance: float, out: FloatArray) -> None:
    """``out`` ``(n, n)`` ← :math:`I - J^+J`, the undamped pseudo-inverse's null-space projector."""
    m, n = jacobian.shape
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    floor = rank_floor(sigma, rank_tolerance)
    for r in range(n):
        for c in range(n):
            out[r, c] = 1.0 if r == c else 0.0
    for i in range(m):
        if sigma[i] > floor:
            inverse = 1.0 / (sigma[i] * sigma[i])
            for r in range(n):
                for c in range(n):
                    out[r, c] -= b[r, i] * b[c, i] * inverse


projector_matrix = compiled(numba.void(F8_2D_IN, numba.float64, F8_2D), _projector_matrix_py)


def _projector_step_py(
    jacobian: FloatArray,
    v: FloatArray,
    dq0: FloatArray,
    q: FloatArray,
    limits: FloatArray,
    dt: float,
    threshold: float,
    max_damping: float,
    rank_tolerance: float,
    out: FloatArray,
    fixed: npt.NDArray[np.bool_],
) -> tuple[int, float, float, float]:
    r"""The projector step into ``out`` = ``[dq, q + dq dt, J#v, αN q̇₀]`` (``n`` each).

    Returns ``(outcome, σ_min, λ², α)``, σ_min and λ² those of the projector's SVD. The outcome
    is :data:`STEP_DONE`; or :data:`STEP_PRIMARY_OUTSIDE` when the primary :math:`J^\#v` alone
    leaves the step bounds: then the step is the resolved-rate step instead
    (:func:`~ivr_pin.control.rate_kernels.resolved_rate`, for a ``(3, n)`` Jacobian), ``out`` =
    ``[q + dq dt, dq, J#v, 0]``, ``fixed`` ← the joints it stopped at a position limit, and α is
    0; or :data:`STEP_NOT_FINITE` when an input holds a NaN or an infinity, or the Jacobian an
    entry beyond :data:`~ivr_pin.control.inputs.MAX_JACOBIAN_ENTRY` (nothing is written, the
    scalars are NaN).
    """
    m, n = jacobian.shape
    if not (usable_2d(jacobian) and finite_1d(v) and finite_1d(dq0) and finite_1d(q)):
        return STEP_NOT_FINITE, math.nan, math.nan, math.nan
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    # fewer joints than task rows: some task direction has σ = 0
    sigma_min = smallest(sigma) if n >= m else 0.0
    lam2 = damping_squared(sigma_min, threshold, max_damping)
    floor = rank_floor(sigma, rank_tolerance)

    primary = out[2 * n : 3 * n]
    secondary = out[3 * n : 4 * n]
    for j in range(n):
        primary[j] = 0.0
        secondary[j] = dq0[j]
    for i in range(m):
        s2 = sigma[i] * sigma[i]
        denominator = s2 + lam2
        wv = 0.0
        for k in range(m):
            wv += w[k, i] * v[k]
        if denominator > 0.0:
            gain = wv / denominator
            for j in range(n):
                primary[j] += gain * b[j, i]
        if sigma[i] > floor:
            bx = 0.0
            for j in range(n):
                bx += b[j, i] * dq0[j]
            ratio = bx / s2
            for j in range(n):
                secondary[j] -= ratio * b[j, i]

    lower = np.empty(n)
    upper = np.empty(n)
    step_bounds_kernel(limits, q, dt, lower, upper)
    for j in range(n):
        if not lower[j] <= primary[j] <= upper[j]:
            # the limited primary, no secondary
            resolved_rate(
                jacobian, (v[0], v[1], v[2]), q, dt, limits, threshold, max_damping, out, fixed
            )
            for k in range(n):
                secondary[k] = 0.0
            return STEP_PRIMARY_OUTSIDE, sigma_min, lam2, 0.0
    # the largest α in [0, 1] that keeps primary + α·secondary in every interval
    alpha = 1.0
    for j in range(n):
        s = secondary[j]
        if s > 0.0:
            room = upper[j] - primary[j]
            if s * alpha > room:
                alpha = room / s
        elif s < 0.0:
            room = lower[j] - primary[j]
            if s * alpha < room:
                alpha = room / s
    alpha = max(alpha, 0.0)
    for j in range(n):
        secondary[j] *= alpha
        # the clamp only removes the rounding of the limiting joint's sum
        out[j] = min(upper[j], max(lower[j], primary[j] + secondary[j]))
    integrate(q, out[:n], limits, dt, out[n : 2 * n])
    return STEP_DONE, sigma_min, lam2, alpha


_STEP_RESULT = numba.types.Tuple((numba.int64, numba.float64, numba.float64, numba.float64))  # type: ignore[no-untyped-call]
projector_step = compiled(
    _STEP_RESULT(
        F8_2D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_2D_IN,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        F8_1D,
        B1_1D,
    ),
    _projector_step_py,
)
