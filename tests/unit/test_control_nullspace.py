"""The null-space projector: J N = 0, the secondary leaves the end effector still, the limits."""

import numpy as np
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError
from ivr_pin.control import (
    Damping,
    JointLimits,
    NullSpaceProjector,
    ResolvedRate,
    damped_least_squares,
    nullspace_projector,
    step_bounds,
)
from ivr_pin.control.rate_kernels import damping_squared
from ivr_pin.joint_vectors import FloatArray

DT = 1.0 / 30.0


def unlimited(nq: int = 4) -> JointLimits:
    return JointLimits(
        lower=(-1e9,) * nq, upper=(1e9,) * nq, velocity=(1e9,) * nq, continuous=(False,) * nq
    )


def sigma_min(jacobian: FloatArray) -> float:
    return float(np.linalg.svd(jacobian, compute_uv=False)[-1])


def test_j_n_is_zero_and_n_is_the_orthogonal_projector(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    worst = 0.0
    for q in random_configurations(arm, rng, 1000):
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


def test_the_secondary_motion_leaves_the_end_effector_still_to_first_order(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    projector = NullSpaceProjector(unlimited())
    for q in random_configurations(arm, rng, 200)[4:]:
        jacobian = arm.frame_jacobian(q, "red")
        dq0 = rng.normal(size=4)
        step = projector.step(jacobian, np.zeros(3), dq0, q, DT)
        secondary = step.secondary
        assert step.secondary_scale == 1.0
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


def test_the_primary_is_damped_least_squares_and_the_damping_law_is_resolved_rates(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    law = Damping()
    for sigma in np.linspace(0.0, 2.0, 41):
        assert damping_squared(sigma, law.threshold, law.max_damping) == law.squared(sigma)
    projector = NullSpaceProjector(unlimited(), law)
    for q in random_configurations(arm, rng, 300):
        jacobian = arm.frame_jacobian(q, "red")
        v = rng.normal(size=3)
        step = projector.step(jacobian, v, np.zeros(4), q, DT)
        np.testing.assert_allclose(
            step.primary, damped_least_squares(jacobian, v, law), rtol=1e-9, atol=1e-10
        )
        np.testing.assert_allclose(step.dq, step.primary, atol=1e-10)
        assert step.sigma_min == pytest.approx(sigma_min(jacobian), abs=1e-10)
        assert step.damping == pytest.approx(np.sqrt(law.squared(sigma_min(jacobian))), abs=1e-9)
        assert np.isfinite(step.dq).all()


def test_every_step_keeps_the_limits_and_the_secondary_gives_way_first(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    limits = JointLimits.from_arm(arm)
    projector = NullSpaceProjector(limits)
    rate = ResolvedRate(limits)
    lower, upper = np.array(limits.lower), np.array(limits.upper)
    scaled = fallback = 0
    for q in random_configurations(arm, rng, 1500):
        jacobian = arm.frame_jacobian(q, "red")
        v = rng.normal(size=3) * rng.choice([0.1, 1.0, 10.0])
        dq0 = rng.normal(size=4) * rng.choice([0.1, 1.0, 10.0])
        step = projector.step(jacobian, v, dq0, q, DT)
        bounds = step_bounds(limits, q, DT)
        assert bounds.violation(step.dq) <= 1e-12
        assert (step.q >= lower).all() and (step.q <= upper).all()
        np.testing.assert_allclose(step.q, np.clip(q + step.dq * DT, lower, upper), atol=1e-12)
        if step.fallback:
            fallback += 1
            np.testing.assert_array_equal(step.dq, rate.step(jacobian, v, q, DT).dq)
            assert step.secondary_scale == 0.0
        else:
            # scaling the secondary never changes what the primary does
            np.testing.assert_allclose(jacobian @ step.dq, jacobian @ step.primary, atol=1e-9)
            assert 0.0 <= step.secondary_scale <= 1.0
            scaled += step.secondary_scale < 1.0
    assert projector.fallbacks == fallback
    assert scaled > 50 and fallback > 50


def test_bad_inputs_are_refused(arm: ArmModel) -> None:
    projector = NullSpaceProjector(JointLimits.from_arm(arm))
    q = np.full(4, 0.2)
    jacobian = arm.frame_jacobian(q, "red")
    v, dq0 = np.zeros(3), np.zeros(4)
    with pytest.raises(InputError, match="jacobian"):
        projector.step(jacobian[:, :3], v, dq0, q, DT)
    with pytest.raises(InputError, match="task_velocity"):
        projector.step(jacobian, np.zeros(4), dq0, q, DT)
    with pytest.raises(InputError, match="secondary_velocity"):
        projector.step(jacobian, v, [0.0, np.nan, 0.0, 0.0], q, DT)
    with pytest.raises(InputError, match="q must be finite"):
        projector.step(jacobian, v, dq0, [0.0, 0.0, np.inf, 0.0], DT)
    with pytest.raises(InputError, match="jacobian must be finite"):
        projector.step(np.full((3, 4), np.nan), v, dq0, q, DT)
    for dt in (0.0, -1.0, float("nan"), True, "0.1"):
        with pytest.raises(InputError, match="dt"):
            projector.step(jacobian, v, dq0, q, dt)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="rank_tolerance"):
        NullSpaceProjector(JointLimits.from_arm(arm), rank_tolerance=2.0)
    with pytest.raises(InputError, match="jacobian"):
        nullspace_projector(np.zeros(4))
