"""Damped least squares and the joint limits: properties over many random configurations."""

import itertools
import math

import numpy as np
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, analytic
from ivr_pin.control import (
    AnalyticEndEffector,
    Damping,
    JointLimits,
    PinocchioEndEffector,
    ResolvedRate,
    damped_least_squares,
)
from ivr_pin.joint_vectors import FloatArray

DT = 1.0 / 30.0


@pytest.fixture(scope="module")
def rate(arm: ArmModel) -> ResolvedRate:
    return ResolvedRate(JointLimits.from_arm(arm))


def unlimited(nq: int = 4) -> ResolvedRate:
    """Limits so wide that no step meets them: the bare damped-least-squares step."""
    return ResolvedRate(
        JointLimits(
            lower=(-1e9,) * nq, upper=(1e9,) * nq, velocity=(1e9,) * nq, continuous=(False,) * nq
        )
    )


def sigma_min(jacobian: FloatArray) -> float:
    return float(np.linalg.svd(jacobian, compute_uv=False)[-1])


def largest_gain(damping: Damping) -> float:
    """max over σ of σ / (σ² + λ²(σ)): the most rad/s any direction gets per m/s."""
    sigmas = np.linspace(1e-6, 20.0, 200_001)
    return max(float(s / (s * s + damping.squared(float(s)))) for s in sigmas)


def test_the_damping_law_is_zero_above_the_threshold_and_largest_at_a_singularity() -> None:
    law = Damping(threshold=1.0, max_damping=0.5)
    assert law.squared(0.0) == pytest.approx(0.25)
    assert law.squared(1.0) == 0.0
    assert law.squared(3.0) == 0.0
    # continuous at the threshold, decreasing towards it
    assert law.squared(1.0 - 1e-9) == pytest.approx(0.0, abs=1e-9)
    values = [law.squared(s) for s in np.linspace(0.0, 1.0, 11)]
    assert all(a >= b for a, b in itertools.pairwise(values))
    with pytest.raises(InputError, match="max_damping"):
        Damping(max_damping=0.0)


