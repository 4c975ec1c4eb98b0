r"""A task stack of any length as quadratic programs: weighted, or strict (one stage per level).

Both choose the joint velocities :math:`\dot q` (rad/s) for the levels :math:`(A_k, b_k)`,
:math:`k = 1 \dots L` (:class:`~ivr_pin.control.task_level.TaskLevel`), with two kinds of hard
constraint at every level: each joint's step interval :math:`[\dot q_{lo}, \dot q_{hi}]`
(position limits over the step and velocity limits, :mod:`ivr_pin.control.limits`) and the
inequalities :math:`C\dot q \le d` given to the step
(:class:`~ivr_pin.control.task_level.LinearInequalities`: the arm's velocity damper against the
box, :mod:`ivr_pin.control.box_clearance_task`).

**Strict** (lexicographic, :class:`StrictStackQP`): one QP per level, in order,

.. math::  \dot q_k = \arg\min_{\dot q}\; \lVert A_k\dot q - b_k\rVert^2
           + (\mu_k^2 + \rho)\,\lVert\dot q - \dot q_{k-1}\rVert^2
           \quad\text{s.t.}\quad E_{k-1}\dot q = E_{k-1}\dot q_{k-1},\;
           \dot q_{lo} \le \dot q \le \dot q_{hi},\; C\dot q \le d ,

with :math:`\dot q_0 = 0`, :math:`\mu_1^2 = \lambda^2(\sigma_{min}(A_1))` the
:class:`~ivr_pin.control.damping.Damping` law (0 away from singularities), :math:`\mu_k` the
level's own damping for :math:`k > 1`, :math:`\rho` a tiny regularisation that keeps each stage
strictly convex, and :math:`E_{k-1}` an orthonormal basis of the rows of :math:`A_1 \dots
A_{k-1}` stacked (from their SVD; singular values below ``rank_tolerance`` × the largest count as
zero). The image :math:`A_i\dot q_i` of each stage's optimum is unique (the cost is strictly
convex in it), and every later stage keeps it as an equality: a lower level never changes a
higher level's task velocity, to the solver's tolerance. :math:`\dot q_{k-1}` is feasible for
stage :math:`k`, so each stage is feasible when the first is. A level with no rows left (the
levels above span every joint) or only zero rows is skipped: :math:`\dot q_k = \dot q_{k-1}`.
Where no bound and no inequality is active this is the projector stack's step
(:class:`~ivr_pin.control.stack_projector.StackProjector`), to :math:`O(\rho)`.

**Weighted** (:class:`WeightedStackQP`): one QP,

.. math::  \min_{\dot q}\; \sum_k w_k\lVert A_k\dot q - b_k\rVert^2
           + (w_1\lambda^2 + \rho)\,\lVert\dot q\rVert^2
           \quad\text{s.t. the same bounds and inequalities},

with :math:`w_1 \gg w_2 \gg \dots` (``weights``; the lower levels' :math:`\mu_k` are not used:
the weighted cost moves continuously with its rows without them). Every level costs the ones
above it a little, of order :math:`w_{k+1}/w_k`; as those ratios go to 0 (and where
:math:`\lambda = 0`) the answer tends to the strict one.

**Feasibility of the inequalities.** A row of :math:`C\dot q \le d` that no velocity in the step
interval meets (an estimate already inside the damper's margin) is relaxed to the least value
the interval allows, :math:`d_i \leftarrow \max(d_i, \min_{\dot q} C_i\dot q)`: the arm moves
away as fast as its limits let it instead of the QP failing. The step counts the relaxed rows.

**Solvers** (:mod:`ivr_pin.control.stage_solvers`): ``"daqp"`` (the default: a persistent
daqp model, an exact active-set method), ``"osqp"`` (a persistent OSQP problem) or any
qpsolvers name. One solver per stage shape, set up the first time that shape is met and
updated in place after.

**Failures** never raise: a stage that does not report success sends the *safe command*: for a
3-row first level :class:`~ivr_pin.control.resolved_rate.ResolvedRate`'s damped least-squares
step within the limits, otherwise no motion; flagged ``solved=False`` and counted in
``solver_failures``. A solved output is clipped into the step interval (an excess up to
``bound_tolerance`` is rounding; more is flagged ``clipped`` and counted).
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import float_array, time_step
from ivr_pin.control.limit_kernels import finish, step_bounds_kernel
from ivr_pin.control.limits import JointLimits, limits_array
from ivr_pin.control.resolved_rate import ResolvedRate
from ivr_pin.control.stack_packing import StackPacking
from ivr_pin.control.stack_qp_kernels import (
    SKIP,
    clip_into,
    disturbance,
    prepare,
    strict_stage,
    weighted_problem,
)
from ivr_pin.control.stage_solvers import STAGE_SOLVERS, StageSolver, stage_solver
from ivr_pin.control.task_level import LinearInequalities, TaskLevel, check_stack
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

DEFAULT_SOLVER = "daqp"
"""The stages' solver unless another is named."""
DEFAULT_WEIGHTS = (1.0, 1e-4, 1e-7)
"""The weighted QP's :math:`w_k` for a stack of up to three levels."""
REGULARISATION = 1e-9
""":math:`\\rho`, in the units of :math:`A^\\top A`."""
BOUND_TOLERANCE = 1e-9
"""rad/s: a solver's output may exceed a bound by this much as rounding (clipped silently)."""
RANK_TOLERANCE = 1e-10
"""Singular values of the levels above below this fraction of the largest count as zero."""


