r"""Levenberg–Marquardt least squares inside box bounds, with steps projected onto the box.

Minimises :math:`\lVert r(x) \rVert^2` for :math:`l \le x \le u` from a start inside the box,
over some of the variables (the ``free`` ones; the others stay at the start). Each step solves
:math:`(J^T J + \lambda I)\,\delta = -J^T r`; a variable at a bound whose step points outwards
is held for that step, and the step is clipped into the box. A step is accepted if it lowers
the cost; λ follows Nielsen's rule (shrunk by the gain ratio after a success, doubled, then
quadrupled, ... after a failure). It starts tiny, since a warm start is normally within the
Gauss–Newton basin.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray

Evaluate = Callable[[FloatArray], tuple[FloatArray, FloatArray]]
"""The residuals r(x) (m,) and their Jacobian (m, n) at x (n,)."""


@dataclass(frozen=True, eq=False)
class BoundedFit:
    """Where :func:`projected_levenberg_marquardt` stopped.

    Attributes:
        x: (n,) the last accepted point, inside the bounds.
        cost: :math:`\\lVert r(x) \\rVert^2` there.
        residual: (m,) r(x).
        jacobian: (m, n) the Jacobian at x.
        iterations: steps tried.
        converged: whether the steps became negligible (or the cost 0) within
            ``max_iterations``.
    """

    x: FloatArray
    cost: float
    residual: FloatArray
    jacobian: FloatArray
    iterations: int
    converged: bool


def projected_levenberg_marquardt(
    evaluate: Evaluate,
    start: FloatArray,
    residual: FloatArray,
    jacobian: FloatArray,
    free: npt.NDArray[np.bool_],
    lower: FloatArray,
    upper: FloatArray,
    *,
    max_iterations: int,
    step_tolerance: float,
) -> BoundedFit:
    """Projected Levenberg–Marquardt over the ``free`` variables from ``start`` (see the module).

    Args:
        evaluate: the residuals and Jacobian at a point.
        start: (n,) inside ``[lower, upper]``.
        residual: (m,) the residuals at ``start``.
        jacobian: (m, n) the Jacobian at ``start``.
        free: (n,) which variables may move.
        lower: (n,) the lower bounds.
        upper: (n,) the upper bounds.
        max_iterations: the most steps to try.
        step_tolerance: converged once the largest step taken is at most this (in the units of
            x), or once a free, undamped step could gain next to nothing.
    """
    eye = np.eye(len(start))
    q = start.copy()
    cost = float(residual @ residual)
    normal = jacobian.T @ jacobian
    scale = max(float(normal.diagonal().max()), 1e-12)
    damping = 1e-6 * scale
    growth = 2.0
    converged = False
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        step = _step(q, normal, jacobian.T @ residual, damping, free, lower, upper, eye)
        # clipping at a limit shortens the step: predict the gain of the step actually taken
        moved = q + step
        clipped = np.minimum(np.maximum(moved, lower), upper)
        taken = clipped - q
        linear = residual + jacobian @ taken
        predicted = cost - float(linear @ linear)
        # done when the step is negligible in q, or (a free, undamped step) in what it could
        # still gain: with noisy data the cost stops at its minimum while the steps shrink
        # only linearly
        if float(np.abs(taken).max()) <= step_tolerance or (
            predicted <= 1e-10 * cost and damping <= 1e-3 * scale and bool(np.all(clipped == moved))
        ):
            converged = True
            break
        trial = clipped
        trial_residual, trial_jacobian = evaluate(trial)
        trial_cost = float(trial_residual @ trial_residual)
        if trial_cost <= cost and predicted > 0:
            gain = (cost - trial_cost) / predicted
            q, cost = trial, trial_cost
            residual, jacobian = trial_residual, trial_jacobian
            normal = jacobian.T @ jacobian
            damping *= max(1 / 3, 1 - (2 * gain - 1) ** 3)
            growth = 2.0
        else:
            damping *= growth
            growth *= 2.0
        if cost == 0.0:
            converged = True
            break
    return BoundedFit(q, cost, residual, jacobian, iterations, converged)


def _step(
    q: FloatArray,
    normal: FloatArray,
    gradient: FloatArray,
    damping: float,
    free: npt.NDArray[np.bool_],
    lower: FloatArray,
    upper: FloatArray,
    eye: FloatArray,
) -> FloatArray:
    """The damped step over the free variables; those pushing past a bound are held too."""
    at_limit = (q <= lower) | (q >= upper)
    if free.all():
        step = np.asarray(np.linalg.solve(normal + damping * eye, -gradient), np.float64)
        if not at_limit.any():  # the usual case: one solve
            return step
    else:
        step = _block_step(normal, gradient, damping, free)
    active = free.copy()
    while True:
        blocked = active & at_limit & (((q <= lower) & (step < 0)) | ((q >= upper) & (step > 0)))
        if not blocked.any():
            return step
        active &= ~blocked
        step = _block_step(normal, gradient, damping, active)


def _block_step(
    normal: FloatArray, gradient: FloatArray, damping: float, active: npt.NDArray[np.bool_]
) -> FloatArray:
    """The damped step over the ``active`` variables only (zero for the others)."""
    step = np.zeros_like(gradient)
    if active.any():
        index = np.flatnonzero(active)
        block = normal[index[:, None], index] + damping * np.eye(index.size)
        step[index] = np.linalg.solve(block, -gradient[index])
    return step
