r"""Stage solvers: one quadratic program of a task stack, answered by a real solver.

Every stage of the stack is the same kind of QP in the joint velocities :math:`x` (rad/s):

.. math::  \min_x\; \tfrac12 x^\top P x + q^\top x
           \quad\text{s.t.}\quad l \le x \le u, \qquad l_A \le A x \le u_A ,

with :math:`P` ``(n, n)`` symmetric positive semidefinite (in the stack a Gram matrix
:math:`J_k^\top J_k` of a task Jacobian in (m/rad)², plus a small regularisation, so positive
definite but possibly ill-conditioned), :math:`q` ``(n,)``, the box :math:`[l, u]` (the joint
position and velocity limits over the tick), and :math:`A` ``(m, n)`` dense with its two-sided
bounds: a row with :math:`l_{A,i} = u_{A,i}` is an equality (the levels above, kept exactly), the
others inequalities (velocity dampers). Bounds may be infinite; ``m`` may be 0; a row of zeros
(the stack's padding to a fixed ``m``) is allowed and constrains nothing when its bounds contain 0.

:func:`stage_solver` makes one solver for a shape ``(n, m)``:

- ``"daqp"``: a persistent daqp workspace, an exact dual active-set method, set up at the first
  solve and updated in place, warm-started from the previous solve's working set; daqp's C
  solver is called from a compiled kernel (:mod:`ivr_pin.control.daqp_native`).
- ``"osqp"``: a persistent OSQP problem (ADMM), set up once with the full dense pattern of
  :math:`P`'s upper triangle and :math:`[I; A]`, updated in place each solve, warm-started from
  its previous primal and dual answer, with tight tolerances and solution polishing
  (:data:`OSQP_SETTINGS`).
- any other name in ``qpsolvers.available_solvers``: ``qpsolvers.solve_qp`` on each call, the
  problem rebuilt (tolerances tightened where the solver has them), for comparison.

**The contract of a solve.** Wrong shapes, non-finite entries of :math:`P`, :math:`q` or
:math:`A`, and NaN bounds raise :class:`~ivr_pin.errors.InputError`. Nothing else raises: a
failed solve answers ``solved=False`` with ``x=None`` and the reason in ``status``. Bounds that
contradict each other (:math:`l_i > u_i`, or a zero row whose bounds exclude 0) are found before
any solver runs (status ``"infeasible bounds"``). A solver's answer counts as solved only if the
solver says so, it is finite, and it meets every bound to :data:`FEASIBILITY_TOLERANCE`; an
answer beyond that is reported ``solved=False`` with the excess in its status. ``x`` of a solved
answer is a fresh array, the caller's to keep.
"""

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import osqp  # type: ignore[import-untyped]
import qpsolvers
import scipy.sparse as sp  # type: ignore[import-untyped]

from ivr_pin.control.daqp_native import (
    BAD_INPUT,
    CONTRADICTION,
    SOLVED,
    DaqpSlots,
    exit_status,
    solve_slot,
    status_text,
)
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

FEASIBILITY_TOLERANCE = 1e-9
"""How far (in the row's units: rad/s for the box) a solved answer may exceed a bound, relative
to ``max(1, |bound|)``, and still count as solved."""

ZERO_ROW = 0.0
"""A row of :math:`A` whose largest magnitude is at most this is a zero row: not handed to
daqp (whose active-set steps divide by a row's norm), checked against its bounds instead."""

OSQP_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-9,
    "eps_prim_inf": 1e-12,
    "eps_dual_inf": 1e-12,
    "max_iter": 20000,
    "check_termination": 5,
    "rho": 0.1,
    "sigma": 1e-8,
    "adaptive_rho": True,
    "adaptive_rho_interval": 25,
    "scaling": 10,
    "scaled_termination": False,
    "polishing": True,
    "polish_refine_iter": 30,
    "delta": 1e-12,
    "warm_starting": True,
    "verbose": False,
}
"""The persistent OSQP problem's settings (``settings=`` overrides any of them); why these, in
:class:`OsqpStage`."""

