r"""The primary task and the secondary one as quadratic programs with hard joint limits.

Both controllers choose the joint velocities :math:`\dot q` (rad/s) for the primary task velocity
:math:`v_1` (m/s, Jacobian :math:`J`, ``(3, n)`` m/rad) and the secondary joint velocity
:math:`\dot q_0` (rad/s) inside the step interval of every joint, a hard constraint
(:mod:`ivr_pin.control.limits`):

.. math::  \max(-\bar v, (q_{lo} - q)/\Delta t) \le \dot q \le \min(\bar v, (q_{hi} - q)/\Delta t).

The primary's cost is that of damped least squares,
:math:`\lVert J\dot q - v_1\rVert^2 + \lambda^2\lVert\dot q\rVert^2` with
:class:`~ivr_pin.control.damping.Damping`'s :math:`\lambda^2(\sigma_{min})`: zero away
from singularities, and there it keeps the step finite as in the projector.

**Weighted** (:class:`WeightedQP`): one QP,

.. math::  \min_{\dot q}\; w_1\bigl(\lVert J\dot q - v_1\rVert^2 + \lambda^2\lVert\dot q\rVert^2
           \bigr) + w_2\lVert\dot q - \dot q_0\rVert^2 + \rho\lVert\dot q\rVert^2 ,

:math:`w_1 \gg w_2`, :math:`\rho` a tiny regularisation. The secondary always costs the primary a
little (of order :math:`w_2/w_1`); as :math:`w_1/w_2` grows the solution tends to the strict one
(where :math:`\lambda = 0`; near a singularity the damping acts on all of :math:`\dot q`, and the
limit is the damped primary instead).

**Strict** (lexicographic, :class:`StrictQP`): two QPs in turn,

1. :math:`\dot q_1^* = \arg\min \lVert J\dot q - v_1\rVert^2 + (\lambda^2 + \rho)\lVert\dot q
   \rVert^2` within the bounds;
2. :math:`\dot q = \arg\min \lVert\dot q - \dot q_0\rVert^2` within the bounds subject to
   :math:`J\dot q = J\dot q_1^*`.

The image :math:`J\dot q_1^*` of stage 1's optimum is unique (the cost is strictly convex in
:math:`J\dot q`), so stage 2 keeps exactly the end-effector velocity stage 1 achieved, and spends
only the freedom left: the null space of :math:`J` and whatever slack the bounds leave. With no
bound active and :math:`\lambda = 0` this is the projector's step
:math:`J^+v_1 + (I - J^+J)\dot q_0` (to :math:`O(\rho/\sigma_{min}^2)`). Tolerances: stage 2's
equality holds to rounding when the active-set method solves it (below), to the solver's
tolerance otherwise (1e-10 for the persistent OSQP problem), so the primary is kept to about
1e-10 m/s.

**Solvers.** ``solver="osqp-persistent"`` (the default, :data:`PERSISTENT_OSQP`) keeps one OSQP
problem per stage, set up once with its sparsity pattern fixed and updated in place each tick
(:class:`~ivr_pin.control.osqp_problem.PersistentOSQP`); any name in
``qpsolvers.available_solvers`` solves the same QPs through ``qpsolvers.solve_qp``, rebuilt each
tick, for comparison (tolerances tightened where the solver has them; ``solver_options`` adds or
overrides settings).

**Polishing.** OSQP's tolerances bound the residuals, not the error of the solution: where the
cost is ill-conditioned (the tiny :math:`\rho` in the null space of :math:`J`, or
:math:`w_2/w_1 = 10^{-6}`) the answer can be off by :math:`10^{-4}` with every residual below
1e-10, and a cold start far from the last tick may not converge at all. So each persistent
stage's answer is *polished*: from it (stage 2: from :math:`\dot q_1^*`, which is feasible) a
primal active-set method (:func:`~ivr_pin.control.qp_kernels.polish`) solves the QP
exactly, the free joints in closed form from an SVD, and stops when the KKT conditions hold.
The polished point is then the optimum itself, and is used even if OSQP had not converged
(status ``"..., polished"``). In a degenerate stage 2 (the free joints' columns spanning fewer
than the task's rows) the multipliers are not unique; along one missing direction the check
takes the multipliers that give the held joints their right signs, if any do
(:func:`~ivr_pin.control.qp_kernels._shift_multipliers_py`). When the check fails (two or
more missing directions, or too many rounds), OSQP's own answer is used if it is ``solved``.
``polish_solution=False`` turns this off. Keep :math:`\rho \ll w_2`: the weighted QP's secondary
target is :math:`w_2/(w_2 + \rho)\,\dot q_0`.

**The previous tick's active set.** The active-set method is a solver in its own right: from any
start (stage 2: any feasible one) it ends at a point that meets the KKT conditions, which for
these convex QPs make it the optimum, or it reports that it did not. So each persistent stage
first runs it alone, from the previous tick's answer of that stage (stage 2 from
:math:`\dot q_1^*`), whose held joints are the previous tick's active set: consecutive ticks
differ little, and one or two rounds usually end it. Only when its check fails (or on the first
tick) does OSQP solve the stage, warm-started from that previous answer, and its answer is polished
as above. The result is the same optimum either way (to rounding); only the time differs
(status ``"solved, active set"`` and no ADMM iterations when OSQP was not needed), and the
bounds are held exactly since every point the method visits is within them.

**Failures.** A solve that does not report success (OSQP's ``solved``; ``qpsolvers`` returning no
solution or raising), or whose output is not finite, never raises: the step returns the *safe
command*, :meth:`ResolvedRate.step <ivr_pin.control.resolved_rate.ResolvedRate.step>`'s damped
least-squares primary within the limits (no secondary), flagged ``solved=False``, and increments
``solver_failures``. A solved output is checked against the bounds: an excess up to
``bound_tolerance`` (1e-9 rad/s) is rounding and is clipped silently; a larger one is clipped too,
as a last resort, flagged ``clipped`` and counted in ``clipped_steps``. Each step reports the raw
output's worst excess as ``violation``.
"""

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import qpsolvers
import scipy.sparse as sp  # type: ignore[import-untyped]

