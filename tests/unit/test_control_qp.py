"""The stack QPs: the strict one's hierarchy and each stage's optimality (an exact KKT check
written here), agreement with the projector stack, the weighted QP tending to the strict one,
bounds and inequalities, failures, any solver by name, and any robot (the 7-DOF Panda).

Every random case builds fresh controllers, so that each answer depends on its case alone."""

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import lsq_linear  # type: ignore[import-untyped]
from stack_cases import DT, StackCase, random_case, random_level, random_limits, unlimited

from ivr_pin import ArmModel, InputError
from ivr_pin.control import (
    STAGE_SOLVERS,
    BoxClearanceTask,
    Clearance,
    ClearanceParameters,
    Damping,
    JointLimits,
    JointMarginTask,
    LinearInequalities,
    StackProjector,
    StrictStackQP,
    TaskLevel,
    WeightedStackQP,
    step_bounds,
)
from ivr_pin.control.stack_qp import DEFAULT_WEIGHTS, LOWER_LEVEL_DAMPING, REGULARISATION
from ivr_pin.joint_vectors import FloatArray

HIERARCHY = 1e-9
"""Relative to ‖A_k‖·max(1, ‖q̇‖∞) (measured: 2e-12 at worst over these sets)."""
FEASIBLE = 1e-9
"""rad/s (and the inequalities' units): bounds and inequalities (measured: 1e-12 at worst)."""
STRICT_VS_PROJECTOR = 2e-6
"""rad/s, the strict QP against the projector stack where nothing is active (measured 4e-7)."""
KKT = 1e-8
"""The stationarity residual relative to the cost gradient's size (measured: 3e-11 at worst)."""


def inside(arm: ArmModel, rng: np.random.Generator, margin: float = 0.2) -> FloatArray:
    """A configuration at least ``margin`` of each joint's range away from its limits."""
    span = arm.upper - arm.lower
    return rng.uniform(arm.lower + margin * span, arm.upper - margin * span)


def relaxed_bound(case: StackCase) -> tuple[FloatArray, FloatArray]:
    """``(C, d)`` with each row's ``d`` raised to the least ``C x`` of the step interval, as the
    module docstring says; empty without inequalities."""
    n = case.q.size
    if case.inequalities is None:
        return np.zeros((0, n)), np.zeros(0)
    bounds = step_bounds(case.limits, case.q, DT)
    c = case.inequalities.matrix
    least = np.minimum(c * bounds.lower, c * bounds.upper).sum(axis=1)
    return c, np.maximum(case.inequalities.bound, least)


def kkt_residual(
    hessian: FloatArray,
    gradient: FloatArray,
    x: FloatArray,
    equalities: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    c: FloatArray,
    d: FloatArray,
) -> float:
    r"""How far ``x`` is from the optimum of :math:`\min \tfrac12 x^\top H x + g^\top x` (the
    cost's gradient at ``x`` is ``H x + g``) s.t. the equalities ``equalities (x - x) = 0``,
    ``lower <= x <= upper`` and ``c x <= d``, as the least relative stationarity residual over
    nonnegative multipliers of the active constraints (free ones for the equalities). For a
    convex QP a feasible point with a zero residual is the optimum (the KKT conditions suffice).
    """
    n = x.size
    g = hessian @ x + gradient
    scale = 1.0 + float(np.abs(x).max())
    columns, low = [], []
    for row in equalities:
        columns.append(row)
        low.append(-np.inf)
    identity = np.eye(n)
    for j in range(n):
        if x[j] - lower[j] <= 1e-9 * scale:
            columns.append(-identity[j])
            low.append(0.0)
        if upper[j] - x[j] <= 1e-9 * scale:
            columns.append(identity[j])
            low.append(0.0)
    for row, bound in zip(c, d, strict=True):
        if bound - row @ x <= 1e-9 * scale * max(1.0, float(np.linalg.norm(row))):
            columns.append(row)
            low.append(0.0)
    size = float(np.linalg.norm(g)) + float(np.linalg.norm(hessian)) * scale
    if not columns:
        return float(np.linalg.norm(g)) / size
    m = np.array(columns).T
    fit = lsq_linear(m, -g, bounds=(np.array(low), np.full(len(low), np.inf)), method="bvls")
    return float(np.linalg.norm(m @ fit.x + g)) / size