WHITENING = 0.25
r"""The exponent :math:`\gamma` of :class:`OsqpStage`'s change of variables
:math:`x = V\Lambda^{-\gamma} y` (0: none; 0.5: the cost becomes :math:`	frac12\lVert y
Vert^2`)."""

DAQP_SETTINGS: dict[str, Any] = {"primal_tol": 1e-12, "sing_tol": 1e-14, "iter_limit": 1000}
"""The persistent daqp workspace's settings (``settings=`` overrides any of them)."""

QPSOLVERS_SETTINGS: dict[str, dict[str, Any]] = {
    "osqp": {
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        "max_iter": 20000,
        "polishing": True,
        "polish_refine_iter": 10,
        "delta": 1e-10,
    },
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
    "daqp": {"primal_tol": 1e-12},
}
"""Tight tolerances for qpsolvers' solvers that have them (``settings=`` adds or overrides)."""


@dataclass(frozen=True, eq=False)
class StageAnswer:
    """One stage's answer.

    Attributes:
        x: ``(n,)`` the solution (rad/s in the stack), ``None`` when not solved.
        solved: the solver reported success, and ``x`` is finite and within every bound to
            :data:`FEASIBILITY_TOLERANCE`.
        status: the solver's own status text (``"solved"``, ``"optimal"``, ...), or why the
            answer was refused (``"infeasible bounds"``, ``"..., outside the bounds by ..."``).
        iterations: ADMM iterations (OSQP), active-set iterations (daqp), or 0 (qpsolvers).
    """

    x: FloatArray | None
    solved: bool
    status: str
    iterations: int


class StageSolver(Protocol):
    """A solver of one stage's QP, of a fixed shape ``(n, m)`` (see the module docstring)."""

    name: str
    n: int
    m: int

    def solve(
        self,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray,
        a_lower: FloatArray,
        a_upper: FloatArray,
    ) -> StageAnswer:
        r""":math:`\min \tfrac12 x^\top P x + q^\top x` s.t. ``lower <= x <= upper`` and
        ``a_lower <= A x <= a_upper``: ``p`` ``(n, n)``, ``q``, ``lower``, ``upper`` ``(n,)``,
        ``a`` ``(m, n)``, ``a_lower``, ``a_upper`` ``(m,)``. Raises ``InputError`` for wrong
        shapes or non-finite data; never for a failed solve."""
        ...


def _qpsolvers_names() -> tuple[str, ...]:
    return tuple(name for name in qpsolvers.available_solvers if name not in ("daqp", "osqp"))


STAGE_SOLVERS: tuple[str, ...] = ("daqp", "osqp", *_qpsolvers_names())
"""The names :func:`stage_solver` accepts: the persistent ``"daqp"`` and ``"osqp"``, then
qpsolvers' other installed solvers."""


