r"""Compiled kernels that build the stack QPs' stages (:mod:`ivr_pin.control.stack_qp`).

The maths are in :mod:`ivr_pin.control.stack_qp`; the levels come packed as in
:mod:`ivr_pin.control.stack_projector_kernels` (``rows`` ``(M, n)``, ``targets`` ``(M,)``,
``ends`` the row after each level's last, ``dampings``). The orthonormal basis of the rows above a
level is the one-sided Jacobi SVD of :mod:`ivr_pin.control.projector_kernels`: its rotated
columns :math:`b_i = \sigma_i\tilde v_i` give the right singular vectors :math:`\tilde v_i` of
the singular values above the rank floor.
"""

import math

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.kernel_support import F8_1D, F8_1D_IN, F8_2D, F8_2D_IN, compiled
from ivr_pin.control.projector_kernels import jacobi_svd, right_jacobi
from ivr_pin.control.stack_projector_kernels import I8_1D_IN, unit_levels
from ivr_pin.joint_vectors import FloatArray

SKIP = -1
""":func:`null_basis`'s answer for a level that has nothing to do: no freedom left to it (the
levels above span every joint) or only zero rows."""


def _has_nonzero_py(rows: FloatArray, start: int, end: int) -> bool:
    """Whether rows ``start`` to ``end`` (excluded) hold a non-zero entry."""
    for i in range(start, end):
        for j in range(rows.shape[1]):
            if rows[i, j] != 0.0:
                return True
    return False


has_nonzero = compiled(numba.boolean(F8_2D_IN, numba.int64, numba.int64), _has_nonzero_py)


def _first_stage_py(
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    weight: float,
    c: FloatArray,
    d: FloatArray,
    p: FloatArray,
    f: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
) -> bool:
    """The first level's stage: ``p``, ``f`` ← the cost
    :math:`\\lVert A_1\\dot q - b_1\rVert^2 + \text{weight}\\,\\lVert\\dot q\rVert^2`
    (``weight`` = :math:`\\lambda^2 + \rho`), ``a``, ``a_lower``, ``a_upper`` ← the ``k`` rows of
    ``c x <= d``; False (nothing written) when the level has only zero rows."""
    n = rows.shape[1]
    end = ends[0]
    if not has_nonzero(rows, 0, end):
        return False
    for i in range(c.shape[0]):
        for j in range(n):
            a[i, j] = c[i, j]
        a_lower[i] = -math.inf
        a_upper[i] = d[i]
    for r in range(n):
        total = 0.0
        for i in range(end):
            total += rows[i, r] * targets[i]
        f[r] = -total
        for col in range(n):
            total = 0.0
            for i in range(end):
                total += rows[i, r] * rows[i, col]
            p[r, col] = total + (weight if r == col else 0.0)
    return True


first_stage = compiled(
    numba.boolean(
        F8_2D_IN, F8_1D_IN, I8_1D_IN, numba.float64, F8_2D_IN, F8_1D_IN, F8_2D, F8_1D, F8_2D,
        F8_1D, F8_1D,
    ),
    _first_stage_py,
)  # fmt: skip


def _weighted_problem_py(
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    weights: FloatArray,
    levels: int,
    diagonal: float,
    p: FloatArray,
    f: FloatArray,
) -> None:
    """``p`` ← :math:`\\sum_k w_k A_k^\\top A_k + \\text{diagonal}\\,I`, ``f`` ←
    :math:`-\\sum_k w_k A_k^\\top b_k`, over the first ``levels`` levels."""
    n = rows.shape[1]
    for r in range(n):
        f[r] = 0.0
        for col in range(n):
            p[r, col] = diagonal if r == col else 0.0
    start = 0
    for level in range(levels):
        end = ends[level]
        w = weights[level]
        for i in range(start, end):
            for r in range(n):
                value = w * rows[i, r]
                f[r] -= value * targets[i]
                for col in range(n):
                    p[r, col] += value * rows[i, col]
        start = end