@dataclass(frozen=True, eq=False)
class QPStackStep:
    r"""One QP step of a task stack.

    Attributes:
        dq: joint velocities, ``(n,)`` rad/s, within every step bound.
        q: the joint position command :math:`q + \dot q\,\Delta t`, ``(n,)`` rad.
        solved: every stage solved; if not, ``dq`` is the safe command.
        status: the last solver status, prefixed ``"level k: "`` where a stage failed.
        disturbance: ``(L,)``, :math:`\lVert A_k(\dot q - \dot q_k)\rVert`, level :math:`k`'s task
            velocity as the levels below changed it (:math:`\dot q_k` the answer of the stack cut
            after level :math:`k`): to tolerance 0 for the strict QP; for the weighted QP
            measured only when asked (``measure_disturbance``), NaN otherwise.
        violation: how far the raw output was outside the step bounds at worst, rad/s (NaN if
            there was none).
        clipped: the output exceeded a bound by more than ``bound_tolerance`` and was clipped.
        relaxed: how many inequality rows were relaxed to be feasible.
        damping: the first level's :math:`\lambda`.
        sigma_min: the first level's smallest singular value.
        iterations: the solvers' iterations over the stages.
    """

    dq: FloatArray
    q: FloatArray
    solved: bool
    status: str
    disturbance: FloatArray
    violation: float
    clipped: bool
    relaxed: int
    damping: float
    sigma_min: float
    iterations: int