def stage_solver(
    name: str, n: int, m: int, *, settings: Mapping[str, Any] | None = None
) -> StageSolver:
    """A solver named ``name`` (one of :data:`STAGE_SOLVERS`) for stages of ``n`` variables and
    ``m`` rows of :math:`A` (``n >= 1``, ``m >= 0``).

    ``settings`` override the solver's defaults (:data:`OSQP_SETTINGS`, :data:`DAQP_SETTINGS`,
    :data:`QPSOLVERS_SETTINGS`): OSQP's ``setup`` keywords, daqp's settings (the names in
    :data:`~ivr_pin.control.daqp_native.SETTINGS`), or ``qpsolvers.solve_qp``'s solver keywords.

    Raises:
        InputError: an unknown name (the message lists the available ones), a bad ``n``/``m``,
            or a daqp setting that is not supported.
    """
    for value, label, least in ((n, "n", 1), (m, "m", 0)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
            raise InputError(f"{label} must be an integer >= {least}; got {value!r}")
    extra = dict(settings or {})
    if name == "daqp":
        return DaqpStage(int(n), int(m), extra)
    if name == "osqp":
        return OsqpStage(int(n), int(m), extra)
    if name in STAGE_SOLVERS:
        return QpsolversStage(name, int(n), int(m), extra)
    raise InputError(f"unknown stage solver {name!r}; the available ones are {STAGE_SOLVERS}")


# --- checking a stage ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Stage:
    r"""A stage's data, checked: float64 arrays of the right shapes, and derived from them the
    bounds of :math:`[I; A]\,x` (``low``, ``high``, ``(n + m,)``) and the zero rows of ``a``."""

    p: FloatArray
    q: FloatArray
    lower: FloatArray
    upper: FloatArray
    a: FloatArray
    a_lower: FloatArray
    a_upper: FloatArray
    low: FloatArray
    high: FloatArray
    zero_rows: npt.NDArray[np.bool_]


_FLOAT64 = np.dtype(np.float64)


def _usual(value: Any, shape: tuple[int, ...]) -> bool:
    """``value`` is a float64 array of ``shape``, taken as it is."""
    return type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == shape


def _array(value: Any, shape: tuple[int, ...], name: str, finite: bool) -> FloatArray:
    if type(value) is np.ndarray and value.dtype is _FLOAT64:
        array = value
    else:
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(
                f"{name} must be a float array of shape {shape}; got {value!r}"
            ) from None
    if array.shape != shape:
        raise InputError(f"{name} must have shape {shape}; got an array of shape {array.shape}")
    # one sum answers for the usual array (finite, or with infinities of one sign); the full
    # test runs only when the sum is not finite
    with np.errstate(invalid="ignore", over="ignore"):  # infinities of both signs, NaN
        total = float(array.sum())
    if finite:
        if not math.isfinite(total) and not np.isfinite(array).all():
            raise InputError(f"{name} must be finite; got {array!r}")
    elif math.isnan(total) and np.isnan(array).any():
        raise InputError(f"{name} must not contain NaN; got {array!r}")
    return array


def checked_stage(
    n: int,
    m: int,
    p: Any,
    q: Any,
    lower: Any,
    upper: Any,
    a: Any,
    a_lower: Any,
    a_upper: Any,
) -> _Stage:
    """The stage as float64 arrays, or an :class:`InputError` naming the argument: wrong
    shapes, non-finite ``p``, ``q``, ``a``, NaN bounds, or ``p`` not symmetric (to 1e-10 of its
    largest entry; it is symmetrised)."""
    p = _array(p, (n, n), "p", True)
    asymmetry = p - p.T
    if float(np.abs(asymmetry).max()) > 1e-10 * float(np.abs(p).max()):
        raise InputError(f"p must be symmetric; got {p!r}")
    lower = _array(lower, (n,), "lower", False)
    upper = _array(upper, (n,), "upper", False)
    a = _array(a, (m, n), "a", True)
    a_lower = _array(a_lower, (m,), "a_lower", False)
    a_upper = _array(a_upper, (m,), "a_upper", False)
    return _Stage(
        p=p - 0.5 * asymmetry,
        q=_array(q, (n,), "q", True),
        lower=lower,
        upper=upper,
        a=a,
        a_lower=a_lower,
        a_upper=a_upper,
        low=np.concatenate((lower, a_lower)),
        high=np.concatenate((upper, a_upper)),
        zero_rows=np.abs(a).max(axis=1, initial=0.0) <= ZERO_ROW,
    )


def contradiction(stage: _Stage) -> str | None:
    """Why the stage's bounds cannot all hold, whatever ``x`` (``None`` if they can at a
    glance): a lower bound above its upper, an infinite bound of the wrong sign, or a zero row
    whose bounds exclude 0 (by more than :data:`FEASIBILITY_TOLERANCE`)."""
    if (stage.low > stage.high).any():
        return "infeasible bounds (a lower bound above its upper)"
    if (stage.low == np.inf).any() or (stage.high == -np.inf).any():
        return "infeasible bounds (an infinite lower or upper bound of the wrong sign)"
    if stage.zero_rows.any():
        low, high = stage.a_lower[stage.zero_rows], stage.a_upper[stage.zero_rows]
        if (low > FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(low))).any() or (
            high < -FEASIBILITY_TOLERANCE * np.maximum(1.0, np.abs(high))
        ).any():
            return "infeasible bounds (a zero row of A whose bounds exclude 0)"
    return None


