"""The QPs through ``qpsolvers.solve_qp``, rebuilt every tick, for any solver qpsolvers has.

:class:`~ivr_pin.control.hierarchical_qp.WeightedQP` and ``StrictQP`` take this path when
``solver`` names one of ``qpsolvers.available_solvers`` instead of the default
(:data:`~ivr_pin.control.hierarchical_qp.PERSISTENT_OSQP`): the same QPs, the matrices built
and the solver called afresh on every tick, with neither the active-set method nor polishing.
It is there to compare solvers on the same problems.
"""

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp  # type: ignore[import-untyped]

from ivr_pin.joint_vectors import FloatArray

SOLVER_DEFAULTS: dict[str, dict[str, Any]] = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 20000, "polishing": False},
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
    "daqp": {"primal_tol": 1e-12},
}
"""Tight settings for qpsolvers' solvers, so that their outputs meet the bounds to 1e-9 too."""


def solver_options(solver: str, overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """``solver``'s keyword arguments: :data:`SOLVER_DEFAULTS`' for it, then ``overrides``."""
    return {**SOLVER_DEFAULTS.get(solver, {}), **(overrides or {})}


def upper_triangle_order(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows and columns of an ``n × n`` upper triangle, column by column, top to bottom:
    the order in which :func:`~ivr_pin.control.qp_kernels.primary_qp` packs ``P``."""
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    return rows[order], cols[order]


def symmetric(packed: FloatArray, rows: np.ndarray, cols: np.ndarray, n: int) -> FloatArray:
    """The dense symmetric ``(n, n)`` matrix of the upper triangle ``packed`` at ``rows``,
    ``cols`` (:func:`upper_triangle_order`)."""
    p = np.zeros((n, n))
    p[rows, cols] = packed
    p[cols, rows] = packed
    return p


def solve(
    solver: str,
    options: Mapping[str, Any],
    p: FloatArray,
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    a: FloatArray | None = None,
    b: FloatArray | None = None,
) -> tuple[FloatArray | None, str]:
    r""":math:`\min \tfrac12 x^\top P x + q^\top x` within ``[lower, upper]`` (and :math:`A x = b`
    if given) by ``qpsolvers.solve_qp`` with ``solver`` (``P`` and ``A`` dense, or CSC for a
    solver that takes only sparse matrices).

    Returns:
        ``(x, "solved")``, or ``(None, why)`` when the solver returns no solution or raises:
        this never raises.
    """
    if solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers:
        p_in: Any = sp.csc_matrix(p)
        a_in: Any = None if a is None else sp.csc_matrix(a)
    else:
        p_in, a_in = p, a
    try:
        with warnings.catch_warnings():
            # qpsolvers' OSQP backend calls OSQP.solve() without raise_error, which osqp 1.1
            # answers with a PendingDeprecationWarning every time; and a solver that fails
            # warns as well as returning no solution: the failure is counted and reported in
            # the step's status instead
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            warnings.simplefilter("ignore", UserWarning)
            x = qpsolvers.solve_qp(
                p_in, q, None, None, a_in, b, lower, upper, solver=solver, **options
            )
    except Exception as error:  # a solver's failure, whatever it raises, must not stop a run
        return None, f"{type(error).__name__}: {error}"
    if x is None:
        return None, "no solution"
    return np.asarray(x, dtype=np.float64), "solved"
