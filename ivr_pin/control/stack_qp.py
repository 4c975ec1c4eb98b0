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
           \quad\text{s.t.}\quad A_i\dot q = A_i\dot q_{k-1}\ (i < k),\;
           \dot q_{lo} \le \dot q \le \dot q_{hi},\; C\dot q \le d ,

with :math:`\dot q_0 = 0`, :math:`\mu_1^2 = \lambda^2(\sigma_{min}(A_1))` the
:class:`~ivr_pin.control.damping.Damping` law (0 away from singularities), :math:`\mu_k` the
level's own damping for :math:`k > 1`, and :math:`\rho` a tiny regularisation that keeps each
stage strictly convex. The image :math:`A_i\dot q_i` of each stage's optimum is unique (the cost
is strictly convex in it), and every later stage keeps it.

The first stage is a QP in :math:`\dot q` with the step interval as bounds. A later stage is
solved in the null space of the levels above: :math:`\dot q = \dot q_{k-1} + Zz`, :math:`Z` an
orthonormal basis of the null space of :math:`A_1 \dots A_{k-1}` stacked (from their SVD, each
level's block scaled to unit size; singular values below ``rank_tolerance`` × the largest count
as zero), so the levels above are kept by construction, to rounding, not to a solver's
tolerance, and the QP in :math:`z` has only inequalities: the step interval and :math:`C\dot q
\le d` as rows in :math:`z`. (Kept instead as equalities in :math:`\dot q`, the levels above and
the active bounds are often linearly dependent, a degenerate vertex where daqp declared one
random stage in sixteen infeasible.) :math:`z = 0` is feasible, so each stage is feasible; a
level with no freedom left or only zero rows is skipped, :math:`\dot q_k = \dot q_{k-1}`.
Where no bound and no inequality is active this is the projector stack's step
(:class:`~ivr_pin.control.stack_projector.StackProjector`), to :math:`O(\rho)`.