weighted_problem = compiled(
    numba.void(F8_2D_IN, F8_1D_IN, I8_1D_IN, F8_1D_IN, numba.int64, numba.float64, F8_2D, F8_1D),
    _weighted_problem_py,
)


def _prepare_py(
    first: FloatArray,
    c: FloatArray,
    bound: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    d: FloatArray,
) -> tuple[float, int]:
    """``d`` ← each inequality's bound relaxed to the least :math:`C_i\\dot q` the step bounds
    allow; returns ``(σ_min of the first level, how many rows were relaxed)``."""
    m, n = first.shape
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(first, b, w, sigma)
    smallest = math.inf
    for s in sigma:
        smallest = min(smallest, s)
    if m > n:
        smallest = 0.0  # fewer joints than rows: some row direction has σ = 0
    relaxed = 0
    for i in range(c.shape[0]):
        least = 0.0
        for j in range(n):
            least += min(c[i, j] * lower[j], c[i, j] * upper[j])
        if bound[i] < least:
            d[i] = least
            relaxed += 1
        else:
            d[i] = bound[i]
    return smallest, relaxed


prepare = compiled(
    numba.types.Tuple((numba.float64, numba.int64))(  # type: ignore[no-untyped-call]
        F8_2D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D
    ),
    _prepare_py,
)


def _clip_into_py(found: FloatArray, lower: FloatArray, upper: FloatArray, x: FloatArray) -> None:
    """``x`` ← ``found`` clipped into ``[lower, upper]``."""
    for j in range(found.shape[0]):
        x[j] = min(upper[j], max(lower[j], found[j]))


clip_into = compiled(numba.void(F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D), _clip_into_py)


def _disturbance_py(
    rows: FloatArray,
    ends: npt.NDArray[np.int64],
    answers: FloatArray,
    x: FloatArray,
    out: FloatArray,
) -> None:
    """``out[k]`` ← :math:`\\lVert A_k(\\dot q - \\dot q_k)\\rVert`, ``answers[k]`` being
    :math:`\\dot q_k`."""
    start = 0
    n = x.shape[0]
    for level in range(ends.shape[0]):
        end = ends[level]
        total = 0.0
        for i in range(start, end):
            change = 0.0
            for j in range(n):
                change += rows[i, j] * (x[j] - answers[level, j])
            total += change * change
        out[level] = math.sqrt(total)
        start = end


disturbance = compiled(numba.void(F8_2D_IN, I8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D), _disturbance_py)


def _null_basis_py(
    rows: FloatArray,
    ends: npt.NDArray[np.int64],
    level: int,
    rank_tolerance: float,
    basis: FloatArray,
) -> int:
    """``basis`` ``(n, n)``, first ``r`` columns ← :math:`Z`, an orthonormal basis of the null
    space of the levels above ``level`` (> 0); returns ``r``, or :data:`SKIP` when the level has
    only zero rows or no freedom is left to it."""
    n = rows.shape[1]
    start = ends[level - 1]
    if not has_nonzero(rows, start, ends[level]):
        return SKIP
    # the levels above, each scaled to unit size (as the projector does): their right singular
    # vectors of σ at the rank floor or below span the null space
    unit = np.empty((start, n))
    unit_levels(rows[:start], ends[:level], unit)
    b = np.empty((start, n))
    v = np.empty((n, n))
    sigma = np.empty(n)
    right_jacobi(unit, b, v, sigma)
    largest = 0.0
    for s in sigma:
        largest = max(largest, s)
    floor = max(rank_tolerance * largest, 1e-300)
    free = 0
    for i in range(n):
        if sigma[i] <= floor:
            for j in range(n):
                basis[j, free] = v[j, i]
            free += 1
    return free if free > 0 else SKIP


null_basis = compiled(
    numba.int64(F8_2D_IN, I8_1D_IN, numba.int64, numba.float64, F8_2D), _null_basis_py
)