def strict_step(case: StackCase, levels: list[TaskLevel] | None = None) -> object:
    return StrictStackQP(case.limits).step(
        case.levels if levels is None else levels, case.q, DT, case.inequalities
    )


def check_strict(case: StackCase) -> bool:
    """Feasibility, the hierarchy and each stage's optimality; False if not solved."""
    full = StrictStackQP(case.limits).step(case.levels, case.q, DT, case.inequalities)
    if not full.solved:
        return False
    bounds = step_bounds(case.limits, case.q, DT)
    c, d = relaxed_bound(case)
    assert bounds.violation(full.dq) <= FEASIBLE
    assert full.violation <= FEASIBLE and not full.clipped
    if c.size:
        assert (c @ full.dq - d).max() <= FEASIBLE
    n = case.q.size
    previous = np.zeros(n)
    lam2 = Damping().squared(float(np.linalg.svd(case.levels[0].matrix, compute_uv=False)[-1]))
    for k, level in enumerate(case.levels):
        cut = StrictStackQP(case.limits).step(case.levels[: k + 1], case.q, DT, case.inequalities)
        assert cut.solved
        changed = float(np.linalg.norm(level.matrix @ (full.dq - cut.dq)))
        size = (
            HIERARCHY * float(np.linalg.norm(level.matrix)) * max(1.0, float(np.abs(full.dq).max()))
        )
        assert changed <= size, (k, changed)
        assert full.disturbance[k] <= size, (k, full.disturbance)
        # stage k: min ‖A x − b‖² + (μ² + ρ)‖x − x_{k−1}‖², the levels above held, within bounds
        above = np.concatenate([lv.matrix for lv in case.levels[:k]]) if k else np.zeros((0, n))
        np.testing.assert_allclose(
            above @ cut.dq,
            above @ previous,
            atol=1e-9 * (1 + np.abs(previous).max()) * max(1.0, np.abs(above).max(initial=0)),
        )
        mu2 = lam2 if k == 0 else level.damping**2
        weight = mu2 + REGULARISATION
        hessian = 2.0 * (level.matrix.T @ level.matrix + weight * np.eye(n))
        gradient = -2.0 * (level.matrix.T @ level.target + weight * previous)
        if np.linalg.matrix_rank(above) < n and level.matrix.any():
            residual = kkt_residual(
                hessian, gradient, cut.dq, above, bounds.lower, bounds.upper, c, d
            )
            assert residual <= KKT, (k, residual)
        else:
            np.testing.assert_allclose(cut.dq, previous, atol=1e-12)
        previous = cut.dq
    return True


def test_the_strict_qp_keeps_the_hierarchy_and_each_stage_is_the_optimum() -> None:
    rng = np.random.default_rng(1408)
    solved = active = 0
    for k in range(160):
        case = random_case(rng, inequalities=int(rng.integers(0, 6)) if k % 2 else 0)
        if check_strict(case):
            solved += 1
            dq = strict_step(case).dq  # type: ignore[attr-defined]
            bounds = step_bounds(case.limits, case.q, DT)
            active += bool(((dq - bounds.lower < 1e-9) | (bounds.upper - dq < 1e-9)).any())
    # bounds are active in most cases
    assert solved >= 140 and active >= 80, (solved, active)


def test_every_stage_of_a_feasible_stack_is_solved() -> None:
    rng = np.random.default_rng(1409)
    failed = []
    for k in range(100):
        case = random_case(rng, inequalities=int(rng.integers(0, 6)) if k % 2 else 0)
        step = strict_step(case)
        if not step.solved:  # type: ignore[attr-defined]
            failed.append(step.status)  # type: ignore[attr-defined]
    assert not failed, failed


