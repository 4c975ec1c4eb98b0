r"""An exact reference for small stage QPs, independent of every solver (a test helper).

The problem is :mod:`ivr_pin.control.stage_solvers`' stage,

.. math::  \min_x \tfrac12 x^\top P x + q^\top x \quad\text{s.t.}\quad l \le x \le u,\;
           l_A \le A x \le u_A ,

with :math:`P` positive definite. It is rewritten as equalities :math:`E x = d` (the rows with
equal sides, and box entries with equal sides) and one-sided inequalities :math:`g_i^\top x \le
h_i` (each finite side of the rest: an upper side as :math:`a^\top x \le u`, a lower side as
:math:`-a^\top x \le -l`); zero rows are left out (their bounds are checked against 0).

:func:`reference` runs a primal active-set method (Nocedal & Wright, *Numerical Optimization*,
algorithm 16.3) from a feasible point the caller knows: each iteration solves the
equality-constrained QP of the working set :math:`W`,

.. math::  \begin{bmatrix} P & C_W^\top \\ C_W & 0 \end{bmatrix}
           \begin{bmatrix} x \\ \lambda \end{bmatrix} = \begin{bmatrix} -q \\ c_W \end{bmatrix},

by LU in float64 with iterative refinement whose residuals are computed in ``np.longdouble``
(64-bit mantissa here), which gives the solution of the float64 data to about float64 rounding
whenever the KKT matrix's condition number is well below 1e19 (mixed-precision refinement).
It walks to the working set's optimum as far as the first blocking inequality, adds it, and
drops the inequality with the most negative multiplier when the optimum of :math:`W` is reached,
until every multiplier has its right sign. The answer is then checked against the KKT
conditions — primal feasibility to 1e-12 (relative to ``max(1, |bound|)``), multipliers
:math:`\lambda_i \ge -10^{-12}` (relative to the gradient's size), stationarity by construction —
and :class:`ReferenceError` raised if they do not hold. For a strictly convex QP these
conditions make the point *the* optimum, so the reference is exact to rounding.
"""

from dataclasses import dataclass

import numpy as np

from ivr_pin.joint_vectors import FloatArray

KKT_TOLERANCE = 1e-12
"""Relative tolerance of the final KKT check (feasibility and multipliers' signs)."""

_LD = np.longdouble


class ReferenceError(ArithmeticError):
    """The reference could not certify an optimum (cycling, a singular working set, KKT fails)."""


@dataclass(frozen=True, eq=False)
class Reference:
    """The optimum and its certificate.

    Attributes:
        x: ``(n,)`` the optimum.
        active: how many inequalities are active (in the final working set).
        iterations: active-set iterations.
        min_multiplier: the smallest multiplier of an active inequality, relative (``inf`` if
            none): how far from degenerate the optimum is.
        kkt_matrix_condition: the condition number of the final KKT matrix.
    """

    x: FloatArray
    active: int
    iterations: int
    min_multiplier: float
    kkt_matrix_condition: float