def _reduced_stage_py(
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    level: int,
    weight: float,
    x: FloatArray,
    c: FloatArray,
    d: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    band_lower: FloatArray,
    band_upper: FloatArray,
    basis: FloatArray,
    p: FloatArray,
    f: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
) -> None:
    r"""Level ``level`` (> 0)'s stage in :math:`z`, :math:`\dot q = x + Zz`, ``Z`` the first
    ``r = p.shape[0]`` columns of ``basis``: ``p``, ``f`` ← the cost
    :math:`\lVert A(x + Zz) - b\rVert^2 + \text{weight}\,\lVert z\rVert^2`; ``a``,
    ``a_lower``, ``a_upper`` (``n + k`` rows) ← the step interval, narrowed to the band where
    ``x`` is outside it, then ``C x <= d``, as rows in :math:`z`. :math:`z = 0` is kept
    feasible exactly (``x`` met these to the solver's tolerance)."""
    n = rows.shape[1]
    free = p.shape[0]
    start = ends[level - 1]
    end = ends[level]
    m = end - start
    az = np.empty((m, free))
    residual = np.empty(m)
    for i in range(m):
        total = -targets[start + i]
        for j in range(n):
            total += rows[start + i, j] * x[j]
        residual[i] = total
        for col in range(free):
            value = 0.0
            for j in range(n):
                value += rows[start + i, j] * basis[j, col]
            az[i, col] = value
    for r in range(free):
        total = 0.0
        for i in range(m):
            total += az[i, r] * residual[i]
        f[r] = total
        for col in range(free):
            total = 0.0
            for i in range(m):
                total += az[i, r] * az[i, col]
            p[r, col] = total + (weight if r == col else 0.0)
    for j in range(n):
        for col in range(free):
            a[j, col] = basis[j, col]
        # a lower level keeps out of the band where the levels above left the joint out of it,
        # and no further in where they did not
        low = min(max(lower[j], band_lower[j]), x[j])
        high = max(min(upper[j], band_upper[j]), x[j])
        a_lower[j] = min(low - x[j], 0.0)
        a_upper[j] = max(high - x[j], 0.0)
    for i in range(c.shape[0]):
        cx = 0.0
        for j in range(n):
            cx += c[i, j] * x[j]
        for col in range(free):
            value = 0.0
            for j in range(n):
                value += c[i, j] * basis[j, col]
            a[n + i, col] = value
        a_lower[n + i] = -math.inf
        a_upper[n + i] = max(d[i] - cx, 0.0)


reduced_stage = compiled(
    numba.void(
        F8_2D_IN, F8_1D_IN, I8_1D_IN, numba.int64, numba.float64, F8_1D_IN, F8_2D_IN, F8_1D_IN,
        F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_2D_IN, F8_2D, F8_1D, F8_2D, F8_1D, F8_1D,
    ),
    _reduced_stage_py,
)  # fmt: skip


def _step_along_py(basis: FloatArray, z: FloatArray, x: FloatArray) -> None:
    r"""``x`` ← :math:`x + Zz`, ``Z`` the first ``len(z)`` columns of ``basis``."""
    for j in range(x.shape[0]):
        total = 0.0
        for col in range(z.shape[0]):
            total += basis[j, col] * z[col]
        x[j] += total


step_along = compiled(numba.void(F8_2D_IN, F8_1D_IN, F8_1D), _step_along_py)


def _relax_jointly_py(
    c: FloatArray, lower: FloatArray, upper: FloatArray, d: FloatArray, row_upper: FloatArray
) -> int:
    r"""``d`` and ``row_upper`` ← each bound of :math:`C\dot q \le d` raised to at least
    :math:`C_i\dot q_0`, with :math:`\dot q_0` the slowest velocity of the step interval
    ``[lower, upper]`` (zero clipped into it; zero itself unless a joint's interval excludes
    it), so that :math:`\dot q_0` meets every row; returns how many were raised."""
    n = lower.shape[0]
    raised = 0
    for i in range(d.shape[0]):
        least = 0.0
        for j in range(n):
            least += c[i, j] * min(upper[j], max(lower[j], 0.0))
        if d[i] < least:
            d[i] = least
            row_upper[i] = least
            raised += 1
    return raised


relax_jointly = compiled(numba.int64(F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D, F8_1D), _relax_jointly_py)