class _StackQP:
    """What both stack QPs share: inputs, bounds, the stage solvers, the safe command."""

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None,
        solver: str,
        settings: Mapping[str, Any] | None,
        regularisation: float,
        bound_tolerance: float,
    ) -> None:
        if solver not in STAGE_SOLVERS:
            raise InputError(
                f"unknown QP solver {solver!r}; the available ones are {list(STAGE_SOLVERS)}"
            )
        for value, name in (
            (regularisation, "regularisation"),
            (bound_tolerance, "bound_tolerance"),
        ):
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and 0 <= value < math.inf
            ):
                raise InputError(f"{name} must be a finite number >= 0; got {value!r}")
        self.limits = limits
        self.damping = Damping() if damping is None else damping
        self.solver = solver
        self.settings = dict(settings or {})
        self.regularisation = float(regularisation)
        self.bound_tolerance = float(bound_tolerance)
        self.nq = len(limits.lower)
        self.rate = ResolvedRate(limits, self.damping)
        self.solver_failures = 0
        """Steps whose solve failed (the safe command was sent instead)."""
        self.clipped_steps = 0
        """Steps whose solved output exceeded a bound by more than ``bound_tolerance``."""
        self._limits = limits_array(limits)
        self._solvers: dict[tuple[int, int], StageSolver] = {}
        self._packing = StackPacking(self.nq)
        self._p = np.empty((self.nq, self.nq))
        self._f = np.empty(self.nq)
        self._rows: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._no_rows = np.zeros((0, self.nq))
        self._no_bound = np.zeros(0)

    def _stage_rows(self, m: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Buffers for up to ``m`` rows of a stage's ``A`` and their bounds."""
        found = self._rows.get(m)
        if found is None:
            found = (np.empty((m, self.nq)), np.empty(m), np.empty(m))
            self._rows[m] = found
        return found

    def _stage_solver(self, stage: int, m: int) -> StageSolver:
        key = (stage, m)
        found = self._solvers.get(key)
        if found is None:
            found = stage_solver(self.solver, self.nq, m, settings=self.settings)
            self._solvers[key] = found
        return found

    def _prepare(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None,
    ) -> tuple[
        FloatArray, float, FloatArray, FloatArray, FloatArray, FloatArray, int, float, float
    ]:
        """``(q, dt, lower, upper, C, d relaxed, relaxed count, σ_min, λ²)``."""
        n = self.nq
        check_stack(levels, n)
        qs = float_array(q, (n,), "q")
        dt = time_step(dt)
        if not np.isfinite(qs).all():
            raise InputError(f"q must be finite; got {qs!r}")
        lower = np.empty(n)
        upper = np.empty(n)
        step_bounds_kernel(self._limits, qs, dt, lower, upper)
        if inequalities is None:
            c, bound = self._no_rows, self._no_bound
        else:
            if inequalities.matrix.shape[1] != n:
                raise InputError(
                    f"inequalities have {inequalities.matrix.shape[1]} columns; the controller "
                    f"has {n} joints"
                )
            c, bound = inequalities.matrix, inequalities.bound
        d = np.empty(c.shape[0])
        sigma_min, relaxed = prepare(levels[0].matrix, c, bound, lower, upper, d)
        lam2 = self.damping.squared(sigma_min)
        return qs, dt, lower, upper, c, d, relaxed, sigma_min, lam2

    def _solve(
        self,
        stage: int,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        rows: FloatArray,
        rows_lower: FloatArray,
        rows_upper: FloatArray,
    ) -> tuple[FloatArray | None, str, int]:
        solver = self._stage_solver(stage, rows.shape[0])
        answer = solver.solve(p, q, lower, upper, rows, rows_lower, rows_upper)
        return answer.x, answer.status, answer.iterations

    def _result(
        self,
        x: FloatArray | None,
        status: str,
        levels: Sequence[TaskLevel],
        qs: FloatArray,
        dt: float,
        lower: FloatArray,
        upper: FloatArray,
        disturbance: FloatArray,
        relaxed: int,
        sigma_min: float,
        lam2: float,
        iterations: int,
    ) -> QPStackStep:
        n = self.nq
        if x is not None:
            out = np.empty(2 * n)
            violation = finish(x, lower, upper, qs, self._limits, dt, out)
            if violation == violation:  # not NaN: finite
                clipped = violation > self.bound_tolerance
                self.clipped_steps += clipped
                return QPStackStep(
                    out[:n], out[n:], True, status, disturbance, violation, clipped, relaxed,
                    math.sqrt(lam2), sigma_min, iterations,
                )  # fmt: skip
            status = f"{status} (not finite)"
        self.solver_failures += 1
        first = levels[0]
        if first.rows == 3:
            safe = self.rate.step(first.matrix, first.target, qs, dt)
            dq, command, lam = safe.dq, safe.q, safe.damping
        else:
            out = np.empty(2 * n)
            finish(np.zeros(n), lower, upper, qs, self._limits, dt, out)
            dq, command, lam = out[:n], out[n:], math.sqrt(lam2)
        return QPStackStep(
            dq, command, False, status, np.full(len(levels), math.nan), math.nan, False,
            relaxed, lam, sigma_min, iterations,
        )  # fmt: skip


class StrictStackQP(_StackQP):
    r"""A task stack as one QP per level, lexicographically, within the joint limits and the
    given inequalities. The maths are in this module's docstring.

    Args:
        limits: the joints' limits.
        damping: the first level's damping law; ``None`` takes :class:`Damping`'s defaults.
        solver: a name in :data:`~ivr_pin.control.stage_solvers.STAGE_SOLVERS`.
        settings: the solver's settings (``stage_solver``'s ``settings``).
        regularisation: :math:`\rho`.
        bound_tolerance: rad/s, see the module docstring.
        rank_tolerance: relative size below which the levels above lose a direction.

    Raises:
        InputError: an unknown solver (the message lists them) or a bad number.
    """

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None = None,
        *,
        solver: str = DEFAULT_SOLVER,
        settings: Mapping[str, Any] | None = None,
        regularisation: float = REGULARISATION,
        bound_tolerance: float = BOUND_TOLERANCE,
        rank_tolerance: float = RANK_TOLERANCE,
    ) -> None:
        super().__init__(limits, damping, solver, settings, regularisation, bound_tolerance)
        if isinstance(rank_tolerance, bool) or not (
            isinstance(rank_tolerance, int | float) and 0 <= rank_tolerance < 1
        ):
            raise InputError(f"rank_tolerance must be a number in [0, 1); got {rank_tolerance!r}")
        self.rank_tolerance = float(rank_tolerance)

    def step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None = None,
    ) -> QPStackStep:
        """One step.

        Args:
            levels: the stack, highest priority first.
            q: ``(n,)`` rad, the joints now.
            dt: the step, s (> 0).
            inequalities: hard constraints :math:`C\\dot q \\le d` at every level; ``None``: none.

        Raises:
            InputError: a wrong shape or type, a NaN or an infinity, a bad ``dt``. (A solver
                failure does not raise: see the module docstring.)
        """
        n = self.nq
        qs, dt, lower, upper, c, d, relaxed, sigma_min, lam2 = self._prepare(
            levels, q, dt, inequalities
        )
        rows, targets, ends, dampings = self._packing.pack(levels)
        k = c.shape[0]
        p, f = self._p, self._f
        a, a_lower, a_upper = self._stage_rows(n + k)
        count = len(levels)
        answers = np.zeros((count, n))  # each stage's answer; row k is x_k
        x = np.zeros(n)
        iterations = 0
        status = "solved"
        for level in range(count):
            mu2 = lam2 if level == 0 else float(dampings[level]) ** 2
            rank = strict_stage(
                rows, targets, ends, level, mu2 + self.regularisation, self.rank_tolerance, x,
                c, d, p, f, a, a_lower, a_upper,
            )  # fmt: skip
            if rank != SKIP:
                m = rank + k
                found, status, used = self._solve(
                    level, p, f, lower, upper, a[:m], a_lower[:m], a_upper[:m]
                )
                iterations += used
                if found is None:
                    return self._result(
                        None, f"level {level + 1}: {status}", levels, qs, dt, lower, upper,
                        self._no_bound, relaxed, sigma_min, lam2, iterations,
                    )  # fmt: skip
                # within the bounds, so that the next stage's equalities are feasible with them
                x = answers[level]
                clip_into(found, lower, upper, x)
            else:
                answers[level] = x
                x = answers[level]
        spread = np.empty(count)
        disturbance(rows, ends, answers, x, spread)
        return self._result(
            x, status, levels, qs, dt, lower, upper, spread, relaxed, sigma_min, lam2,
            iterations,
        )  # fmt: skip


