"""The null-space projector and the projector stack: J N = 0, the hierarchy (a lower level never
changes a higher level's task velocity), damped least squares at the top, zero rows, continuity
as a level fades out, the limits."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from stack_cases import DT, random_case, random_level, random_limits, unlimited

from conftest import random_configurations
from ivr_pin import ArmModel, InputError
from ivr_pin.control import (
    Damping,
    JointLimits,
    ResolvedRate,
    StackProjector,
    TaskLevel,
    damped_least_squares,
    nullspace_projector,
    step_bounds,
)
from ivr_pin.control.rate_kernels import damping_squared
from ivr_pin.joint_vectors import FloatArray

HIERARCHY = 1e-9
"""A level's task velocity as the levels below changed it, relative to ‖A_k‖·max(1, ‖q̇‖∞)
(measured: 4e-13 at worst over these sets)."""


def sigma_min(jacobian: FloatArray) -> float:
    return float(np.linalg.svd(jacobian, compute_uv=False)[-1])


def hierarchy_scale(level: TaskLevel, dq: FloatArray) -> float:
    return HIERARCHY * float(np.linalg.norm(level.matrix)) * max(1.0, float(np.abs(dq).max()))


def test_j_n_is_zero_and_n_is_the_orthogonal_projector(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    worst = 0.0
    for q in random_configurations(arm, rng, 500):
        jacobian = arm.frame_jacobian(q, "red")
        n = nullspace_projector(jacobian)
        worst = max(worst, float(np.abs(jacobian @ n).max()))
        np.testing.assert_allclose(n, n.T, atol=1e-14)
        np.testing.assert_allclose(n @ n, n, atol=1e-12)
        if sigma_min(jacobian) > 1e-3:
            np.testing.assert_allclose(
                n, np.eye(4) - np.linalg.pinv(jacobian) @ jacobian, atol=1e-10
            )
            assert np.trace(n) == pytest.approx(1.0)  # one spare degree of freedom
    assert worst <= 1e-10, f"max |J N| = {worst:.1e}"
    # stretched straight up (q = 0) J has rank 2: a two-dimensional null space
    assert np.trace(nullspace_projector(arm.frame_jacobian(np.zeros(4), "red"))) == pytest.approx(2)


def check_hierarchy(projector: StackProjector, levels: list[TaskLevel], q: FloatArray) -> bool:
    """The hierarchy, bounds and scales of one step; returns whether it fell back."""
    full = projector.step(levels, q, DT)
    bounds = step_bounds(projector.limits, q, DT)
    assert bounds.violation(full.dq) <= 1e-12
    assert np.isfinite(full.dq).all()
    assert ((full.scales >= 0.0) & (full.scales <= 1.0)).all(), full.scales
    if full.fallback:
        return True
    np.testing.assert_allclose(full.steps.sum(axis=0), full.dq, atol=1e-12)
    for i, level in enumerate(levels):
        cut = projector.step(levels[: i + 1], q, DT)
        assert not cut.fallback
        changed = float(np.linalg.norm(level.matrix @ (full.dq - cut.dq)))
        assert changed <= hierarchy_scale(level, full.dq), (i, changed)
        assert full.disturbance[i] <= hierarchy_scale(level, full.dq), (i, full.disturbance)
        # the stack cut after level i is the full stack's sum of steps up to i
        np.testing.assert_allclose(cut.dq, full.steps[: i + 1].sum(axis=0), atol=1e-12)
    return False


def test_a_lower_level_never_changes_a_higher_levels_task_velocity() -> None:
    rng = np.random.default_rng(1404)
    fallbacks = scaled = 0
    for _ in range(400):
        case = random_case(rng)
        projector = StackProjector(case.limits)
        fell_back = check_hierarchy(projector, case.levels, case.q)
        fallbacks += fell_back
        scaled += bool((projector.step(case.levels, case.q, DT).scales < 1.0).any())
    # the random set exercises the limits: lower levels scaled, a first level falling back
    assert scaled > 80 and fallbacks > 8, (scaled, fallbacks)


# elements that make exact duplicates and zeros likely
entries = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, 1.0, -1.0]))


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    blocks=st.lists(
        st.tuples(
            hnp.arrays(np.float64, st.tuples(st.integers(1, 3), st.just(4)), elements=entries),
            st.sampled_from([0.01, 0.1, 1.0]),
        ),
        min_size=1,
        max_size=4,
    ),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_hierarchy_holds_for_drawn_rows(
    blocks: list[tuple[FloatArray, float]], seed: int
) -> None:
    rng = np.random.default_rng(seed)
    limits = random_limits(4, rng)
    q = rng.uniform(limits.lower, limits.upper)
    levels = [TaskLevel(a, np.asarray(rng.normal(size=a.shape[0])), mu) for a, mu in blocks]
    check_hierarchy(StackProjector(limits), levels, q)


def test_a_nearly_dependent_undamped_lower_level_does_not_leak_upwards() -> None:
    # a regression test: before N_{k-1} came from one SVD of the unit-scaled rows above and each
    # step was projected through it once more, such a level leaked into the one above by ~1e-4
    rng = np.random.default_rng(7)
    projector = StackProjector(JointLimits((-3.0,) * 4, (3.0,) * 4, (5.0,) * 4, (False,) * 4))
    worst = 0.0
    for eps in (1e-6, 1e-8, 1e-9, 1e-10):
        for _ in range(100):
            q = rng.uniform(-1.0, 1.0, 4)
            a1 = rng.normal(size=(2, 4))
            a2 = rng.normal(size=(1, 2)) @ a1 + eps * rng.normal(size=(1, 4))
            levels = [TaskLevel(a1, 0.1 * rng.normal(size=2)), TaskLevel(a2, rng.normal(size=1))]
            full, cut = projector.step(levels, q, DT), projector.step(levels[:1], q, DT)
            if not full.fallback:
                worst = max(worst, float(np.linalg.norm(a1 @ (full.dq - cut.dq))))
    assert worst <= 1e-9 * 5.0 * 3.0, worst


def test_a_row_in_the_span_of_the_levels_above_is_ignored() -> None:
    # found by hypothesis (a regression test): with N updated level by level the third row's
    # projected σ came out ~1e-10, a rounding direction taken as real (levels 1, 2 moved 1.7e-6)
    levels = [
        TaskLevel(np.array([[1e-6, 1.25, 0.0, 0.0]]), np.array([-0.54]), 0.01),
        TaskLevel(np.array([[0.0, 1.0, 0.0, 0.0]]), np.array([0.3]), 0.01),
        TaskLevel(np.array([[1.0, 0.0, 0.0, 0.0]]), np.array([1.0]), 0.01),
    ]
    q = np.array([1.9, -1.4, 1.3, -0.4])
    check_hierarchy(StackProjector(JointLimits.from_arm(ArmModel())), levels, q)


def test_the_first_level_alone_is_damped_least_squares() -> None:
    rng = np.random.default_rng(1405)
    law = Damping()
    for sigma in np.linspace(0.0, 2.0, 41):
        assert damping_squared(sigma, law.threshold, law.max_damping) == law.squared(sigma)
    compared = 0
    for k in range(200):
        n = 4 if k % 2 else 7
        level = random_level(n, rng)
        # unlimited, then the real limits wherever the step is inside them
        for limits in (unlimited(n), random_limits(n, rng)):
            q = rng.uniform(limits.lower, limits.upper) if limits.lower[0] > -1e8 else np.zeros(n)
            expected = damped_least_squares(level.matrix, level.target, law)
            if step_bounds(limits, q, DT).violation(expected) > 0.0:
                continue
            step = StackProjector(limits, law).step([level], q, DT)
            np.testing.assert_allclose(step.dq, expected, rtol=1e-9, atol=1e-10)
            assert not step.fallback and step.scales[0] == 1.0
            s = sigma_min(level.matrix)
            assert step.sigma_min == pytest.approx(s, abs=1e-10)
            assert step.damping == pytest.approx(np.sqrt(law.squared(s)), abs=1e-9)
            compared += 1
    assert compared > 230


def test_zero_rows_change_nothing() -> None:
    rng = np.random.default_rng(1406)
    for _ in range(150):
        case = random_case(rng)
        n = case.q.size
        projector = StackProjector(case.limits)
        expected = projector.step(case.levels, case.q, DT).dq
        # a level of zero rows anywhere below the first ...
        at = int(rng.integers(1, len(case.levels) + 1))
        rows = int(rng.integers(1, 4))
        zero = TaskLevel(np.zeros((rows, n)), np.zeros(rows), float(rng.choice([0.0, 0.1])))
        inserted = [*case.levels[:at], zero, *case.levels[at:]]
        np.testing.assert_allclose(projector.step(inserted, case.q, DT).dq, expected, atol=1e-12)
        # ... and zero rows added to a lower level
        if len(case.levels) > 1:
            k = int(rng.integers(1, len(case.levels)))
            level = case.levels[k]
            padded = TaskLevel(
                np.vstack([level.matrix, np.zeros((2, n))]),
                np.concatenate([level.target, np.zeros(2)]),
                level.damping,
            )
            stack = [*case.levels[:k], padded, *case.levels[k + 1 :]]
            np.testing.assert_allclose(projector.step(stack, case.q, DT).dq, expected, atol=1e-11)


def test_a_damped_level_fading_out_takes_a_step_that_fades_as_its_weight_squared() -> None:
    rng = np.random.default_rng(1407)
    for _ in range(60):
        n = int(rng.choice([4, 7]))
        limits = unlimited(n)
        q = np.zeros(n)
        top = random_level(n, rng, rows=int(rng.integers(1, 3)))
        fading = random_level(n, rng, damping=float(rng.choice([0.01, 0.1, 1.0])))
        projector = StackProjector(limits)
        above = projector.step([top], q, DT).dq
        residual = float(np.linalg.norm(fading.target - fading.matrix @ above))
        bound = float(np.linalg.norm(fading.matrix, 2)) * residual / fading.damping**2
        sizes = []
        for w in (1e-1, 1e-2, 1e-3, 1e-4):
            scaled = TaskLevel(w * fading.matrix, w * fading.target, fading.damping)
            step = projector.step([top, scaled], q, DT)
            size = float(np.linalg.norm(step.steps[1]))
            # ‖Σ wσ/(w²σ² + μ²) uᵀ(w r) v‖ ≤ w² σ_max ‖r‖ / μ²
            assert size <= w**2 * bound * (1 + 1e-9) + 1e-15, (w, size, bound)
            np.testing.assert_allclose(step.steps[0], above, atol=1e-12)
            sizes.append(size)
        assert sizes[-1] <= 1e-8 * max(1.0, bound)
    # undamped, the same level's step does not fade: the pseudo-inverse ignores the row's size
    level = TaskLevel(np.array([[1.0, 2.0, 0.0, 0.0]]), np.array([1.0]))
    top = TaskLevel(np.array([[0.0, 0.0, 1.0, 0.0]]), np.array([0.0]))
    projector = StackProjector(unlimited(4))
    full = projector.step([top, level], np.zeros(4), DT).steps[1]
    faded = TaskLevel(1e-6 * level.matrix, 1e-6 * level.target)
    np.testing.assert_allclose(projector.step([top, faded], np.zeros(4), DT).steps[1], full)


def test_the_secondary_motion_leaves_the_end_effector_still_to_first_order(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    projector = StackProjector(unlimited(4))
    for q in random_configurations(arm, rng, 200)[4:]:
        jacobian = arm.frame_jacobian(q, "red")
        dq0 = rng.normal(size=4)
        levels = [TaskLevel(jacobian, np.zeros(3)), TaskLevel(np.eye(4), dq0)]
        step = projector.step(levels, q, DT)
        secondary = step.steps[1]
        assert step.scales[1] == 1.0
        np.testing.assert_allclose(secondary, nullspace_projector(jacobian) @ dq0, atol=1e-12)
        assert np.abs(jacobian @ secondary).max() <= 1e-10
        if np.linalg.norm(secondary) < 1e-3:
            continue
        p = arm.frame_position(q, "red")
        # FK(q + h N q̇₀) − FK(q) = O(h²): a tenth of the step moves it a hundredth as far
        errors = [
            np.linalg.norm(arm.frame_position(q + h * secondary, "red") - p) for h in (1e-2, 1e-3)
        ]
        scale = np.linalg.norm(secondary) ** 2 * 1e-4
        assert errors[0] <= 200 * scale
        assert errors[1] <= 0.02 * errors[0] + 1e-13


def test_every_step_keeps_the_limits_and_the_lower_levels_give_way_first(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    limits = JointLimits.from_arm(arm)
    projector = StackProjector(limits)
    rate = ResolvedRate(limits)
    lower, upper = np.array(limits.lower), np.array(limits.upper)
    scaled = fallback = 0
    for q in random_configurations(arm, rng, 500):
        jacobian = arm.frame_jacobian(q, "red")
        v = rng.normal(size=3) * rng.choice([0.1, 1.0, 10.0])
        dq0 = rng.normal(size=4) * rng.choice([0.1, 1.0, 10.0])
        step = projector.step([TaskLevel(jacobian, v), TaskLevel(np.eye(4), dq0)], q, DT)
        bounds = step_bounds(limits, q, DT)
        assert bounds.violation(step.dq) <= 1e-12
        assert (step.q >= lower).all() and (step.q <= upper).all()
        np.testing.assert_allclose(step.q, np.clip(q + step.dq * DT, lower, upper), atol=1e-12)
        if step.fallback:
            fallback += 1
            np.testing.assert_array_equal(step.dq, rate.step(jacobian, v, q, DT).dq)
            assert step.scales[1] == 0.0 and not step.steps[1].any()
        else:
            # scaling the secondary never changes what the primary does
            np.testing.assert_allclose(jacobian @ step.dq, jacobian @ step.steps[0], atol=1e-9)
            assert 0.0 <= step.scales[1] <= 1.0
            scaled += step.scales[1] < 1.0
    assert projector.fallbacks == fallback
    assert scaled > 15 and fallback > 15


def test_bad_inputs_are_refused(arm: ArmModel) -> None:
    projector = StackProjector(JointLimits.from_arm(arm))
    q = np.full(4, 0.2)
    jacobian = arm.frame_jacobian(q, "red")
    good = TaskLevel(jacobian, np.zeros(3))
    with pytest.raises(InputError, match="matrix"):
        TaskLevel(np.zeros(4), np.zeros(4))
    with pytest.raises(InputError, match="target"):
        TaskLevel(jacobian, np.zeros(4))
    with pytest.raises(InputError, match="target"):
        TaskLevel(jacobian, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(InputError, match="matrix"):
        TaskLevel(np.full((3, 4), np.inf), np.zeros(3))
    for damping in (-1.0, float("nan"), float("inf"), True, "0.1"):
        with pytest.raises(InputError, match="damping"):
            TaskLevel(jacobian, np.zeros(3), damping)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="at least one level"):
        projector.step([], q, DT)
    with pytest.raises(InputError, match="3 columns"):
        projector.step([TaskLevel(jacobian[:, :3], np.zeros(3))], q, DT)
    with pytest.raises(InputError, match="level 1 must be a TaskLevel"):
        projector.step([good, (jacobian, np.zeros(3))], q, DT)  # type: ignore[list-item]
    with pytest.raises(InputError, match="q must be finite"):
        projector.step([good], [0.0, 0.0, np.inf, 0.0], DT)
    with pytest.raises(InputError, match="q"):
        projector.step([good], np.zeros(5), DT)
    for dt in (0.0, -1.0, float("nan"), True, "0.1"):
        with pytest.raises(InputError, match="dt"):
            projector.step([good], q, dt)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="rank_tolerance"):
        StackProjector(JointLimits.from_arm(arm), rank_tolerance=2.0)
    with pytest.raises(InputError, match="jacobian"):
        nullspace_projector(np.zeros(4))