def test_the_compiled_tick_is_the_stage_by_stage_path_to_the_last_bit() -> None:
    """StrictStackQP with daqp solves a tick in one compiled call (ivr_pin.control.strict_tick);
    its stage-by-stage path (each stage a DaqpStage) takes the same steps: the same answers,
    statuses and counters, bit for bit, tick after tick (both warm-started from the same ticks:
    a stack of one shape, the inequalities' count varying)."""
    rng = np.random.default_rng(1411)
    for n, levels in ((4, 3), (7, 3), (7, 4)):
        limits = random_limits(n, rng)
        compiled, staged = StrictStackQP(limits), StrictStackQP(limits)
        for _ in range(100):
            case = random_case(rng, n=n, levels=levels, inequalities=int(rng.integers(0, 6)))
            q = rng.uniform(limits.lower, limits.upper)
            ours = compiled.step(case.levels, q, DT, case.inequalities)
            theirs = staged._staged_step(case.levels, q, DT, case.inequalities)
            assert np.array_equal(ours.dq, theirs.dq)
            assert np.array_equal(ours.disturbance, theirs.disturbance, equal_nan=True)
            assert (ours.solved, ours.status, ours.iterations, ours.relaxed) == (
                theirs.solved, theirs.status, theirs.iterations, theirs.relaxed,
            )  # fmt: skip
        for counter in ("solver_failures", "partial_steps", "retried_stages", "clipped_steps"):
            assert getattr(compiled, counter) == getattr(staged, counter), counter


@pytest.mark.parametrize("kind", [StrictStackQP, WeightedStackQP])
def test_a_reused_qp_solves_every_step(kind: type[StrictStackQP | WeightedStackQP]) -> None:
    # a regression test: DaqpStage's warm update with no rows (a first level without
    # inequalities) raised IndexError every second step until da47e9b
    rng = np.random.default_rng(1410)
    limits = random_limits(4, rng)
    controller = kind(limits)
    for _ in range(6):
        level = random_level(4, rng)
        controller.step([level], np.zeros(4), DT)
    assert controller.solver_failures == 0


def test_without_active_bounds_the_strict_qp_is_the_projector_stack() -> None:
    rng = np.random.default_rng(1411)
    compared, worst = 0, 0.0
    while compared < 150:
        case = random_case(rng)
        limits, n = case.limits, case.q.size
        stacked = np.concatenate([lv.matrix for lv in case.levels])
        # the two differ by O(ρ/σ²) of the projected rows (ρ = 1e-9): well-conditioned stacks
        if stacked.shape[0] > n or np.linalg.svd(stacked, compute_uv=False)[-1] < 0.3:
            continue
        q = rng.uniform(np.array(limits.lower) / 2, np.array(limits.upper) / 2)
        levels = [TaskLevel(lv.matrix, lv.target / 20, lv.damping) for lv in case.levels]
        expected = StackProjector(limits).step(levels, q, DT)
        bounds = step_bounds(limits, q, DT)
        margin = min((expected.dq - bounds.lower).min(), (bounds.upper - expected.dq).min())
        if expected.fallback or (expected.scales < 1.0).any() or margin < 1e-3:
            continue
        got = StrictStackQP(limits).step(levels, q, DT)
        assert got.solved
        # not 1e-7: each stage's Hessian AᵀA + ρI has a condition number ‖A‖²/ρ ~ 1e9-1e10
        # (a level's few rows, ρ = 1e-9), and daqp's factorisation of it loses ~4e-7 (measured)
        np.testing.assert_allclose(got.dq, expected.dq, atol=STRICT_VS_PROJECTOR)
        worst = max(worst, float(np.abs(got.dq - expected.dq).max()))
        compared += 1
    assert worst > 0.0