class WeightedStackQP(_StackQP):
    r"""A task stack as one weighted QP within the joint limits and the given inequalities.
    The maths are in this module's docstring.

    Args:
        limits: the joints' limits.
        damping: the first level's damping law; ``None`` takes :class:`Damping`'s defaults.
        weights: :math:`w_k > 0`, one per level at least (s²/unit²), highest first.
        solver, settings, regularisation, bound_tolerance: as for :class:`StrictStackQP`.
        measure_disturbance: also solve the stack cut after each level, to report
            ``disturbance`` (costs one more solve per level).

    Raises:
        InputError: an unknown solver, a bad weight or number.
    """

    def __init__(
        self,
        limits: JointLimits,
        damping: Damping | None = None,
        *,
        weights: Sequence[float] = DEFAULT_WEIGHTS,
        solver: str = DEFAULT_SOLVER,
        settings: Mapping[str, Any] | None = None,
        regularisation: float = REGULARISATION,
        bound_tolerance: float = BOUND_TOLERANCE,
        measure_disturbance: bool = False,
    ) -> None:
        super().__init__(limits, damping, solver, settings, regularisation, bound_tolerance)
        values = tuple(weights)
        if not values or any(
            isinstance(w, bool) or not (isinstance(w, int | float) and 0 < w < math.inf)
            for w in values
        ):
            raise InputError(f"weights must be finite numbers > 0, one per level; got {weights!r}")
        self.weights = tuple(float(w) for w in values)
        self._weights = np.array(self.weights)
        self.measure_disturbance = bool(measure_disturbance)

    def step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None = None,
    ) -> QPStackStep:
        """One step; arguments and errors as for :meth:`StrictStackQP.step`; also InputError
        for a stack longer than ``weights``."""
        if len(levels) > len(self.weights):
            raise InputError(
                f"a stack of {len(levels)} levels needs as many weights; got {self.weights}"
            )
        qs, dt, lower, upper, c, d, relaxed, sigma_min, lam2 = self._prepare(
            levels, q, dt, inequalities
        )
        x, status, iterations = self._weighted(levels, lam2, lower, upper, c, d, 0)
        if x is None:
            return self._result(
                None, status, levels, qs, dt, lower, upper, np.empty(0), relaxed, sigma_min,
                lam2, iterations,
            )  # fmt: skip
        disturbance = np.full(len(levels), math.nan)
        if self.measure_disturbance:
            disturbance[-1] = 0.0
            for k in range(len(levels) - 1):
                cut, _, used = self._weighted(levels[: k + 1], lam2, lower, upper, c, d, k + 1)
                iterations += used
                if cut is not None:
                    disturbance[k] = float(np.linalg.norm(levels[k].matrix @ (x - cut)))
        return self._result(
            x, status, levels, qs, dt, lower, upper, disturbance, relaxed, sigma_min, lam2,
            iterations,
        )  # fmt: skip

    def _weighted(
        self,
        levels: Sequence[TaskLevel],
        lam2: float,
        lower: FloatArray,
        upper: FloatArray,
        c: FloatArray,
        d: FloatArray,
        stage: int,
    ) -> tuple[FloatArray | None, str, int]:
        rows, targets, ends, _ = self._packing.pack(levels)
        weighted_problem(
            rows, targets, ends, self._weights, len(levels),
            self.weights[0] * lam2 + self.regularisation, self._p, self._f,
        )  # fmt: skip
        k = c.shape[0]
        a, a_lower, a_upper = self._stage_rows(k)
        a[:] = c
        a_lower[:] = -np.inf
        a_upper[:] = d
        return self._solve(stage, self._p, self._f, lower, upper, a, a_lower, a_upper)
