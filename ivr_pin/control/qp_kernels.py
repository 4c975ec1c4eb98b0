r"""Compiled kernels of the QPs (:mod:`ivr_pin.control.hierarchical_qp`): their data, and the
primal active-set method that solves them exactly.

- :func:`primary_qp` and :func:`hierarchy_qp` write the data of the weighted QP (or the strict
  hierarchy's stage 1) and of the strict hierarchy's stage 2, in OSQP's form
  :math:`\min \tfrac12 x^\top P x + q^\top x` subject to :math:`l \le A x \le u`, with the
  sparsity patterns of :class:`~ivr_pin.control.osqp_problem.PersistentOSQP`'s problems.
- :func:`polish` solves a box-constrained least-squares QP (either stage) by a primal active-set
  method, the free joints in closed form from the SVD of their columns
  (:func:`~ivr_pin.control.projector_kernels.jacobi_svd`), and reports whether the KKT
  conditions hold at its answer.

``limits`` is laid out as in :mod:`ivr_pin.control.kernel_support`.
"""

import math

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.kernel_support import (
    F8_1D,
    F8_1D_IN,
    F8_2D,
    F8_2D_IN,
    compiled,
    finite_1d,
    usable_2d,
)
from ivr_pin.control.limit_kernels import step_bounds_kernel
from ivr_pin.control.projector_kernels import jacobi_svd, rank_floor, smallest
from ivr_pin.control.rate_kernels import damping_squared
from ivr_pin.joint_vectors import FloatArray


def _primary_qp_py(
    jacobian: FloatArray,
    v: FloatArray,
    dq0: FloatArray,
    q: FloatArray,
    limits: FloatArray,
    dt: float,
    w1: float,
    w2: float,
    regularisation: float,
    threshold: float,
    max_damping: float,
    out: FloatArray,
) -> bool:
    r"""The data of :math:`\min w_1(\lVert J x - v\rVert^2 + \lambda^2\lVert x\rVert^2)
    + w_2\lVert x - \dot q_0\rVert^2 + \rho\lVert x\rVert^2` within the step bounds, halved
    for OSQP's :math:`\tfrac12 x^\top P x + q^\top x`:
    :math:`P = w_1 (J^\top J + \lambda^2 I) + (w_2 + \rho) I`,
    :math:`q = -(w_1 J^\top v + w_2 \dot q_0)`.

    ``out`` ← ``[P's upper triangle column by column (n(n+1)/2), q (n), lower (n), upper (n),
    σ_min, λ²]``. Returns False (and writes nothing) if an input is not finite.
    """
    m, n = jacobian.shape
    if not (usable_2d(jacobian) and finite_1d(v) and finite_1d(dq0) and finite_1d(q)):
        return False
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    sigma_min = smallest(sigma) if n >= m else 0.0
    lam2 = damping_squared(sigma_min, threshold, max_damping)
    index = 0
    for c in range(n):
        for r in range(c + 1):
            total = 0.0
            for k in range(m):
                total += jacobian[k, r] * jacobian[k, c]
            value = w1 * total
            if r == c:
                value += w1 * lam2 + w2 + regularisation
            out[index] = value
            index += 1
    for c in range(n):
        total = 0.0
        for k in range(m):
            total += jacobian[k, c] * v[k]
        out[index + c] = -(w1 * total + w2 * dq0[c])
    index += n
    step_bounds_kernel(limits, q, dt, out[index : index + n], out[index + n : index + 2 * n])
    index += 2 * n
    out[index] = sigma_min
    out[index + 1] = lam2
    return True


primary_qp = compiled(
    numba.boolean(
        F8_2D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_2D_IN,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        F8_1D,
    ),
    _primary_qp_py,
)


def _hierarchy_qp_py(
    jacobian: FloatArray,
    x1: FloatArray,
    dq0: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    out: FloatArray,
) -> None:
    r"""The data of the strict hierarchy's second stage, :math:`\min \lVert x - \dot q_0\rVert^2`
    within the step bounds subject to :math:`J x = J x_1`: :math:`P = I`, :math:`q = -\dot q_0`,
    :math:`A = [I; J]` column by column, :math:`l = [lower; J x_1]`, :math:`u = [upper; J x_1]`.

    ``out`` ← ``[A's entries (n(m+1)), l (n+m), u (n+m), q (n)]``.
    """
    m, n = jacobian.shape
    index = 0
    for c in range(n):
        out[index] = 1.0
        for k in range(m):
            out[index + 1 + k] = jacobian[k, c]
        index += m + 1
    rows = n + m
    for j in range(n):
        out[index + j] = lower[j]
        out[index + rows + j] = upper[j]
    for k in range(m):
        total = 0.0
        for c in range(n):
            total += jacobian[k, c] * x1[c]
        out[index + n + k] = total
        out[index + rows + n + k] = total
    index += 2 * rows
    for j in range(n):
        out[index + j] = -dq0[j]