def test_without_active_bounds_the_strict_qp_is_the_projector_on_the_arm(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    limits = JointLimits.from_arm(arm)
    compared = 0
    while compared < 100:
        q = inside(arm, rng)
        jacobian = arm.frame_jacobian(q, "red")
        if np.linalg.svd(jacobian, compute_uv=False)[-1] < 1.2:
            continue  # the damping is zero only away from singularities
        v, dq0 = rng.normal(size=3) * 0.2, rng.normal(size=4) * 0.2
        levels = [TaskLevel(jacobian, v), TaskLevel(np.eye(4), dq0)]
        expected = StackProjector(limits).step(levels, q, DT)
        bounds = step_bounds(limits, q, DT)
        if (expected.dq - bounds.lower).min() < 1e-3 or (bounds.upper - expected.dq).min() < 1e-3:
            continue
        got = StrictStackQP(limits).step(levels, q, DT)
        assert got.solved and expected.damping == 0.0 and expected.scales[1] == 1.0
        np.testing.assert_allclose(got.dq, expected.dq, atol=1e-7)
        compared += 1


def weighted_distances(
    rng: np.random.Generator, sizes: dict[int, list[int]], epsilons: tuple[float, ...]
) -> list[float]:
    """max |q̇_weighted − q̇_strict| for weights (1, ε, ε², …) on one random well-conditioned
    stack (rows of singular values 1.2–2, the first level undamped, more rows than joints so
    that the levels conflict and no direction is left to the regularisation alone), bounds
    not active."""
    n = int(rng.choice([4, 7]))
    limits = random_limits(n, rng)
    q = rng.uniform(np.array(limits.lower) / 2, np.array(limits.upper) / 2)
    levels = []
    for m in sizes[n]:
        u, _, vt = np.linalg.svd(rng.normal(size=(m, n)), full_matrices=False)
        matrix = u @ np.diag(rng.uniform(1.2, 2.0, m)) @ vt
        levels.append(TaskLevel(matrix, rng.normal(size=m) * 0.1))
    # with no bound active the strict answer is the projector stack's (exact to rounding);
    # the strict QP's own is that to STRICT_VS_PROJECTOR, too coarse a reference at ε = 1e-6
    strict = StackProjector(limits).step(levels, q, DT)
    assert not strict.fallback and (strict.scales == 1.0).all()
    qp = StrictStackQP(limits).step(levels, q, DT)
    assert qp.solved
    np.testing.assert_allclose(qp.dq, strict.dq, atol=STRICT_VS_PROJECTOR)
    errors = []
    for eps in epsilons:
        weights = tuple(eps**k for k in range(len(levels)))
        step = WeightedStackQP(
            limits, weights=weights, regularisation=1e-14, lower_level_damping=0.0
        ).step(levels, q, DT)
        assert step.solved
        errors.append(float(np.abs(step.dq - strict.dq).max()))
    return errors


def test_the_weighted_qp_tends_to_the_strict_one_as_the_weights_part() -> None:
    rng = np.random.default_rng(1412)
    for _ in range(30):
        # two levels, weights (1, ε): the error is O(ε)
        errors = weighted_distances(rng, {4: [2, 3], 7: [4, 4]}, (1e-2, 1e-4, 1e-6))
        assert errors[0] > errors[1] > errors[2], errors
        assert errors[2] < 1e-5, errors
        # three levels, weights (1, ε, ε²). Not down to ε = 1e-6: the Hessian's entries are
        # O(1), so float64 holds the third level's ε² = 1e-12 part to four digits, and any
        # solver given the Hessian misses by 1e-2..1 there (measured); at ε = 1e-3 it holds 1e-6
        # of it, more than the O(ε) error
        errors = weighted_distances(rng, {4: [2, 1, 2], 7: [3, 3, 2]}, (1e-1, 1e-2, 1e-3))
        assert errors[0] > errors[1] > errors[2], errors
        assert errors[2] < errors[0] / 10, errors  # O(ε): measured 0.49, 0.13, 0.015 at worst


def test_the_weighted_qp_damps_each_level_that_asks_for_something_with_its_own_weight() -> None:
    """Within bounds that never bind, the weighted QP's answer is the closed form of its cost,
    (Σ wₖAₖᵀAₖ + (w₁λ² + Σ_{k>1, Aₖ≠0} wₖ max(μₖ, μ₀)² + ρ) I)⁻¹ Σ wₖAₖᵀbₖ: each lower level's
    damping counts with its own weight, at least μ₀, and a level of zero rows (a margin no joint
    is inside) damps nothing. Without that the margin level near the gimbal lock asked joints 1
    and 3 for 1.1 rad/s the servos could not stop in time (docs/design.md)."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.choice([4, 7]))
        levels = [TaskLevel(rng.normal(size=(2, n)), 0.1 * rng.normal(size=2))]
        for _ in range(2):
            rows = rng.normal(size=(int(rng.integers(1, 3)), n))
            if rng.random() < 0.3:
                rows[:] = 0.0
            levels.append(
                TaskLevel(rows, 0.1 * rng.normal(size=len(rows)), rng.choice([0, 0.05, 0.5]))
            )
        step = WeightedStackQP(unlimited(n)).step(levels, np.zeros(n), DT)
        assert step.solved, step.status
        weights = DEFAULT_WEIGHTS
        hessian = sum(
            w * level.matrix.T @ level.matrix for w, level in zip(weights, levels, strict=True)
        )
        gradient = sum(
            w * level.matrix.T @ level.target for w, level in zip(weights, levels, strict=True)
        )
        damping = weights[0] * step.damping**2 + REGULARISATION
        damping += sum(
            w * max(level.damping, LOWER_LEVEL_DAMPING) ** 2
            for w, level in zip(weights[1:], levels[1:], strict=True)
            if level.matrix.any()
        )
        expected = np.linalg.solve(hessian + damping * np.eye(n), gradient)
        # daqp's tolerances (measured: 2e-7 of the answer at worst)
        np.testing.assert_allclose(step.dq, expected, atol=2e-6 * max(1.0, np.abs(expected).max()))


def test_an_infeasible_row_is_relaxed_and_rows_that_contradict_are_relaxed_to_no_closer(
    arm: ArmModel,
) -> None:
    limits = JointLimits.from_arm(arm)
    q = np.array([0.3, 0.5, -0.4, 0.7])
    jacobian = arm.frame_jacobian(q, "red")
    v = np.array([0.5, -0.2, 0.1])
    levels = [TaskLevel(jacobian, v), TaskLevel(np.eye(4), np.full(4, 0.1), 0.1)]
    bounds = step_bounds(limits, q, DT)
    # q̇₁ ≤ −100 rad/s: beyond any velocity of the interval, relaxed to its least, q̇₁ = lower
    far = LinearInequalities(
        np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]), np.array([-100.0, 1.0])
    )
    for kind in (WeightedStackQP, StrictStackQP):
        controller = kind(limits)
        step = controller.step(levels, q, DT, far)
        assert step.solved and step.relaxed == 1, step.status
        assert step.dq[0] == pytest.approx(bounds.lower[0], abs=1e-9)
        assert controller.solver_failures == 0
    # q̇₁ ≤ −0.5 and q̇₁ ≥ 0.5: each row can be met, not both (a damper's rows with the arm
    # already inside the box): both relaxed to "no closer", q̇₁ ≤ 0 and q̇₁ ≥ 0, so q̇₁ = 0
    contradiction = LinearInequalities(
        np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]]), np.array([-0.5, -0.5])
    )
    for kind in (WeightedStackQP, StrictStackQP):
        controller = kind(limits)
        step = controller.step(levels, q, DT, contradiction)
        assert step.solved and step.relaxed == 2, step.status
        assert step.dq[0] == pytest.approx(0.0, abs=1e-9)
        assert controller.solver_failures == 0


def test_bad_solver_names_weights_and_inputs_are_refused(arm: ArmModel) -> None:
    limits = JointLimits.from_arm(arm)
    for kind in (WeightedStackQP, StrictStackQP):
        with pytest.raises(InputError, match=r"unknown QP solver 'gurobi'") as error:
            kind(limits, solver="gurobi")
        assert str(list(STAGE_SOLVERS)) in str(error.value)
        for name in ("regularisation", "bound_tolerance"):
            for bad in (-1.0, float("inf"), float("nan"), True):
                with pytest.raises(InputError, match=name):
                    kind(limits, **{name: bad})  # type: ignore[arg-type]
    with pytest.raises(InputError, match="rank_tolerance"):
        StrictStackQP(limits, rank_tolerance=1.0)
    for weights in ((), (1.0, 0.0), (1.0, float("nan")), (True,)):
        with pytest.raises(InputError, match="weights"):
            WeightedStackQP(limits, weights=weights)
    with pytest.raises(InputError, match=r"LinearInequalities.*bound"):
        LinearInequalities(np.ones((1, 4)), np.array([-np.inf]))
    with pytest.raises(InputError, match=r"LinearInequalities.*bound"):
        LinearInequalities(np.ones((1, 4)), np.array([np.nan]))
    with pytest.raises(InputError, match=r"LinearInequalities.*matrix"):
        LinearInequalities(np.ones((2, 4)), np.array([1.0]))
    with pytest.raises(InputError, match="matrix"):
        LinearInequalities(np.full((1, 4), np.nan), np.array([1.0]))
    q = np.full(4, 0.2)
    jacobian = arm.frame_jacobian(q, "red")
    level = TaskLevel(jacobian, np.zeros(3))
    for kind in (WeightedStackQP, StrictStackQP):
        controller = kind(limits)
        with pytest.raises(InputError, match="3 columns"):
            controller.step([TaskLevel(jacobian[:, :3], np.zeros(3))], q, DT)
        with pytest.raises(InputError, match="at least one level"):
            controller.step([], q, DT)
        with pytest.raises(InputError, match="q must have shape"):
            controller.step([level], np.zeros(5), DT)
        with pytest.raises(InputError, match="q must be finite"):
            controller.step([level], [0.0, np.nan, 0.0, 0.0], DT)
        with pytest.raises(InputError, match="dt"):
            controller.step([level], q, -DT)
        with pytest.raises(InputError, match="inequalities have 3 columns"):
            controller.step([level], q, DT, LinearInequalities(np.ones((1, 3)), np.array([1.0])))
        assert controller.solver_failures == 0
    with pytest.raises(InputError, match="4 levels needs as many weights"):
        WeightedStackQP(limits).step([level] * 4, q, DT)


def run(
    make: type[WeightedStackQP | StrictStackQP], arm: ArmModel, steps: int = 300
) -> dict[str, float]:
    """Track the original orbit (kept in reach), the box moving as an obstacle, the tracker's
    three-level stack and damper; kinematics only; a fresh controller each step."""
    limits = JointLimits.from_arm(arm)
    clearance = BoxClearanceTask(arm)
    margins = JointMarginTask(limits)
    lower, upper = np.array(limits.lower), np.array(limits.upper)
    q = np.array([0.0, 0.3, 0.3, 0.5])
    worst_bound = worst_position = worst_raw = worst_damper = 0.0
    errors, failures = [], 0
    omega = np.pi / 15
    for k in range(steps):
        t = k * DT
        target = np.array(
            [0.5 + 2.5 * np.cos(omega * t), 2.5 * np.sin(omega * t), 6.0 + np.sin(omega * t)]
        )
        speed = omega * np.array(
            [-2.5 * np.sin(omega * t), 2.5 * np.cos(omega * t), np.cos(omega * t)]
        )
        box = np.array([2 + 2 * np.cos(omega * t), 2.5 + 1.5 * np.sin(omega * t), 7.0])
        jacobian = arm.frame_jacobian(q, "red")
        p = arm.frame_position(q, "red")
        errors.append(float(np.linalg.norm(target - p)))
        rows = clearance.rows(q, box)
        levels = [TaskLevel(jacobian, speed + 2.0 * (target - p)), rows.level, margins.level(q)]
        controller = make(limits)
        step = controller.step(levels, q, DT, rows.damper)
        failures += controller.solver_failures
        worst_bound = max(worst_bound, step_bounds(limits, q, DT).violation(step.dq))
        worst_position = max(
            worst_position, float(np.maximum(lower - step.q, step.q - upper).max())
        )
        if step.solved:
            worst_raw = max(worst_raw, step.violation)
            worst_damper = max(worst_damper, rows.damper.violation(step.dq))
        q = step.q
    return {
        "bound": worst_bound,
        "position": worst_position,
        "raw": worst_raw,
        "damper": worst_damper,
        "failures": failures,
        "error": float(np.median(errors[60:])),
    }


@pytest.mark.parametrize("kind", [WeightedStackQP, StrictStackQP])
def test_over_a_long_run_no_bound_is_exceeded(
    arm: ArmModel, kind: type[WeightedStackQP | StrictStackQP]
) -> None:
    result = run(kind, arm)
    assert result["failures"] == 0
    # the solver's own output, before any clipping, and the command sent
    assert result["raw"] <= 1e-9
    assert result["bound"] <= 1e-9
    assert result["position"] <= 1e-9
    assert result["damper"] <= 1e-9
    assert result["error"] < 0.05


PROXQP_OFF = pytest.mark.xfail(
    strict=True,
    reason="proxqp's answer on one of these stacks misses the others' task velocities by 0.04 "
    "(its KKT residual 9e-2 where daqp's, OSQP's and quadprog's are below 1e-11)",
)


@pytest.mark.parametrize(
    "solver",
    [
        pytest.param(name, marks=PROXQP_OFF) if name == "proxqp" else name
        for name in STAGE_SOLVERS
        if name != "daqp"
    ],
)
def test_every_solver_gives_daqps_answer(solver: str) -> None:
    rng = np.random.default_rng(1413)
    compared = failures = 0
    for k in range(24):
        case = random_case(rng, n=4, levels=int(rng.integers(1, 4)), inequalities=3 if k % 2 else 0)
        for kind in (WeightedStackQP, StrictStackQP):
            expected = kind(case.limits).step(case.levels[:3], case.q, DT, case.inequalities)
            named = kind(case.limits, solver=solver)
            got = named.step(case.levels[:3], case.q, DT, case.inequalities)
            for step in (expected, got):
                assert step_bounds(case.limits, case.q, DT).violation(step.dq) <= 1e-9
            if expected.solved and got.solved:
                # each level's task velocity: along directions only the regularisation (1e-9)
                # weighs, a residual of 1e-12 moves q̇ by 1e-3, and the solvers do differ there
                for level in case.levels[:3]:
                    np.testing.assert_allclose(
                        level.matrix @ got.dq, level.matrix @ expected.dq, atol=1e-5
                    )
                compared += 1
            failures += named.solver_failures
    # OSQP stops at its iteration limit on 6 of these 48 stacks, quadprog finds no solution on
    # 3 degenerate ones (the step is then the safe command, counted)
    assert compared >= 36 and failures <= 8, (compared, failures)


@pytest.fixture(scope="module")
def panda() -> ArmModel:
    """example-robot-data's Panda with its two finger joints locked: 7 joints."""
    model = example_robot_data.load("panda").model
    fingers = [model.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
    return ArmModel.from_pinocchio(pin.buildReducedModel(model, fingers, pin.neutral(model)))


@pytest.mark.parametrize("kind", [StackProjector, WeightedStackQP, StrictStackQP])
def test_any_robot_the_panda_moves_its_elbow_without_disturbing_its_hand(
    panda: ArmModel, kind: type[StackProjector | WeightedStackQP | StrictStackQP]
) -> None:
    assert panda.nq == 7
    limits = JointLimits.from_arm(panda)
    # the Panda's links are tenths of a metre: so are its singular values
    damping = Damping(threshold=0.05, max_damping=0.05)
    hand = "panda_hand_tcp"
    clearance = Clearance(
        panda, ClearanceParameters(gain=1.0, activation_distance=0.6), frame="panda_link4"
    )
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    start_hand = panda.frame_position(q, hand)
    start_elbow = panda.frame_position(q, "panda_link4")
    obstacle = start_elbow + np.array([0.0, 0.2, 0.0])
    dt, worst, failures = 0.01, 0.0, 0
    for k in range(200):
        # a small circle of 2 cm about the starting point, at 0.5 Hz
        phase = np.pi * k * dt
        target = start_hand + 0.02 * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0])
        speed = 0.02 * np.pi * np.array([-np.sin(phase), np.cos(phase), 0.0])
        p = panda.frame_position(q, hand)
        worst = max(worst, float(np.linalg.norm(target - p)))
        dq0 = clearance.evaluate(q, obstacle).velocity
        levels = [
            TaskLevel(panda.frame_jacobian(q, hand), speed + 5.0 * (target - p)),
            TaskLevel(np.eye(7), dq0),
        ]
        controller = kind(limits, damping)
        step = controller.step(levels, q, dt)
        failures += getattr(controller, "solver_failures", 0) + getattr(controller, "fallbacks", 0)
        assert step_bounds(limits, q, dt).violation(step.dq) <= 1e-9
        q = step.q
    moved = np.linalg.norm(panda.frame_position(q, "panda_link4") - start_elbow)
    assert worst < 2e-3, f"hand error {worst:.2e} m"
    assert moved > 0.03, f"elbow moved {moved:.3f} m"
    assert clearance.distance(q, obstacle) > 0.2 + 0.03
    assert failures == 0