def excess(stage: _Stage, x: FloatArray) -> float:
    """The largest amount by which ``x`` exceeds a bound, each relative to ``max(1, |bound|)``
    (0 within every bound)."""
    values = np.concatenate((x, stage.a @ x))
    low = np.maximum(stage.low, -1e300)  # an infinite bound as a finite one no x reaches
    high = np.minimum(stage.high, 1e300)
    below = (low - values) / np.maximum(1.0, np.abs(low))
    above = (values - high) / np.maximum(1.0, np.abs(high))
    return max(0.0, float(np.maximum(below, above).max()))


def answer(stage: _Stage, x: Any, solved: bool, status: str, iterations: int) -> StageAnswer:
    """The :class:`StageAnswer` of a solver's output: refused (``solved=False``, ``x=None``)
    unless the solver said solved and ``x`` is finite and within the bounds."""
    if not solved or x is None:
        return StageAnswer(None, False, status, iterations)
    x = np.array(x, dtype=np.float64)  # a fresh copy
    if x.shape != stage.q.shape or not np.isfinite(x).all():
        return StageAnswer(None, False, f"{status}, but not a finite answer", iterations)
    worst = excess(stage, x)
    if worst > FEASIBILITY_TOLERANCE:
        return StageAnswer(
            None, False, f"{status}, but outside the bounds by {worst:.3g}", iterations
        )
    return StageAnswer(x, True, status, iterations)


# --- daqp ---------------------------------------------------------------------------------------


class DaqpStage:
    r"""A persistent daqp workspace for stages of shape ``(n, m)``: each stage is solved by
    daqp's C solver (``setup_daqp``, ``daqp_update_ldp``, ``daqp_solve``), called from one
    compiled kernel (:func:`~ivr_pin.control.daqp_native.solve_slot`) that also checks the
    stage and the answer.

    daqp takes the box as its first ``n`` ("simple") constraints and the rows of :math:`A`
    after them, each two-sided. A row or bound with equal sides is handed over as an equality
    (sense ``ACTIVE | IMMUTABLE``); a zero row as ``IMMUTABLE`` and inactive, so daqp never
    touches it (its bounds were checked against 0 beforehand). The workspace is set up at the
    first solve and updated in place after; its working set carries over from one solve to the
    next (daqp's warm start) unless the pattern of equalities and zero rows changes, when it
    starts from those alone. A warm-started solve that fails is repeated once from the
    equalities alone, and then once more with ``primal_tol`` at :data:`FEASIBILITY_TOLERANCE`
    (at a degenerate vertex 1e-12 was seen to call feasible stages infeasible). These are
    ``daqp.Model``'s steps, in its order, so the answers are the Model's. daqp needs :math:`P`
    positive definite; a semidefinite :math:`P` is left to its proximal-point iterations
    (``eps_prox``). ``settings`` may name the daqp settings in
    :data:`~ivr_pin.control.daqp_native.SETTINGS` (others raise ``InputError``).
    """

    def __init__(self, n: int, m: int, settings: Mapping[str, Any]) -> None:
        self.name = "daqp"
        self.n = n
        self.m = m
        self.settings = {**DAQP_SETTINGS, **settings}
        self._slots = DaqpSlots(1, n, m, self.settings)
        self._x = self._slots.x(0, n)

    def solve(
        self,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray,
        a_lower: FloatArray,
        a_upper: FloatArray,
    ) -> StageAnswer:
        """See :class:`StageSolver`."""
        n, m = self.n, self.m
        if not (
            _usual(p, (n, n))
            and _usual(q, (n,))
            and _usual(lower, (n,))
            and _usual(upper, (n,))
            and _usual(a, (m, n))
            and _usual(a_lower, (m,))
            and _usual(a_upper, (m,))
        ):
            # converts, or raises naming the argument
            stage = checked_stage(n, m, p, q, lower, upper, a, a_lower, a_upper)
            p, q, lower, upper = stage.p, stage.q, stage.lower, stage.upper
            a, a_lower, a_upper = stage.a, stage.a_lower, stage.a_upper
        slots = self._slots
        code, flag, iterations, worst = solve_slot(
            slots.handles, slots.data, slots.senses, 0, p, q, lower, upper, a, a_lower,
            a_upper, FEASIBILITY_TOLERANCE,
        )  # fmt: skip
        if code == SOLVED:
            return StageAnswer(self._x.copy(), True, exit_status(flag), iterations)
        if code in (BAD_INPUT, CONTRADICTION):
            # the kernel's checks flagged the stage: numpy's name what is wrong
            stage = checked_stage(n, m, p, q, lower, upper, a, a_lower, a_upper)  # may raise
            why = contradiction(stage)
            if code == BAD_INPUT or why is None:  # pragma: no cover - the two agree
                raise InputError("the stage's data were refused, but pass numpy's checks")
            return StageAnswer(None, False, why, 0)
        return StageAnswer(None, False, status_text(code, flag, worst), iterations)