hierarchy_qp = compiled(
    numba.void(F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D), _hierarchy_qp_py
)


def _free_optimum_py(
    jacobian: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    state: npt.NDArray[np.int64],
    x: FloatArray,
    rank_tolerance: float,
    out: FloatArray,
    nu: FloatArray,
    left_null: FloatArray,
) -> int:
    """``out`` ← ``x`` with the free joints (``state == 0``) at the subproblem's optimum, the
    held ones as in ``x``; ``nu`` ← the equality's multipliers of least norm (used when
    ``mu == 0``), ``left_null[:, :k]`` ← an orthonormal basis of the left null space of the
    free joints' columns :math:`J_F` (``mu == 0``; any multiple of it may be added to ``nu``).
    Returns ``k``."""
    m, n = jacobian.shape
    nf = 0
    for j in range(n):
        if state[j] == 0:
            nf += 1
    r = np.empty(m)
    for k in range(m):
        r[k] = v[k]
        nu[k] = 0.0
    columns = np.empty((m, max(nf, 1)))
    index = 0
    for j in range(n):
        if state[j] == 0:
            out[j] = c[j]
            for k in range(m):
                columns[k, index] = jacobian[k, j]
                r[k] -= jacobian[k, j] * c[j]
            index += 1
        else:
            out[j] = x[j]
            for k in range(m):
                r[k] -= jacobian[k, j] * x[j]
    if nf == 0:
        # no free joint: every multiplier is free
        for k in range(m):
            for i in range(m):
                left_null[k, i] = 1.0 if k == i else 0.0
        return int(m)
    b = np.empty((nf, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(columns[:, :nf], b, w, sigma)
    floor = rank_floor(sigma, rank_tolerance)
    null = 0
    for i in range(m):
        s2 = sigma[i] * sigma[i]
        if mu > 0.0:
            denominator = s2 + mu
        elif sigma[i] > floor:
            denominator = s2
        else:
            for k in range(m):
                left_null[k, null] = w[k, i]
            null += 1
            continue
        wr = 0.0
        for k in range(m):
            wr += w[k, i] * r[k]
        gain = wr / denominator
        index = 0
        for j in range(n):
            if state[j] == 0:
                out[j] += gain * b[index, i]
                index += 1
        if mu == 0.0:
            # free joints: (x_F - c_F) + J_Fᵀν = 0, so ν = -(J_Fᵀ)⁺(x_F - c_F) = -Σ w_i gain
            for k in range(m):
                nu[k] -= w[k, i] * gain
    return null


_free_optimum = compiled(
    numba.int64(
        F8_2D_IN,
        F8_1D_IN,
        numba.float64,
        F8_1D_IN,
        numba.int64[:],
        F8_1D_IN,
        numba.float64,
        F8_1D,
        F8_1D,
        F8_2D,
    ),
    _free_optimum_py,
)


def _shift_multipliers_py(
    jacobian: FloatArray, state: npt.NDArray[np.int64], left_null: FloatArray, g: FloatArray
) -> None:
    r"""With fewer independent free columns than task rows (stage 2 with joints held), the
    multipliers are :math:`\nu + t\,w_0` for any :math:`t` (:math:`w_0` = ``left_null[:, 0]``,
    :math:`J_F^\top w_0 = 0`, so the free joints stay stationary), and the held joints'
    :math:`g_j + t\,(J^\top w_0)_j`. ``g`` ← those at the :math:`t` nearest 0 that gives every
    held joint its right sign (≥ 0 at a lower bound, ≤ 0 at an upper), if there is one: then the
    KKT conditions hold; otherwise ``g`` is left as it was (the least-norm multipliers)."""
    m, n = jacobian.shape
    lowest, highest = -math.inf, math.inf
    for j in range(n):
        if state[j] == 0:
            continue
        sign = 1.0 if state[j] < 0 else -1.0
        a = 0.0
        for k in range(m):
            a += jacobian[k, j] * left_null[k, 0]
        # sign·(g_j + t a) ≥ 0
        slope, value = sign * a, sign * g[j]
        if abs(slope) <= 1e-12:
            if value < -1e-12:
                return
        elif slope > 0.0:
            lowest = max(lowest, -value / slope)
        else:
            highest = min(highest, -value / slope)
    if lowest > highest:
        return
    t = min(highest, max(lowest, 0.0))
    for j in range(n):
        if state[j] != 0:
            a = 0.0
            for k in range(m):
                a += jacobian[k, j] * left_null[k, 0]
            g[j] += t * a


_shift_multipliers = compiled(
    numba.void(F8_2D_IN, numba.int64[:], F8_2D, F8_1D), _shift_multipliers_py
)


def _polish_py(
    jacobian: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    start: FloatArray,
    rank_tolerance: float,
    out: FloatArray,
) -> bool:
    r"""The exact solution of a box-constrained least-squares QP by a primal active-set method.

    With :math:`\mu > 0`: :math:`\min \lVert Jx - v\rVert^2 + \mu\lVert x - c\rVert^2` within
    ``[lower, upper]``. With :math:`\mu = 0`: :math:`\min \lVert x - c\rVert^2` within the bounds
    subject to :math:`Jx = Jx_s`, ``v`` being :math:`J x_s` for the feasible ``start``
    :math:`x_s`. For a set of joints held at their bounds the free ones are in closed form from
    the SVD of their columns :math:`J_F` (``r`` what the held ones leave of ``v``):
    :math:`x_F = c_F + J_F^\top(J_F J_F^\top + \mu I)^{-1}(r - J_F c_F)`, the pseudo-inverse for
    :math:`\mu = 0`. From ``start`` clipped into the bounds (its joints at a bound held), each
    round moves towards that optimum as far as the bounds allow (Nocedal and Wright, 16.3): a
    joint that blocks the move is held; at the optimum, a held joint whose multiplier has the
    wrong sign is freed; until the KKT conditions hold (``out`` ← the solution, True) or 8n
    rounds have passed (False). The KKT conditions are sufficient for this convex QP, so True
    means ``out`` is the optimum whatever ``start`` was (any point: it only decides how many
    rounds are needed).
    """
    m, n = jacobian.shape
    state = np.zeros(n, dtype=np.int64)  # -1 held at the lower bound, +1 at the upper, 0 free
    x = np.empty(n)
    for j in range(n):
        value = start[j] if math.isfinite(start[j]) else 0.0
        # a solver's start near a bound is taken as on it; an exactly feasible one as it is
        near = 1e-7 * (1.0 + abs(value)) if mu > 0.0 else 0.0
        if value <= lower[j] + near:
            state[j] = -1
            x[j] = lower[j]
        elif value >= upper[j] - near:
            state[j] = 1
            x[j] = upper[j]
        else:
            x[j] = value
    if mu == 0.0:
        # the start must meet the equality: it is the start's own image
        for k in range(m):
            total = 0.0
            for j in range(n):
                total += jacobian[k, j] * x[j]
            if abs(total - v[k]) > 1e-12 * (1.0 + abs(v[k])):
                return False
    target = np.empty(n)
    nu = np.empty(m)
    g = np.empty(n)
    residual = np.empty(m)
    left_null = np.empty((m, m))
    for _ in range(8 * n + 1):
        null = _free_optimum(jacobian, v, mu, c, state, x, rank_tolerance, target, nu, left_null)
        # the longest step towards the target within the bounds
        alpha, blocking = 1.0, -1
        for j in range(n):
            if state[j] == 0:
                step = target[j] - x[j]
                if step > 0.0 and x[j] + step > upper[j]:
                    reach = (upper[j] - x[j]) / step
                    if reach < alpha:
                        alpha, blocking = reach, j
                elif step < 0.0 and x[j] + step < lower[j]:
                    reach = (lower[j] - x[j]) / step
                    if reach < alpha:
                        alpha, blocking = reach, j
        if blocking >= 0:
            for j in range(n):
                if state[j] == 0:
                    x[j] += alpha * (target[j] - x[j])
            x[blocking] = upper[blocking] if target[blocking] > x[blocking] else lower[blocking]
            if target[blocking] > upper[blocking]:
                x[blocking], state[blocking] = upper[blocking], 1
            else:
                x[blocking], state[blocking] = lower[blocking], -1
            continue
        for j in range(n):
            x[j] = target[j]
        # multipliers of the held joints: g = ∂cost/∂x/2, ≥ 0 at a lower bound, ≤ 0 at an upper
        if mu == 0.0:
            for j in range(n):
                total = x[j] - c[j]
                for k in range(m):
                    total += jacobian[k, j] * nu[k]
                g[j] = total
            if null == 1:
                _shift_multipliers(jacobian, state, left_null, g)
        else:
            for k in range(m):
                total = -v[k]
                for j in range(n):
                    total += jacobian[k, j] * x[j]
                residual[k] = total
            for j in range(n):
                total = mu * (x[j] - c[j])
                for k in range(m):
                    total += jacobian[k, j] * residual[k]
                g[j] = total
        worst, which = 1e-12, -1
        for j in range(n):
            wrong = -g[j] if state[j] < 0 else (g[j] if state[j] > 0 else 0.0)
            if wrong > worst:
                worst, which = wrong, j
        if which < 0:
            for j in range(n):
                out[j] = min(upper[j], max(lower[j], x[j]))
            return True
        state[which] = 0
    return False


polish = compiled(
    numba.boolean(
        F8_2D_IN,
        F8_1D_IN,
        numba.float64,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        numba.float64,
        F8_1D,
    ),
    _polish_py,
)