*The lower levels' band* (``lower_level_limits``): the levels below the first keep to limits of
their own, narrower than the joints' (the margin band of
:class:`~ivr_pin.control.joint_margin_task.JointMarginTask`), wherever the levels above left the
joint inside them; where the levels above took it into the band, a lower level may not take it
further. So a lower level (the clearance, swinging the elbow out of the box's way) never drives
joint 2 into the gimbal lock or a joint into its stop, while the end effector may.

**Weighted** (:class:`WeightedStackQP`): one QP,

.. math::  \min_{\dot q}\; \sum_k w_k\lVert A_k\dot q - b_k\rVert^2
           + \Bigl(w_1\lambda^2 + \sum_{k > 1,\, A_k \ne 0} w_k \max(\mu_k, \mu_0)^2
           + \rho\Bigr) \lVert\dot q\rVert^2
           \quad\text{s.t. the same bounds and inequalities},

with :math:`w_1 \gg w_2 \gg \dots` (``weights``). Each level below the first is damped with its
own weight, by its own μ_k but at least μ₀ (``lower_level_damping``, 0.5), and only while it
asks for something (a level of zero rows, a margin no joint is inside, damps nothing). The one
solve has no band to keep its lower levels out of the joints' margins, and near a singularity
of the levels above their rows are met by fast internal motion: on gimbal-lock, undamped, the
margin on q₂ asked joints 1 and 3 for 1.1 rad/s of counter-rotation, stopped at once, and
joint 1's acceleration limit carried it 0.11 rad past the command, unseen by the cameras at the
lock (0.26 m off). The price is a gentler clearance than the strict QP's. Every level costs the
ones above it a little, of order :math:`w_{k+1}/w_k`; as those ratios go to 0 the answer tends
to the strict one where the levels are undamped (with ``lower_level_damping=0``; a damped
level's :math:`w_k\mu_k^2` weighs on the levels below it as :math:`w_k \mu_k^2 / w_{k+1}`).

**Feasibility of the inequalities.** A row of :math:`C\dot q \le d` that no velocity in the step
interval meets (an estimate already inside the damper's margin) is relaxed to the least value
the interval allows, :math:`d_i \leftarrow \max(d_i, \min_{\dot q} C_i\dot q)`: the arm moves
away as fast as its limits let it instead of the QP failing. Rows that each hold alone may
still not hold together (several geometries of an arm already inside the box, each asked to
back out); when the first stage then fails, each row is raised to at least
:math:`C_i\dot q_0`, "no closer" than the slowest velocity :math:`\dot q_0` of the step
interval (zero clipped into it: zero itself unless an acceleration window excludes it), which
then meets them all, and the stage solved again. The step counts the relaxed rows.

**Solvers** (:mod:`ivr_pin.control.stage_solvers`): ``"daqp"`` (the default: a persistent
daqp model, an exact active-set method), ``"osqp"`` (a persistent OSQP problem) or any
qpsolvers name. One solver per stage shape, set up the first time that shape is met and
updated in place after.

**Failures** never raise. A later stage that does not solve is tried once more with its pull
towards :math:`\dot q_{k-1}` raised to 1e-6 of the level's size (what fails there is an
ill-conditioned cost: an undamped level of low rank, regularised by :math:`\rho` alone; counted
in ``retried_stages``); if it fails again, the levels above it are sent, flagged
``solved=False`` and counted in ``solver_failures`` and ``partial_steps``. A first stage that
does not solve (or a weighted QP) sends the *safe command*: for a 3-row first level
:class:`~ivr_pin.control.resolved_rate.ResolvedRate`'s damped least-squares step within the
limits, otherwise no motion; flagged ``solved=False`` and counted in ``solver_failures``. A
solved output is clipped into the step interval (an excess up to ``bound_tolerance`` is
rounding; more is flagged ``clipped`` and counted).
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.daqp_native import DaqpSlots, status_text
from ivr_pin.control.inputs import float_array, time_step
from ivr_pin.control.limit_kernels import finish, step_bounds_kernel
from ivr_pin.control.limits import JointLimits, limits_array, window_from
from ivr_pin.control.resolved_rate import ResolvedRate
from ivr_pin.control.stack_packing import StackPacking
from ivr_pin.control.stack_qp_kernels import (
    SKIP,
    clip_into,
    disturbance,
    first_stage,
    null_basis,
    prepare,
    reduced_stage,
    relax_jointly,
    step_along,
    weighted_problem,
)
from ivr_pin.control.stage_solvers import (
    DAQP_SETTINGS,
    FEASIBILITY_TOLERANCE,
    STAGE_SOLVERS,
    StageSolver,
    stage_solver,
)
from ivr_pin.control.strict_tick import FIRST_FAILED, PARTIAL, REFUSED, slot_count, strict_tick
from ivr_pin.control.task_level import LinearInequalities, TaskLevel, check_stack
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

DEFAULT_SOLVER = "daqp"
"""The stages' solver unless another is named."""
DEFAULT_WEIGHTS = (1.0, 1e-4, 1e-7)
"""The weighted QP's :math:`w_k` for a stack of up to three levels."""
LOWER_LEVEL_DAMPING = 0.5
"""The weighted QP's least damping μ of each level below the first (rad/rad; see
:class:`WeightedStackQP`)."""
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
        solved: every stage solved; if not, ``dq`` is the answer of the levels above the one
            that failed, or the safe command when the first did (module docstring).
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


_ReducedBuffers = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray
]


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
        lower_level_limits: JointLimits | None = None,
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
        # writable copies: the acceleration window's centre is this controller's last velocity
        self._limits = limits_array(limits).copy()
        self.lower_level_limits = lower_level_limits
        self._band = None if lower_level_limits is None else limits_array(lower_level_limits).copy()
        self._solvers: dict[tuple[int, int, int], StageSolver] = {}
        self._packing = StackPacking(self.nq)
        self._p = np.empty((self.nq, self.nq))
        self._f = np.empty(self.nq)
        self._rows: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._no_rows = np.zeros((0, self.nq))
        self._no_bound = np.zeros(0)
        self._basis = np.empty((self.nq, self.nq))
        self._free: dict[tuple[int, int], _ReducedBuffers] = {}
        self.partial_steps = 0
        """Steps whose lower level failed: the levels above it were sent (also counted in
        ``solver_failures``)."""
        self.retried_stages = 0
        """Lower stages solved on the second try, with a stronger pull towards the level above."""

    def reset(self) -> None:
        """The arm at rest: the acceleration window centred on zero velocity."""
        self._recentre(np.zeros(self.nq))

    def _recentre(self, dq: FloatArray) -> None:
        """Centre the acceleration window on ``dq``, the velocity just commanded."""
        if self.limits.acceleration is None:
            return
        window_from(self._limits, dq)
        if self._band is not None:
            window_from(self._band, dq)

    def _reduced(self, free: int, m: int) -> _ReducedBuffers:
        """Buffers of a reduced stage with ``free`` variables and ``m`` rows: ``P``, ``f``,
        ``A``, its bounds, and the variables' (infinite) bounds."""
        key = (free, m)
        found = self._free.get(key)
        if found is None:
            found = (
                np.empty((free, free)), np.empty(free), np.empty((m, free)), np.empty(m),
                np.empty(m), np.full(free, -np.inf), np.full(free, np.inf),
            )  # fmt: skip
            self._free[key] = found
        return found

    def _stage_rows(self, m: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Buffers for up to ``m`` rows of a stage's ``A`` and their bounds."""
        found = self._rows.get(m)
        if found is None:
            found = (np.empty((m, self.nq)), np.empty(m), np.empty(m))
            self._rows[m] = found
        return found

    def _stage_solver(self, stage: int, n: int, m: int) -> StageSolver:
        key = (stage, n, m)
        found = self._solvers.get(key)
        if found is None:
            found = stage_solver(self.solver, n, m, settings=self.settings)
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
        solver = self._stage_solver(stage, p.shape[0], rows.shape[0])
        try:
            answer = solver.solve(p, q, lower, upper, rows, rows_lower, rows_upper)
        except InputError as error:
            # the stack's own data were checked: what is left is a level too large to square
            raise InputError(
                f"the stack's level {stage + 1} makes a QP that cannot be solved ({error}): are "
                "its rows or targets beyond 1e150 (their squares overflow)?"
            ) from None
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
        solved: bool = True,
    ) -> QPStackStep:
        """The step of the answer ``x`` (``solved=False``: the levels above a lower level that
        failed), or the safe command where there is none or it is not finite."""
        n = self.nq
        if x is not None:
            out = np.empty(2 * n)
            violation = finish(x, lower, upper, qs, self._limits, dt, out)
            if violation == violation:  # not NaN: finite
                clipped = solved and violation > self.bound_tolerance
                self.clipped_steps += clipped
                return QPStackStep(
                    out[:n], out[n:], solved, status, disturbance, violation, clipped, relaxed,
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

    def _band_bounds(
        self, qs: FloatArray, dt: float, lower: FloatArray, upper: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The step interval of the lower levels' limits (the step's own without them)."""
        if self._band is None:
            return lower, upper
        band_lower = np.empty(self.nq)
        band_upper = np.empty(self.nq)
        step_bounds_kernel(self._band, qs, dt, band_lower, band_upper)
        return band_lower, band_upper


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
        lower_level_limits: limits the levels below the first keep to where the levels above
            them kept to them (the joints' margin band: :meth:`JointMarginTask.band
            <ivr_pin.control.joint_margin_task.JointMarginTask.band>`); ``None``: ``limits``.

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
        lower_level_limits: JointLimits | None = None,
    ) -> None:
        super().__init__(
            limits, damping, solver, settings, regularisation, bound_tolerance, lower_level_limits
        )
        if isinstance(rank_tolerance, bool) or not (
            isinstance(rank_tolerance, int | float) and 0 <= rank_tolerance < 1
        ):
            raise InputError(f"rank_tolerance must be a number in [0, 1); got {rank_tolerance!r}")
        self.rank_tolerance = float(rank_tolerance)
        self._slots: dict[tuple[int, int], DaqpSlots] = {}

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
        if self.solver == "daqp":
            result = self._compiled_step(levels, q, dt, inequalities)
        else:
            result = self._staged_step(levels, q, dt, inequalities)
        self._recentre(result.dq)
        return result

    def _compiled_step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None,
    ) -> QPStackStep:
        """:meth:`step` with daqp: the stages built and solved in one compiled call
        (:func:`~ivr_pin.control.strict_tick.strict_tick`); a stage whose data it refuses is
        left to :meth:`_staged_step`, which says why."""
        n = self.nq
        qs, dt, lower, upper, c, d, relaxed, sigma_min, lam2 = self._prepare(
            levels, q, dt, inequalities
        )
        rows, targets, ends, dampings = self._packing.pack(levels)
        count = len(levels)
        k = c.shape[0]
        slots = self._slots.get((count, k))
        if slots is None:
            slots = DaqpSlots(slot_count(count, n), n, n + k, {**DAQP_SETTINGS, **self.settings})
            self._slots[(count, k)] = slots
        band_lower, band_upper = self._band_bounds(qs, dt, lower, upper)
        answers = np.empty((count, n))
        spread = np.empty(count)
        outcome, level, code, flag, iterations, raised, retried, worst = strict_tick(
            slots.handles, slots.data, slots.senses, rows, targets, ends, dampings, c, d,
            lower, upper, band_lower, band_upper, lam2 + self.regularisation,
            self.regularisation, self.rank_tolerance, FEASIBILITY_TOLERANCE, answers, spread,
        )  # fmt: skip
        if outcome == REFUSED:
            return self._staged_step(levels, q, dt, inequalities)
        relaxed += raised
        self.retried_stages += retried
        status = "solved" if flag == 0 else status_text(code, flag, worst)
        if outcome == FIRST_FAILED:
            return self._result(
                None, f"level 1: {status}", levels, qs, dt, lower, upper, self._no_bound,
                relaxed, sigma_min, lam2, iterations,
            )  # fmt: skip
        if outcome == PARTIAL:
            self.solver_failures += 1
            self.partial_steps += 1
            return self._result(
                answers[-1], f"level {level + 1}: {status}", levels, qs, dt, lower, upper,
                spread, relaxed, sigma_min, lam2, iterations, solved=False,
            )  # fmt: skip
        return self._result(
            answers[-1], status, levels, qs, dt, lower, upper, spread, relaxed, sigma_min,
            lam2, iterations,
        )  # fmt: skip

    def _staged_step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None,
    ) -> QPStackStep:
        """:meth:`step` stage by stage, each stage by the solver's :class:`StageSolver`."""
        n = self.nq
        qs, dt, lower, upper, c, d, relaxed, sigma_min, lam2 = self._prepare(
            levels, q, dt, inequalities
        )
        rows, targets, ends, dampings = self._packing.pack(levels)
        k = c.shape[0]
        p, f = self._p, self._f
        a, a_lower, a_upper = self._stage_rows(n + k)
        count = len(levels)
        basis = self._basis
        answers = np.zeros((count, n))  # each stage's answer; row k is x_k
        x = np.zeros(n)
        iterations = 0
        status = "solved"
        band_lower, band_upper = self._band_bounds(qs, dt, lower, upper)
        for level in range(count):
            if level == 0:
                if not first_stage(
                    rows, targets, ends, lam2 + self.regularisation, c, d, p, f, a, a_lower,
                    a_upper,
                ):  # fmt: skip
                    answers[0] = x
                    x = answers[0]
                    continue
                found, status, used = self._solve(0, p, f, lower, upper, a[:k], a_lower[:k],
                                                  a_upper[:k])  # fmt: skip
                iterations += used
                if found is None and k:
                    # the inequalities may not hold together (a damper's rows with the arm
                    # already inside the box): each relaxed to "no closer" than the slowest
                    # velocity of the step interval takes it (which then meets them all)
                    relaxed += relax_jointly(c, lower, upper, d, a_upper[:k])
                    found, status, used = self._solve(
                        0, p, f, lower, upper, a[:k], a_lower[:k], a_upper[:k]
                    )
                    iterations += used
                if found is None:
                    return self._result(
                        None, f"level 1: {status}", levels, qs, dt, lower, upper,
                        self._no_bound, relaxed, sigma_min, lam2, iterations,
                    )  # fmt: skip
                x = answers[0]
                clip_into(found, lower, upper, x)
                continue
            free = null_basis(rows, ends, level, self.rank_tolerance, basis)
            if free == SKIP:
                answers[level] = x
                x = answers[level]
                continue
            mu2 = float(dampings[level]) ** 2
            weight = mu2 + self.regularisation
            pz, fz, az, az_lower, az_upper, unbounded_lower, unbounded_upper = self._reduced(
                free, n + k
            )
            reduced_stage(
                rows, targets, ends, level, weight, x, c, d, lower, upper, band_lower,
                band_upper, basis, pz, fz, az, az_lower, az_upper,
            )  # fmt: skip
            found, status, used = self._solve(
                level, pz, fz, unbounded_lower, unbounded_upper, az, az_lower, az_upper
            )
            iterations += used
            if found is None:
                # z = 0 is feasible by construction: what fails is an ill-conditioned cost (an
                # undamped level's AᵀA of low rank, regularised by ρ alone); once more with the
                # pull towards x raised to 1e-6 of the level's size
                weight = mu2 + max(
                    self.regularisation, 1e-6 * float(np.sum(levels[level].matrix ** 2))
                )
                reduced_stage(
                    rows, targets, ends, level, weight, x, c, d, lower, upper, band_lower,
                    band_upper, basis, pz, fz, az, az_lower, az_upper,
                )  # fmt: skip
                found, status, used = self._solve(
                    level, pz, fz, unbounded_lower, unbounded_upper, az, az_lower, az_upper
                )
                iterations += used
                self.retried_stages += found is not None
            answers[level] = x
            if found is None:
                # the levels above stand: a lower level's failure costs only that level
                self.solver_failures += 1
                self.partial_steps += 1
                for rest in range(level + 1, count):
                    answers[rest] = x
                spread = np.empty(count)
                disturbance(rows, ends, answers, x, spread)
                return self._result(
                    x, f"level {level + 1}: {status}", levels, qs, dt, lower, upper, spread,
                    relaxed, sigma_min, lam2, iterations, solved=False,
                )  # fmt: skip
            x = answers[level]
            step_along(basis, found, x)
            clip_into(x.copy(), lower, upper, x)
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
        lower_level_damping: μ₀, the least damping of each level below the first (rad/rad,
            ≥ 0; see the module docstring).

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
        lower_level_damping: float = LOWER_LEVEL_DAMPING,
    ) -> None:
        super().__init__(limits, damping, solver, settings, regularisation, bound_tolerance)
        if not (
            isinstance(lower_level_damping, int | float) and 0 <= lower_level_damping < math.inf
        ):
            raise InputError(
                f"lower_level_damping must be a finite number >= 0; got {lower_level_damping!r}"
            )
        self.lower_level_damping = float(lower_level_damping)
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
        result = self._weighted_step(levels, q, dt, inequalities)
        self._recentre(result.dq)
        return result

    def _weighted_step(
        self,
        levels: Sequence[TaskLevel],
        q: npt.ArrayLike,
        dt: float,
        inequalities: LinearInequalities | None,
    ) -> QPStackStep:
        if len(levels) > len(self.weights):
            raise InputError(
                f"a stack of {len(levels)} levels needs as many weights; got {self.weights}"
            )
        qs, dt, lower, upper, c, d, relaxed, sigma_min, lam2 = self._prepare(
            levels, q, dt, inequalities
        )
        # the cost's damping for the stack cut after each level (see the module docstring)
        damping = [self.weights[0] * lam2 + self.regularisation]
        for weight, level in zip(self.weights[1:], levels[1:], strict=False):
            asks = level.matrix.any()  # a level asking for nothing damps nothing
            term = weight * max(level.damping, self.lower_level_damping) ** 2 if asks else 0.0
            damping.append(damping[-1] + term)
        x, status, iterations, raised = self._weighted(levels, damping[-1], lower, upper, c, d, 0)
        relaxed += raised
        if x is None:
            return self._result(
                None, status, levels, qs, dt, lower, upper, np.empty(0), relaxed, sigma_min,
                lam2, iterations,
            )  # fmt: skip
        disturbance = np.full(len(levels), math.nan)
        if self.measure_disturbance:
            disturbance[-1] = 0.0
            for k in range(len(levels) - 1):
                cut, _, used, _ = self._weighted(
                    levels[: k + 1], damping[k], lower, upper, c, d, k + 1
                )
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
        damping: float,
        lower: FloatArray,
        upper: FloatArray,
        c: FloatArray,
        d: FloatArray,
        stage: int,
    ) -> tuple[FloatArray | None, str, int, int]:
        """The weighted QP of ``levels`` with the cost's ``damping`` (the factor of ‖q̇‖²):
        ``(answer, status, iterations, rows relaxed)``."""
        rows, targets, ends, _ = self._packing.pack(levels)
        weighted_problem(rows, targets, ends, self._weights, len(levels), damping, self._p, self._f)
        k = c.shape[0]
        a, a_lower, a_upper = self._stage_rows(k)
        a[:] = c
        a_lower[:] = -np.inf
        a_upper[:] = d
        x, status, iterations = self._solve(
            stage, self._p, self._f, lower, upper, a, a_lower, a_upper
        )
        raised = 0
        if x is None and k:
            raised = relax_jointly(c, lower, upper, d, a_upper)
        if raised:
            # rows that do not hold together, relaxed to "no closer" (see the module docstring)
            x, status, used = self._solve(
                stage, self._p, self._f, lower, upper, a, a_lower, a_upper
            )
            iterations += used
        return x, status, iterations, raised