from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import float_array, refuse_unusable, time_step
from ivr_pin.control.limit_kernels import finish
from ivr_pin.control.limits import JointLimits, limits_array
from ivr_pin.control.nullspace import DEFAULT_RANK_TOLERANCE
from ivr_pin.control.osqp_problem import OSQPResult, OSQPSettings, PersistentOSQP, dense_csc
from ivr_pin.control.qp_kernels import hierarchy_qp, polish, primary_qp
from ivr_pin.control.resolved_rate import ResolvedRate
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

PERSISTENT_OSQP = "osqp-persistent"
"""The solver name of the persistent OSQP problems (the fast path)."""

BOUND_TOLERANCE = 1e-9
"""rad/s: a solver's output may exceed a bound by this much as rounding (clipped silently)."""

WARM_STATUS = "solved, active set"
"""The status of a step whose persistent stages all came from the active-set method alone."""

# Tight settings for qpsolvers' solvers, so that their outputs meet the bounds to 1e-9 too.
_SOLVER_DEFAULTS: dict[str, dict[str, Any]] = {
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 20000, "polishing": False},
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
    "daqp": {"primal_tol": 1e-12},
}


def available_solvers() -> tuple[str, ...]:
    """The names ``solver`` accepts: :data:`PERSISTENT_OSQP`, then qpsolvers' installed ones."""
    return (PERSISTENT_OSQP, *qpsolvers.available_solvers)


@dataclass(frozen=True)
class QPWeights:
    r"""Weights of the QPs' costs.

    Attributes:
        primary: :math:`w_1`, s²/m², on the primary's damped least-squares cost (the weighted QP).
        secondary: :math:`w_2`, s²/rad², on :math:`\lVert\dot q - \dot q_0\rVert^2` (the weighted
            QP); :math:`w_1 \gg w_2` makes the primary dominate.
        regularisation: :math:`\rho`, s²/rad², a tiny cost on :math:`\lVert\dot q\rVert^2` in both
            QPs (the strict one's stage 1, the weighted one), so that the QPs are strictly convex
            at singularities too.
    """

    primary: float = 1.0
    secondary: float = 1e-4
    regularisation: float = 1e-9

    def __post_init__(self) -> None:
        for name in ("primary", "secondary", "regularisation"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value >= 0
            ):
                raise InputError(f"QPWeights.{name} must be a finite number >= 0; got {value!r}")
        if self.primary <= 0:
            raise InputError(f"QPWeights.primary must be > 0; got {self.primary!r}")