def test_dls_is_the_pseudo_inverse_solution_where_the_arm_is_well_conditioned(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    law = Damping()
    well_conditioned = 0
    for q in random_configurations(arm, rng, 300):
        jacobian = arm.frame_jacobian(q, "red")
        if sigma_min(jacobian) < law.threshold:
            continue
        well_conditioned += 1
        v = rng.normal(size=3)
        expected = np.linalg.pinv(jacobian) @ v
        np.testing.assert_allclose(damped_least_squares(jacobian, v, law), expected, atol=1e-12)
        step = unlimited().step(jacobian, v, q, DT)
        np.testing.assert_allclose(step.dq, expected, rtol=1e-9, atol=1e-12)
        assert step.damping == 0.0
        np.testing.assert_allclose(jacobian @ step.dq, v, atol=1e-9)
    assert well_conditioned > 100


def test_the_closed_form_step_equals_the_svd_form_everywhere(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    """Damped or not: the float 3 × 3 solve and the SVD reference are the same numbers."""
    qs = np.vstack([random_configurations(arm, rng, 200), near_singular(rng, 100)])
    damped = 0
    for q in qs:
        jacobian = arm.frame_jacobian(q, "red")
        v = rng.normal(size=3) * 2.0
        step = unlimited().step(jacobian, v, q, DT)
        reference = damped_least_squares(jacobian, v)
        np.testing.assert_allclose(step.dq, reference, rtol=1e-8, atol=1e-10)
        assert step.sigma_min == pytest.approx(sigma_min(jacobian), abs=1e-9)
        damped += step.damping > 0
    assert damped > 50


def near_singular(rng: np.random.Generator, n: int) -> FloatArray:
    """Stretched poses (joint 4 near 0: the forearm in line with the upper arm) and poses near
    q = 0 (straight up), where σ_min is 0 or nearly."""
    qs = rng.uniform(-1.5, 1.5, size=(n, 4))
    qs[: n // 2, 3] = rng.normal(scale=1e-3, size=n // 2)
    qs[n // 2 :] *= 1e-3
    qs[0] = 0.0
    return qs


def test_dls_stays_finite_and_bounded_at_q_zero_and_near_singularities(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    law = Damping()
    bound = largest_gain(law)
    assert bound < 1.2  # rad per m: what the law promises for these gains
    at_zero = arm.frame_jacobian(np.zeros(4), "red")
    assert sigma_min(at_zero) < 1e-12  # q = 0 is singular
    for q in near_singular(rng, 200):
        jacobian = arm.frame_jacobian(q, "red")
        for _ in range(5):
            v = rng.normal(size=3) * 10.0
            dq = unlimited().step(jacobian, v, q, DT).dq
            assert np.isfinite(dq).all()
            assert np.linalg.norm(dq) <= bound * np.linalg.norm(v) * (1 + 1e-9)
    # straight up, a task velocity along the arm moves nothing; sideways moves joint 3
    v_up = unlimited().step(at_zero, [0.0, 0.0, 1.0], np.zeros(4), DT)
    np.testing.assert_allclose(v_up.dq, 0.0, atol=1e-12)
    assert v_up.damping == pytest.approx(law.max_damping)
    sideways = unlimited().step(at_zero, [1.0, 0.0, 0.0], np.zeros(4), DT).dq
    assert sideways[2] == pytest.approx(6.5 / (6.5**2 + 0.25))


def test_velocity_limits_are_never_exceeded_and_scaling_keeps_the_direction(
    arm: ArmModel, rate: ResolvedRate, rng: np.random.Generator
) -> None:
    speed = np.asarray(rate.limits.velocity)
    scaled = 0
    for q in random_configurations(arm, rng, 300):
        jacobian = arm.frame_jacobian(q, "red")
        v = rng.normal(size=3) * rng.uniform(0.1, 60.0)
        dt = float(rng.uniform(1e-3, 0.2))
        step = rate.step(jacobian, v, q, dt)
        assert np.all(np.abs(step.dq) <= speed * (1 + 1e-12))
        if step.scale < 1.0 and not any(step.fixed):
            scaled += 1
            free = damped_least_squares(jacobian, v)
            np.testing.assert_allclose(step.dq, step.scale * free, rtol=1e-8, atol=1e-10)
            # the task velocity is missed by (1 - scale): saturated past 5 %
            assert step.saturated == (step.scale < 0.95 or step.damping > 0)
    assert scaled > 20


def test_position_limits_are_respected_and_a_continuous_joint_wraps(
    arm: ArmModel, rate: ResolvedRate, rng: np.random.Generator
) -> None:
    lower, upper = arm.lower, arm.upper
    qs = random_configurations(arm, rng, 300)
    # half of them on or a hair from a limit
    edge = rng.integers(0, 4, size=150)
    qs[150:, edge] = np.where(rng.random(150) < 0.5, lower[edge], upper[edge]) * (
        1 - rng.uniform(0, 1e-3, size=150)
    )
    for q in qs:
        jacobian = arm.frame_jacobian(q, "red")
        v = rng.normal(size=3) * rng.uniform(0.1, 30.0)
        dt = float(rng.uniform(1e-3, 0.2))
        step = rate.step(jacobian, v, q, dt)
        assert np.all(step.q >= lower) and np.all(step.q <= upper)
        np.testing.assert_allclose(step.q, q + step.dq * dt, atol=1e-12)  # the command is the step
    # the arm's joint 1 has end stops at ±π: pushed past +π it stops there
    near_end = np.array([math.pi - 0.01, 0.3, 0.2, 0.4])
    jacobian = arm.frame_jacobian(near_end, "red")
    stopped = rate.step(jacobian, jacobian[:, 0] * 10.0, near_end, 0.1)  # mostly joint 1
    assert stopped.q[0] == math.pi and stopped.fixed[0]
    # a joint declared continuous wraps across the seam instead
    limits = JointLimits.from_arm(arm)
    seamless = ResolvedRate(
        JointLimits(limits.lower, limits.upper, limits.velocity, (True, False, False, False))
    )
    turn = seamless.step(jacobian, jacobian[:, 0] * 10.0, near_end, 0.1)
    assert turn.dq[0] * 0.1 > 0.01  # across +π ...
    assert turn.q[0] == pytest.approx(near_end[0] + turn.dq[0] * 0.1 - 2 * math.pi)  # ... to -π
    assert turn.q[0] < 0 and not any(turn.fixed)


def test_a_joint_pushing_into_its_limit_stops_on_it_and_the_others_take_over(
    arm: ArmModel, rate: ResolvedRate
) -> None:
    q = np.array([0.3, 0.4, -0.2, -math.pi / 2 + 0.01])
    jacobian = arm.frame_jacobian(q, "red")
    # a task velocity that the undamped solution would make mostly with joint 4, downwards
    v = jacobian @ np.array([0.0, 0.0, 0.0, -1.0])
    step = rate.step(jacobian, v, q, DT)
    assert step.fixed == (False, False, False, True)
    assert step.q[3] == -math.pi / 2  # lands exactly on the limit
    assert step.dq[3] == pytest.approx(-0.01 / DT)
    # the three free joints cover the rest of the task velocity as well as they can
    rest = v - jacobian[:, 3] * step.dq[3]
    expected = damped_least_squares(jacobian[:, :3], rest)
    np.testing.assert_allclose(step.dq[:3], expected, atol=1e-9)


def test_an_estimate_beyond_a_limit_is_brought_back_onto_it(
    arm: ArmModel, rate: ResolvedRate
) -> None:
    q = np.array([0.0, 0.2, 0.1, math.pi / 2 + 0.5])
    jacobian = arm.frame_jacobian(q, "red")
    step = rate.step(jacobian, [0.0, 0.0, 0.0], q, DT)
    assert step.q[3] == math.pi / 2  # in one step, faster than 5 rad/s: the position bound wins
    assert step.dq[3] == pytest.approx(-0.5 / DT)
    assert step.fixed[3] and np.isfinite(step.q).all()
    assert np.all(np.abs(step.dq[:3]) <= 5.0)  # the others, scaled, keep the end effector still


def test_resolved_rate_rejects_bad_input_naming_it(arm: ArmModel, rate: ResolvedRate) -> None:
    jacobian = arm.frame_jacobian(np.zeros(4), "red")
    with pytest.raises(InputError, match="jacobian"):
        rate.step(jacobian[:2], [0, 0, 1], np.zeros(4), DT)
    with pytest.raises(InputError, match="task_velocity"):
        rate.step(jacobian, [0, 0, np.nan], np.zeros(4), DT)
    with pytest.raises(InputError, match="dt"):
        rate.step(jacobian, [0, 0, 1], np.zeros(4), 0.0)
    with pytest.raises(InputError, match="continuous"):
        JointLimits((-1.0,), (1.0,), (1.0,), (True,))


def test_the_urdf_limits_have_end_stops_on_every_joint(arm: ArmModel) -> None:
    # joint 1 spans a whole turn, but a revolute joint cannot be commanded across ±π
    limits = JointLimits.from_arm(arm)
    assert limits.continuous == (False, False, False, False)
    assert limits.lower[0] == -math.pi and limits.upper[0] == math.pi
    assert limits.velocity == (5.0, 5.0, 5.0, 5.0)
    assert limits.upper[1:] == (math.pi / 2,) * 3


def test_pinocchio_and_the_hand_written_kinematics_agree(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    pinocchio, hand = PinocchioEndEffector(arm), AnalyticEndEffector()
    for q in random_configurations(arm, rng, 200):
        position, jacobian = pinocchio(q)
        np.testing.assert_allclose(position, analytic.fk(q), atol=1e-12)
        np.testing.assert_allclose(jacobian, analytic.jacobian(q), atol=1e-12)
        hand_position, hand_jacobian = hand(q)
        np.testing.assert_allclose(position, hand_position, atol=1e-12)
        np.testing.assert_allclose(jacobian, hand_jacobian, atol=1e-12)
        np.testing.assert_allclose(jacobian, arm.frame_jacobian(q, "red"), atol=1e-12)


@pytest.mark.parametrize("nq", [1, 2, 3, 7])
def test_the_compiled_step_equals_the_svd_form_for_any_number_of_joints(
    nq: int, rng: np.random.Generator
) -> None:
    """One or two columns take the k × k normal equations, three or more the 3 × 3 adjugate:
    both are the SVD's numbers, damped or not, down to rank-deficient and zero columns."""
    damped = 0
    for trial in range(300):
        jacobian = rng.normal(size=(3, nq)) * rng.uniform(0.01, 5.0)
        if trial % 3 == 0:  # a rank-deficient Jacobian: one column a multiple of another
            jacobian[:, -1] = jacobian[:, 0] * rng.uniform(-2, 2) if nq > 1 else 0.0
        v = rng.normal(size=3)
        step = unlimited(nq).step(jacobian, v, np.zeros(nq), DT)
        np.testing.assert_allclose(
            step.dq, damped_least_squares(jacobian, v), rtol=1e-8, atol=1e-10
        )
        damped += step.damping > 0
    assert damped > 20  # both branches, damped and not, for every size
