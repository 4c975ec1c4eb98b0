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
tolerance otherwise (1e-10 for the persistent OSQP problem), so the primary is kept to that
tolerance, in m/s.

**Solvers.** The default, ``solver="osqp-persistent"`` (:data:`PERSISTENT_OSQP`), answers each
stage by a primal active-set method first and by OSQP only where that fails
(:mod:`ivr_pin.control.qp_stages`):

- The active-set method (:func:`~ivr_pin.control.qp_kernels.polish`, compiled) solves a stage
  exactly from a start, the free joints in closed form from an SVD, and checks the KKT
  conditions at its answer, which for these convex QPs make it the optimum; it reports when they
  do not hold. Each stage starts it from the previous tick's answer of that stage, whose held
  joints are the previous tick's active set (stage 2 starts from :math:`\dot q_1^*`, which is
  feasible). When it ends in the optimum, that is the stage's answer and OSQP does not run:
  status ``"solved, active set"`` (:data:`WARM_STATUS`) if no stage needed OSQP, and no ADMM
  iterations. The bounds are then held exactly, since every point the method visits is within
  them.
- OSQP solves the stage when there is no previous answer (the first tick, or the tick after a
  failure) or the active-set method's check fails. Its problem is persistent
  (:class:`~ivr_pin.control.osqp_problem.PersistentOSQP`: set up once with its sparsity pattern
  fixed, updated in place each tick) and warm-started from the previous answer (stage 2: from
  its own last solution). OSQP's
  tolerances bound the residuals, not the error of the solution: where the cost is
  ill-conditioned (the tiny :math:`\rho` in the null space of :math:`J`, or a small
  :math:`w_2/w_1`) its answer can be far from the optimum with every residual within tolerance,
  and a cold start far from the last tick may not converge. So the weighted QP's and stage 1's
  OSQP answer is *polished*: the active-set method is started from it, and the point it ends
  in is the optimum itself, used even if OSQP had not converged (status ``"..., polished"``);
  when the check fails again, OSQP's answer is used if it is ``solved``. (Stage 2 has already
  run the active-set method from :math:`\dot q_1^*`; its OSQP answer is used as it is, if
  ``solved``.)
- In a degenerate stage 2 (the free joints' columns spanning fewer than the task's rows) the
  multipliers are not unique; along one missing direction the check takes the multipliers that
  give the held joints their right signs, if any do
  (:func:`~ivr_pin.control.qp_kernels._shift_multipliers_py`); with two or more missing
  directions it fails, and OSQP solves.

The answer is the same optimum, to rounding, whichever of the two gave it.
``polish_solution=False`` turns the active-set method off altogether: OSQP answers every stage
of every tick, its answer used as it is. Keep :math:`\rho \ll w_2`: the weighted QP's
secondary target is :math:`w_2/(w_2 + \rho)\,\dot q_0`.

Any name in ``qpsolvers.available_solvers`` instead solves the same QPs through
``qpsolvers.solve_qp``, the problem rebuilt each tick, without the active-set method
(:mod:`ivr_pin.control.qp_by_name`; tolerances tightened where the solver has them,
``solver_options`` adds or overrides settings): the path for comparing solvers.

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
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import qpsolvers

from ivr_pin.control import qp_by_name
from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import float_array, refuse_unusable, time_step
from ivr_pin.control.limit_kernels import finish
from ivr_pin.control.limits import JointLimits, limits_array
from ivr_pin.control.osqp_problem import OSQPResult, OSQPSettings, PersistentOSQP
from ivr_pin.control.qp_kernels import hierarchy_qp, primary_qp
from ivr_pin.control.qp_stages import (
    box_problem,
    equality_problem,
    exact_optimum,
    from_previous_answer,
    polished,
)
from ivr_pin.control.resolved_rate import ResolvedRate
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

PERSISTENT_OSQP = "osqp-persistent"
"""The default solver name: each stage by the active-set method from the previous tick's answer,
a persistent OSQP problem where that fails (see the module docstring)."""