@dataclass(frozen=True, eq=False)
class QPStep:
    r"""One QP step.

    Attributes:
        dq: joint velocities :math:`\dot q`, ``(n,)`` rad/s, within every step bound.
        q: the joint position command :math:`q + \dot q\,\Delta t`, ``(n,)`` rad, within the
            position limits.
        solved: the solver (every stage) reported success; if not, ``dq`` is the safe command.
        status: the solver's status text of the last stage run (``"solved"``, ...).
        violation: how far the raw solver output was outside the bounds at worst, rad/s (0 when
            inside; NaN when it was not finite or there was none).
        clipped: the output exceeded a bound by more than ``bound_tolerance`` and was clipped.
        damping: :math:`\lambda`, m/rad (0 away from singularities).
        sigma_min: the smallest singular value of :math:`J`, m/rad.
        iterations: ADMM iterations over all stages (persistent OSQP; 0 for other solvers).
    """

    dq: FloatArray
    q: FloatArray
    solved: bool
    status: str
    violation: float
    clipped: bool
    damping: float
    sigma_min: float
    iterations: int


class _BoundedQP:
    """What both QP controllers share: inputs, bounds, the safe command, the counters."""

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None,
        weights: QPWeights | None,
        solver: str,
        osqp_settings: OSQPSettings | None,
        solver_options: Mapping[str, Any] | None,
        bound_tolerance: float,
        polish_solution: bool,
    ) -> None:
        names = available_solvers()
        if solver not in names:
            raise InputError(f"unknown QP solver {solver!r}; the available ones are {list(names)}")
        if isinstance(bound_tolerance, bool) or not (
            isinstance(bound_tolerance, int | float) and 0 <= bound_tolerance < math.inf
        ):
            raise InputError(f"bound_tolerance must be a number >= 0; got {bound_tolerance!r}")
        self.limits = limits
        self.damping = Damping() if damping is None else damping
        self.weights = QPWeights() if weights is None else weights
        self.solver = solver
        self.osqp_settings = OSQPSettings() if osqp_settings is None else osqp_settings
        self.solver_options: dict[str, Any] = {
            **_SOLVER_DEFAULTS.get(solver, {}),
            **(solver_options or {}),
        }
        self.bound_tolerance = float(bound_tolerance)
        self.nq = n = len(limits.lower)
        self.rate = ResolvedRate(limits, self.damping)
        self.solver_failures = 0
        """Steps whose solve failed (the safe command was sent instead)."""
        self.clipped_steps = 0
        """Steps whose solved output exceeded a bound by more than ``bound_tolerance``."""
        self._limits = limits_array(limits)
        self._j_shape = (3, n)
        self._q_shape = (n,)
        self._triangle = n * (n + 1) // 2
        self._primary_size = self._triangle + 3 * n + 2
        rows, cols = np.triu_indices(n)
        # the upper triangle column by column, as the kernel writes it
        order = np.lexsort((rows, cols))
        self._upper_rows, self._upper_cols = rows[order], cols[order]
        self._persistent = solver == PERSISTENT_OSQP
        self.polish = bool(polish_solution)
        self._zeros = np.zeros(n)

    def _active_set(
        self,
        j: FloatArray,
        v: FloatArray,
        mu: float,
        c: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        start: FloatArray,
    ) -> FloatArray | None:
        """The stage's exact optimum by the active-set kernel from ``start``, or ``None`` when
        its KKT check fails (see the module docstring)."""
        exact = np.empty(self.nq)
        if polish(j, v, mu, c, lower, upper, start, DEFAULT_RANK_TOLERANCE, exact):
            return exact
        return None

    def _polished(
        self,
        result: OSQPResult,
        j: FloatArray,
        v: FloatArray,
        mu: float,
        c: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        start: FloatArray,
    ) -> tuple[FloatArray | None, str]:
        """OSQP's answer, polished to the exact optimum by the active-set method from ``start``
        (see the module docstring)."""
        if self.polish:
            exact = self._active_set(j, v, mu, c, lower, upper, start)
            if exact is not None:
                return exact, result.status if result.solved else f"{result.status}, polished"
        return (result.x if result.solved else None), result.status

    def _warm(
        self,
        problem: PersistentOSQP,
        j: FloatArray,
        v: FloatArray,
        mu: float,
        c: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> FloatArray | None:
        """The stage's optimum from the previous tick's (its active set), without OSQP, or
        ``None`` (no previous tick, polishing off, or the KKT check failed: OSQP solves)."""
        previous = problem.last_x
        if previous is None or not self.polish:
            return None
        exact = self._active_set(j, v, mu, c, lower, upper, previous)
        if exact is None:
            # OSQP's own warm start is from the last tick it ran: start it here instead
            problem.warm_start(previous)
        return exact

    def _inputs(
        self,
        jacobian: npt.ArrayLike,
        task_velocity: npt.ArrayLike,
        secondary_velocity: npt.ArrayLike,
        q: npt.ArrayLike,
        dt: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
        return (
            float_array(jacobian, self._j_shape, "jacobian"),
            float_array(task_velocity, (3,), "task_velocity"),
            float_array(secondary_velocity, self._q_shape, "secondary_velocity"),
            float_array(q, self._q_shape, "q"),
            time_step(dt),
        )

    def _primary_data(
        self,
        j: FloatArray,
        v: FloatArray,
        dq0: FloatArray,
        qs: FloatArray,
        dt: float,
        w1: float,
        w2: float,
    ) -> FloatArray:
        """``[P's upper triangle, q, lower, upper, σ_min, λ²]``; InputError if not finite."""
        out = np.empty(self._primary_size)
        damping = self.damping
        if not primary_qp(
            j, v, dq0, qs, self._limits, dt, w1, w2, self.weights.regularisation,
            damping.threshold, damping.max_damping, out,
        ):  # fmt: skip
            refuse_unusable(j, v, dq0, qs)
        return out

    def _dense_p(self, packed: FloatArray) -> FloatArray:
        n = self.nq
        p = np.zeros((n, n))
        p[self._upper_rows, self._upper_cols] = packed
        p[self._upper_cols, self._upper_rows] = packed
        return p

    def _solve_by_name(
        self,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray | None = None,
        b: FloatArray | None = None,
    ) -> tuple[FloatArray | None, str]:
        """``qpsolvers.solve_qp`` (P dense or CSC as the solver wants); never raises."""
        if self.solver in qpsolvers.sparse_solvers and self.solver not in qpsolvers.dense_solvers:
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
                    p_in, q, None, None, a_in, b, lower, upper, solver=self.solver,
                    **self.solver_options,
                )  # fmt: skip
        except Exception as error:  # a solver's failure, whatever it raises, must not stop a run
            return None, f"{type(error).__name__}: {error}"
        if x is None:
            return None, "no solution"
        return np.asarray(x, dtype=np.float64), "solved"

    def _result(
        self,
        x: FloatArray | None,
        status: str,
        lower: FloatArray,
        upper: FloatArray,
        j: FloatArray,
        v: FloatArray,
        qs: FloatArray,
        dt: float,
        scalars: tuple[float, float],
        iterations: int,
    ) -> QPStep:
        sigma_min, lam2 = scalars
        if x is not None:
            out = np.empty(2 * self.nq)
            violation = finish(x, lower, upper, qs, self._limits, dt, out)
            if violation == violation:  # not NaN: the output is finite
                clipped = violation > self.bound_tolerance
                self.clipped_steps += clipped
                n = self.nq
                return QPStep(
                    dq=out[:n],
                    q=out[n:],
                    solved=True,
                    status=status,
                    violation=violation,
                    clipped=clipped,
                    damping=math.sqrt(lam2),
                    sigma_min=sigma_min,
                    iterations=iterations,
                )
            status = f"{status} (not finite)"
        return self._safe(j, v, qs, dt, status, scalars, iterations)

    def _safe(
        self,
        j: FloatArray,
        v: FloatArray,
        qs: FloatArray,
        dt: float,
        status: str,
        scalars: tuple[float, float],
        iterations: int,
    ) -> QPStep:
        """The safe command of a failed solve: ResolvedRate's limited primary."""
        self.solver_failures += 1
        limited = self.rate.step(j, v, qs, dt)
        return QPStep(
            dq=limited.dq,
            q=limited.q,
            solved=False,
            status=status,
            violation=math.nan,
            clipped=False,
            damping=limited.damping,
            sigma_min=scalars[0],
            iterations=iterations,
        )


class WeightedQP(_BoundedQP):
    r"""Primary and secondary in one QP, weighted, within the joint limits.

    The maths, the solvers and the failure handling are in this module's docstring.

    Args:
        limits: the joints' limits.
        damping: the primary's damping law; ``None`` takes :class:`Damping`'s defaults.
        weights: :math:`w_1, w_2, \rho`; ``None`` takes :class:`QPWeights`'s defaults.
        solver: :data:`PERSISTENT_OSQP` or a name in ``qpsolvers.available_solvers``.
        osqp_settings: the persistent OSQP problem's settings.
        solver_options: extra keyword arguments for ``qpsolvers.solve_qp``.
        bound_tolerance: rad/s, see the module docstring.
        polish_solution: polish the persistent OSQP problems' answers (module docstring).

    Raises:
        InputError: an unknown solver name (the message lists the available ones).
    """

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None = None,
        weights: QPWeights | None = None,
        *,
        solver: str = PERSISTENT_OSQP,
        osqp_settings: OSQPSettings | None = None,
        solver_options: Mapping[str, Any] | None = None,
        bound_tolerance: float = BOUND_TOLERANCE,
        polish_solution: bool = True,
    ) -> None:
        super().__init__(
            limits,
            damping,
            weights,
            solver,
            osqp_settings,
            solver_options,
            bound_tolerance,
            polish_solution,
        )
        n = self.nq
        self._problem: PersistentOSQP | None = None
        if self._persistent:
            self._problem = PersistentOSQP(
                dense_csc(np.eye(n) * n + np.ones((n, n)), upper=True),
                np.zeros(n),
                dense_csc(np.eye(n), pattern=np.eye(n, dtype=bool)),
                -np.ones(n),
                np.ones(n),
                self.osqp_settings,
            )

    def step(
        self,
        jacobian: npt.ArrayLike,
        task_velocity: npt.ArrayLike,
        secondary_velocity: npt.ArrayLike,
        q: npt.ArrayLike,
        dt: float,
    ) -> QPStep:
        """One step.

        Args:
            jacobian: the primary's ``(3, n)`` Jacobian at ``q``, m/rad.
            task_velocity: :math:`v_1`, ``(3,)`` m/s.
            secondary_velocity: :math:`\\dot q_0`, ``(n,)`` rad/s.
            q: ``(n,)`` rad, the joints now.
            dt: the step, s (> 0).

        Raises:
            InputError: a wrong shape or type, a NaN or an infinity, a bad ``dt``. (A solver
                failure does not raise: see the module docstring.)
        """
        j, v, dq0, qs, dt = self._inputs(jacobian, task_velocity, secondary_velocity, q, dt)
        weights = self.weights
        data = self._primary_data(j, v, dq0, qs, dt, weights.primary, weights.secondary)
        t, n = self._triangle, self.nq
        px, qv = data[:t], data[t : t + n]
        lower, upper = data[t + n : t + 2 * n], data[t + 2 * n : t + 3 * n]
        scalars = (float(data[-2]), float(data[-1]))
        problem = self._problem
        if problem is not None:
            # the cost divided by w₁ is ‖Jq̇ − v‖² + μ‖q̇ − c‖² (see the module docstring)
            mu = scalars[1] + (weights.secondary + weights.regularisation) / weights.primary
            c = (weights.secondary / weights.primary / mu) * dq0
            x = self._warm(problem, j, v, mu, c, lower, upper)
            if x is not None:
                problem.last_x = x
                return self._result(x, WARM_STATUS, lower, upper, j, v, qs, dt, scalars, 0)
            result = problem.solve(qv, lower, upper, Px=px)
            x, status = self._polished(result, j, v, mu, c, lower, upper, result.x)
            problem.last_x = x
            return self._result(x, status, lower, upper, j, v, qs, dt, scalars, result.iterations)
        x, status = self._solve_by_name(self._dense_p(px), qv, lower, upper)
        return self._result(x, status, lower, upper, j, v, qs, dt, scalars, 0)


