r"""The QPs' default solver path, one stage at a time: the active-set method from the previous
tick's answer, and a persistent OSQP problem where that does not end in the optimum.

A stage is one box-constrained least-squares QP, :math:`\min \lVert Jx - v\rVert^2 +
\mu\lVert x - c\rVert^2` within ``[lower, upper]`` (:math:`\mu > 0`: the weighted QP, the strict
hierarchy's stage 1), or :math:`\min \lVert x - c\rVert^2` within the bounds subject to
:math:`Jx = v` (:math:`\mu = 0`: stage 2). The primal active-set method
(:func:`~ivr_pin.control.qp_kernels.polish`) solves either exactly from a start, and says
whether the KKT conditions hold at its answer (which for these convex QPs makes it the
optimum). How the controllers use it, and OSQP, is in :mod:`ivr_pin.control.hierarchical_qp`.
"""

import numpy as np

from ivr_pin.control.nullspace import DEFAULT_RANK_TOLERANCE
from ivr_pin.control.osqp_problem import OSQPResult, OSQPSettings, PersistentOSQP, dense_csc
from ivr_pin.control.qp_kernels import polish
from ivr_pin.joint_vectors import FloatArray


def box_problem(n: int, settings: OSQPSettings) -> PersistentOSQP:
    """The OSQP problem of a stage over ``n`` joints within bounds: ``P`` dense (its upper
    triangle stored), ``A`` the identity."""
    return PersistentOSQP(
        dense_csc(np.eye(n) * n + np.ones((n, n)), upper=True),
        np.zeros(n),
        dense_csc(np.eye(n), pattern=np.eye(n, dtype=bool)),
        -np.ones(n),
        np.ones(n),
        settings,
    )


def equality_problem(n: int, m: int, settings: OSQPSettings) -> PersistentOSQP:
    """The OSQP problem of the strict hierarchy's stage 2 over ``n`` joints and an ``m``-row
    task: ``P`` the identity, ``A = [I; J]`` (the identity's diagonal and every entry of
    :math:`J`, column by column)."""
    stacked = np.vstack([np.eye(n), np.ones((m, n))])
    return PersistentOSQP(
        dense_csc(np.eye(n), upper=True),
        np.zeros(n),
        dense_csc(stacked, pattern=stacked != 0),
        -np.ones(n + m),
        np.ones(n + m),
        settings,
    )


def exact_optimum(
    j: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    start: FloatArray,
) -> FloatArray | None:
    """The stage's optimum by the active-set method from ``start``, or ``None`` when its KKT
    check fails."""
    exact = np.empty(j.shape[1])
    if polish(j, v, mu, c, lower, upper, start, DEFAULT_RANK_TOLERANCE, exact):
        return exact
    return None


def from_previous_answer(
    problem: PersistentOSQP,
    j: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> FloatArray | None:
    """The stage's optimum by the active-set method from the previous tick's answer
    (``problem.last_x``), without OSQP; ``None`` when there is none or the check fails, and
    then OSQP's next solve starts from that previous answer."""
    previous = problem.last_x
    if previous is None:
        return None
    exact = exact_optimum(j, v, mu, c, lower, upper, previous)
    if exact is None:
        # OSQP's own warm start is from the last tick it ran: start it here instead
        problem.warm_start(previous)
    return exact


def polished(
    result: OSQPResult,
    j: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> tuple[FloatArray | None, str]:
    """OSQP's answer polished to the optimum by the active-set method started there, with the
    status: OSQP's, and ``", polished"`` after it when OSQP had not reported success. When the
    check fails, OSQP's own answer if it is ``solved`` (else ``None``) and OSQP's status."""
    exact = exact_optimum(j, v, mu, c, lower, upper, result.x)
    if exact is not None:
        return exact, result.status if result.solved else f"{result.status}, polished"
    return (result.x if result.solved else None), result.status
