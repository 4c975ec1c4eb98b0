r"""Compiled kernels of the null-space projectors: a Jacobian's SVD and the projector.

:func:`projector_matrix` computes :mod:`ivr_pin.control.nullspace`'s :math:`I - J^+J` in machine
code through numba (:mod:`ivr_pin.control.kernel_support`). The task stack's kernels
(:mod:`ivr_pin.control.stack_projector_kernels`, :mod:`ivr_pin.control.stack_qp_kernels`)
decompose a level, and the rows above it, by :func:`right_jacobi`: the same rotations applied to
the ``n`` columns of a matrix of many rows, where :func:`jacobi_svd` applies them to its rows
(it is :func:`right_jacobi` on :math:`J^\top`).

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

from ivr_pin.control.kernel_support import (
    F8_1D,
    F8_2D,
    F8_2D_IN,
    compiled,
)
from ivr_pin.joint_vectors import FloatArray

# Jacobi stops rotating a pair whose cosine is below this: orthogonal to rounding.
_ORTHOGONAL = 1e-15
_MAX_SWEEPS = 60  # a bound on the sweeps; Jacobi converges quadratically


def _right_jacobi_py(a: FloatArray, b: FloatArray, v: FloatArray, sigma: FloatArray) -> None:
    r"""One-sided Jacobi on the columns of ``a`` ``(m, n)``: ``v`` ``(n, n)`` ← an orthogonal
    :math:`V` such that the columns of ``b`` ``(m, n)`` ← :math:`AV` are mutually orthogonal,
    ``sigma`` ``(n,)`` ← their norms (the singular values, unsorted; ``n - m`` or more of them 0
    when ``m < n``): :math:`b_i = \sigma_i u_i`, :math:`u_i` the left singular vectors.

    The columns of :math:`V` are the right singular vectors: those of a non-zero
    :math:`\sigma` span the row space of :math:`A`, the others its null space. Rotating the
    ``n`` columns of ``a`` costs ``n(n-1)/2`` pairs of length ``m`` a sweep, however many rows
    are stacked, where :func:`jacobi_svd` rotates pairs of its ``m`` rows (with ``m × m``
    left vectors): the way for a stack's many rows over a few joints."""
    m, n = a.shape
    for i in range(m):
        for j in range(n):
            b[i, j] = a[i, j]
    for i in range(n):
        for k in range(n):
            v[i, k] = 1.0 if i == k else 0.0
    # a column this small against the whole is a null direction already (rounding's size): the
    # relative test alone would never pass for it, and every sweep would be spent on it
    total = 0.0
    for i in range(m):
        for j in range(n):
            total += b[i, j] * b[i, j]
    negligible = (1e-15 * 1e-15) * total
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(n - 1):
            for k in range(i + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for r in range(m):
                    alpha += b[r, i] * b[r, i]
                    beta += b[r, k] * b[r, k]
                    gamma += b[r, i] * b[r, k]
                if (
                    gamma == 0.0
                    or abs(gamma) <= _ORTHOGONAL * math.sqrt(alpha * beta)
                    or min(alpha, beta) <= negligible
                ):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for r in range(m):
                    bi = b[r, i]
                    bk = b[r, k]
                    b[r, i] = c * bi - s * bk
                    b[r, k] = s * bi + c * bk
                for r in range(n):
                    vi = v[r, i]
                    vk = v[r, k]
                    v[r, i] = c * vi - s * vk
                    v[r, k] = s * vi + c * vk
        if not rotated:
            break
    for i in range(n):
        total = 0.0
        for r in range(m):
            total += b[r, i] * b[r, i]
        sigma[i] = math.sqrt(total)


right_jacobi = compiled(numba.void(F8_2D_IN, F8_2D, F8_2D, F8_1D), _right_jacobi_py)
"""``right_jacobi(a, b, v, sigma)``: the SVD of ``a`` by its columns (see above)."""


def _jacobi_svd_py(jacobian: FloatArray, b: FloatArray, w: FloatArray, sigma: FloatArray) -> None:
    """One-sided Jacobi on the rows of ``jacobian`` ``(m, n)``, i.e. :func:`right_jacobi` on
    :math:`J^\top`: ``b`` ``(n, m)`` ← :math:`J^\top W` with orthogonal columns, ``w``
    ``(m, m)`` ← :math:`W`, ``sigma`` ``(m,)`` ← the columns' norms (the singular values,
    unsorted)."""
    right_jacobi(jacobian.T, b, w, sigma)


jacobi_svd = compiled(numba.void(F8_2D_IN, F8_2D, F8_2D, F8_1D), _jacobi_svd_py)


def _null_projector_py(a: FloatArray, rank_tolerance: float, out: FloatArray) -> None:
    """``out`` ``(n, n)`` ← the orthogonal projector onto the null space of ``a`` ``(m, n)``,
    :math:`\\sum_{\\sigma_i \\le \tau} v_i v_i^\top` from :func:`right_jacobi` (``τ`` =
    ``rank_tolerance`` × the largest σ): :math:`I - A^+A`, for any number of rows."""
    m, n = a.shape
    b = np.empty((m, n))
    v = np.empty((n, n))
    sigma = np.empty(n)
    right_jacobi(a, b, v, sigma)
    floor = rank_floor(sigma, rank_tolerance)
    for r in range(n):
        for c in range(n):
            out[r, c] = 0.0
    for i in range(n):
        if sigma[i] <= floor:
            for r in range(n):
                for c in range(n):
                    out[r, c] += v[r, i] * v[c, i]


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


null_projector = compiled(numba.void(F8_2D_IN, numba.float64, F8_2D), _null_projector_py)
"""``null_projector(a, rank_tolerance, out)``: :math:`I - A^+A` by :func:`right_jacobi`."""