def one_sided(
    lower: FloatArray,
    upper: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(E, d, G, h)``: the equalities ``E x = d`` and inequalities ``G x <= h`` of the box
    and the rows (zero rows left out; infinite sides dropped)."""
    n = len(lower)
    identity = np.eye(n)
    rows = np.vstack((identity, a))
    low = np.concatenate((lower, a_lower))
    high = np.concatenate((upper, a_upper))
    nonzero = np.abs(rows).max(axis=1) > 0
    equal = nonzero & (low == high)
    above = nonzero & ~equal & np.isfinite(high)
    below = nonzero & ~equal & np.isfinite(low)
    e, d = rows[equal], low[equal]
    g = np.vstack((rows[above], -rows[below]))
    h = np.concatenate((high[above], -low[below]))
    return e, d, g, h


def _refined_solve(k: FloatArray, rhs: FloatArray) -> FloatArray:
    """``k⁻¹ rhs``, refined with residuals in long double until the correction stops shrinking."""
    z = np.linalg.solve(k, rhs).astype(_LD)
    k_ld = k.astype(_LD)
    rhs_ld = rhs.astype(_LD)
    previous = np.inf
    for _ in range(20):
        residual = rhs_ld - k_ld @ z
        dz = np.linalg.solve(k, residual.astype(np.float64))
        z = z + dz.astype(_LD)
        size = float(np.abs(dz).max(initial=0.0))
        scale = float(np.abs(z).max(initial=0.0))
        if size <= 1e-19 * max(scale, 1e-300) or size >= previous:
            break
        previous = size
    return z.astype(np.float64)


def _working_optimum(
    p: FloatArray, q: FloatArray, c: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray, float]:
    """The optimum of ``½xᵀPx + qᵀx`` s.t. ``c x = b``, its multipliers, and the condition number
    of the KKT matrix."""
    n, k = len(q), len(b)
    kkt = np.zeros((n + k, n + k))
    kkt[:n, :n] = p
    kkt[:n, n:] = c.T
    kkt[n:, :n] = c
    try:
        z = _refined_solve(kkt, np.concatenate((-q, b)))
    except np.linalg.LinAlgError as error:
        raise ReferenceError(f"singular working set: {error}") from None
    return z[:n], z[n:], float(np.linalg.cond(kkt))


def reference(
    p: FloatArray,
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
    feasible: FloatArray,
    max_iterations: int = 200,
) -> Reference:
    """The exact optimum of the stage, from a point ``feasible`` that meets every constraint
    (its equalities to 1e-12): see the module docstring.

    Raises:
        ReferenceError: the optimum could not be certified.
    """
    e, d, g, h = one_sided(lower, upper, a, a_lower, a_upper)
    x = np.array(feasible, dtype=np.float64)
    work: list[int] = []  # the inequalities held
    gradient_scale = max(1.0, float(np.abs(q).max()), float(np.abs(p).max()))
    for iteration in range(max_iterations):
        c = np.vstack((e, g[work]))
        b = np.concatenate((d, h[work]))
        target, multipliers, condition = _working_optimum(p, q, c, b)
        step = target - x
        if float(np.abs(step).max()) <= 1e-13 * max(1.0, float(np.abs(x).max())):
            x = target
            inequality = multipliers[len(d) :]
            if not work or inequality.min() >= -KKT_TOLERANCE * gradient_scale:
                return _certified(p, q, e, d, g, h, x, work, multipliers, iteration, condition)
            work.pop(int(np.argmin(inequality)))
            continue
        # the first inequality outside the working set that the step would cross
        rate = g @ step
        room = h - g @ x
        alpha, blocking = 1.0, -1
        for i in np.flatnonzero(rate > 0):
            if i in work:
                continue
            ratio = max(room[i], 0.0) / rate[i]
            if ratio < alpha:
                alpha, blocking = ratio, int(i)
        x = x + alpha * step
        if blocking >= 0:
            work.append(blocking)
        else:
            x = target
    raise ReferenceError(f"no optimum within {max_iterations} active-set iterations")


def _certified(
    p: FloatArray,
    q: FloatArray,
    e: FloatArray,
    d: FloatArray,
    g: FloatArray,
    h: FloatArray,
    x: FloatArray,
    work: list[int],
    multipliers: FloatArray,
    iterations: int,
    condition: float,
) -> Reference:
    """``x`` as a :class:`Reference` if it meets the KKT conditions to :data:`KKT_TOLERANCE`."""
    if len(h):
        excess = (g @ x - h) / np.maximum(1.0, np.abs(h))
        if excess.max() > KKT_TOLERANCE:
            raise ReferenceError(f"an inequality fails by {excess.max():.3g}")
    if len(d):
        gap = np.abs(e @ x - d) / np.maximum(1.0, np.abs(d))
        if gap.max() > KKT_TOLERANCE:
            raise ReferenceError(f"an equality fails by {gap.max():.3g}")
    c = np.vstack((e, g[work]))
    stationarity = p @ x + q + c.T @ multipliers
    gradient_scale = max(1.0, float(np.abs(q).max()), float(np.abs(p).max()))
    if np.abs(stationarity).max() > 1e-10 * gradient_scale:
        raise ReferenceError(f"stationarity fails by {np.abs(stationarity).max():.3g}")
    inequality = multipliers[len(d) :]
    if len(inequality) and inequality.min() < -KKT_TOLERANCE * gradient_scale:
        raise ReferenceError(f"a multiplier has the wrong sign: {inequality.min():.3g}")
    smallest = float(inequality.min()) / gradient_scale if len(inequality) else np.inf
    return Reference(x, len(work), iterations + 1, smallest, condition)