class StrictQP(_BoundedQP):
    r"""The strict (lexicographic) hierarchy as two QPs, within the joint limits.

    The maths, the solvers and the failure handling are in this module's docstring. Arguments as
    for :class:`WeightedQP`; only ``weights.regularisation`` is used (stage 1's :math:`\rho`).
    """

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None = None,
        weights: QPWeights | None = None,
        *,
        solver: str = PERSISTENT_OSQP,
        osqp_settings: OSQPSettings | None = None,
        solver_options: Mapping[str, Any] | None = None,
        bound_tolerance: float = BOUND_TOLERANCE,
        polish_solution: bool = True,
    ) -> None:
        super().__init__(
            limits,
            damping,
            weights,
            solver,
            osqp_settings,
            solver_options,
            bound_tolerance,
            polish_solution,
        )
        n = self.nq
        self._stage2_size = n * 4 + 2 * (n + 3) + n
        self._stage1: PersistentOSQP | None = None
        self._stage2: PersistentOSQP | None = None
        if self._persistent:
            self._stage1 = PersistentOSQP(
                dense_csc(np.eye(n) * n + np.ones((n, n)), upper=True),
                np.zeros(n),
                dense_csc(np.eye(n), pattern=np.eye(n, dtype=bool)),
                -np.ones(n),
                np.ones(n),
                self.osqp_settings,
            )
            stacked = np.vstack([np.eye(n), np.ones((3, n))])
            self._stage2 = PersistentOSQP(
                dense_csc(np.eye(n), upper=True),
                np.zeros(n),
                # [I; J]: I's diagonal and every entry of J, column by column
                dense_csc(stacked, pattern=stacked != 0),
                -np.ones(n + 3),
                np.ones(n + 3),
                self.osqp_settings,
            )

    def step(
        self,
        jacobian: npt.ArrayLike,
        task_velocity: npt.ArrayLike,
        secondary_velocity: npt.ArrayLike,
        q: npt.ArrayLike,
        dt: float,
    ) -> QPStep:
        """One step; arguments and errors as for :meth:`WeightedQP.step`."""
        j, v, dq0, qs, dt = self._inputs(jacobian, task_velocity, secondary_velocity, q, dt)
        data = self._primary_data(j, v, dq0, qs, dt, 1.0, 0.0)
        t, n = self._triangle, self.nq
        px, qv = data[:t], data[t : t + n]
        lower, upper = data[t + n : t + 2 * n], data[t + 2 * n : t + 3 * n]
        scalars = (float(data[-2]), float(data[-1]))
        stage1, stage2 = self._stage1, self._stage2
        iterations = 0
        status = WARM_STATUS
        if stage1 is not None and stage2 is not None:
            mu = scalars[1] + self.weights.regularisation
            warm = self._warm(stage1, j, v, mu, self._zeros, lower, upper)
            if warm is None:
                first = stage1.solve(qv, lower, upper, Px=px)
                iterations = first.iterations
                warm, status = self._polished(first, j, v, mu, self._zeros, lower, upper, first.x)
            stage1.last_x = warm
            if warm is None:
                return self._safe(j, v, qs, dt, f"stage 1: {status}", scalars, iterations)
            x1 = warm
        else:
            p = self._dense_p(px)
            found, status = self._solve_by_name(p, qv, lower, upper)
            if found is None:
                return self._safe(j, v, qs, dt, f"stage 1: {status}", scalars, 0)
            x1 = found

        # stage 2 keeps the image J x₁ of stage 1's optimum (clipped into the bounds first, so
        # that the equality is feasible with them even if stage 1 overshot by its tolerance)
        x1 = np.minimum(upper, np.maximum(lower, x1))
        data2 = np.empty(self._stage2_size)
        hierarchy_qp(j, x1, dq0, lower, upper, data2)
        a_size, rows = 4 * n, n + 3
        ax = data2[:a_size]
        l2, u2 = data2[a_size : a_size + rows], data2[a_size + rows : a_size + 2 * rows]
        q2 = data2[a_size + 2 * rows :]
        if stage2 is not None:
            # the active-set method starts from x₁, feasible: OSQP only when its check fails
            x = self._active_set(j, l2[n:], 0.0, dq0, lower, upper, x1) if self.polish else None
            if x is None:
                second = stage2.solve(q2, l2, u2, Ax=ax)
                iterations += second.iterations
                x, status = (second.x if second.solved else None), second.status
            return self._result(x, status, lower, upper, j, v, qs, dt, scalars, iterations)
        b = l2[n:]
        found, status = self._solve_by_name(np.eye(n), q2, lower, upper, a=j, b=b)
        return self._result(found, status, lower, upper, j, v, qs, dt, scalars, 0)