# --- OSQP ---------------------------------------------------------------------------------------

_OSQP_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


class OsqpStage:
    r"""A persistent OSQP problem for stages of shape ``(n, m)``.

    OSQP solves :math:`\min \tfrac12 y^\top P_y y + q_y^\top y` s.t. :math:`l \le C y \le u` by
    ADMM. Its answer meets the residual tolerances, which do not bound the error of the
    solution: along an eigenvector of :math:`P` with eigenvalue :math:`\lambda` a dual residual
    :math:`r` moves the optimum by :math:`r/\lambda`, and the stack's :math:`\lambda` go down to
    the regularisation (1e-9), so a residual of 1e-9 can leave :math:`x` a whole rad/s off. The
    exact answer comes from OSQP's *polishing* (guess the active set from ADMM's answer, solve
    the reduced KKT system directly, refine), which needs ADMM's answer good enough to show the
    active set, and that needs the problem better conditioned than :math:`P`. So:

    - **Change of variables.** With :math:`P = V\Lambda V^\top` (``eigh``, each solve),
      :math:`x = T y`, :math:`T = V\Lambda^{-\gamma}` (:data:`WHITENING`,
      :math:`\gamma = 1/4`; eigenvalues floored at 1e-14 of the largest, so a semidefinite
      :math:`P` is fine): the cost becomes :math:`\tfrac12 y^\top \Lambda^{1-2\gamma} y +
      (T^\top q)^\top y` and the constraints :math:`l \le [T; AT]\,y \le u`, the condition
      number :math:`\kappa(P)` shared out as :math:`\kappa^{1/2}` in the cost and
      :math:`\kappa^{1/4}` in the rows. On 1000 stages of the stress set
      (tests/unit/test_stage_solvers.py) :math:`\gamma = 0` (OSQP on :math:`P` as given) left
      3.1 % unsolved or more than 1e-6 off, :math:`\gamma = 1/4` 0.9 %; with the equalities
      eliminated as well, :math:`\gamma = 1/2` left 1.1 % (more ADMM stalls). The
      least-squares form (auxiliary variables :math:`r = Rx`, :math:`P = R^\top R`) left 4 %
      of 500 where the direct form left 5.2 %.
    - **A dummy variable** :math:`s` with cost :math:`\tfrac12 s^2 + s` and the row
      :math:`0 \le s \le 0`, whose multiplier is always 1: OSQP skips polishing when it sees no
      active constraint (and prints a line on stdout from C, whatever ``verbose`` says), and on
      these costs the unpolished ADMM answer is the inaccurate one.
    - **Settings** (:data:`OSQP_SETTINGS`): residual tolerances 1e-9 on the unscaled problem;
      polishing with regularisation ``delta`` = 1e-12 (its default 1e-6 exceeds the smallest
      eigenvalues, so the refinement, whose contraction is :math:`\delta/(\lambda+\delta)`,
      stalls) and 30 refinement steps; ``sigma`` = 1e-8; adaptive rho at a fixed interval (so
      that solves do not depend on the machine's speed).

    The problem is set up at the first solve with every entry of :math:`P_y`'s upper triangle
    and of :math:`C = [T, 0; AT, 0; 0, 1]` stored, zeros included, so each later solve only
    replaces the numbers (``update(Px=..., Ax=..., q=..., l=..., u=...)``, which refactors the
    KKT matrix), and ADMM starts from the previous answer (:math:`T^{-1}x` and the rows'
    multipliers, the same in both variables) unless that solve failed.
    """

    def __init__(self, n: int, m: int, settings: Mapping[str, Any]) -> None:
        self.name = "osqp"
        self.n = n
        self.m = m
        self.settings = {**OSQP_SETTINGS, **settings}
        self._problem: Any = None
        rows, cols = np.triu_indices(n + 1)
        order = np.lexsort((rows, cols))  # column by column, top to bottom
        self._rows, self._cols = rows[order], cols[order]
        self._last: tuple[FloatArray, FloatArray] | None = None

    def solve(
        self,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray,
        a_lower: FloatArray,
        a_upper: FloatArray,
    ) -> StageAnswer:
        """See :class:`StageSolver`."""
        stage = checked_stage(self.n, self.m, p, q, lower, upper, a, a_lower, a_upper)
        why = contradiction(stage)
        if why is not None:
            return StageAnswer(None, False, why, 0)
        n, m = self.n, self.m
        eigenvalues, vectors = np.linalg.eigh(stage.p)
        floored = np.maximum(eigenvalues, 1e-14 * max(float(eigenvalues[-1]), 1e-300))
        scale = floored**-WHITENING
        t = vectors * scale
        p_y = np.zeros((n + 1, n + 1))
        p_y[np.arange(n), np.arange(n)] = eigenvalues * scale**2
        p_y[n, n] = 1.0
        q_y = np.append(t.T @ stage.q, 1.0)
        c = np.zeros((n + m + 1, n + 1))
        c[:n, :n] = t
        c[n : n + m, :n] = stage.a @ t
        c[n + m, n] = 1.0
        low = np.append(stage.low, 0.0)
        high = np.append(stage.high, 0.0)
        try:
            if self._problem is None:
                self._problem = osqp.OSQP()
                self._problem.setup(
                    dense_csc(p_y, upper=True), q_y, dense_csc(c), low, high, **self.settings
                )
            else:
                self._problem.update(
                    Px=p_y[self._rows, self._cols], Ax=c.ravel(order="F"), q=q_y, l=low, u=high
                )
                if self._last is not None:
                    x_last, y_last = self._last
                    self._problem.warm_start(
                        x=np.append((vectors.T @ x_last) / scale, 0.0), y=y_last
                    )
            result = self._problem.solve(raise_error=False)
        except Exception as error:  # a solver's failure must not stop the stack
            self._problem = None
            self._last = None
            return StageAnswer(None, False, f"{type(error).__name__}: {error}", 0)
        info = result.info
        solved = info.status_val == _OSQP_SOLVED
        x: FloatArray | None = t @ result.x[:n] if solved else None
        self._last = None
        if x is not None and np.isfinite(x).all():
            self._last = (x, np.array(result.y, dtype=np.float64))
        else:
            # a failed answer is a poor start for the next solve
            self._problem.warm_start(x=np.zeros(n + 1), y=np.zeros(n + m + 1))
        return answer(stage, x, solved, str(info.status), int(info.iter))