BOUND_TOLERANCE = 1e-9
"""rad/s: a solver's output may exceed a bound by this much as rounding (clipped silently)."""

WARM_STATUS = "solved, active set"
"""The status of a default-path step whose every stage the active-set method answered alone."""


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
        solved: every stage found its answer (the active-set method's optimum, or a solver's
            reported success); if not, ``dq`` is the safe command.
        status: :data:`WARM_STATUS` when the active-set method answered every stage alone;
            otherwise the status text of the last stage a solver ran on (OSQP's ``"solved"``,
            ``"maximum iterations reached, polished"``, ...; qpsolvers' ``"solved"`` or why it
            gave no solution), prefixed ``"stage 1: "`` when the strict hierarchy's first stage
            failed.
        violation: how far the raw solver output was outside the bounds at worst, rad/s (0 when
            inside; NaN when it was not finite or there was none).
        clipped: the output exceeded a bound by more than ``bound_tolerance`` and was clipped.
        damping: :math:`\lambda`, m/rad (0 away from singularities).
        sigma_min: the smallest singular value of :math:`J`, m/rad.
        iterations: OSQP's ADMM iterations over the stages it solved on the default path (0
            when the active-set method answered every stage, and for qpsolvers' solvers).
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
        self.solver_options: dict[str, Any] = qp_by_name.solver_options(solver, solver_options)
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
        self._upper_rows, self._upper_cols = qp_by_name.upper_triangle_order(n)
        self._persistent = solver == PERSISTENT_OSQP
        self.polish = bool(polish_solution)
        self._zeros = np.zeros(n)

    def _polished(
        self,
        result: OSQPResult,
        j: FloatArray,
        v: FloatArray,
        mu: float,
        c: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> tuple[FloatArray | None, str]:
        """OSQP's answer and status, polished by the active-set method unless that is off."""
        if self.polish:
            return polished(result, j, v, mu, c, lower, upper)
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
        """The stage's optimum by the active-set method from the previous tick's answer, or
        ``None`` (no previous answer, the method off, or its check failed: OSQP solves)."""
        if not self.polish:
            return None
        return from_previous_answer(problem, j, v, mu, c, lower, upper)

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
        return qp_by_name.symmetric(packed, self._upper_rows, self._upper_cols, self.nq)

    def _solve_by_name(
        self,
        p: FloatArray,
        q: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray | None = None,
        b: FloatArray | None = None,
    ) -> tuple[FloatArray | None, str]:
        """``qpsolvers.solve_qp`` with this controller's solver and options; never raises."""
        return qp_by_name.solve(self.solver, self.solver_options, p, q, lower, upper, a, b)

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
        solver: :data:`PERSISTENT_OSQP` (the active-set method, OSQP where it fails) or a name
            in ``qpsolvers.available_solvers`` (module docstring).
        osqp_settings: the persistent OSQP problem's settings (the default solver).
        solver_options: extra keyword arguments for ``qpsolvers.solve_qp``.
        bound_tolerance: rad/s, see the module docstring.
        polish_solution: run the active-set method on the default path, from the previous
            tick's answer and on OSQP's; ``False``: OSQP alone answers every stage.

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
            self._problem = box_problem(n, self.osqp_settings)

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
            x, status = self._polished(result, j, v, mu, c, lower, upper)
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
            self._stage1 = box_problem(n, self.osqp_settings)
            self._stage2 = equality_problem(n, 3, self.osqp_settings)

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
                warm, status = self._polished(first, j, v, mu, self._zeros, lower, upper)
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
            x = exact_optimum(j, l2[n:], 0.0, dq0, lower, upper, x1) if self.polish else None
            if x is None:
                second = stage2.solve(q2, l2, u2, Ax=ax)
                iterations += second.iterations
                x, status = (second.x if second.solved else None), second.status
            return self._result(x, status, lower, upper, j, v, qs, dt, scalars, iterations)
        b = l2[n:]
        found, status = self._solve_by_name(np.eye(n), q2, lower, upper, a=j, b=b)
        return self._result(found, status, lower, upper, j, v, qs, dt, scalars, 0)