# --- qpsolvers ----------------------------------------------------------------------------------


class QpsolversStage:
    """``qpsolvers.solve_qp`` with one named solver, the problem rebuilt on every call.

    The rows of :math:`A` are split for qpsolvers' form: equalities (equal sides) into
    ``A x = b``, each finite side of the others into ``G x <= h``; zero rows are dropped (their
    bounds were checked against 0); infinite box bounds become ±1e20 (not every solver takes
    infinities).
    """

    def __init__(self, name: str, n: int, m: int, settings: Mapping[str, Any]) -> None:
        self.name = name
        self.n = n
        self.m = m
        self.settings = {**QPSOLVERS_SETTINGS.get(name, {}), **settings}
        self._sparse = name in qpsolvers.sparse_solvers and name not in qpsolvers.dense_solvers

    def solve(
        self,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray,
        a_lower: FloatArray,
        a_upper: FloatArray,
    ) -> StageAnswer:
        """See :class:`StageSolver`."""
        stage = checked_stage(self.n, self.m, p, q, lower, upper, a, a_lower, a_upper)
        zero_rows = stage.zero_rows
        why = contradiction(stage)
        if why is not None:
            return StageAnswer(None, False, why, 0)
        rows = ~zero_rows
        equal = rows & (stage.a_lower == stage.a_upper)
        above = rows & ~equal & np.isfinite(stage.a_upper)
        below = rows & ~equal & np.isfinite(stage.a_lower)
        g = np.vstack((stage.a[above], -stage.a[below]))
        h = np.concatenate((stage.a_upper[above], -stage.a_lower[below]))
        arrays: dict[str, Any] = {
            "P": stage.p,
            "G": g if len(h) else None,
            "h": h if len(h) else None,
            "A": stage.a[equal] if equal.any() else None,
            "b": stage.a_lower[equal] if equal.any() else None,
        }
        if self._sparse:
            arrays = {
                key: sp.csc_matrix(value) if key in "PGA" and value is not None else value
                for key, value in arrays.items()
            }
        big = 1e20
        try:
            with warnings.catch_warnings():
                # qpsolvers' OSQP backend calls OSQP.solve() without raise_error (osqp 1.1
                # warns each time), and a failing solver warns as well as returning None
                warnings.simplefilter("ignore", PendingDeprecationWarning)
                warnings.simplefilter("ignore", UserWarning)
                warnings.simplefilter("ignore", RuntimeWarning)
                x = qpsolvers.solve_qp(
                    q=stage.q,
                    lb=np.clip(stage.lower, -big, big),
                    ub=np.clip(stage.upper, -big, big),
                    solver=self.name,
                    **arrays,
                    **self.settings,
                )
        except Exception as error:  # a solver's failure, whatever it raises, must not stop
            return StageAnswer(None, False, f"{type(error).__name__}: {error}", 0)
        if x is None:
            return StageAnswer(None, False, "no solution", 0)
        return answer(stage, x, True, "solved", 0)


def dense_csc(
    values: FloatArray, upper: bool = False, pattern: npt.NDArray[np.bool_] | None = None
) -> sp.csc_matrix:
    """``values`` (2-D) as a CSC matrix that stores every entry of ``pattern`` (all of them if
    ``None``; only the upper triangle's if ``upper``), zeros included: a fixed pattern whose
    numbers are replaced later, column by column, top to bottom."""
    rows, cols = values.shape
    keep = np.ones((rows, cols), dtype=bool) if pattern is None else np.asarray(pattern, bool)
    if upper:
        keep = np.triu(keep)
    indices: list[int] = []
    data: list[float] = []
    indptr = [0]
    for c in range(cols):
        column = [r for r in range(rows) if keep[r, c]]
        indices.extend(column)
        data.extend(float(values[r, c]) for r in column)
        indptr.append(len(indices))
    return sp.csc_matrix(
        (np.array(data), np.array(indices, dtype=np.int32), np.array(indptr, dtype=np.int32)),
        shape=(rows, cols),
    )
