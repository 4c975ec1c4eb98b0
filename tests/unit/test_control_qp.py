"""The weighted and strict QPs: agreement with the projector, bounds over a run, failures, any
solver by name, and any robot (the 7-DOF Panda)."""

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

from ivr_pin import ArmModel, InputError
from ivr_pin.control import (
    PERSISTENT_OSQP,
    Clearance,
    ClearanceParameters,
    Damping,
    JointLimits,
    NullSpaceProjector,
    OSQPSettings,
    QPStep,
    QPWeights,
    ResolvedRate,
    StrictQP,
    WeightedQP,
    available_solvers,
    step_bounds,
)
from ivr_pin.joint_vectors import FloatArray

DT = 1.0 / 30.0


def inside(arm: ArmModel, rng: np.random.Generator, margin: float = 0.2) -> FloatArray:
    """A configuration at least ``margin`` of each joint's range away from its limits."""
    span = arm.upper - arm.lower
    return rng.uniform(arm.lower + margin * span, arm.upper - margin * span)


def test_without_active_bounds_the_strict_qp_is_the_projector(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    limits = JointLimits.from_arm(arm)
    projector, strict = NullSpaceProjector(limits), StrictQP(limits)
    compared = 0
    while compared < 100:
        q = inside(arm, rng)
        jacobian = arm.frame_jacobian(q, "red")
        if np.linalg.svd(jacobian, compute_uv=False)[-1] < 1.2:
            continue  # the damping is zero only away from singularities
        v, dq0 = rng.normal(size=3) * 0.2, rng.normal(size=4) * 0.2
        expected = projector.step(jacobian, v, dq0, q, DT)
        got = strict.step(jacobian, v, dq0, q, DT)
        bounds = step_bounds(limits, q, DT)
        if (expected.dq - bounds.lower).min() < 1e-3 or (bounds.upper - expected.dq).min() < 1e-3:
            continue
        assert got.solved and expected.damping == 0.0 and expected.secondary_scale == 1.0
        np.testing.assert_allclose(got.dq, expected.dq, atol=1e-6)
        compared += 1
    assert strict.solver_failures == 0


def test_the_weighted_qp_tends_to_the_strict_one_as_the_primary_weight_grows(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    limits = JointLimits.from_arm(arm)
    strict = StrictQP(limits)
    weighted = {
        ratio: WeightedQP(limits, weights=QPWeights(primary=ratio, secondary=1.0))
        for ratio in (1e2, 1e4, 1e6)
    }
    for _ in range(20):
        q = inside(arm, rng)
        jacobian = arm.frame_jacobian(q, "red")
        if np.linalg.svd(jacobian, compute_uv=False)[-1] < 1.0:
            continue
        v, dq0 = rng.normal(size=3), rng.normal(size=4)
        target = strict.step(jacobian, v, dq0, q, DT).dq
        errors = [
            np.abs(w.step(jacobian, v, dq0, q, DT).dq - target).max() for w in weighted.values()
        ]
        assert errors[0] > errors[1] > errors[2], errors
        assert errors[2] < 1e-5


def run(
    controller: WeightedQP | StrictQP | NullSpaceProjector, arm: ArmModel, steps: int = 300
) -> dict[str, float]:
    """Track the original orbit (kept in reach), the box as obstacle; kinematics only."""
    limits = controller.limits
    clearance = Clearance(arm, ClearanceParameters(gain=2.0, activation_distance=5.0))
    lower, upper = np.array(limits.lower), np.array(limits.upper)
    q = np.array([0.0, 0.3, 0.3, 0.5])
    worst_bound = worst_position = worst_raw = 0.0
    errors = []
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
        dq0 = clearance.evaluate(q, box).velocity
        step = controller.step(jacobian, speed + 2.0 * (target - p), dq0, q, DT)
        worst_bound = max(worst_bound, step_bounds(limits, q, DT).violation(step.dq))
        worst_position = max(
            worst_position, float(np.maximum(lower - step.q, step.q - upper).max())
        )
        if isinstance(step, QPStep):
            worst_raw = max(worst_raw, step.violation)
        q = step.q
    return {
        "bound": worst_bound,
        "position": worst_position,
        "raw": worst_raw,
        "error": float(np.median(errors[60:])),
    }


@pytest.mark.parametrize("kind", [WeightedQP, StrictQP])
def test_over_a_long_run_no_bound_is_exceeded(
    arm: ArmModel, kind: type[WeightedQP | StrictQP]
) -> None:
    controller = kind(JointLimits.from_arm(arm))
    result = run(controller, arm)
    assert controller.solver_failures == 0
    assert controller.clipped_steps == 0
    # the solver's own output, before any clipping, and the command sent
    assert result["raw"] <= 1e-9
    assert result["bound"] <= 1e-9
    assert result["position"] <= 1e-9
    assert result["error"] < 0.05


def test_a_failed_solve_is_counted_and_sends_the_safe_command(arm: ArmModel) -> None:
    limits = JointLimits.from_arm(arm)
    q = np.array([0.3, 0.5, -0.4, 0.7])
    jacobian = arm.frame_jacobian(q, "red")
    v, dq0 = np.array([0.5, -0.2, 0.1]), np.array([0.3, 0.0, -0.2, 0.1])
    safe = ResolvedRate(limits).step(jacobian, v, q, DT)
    for kind in (WeightedQP, StrictQP):
        # one ADMM iteration from a cold start cannot meet a 1e-10 tolerance
        controller = kind(
            limits,
            osqp_settings=OSQPSettings(max_iter=1, check_termination=1),
            polish_solution=False,
        )
        step = controller.step(jacobian, v, dq0, q, DT)
        assert not step.solved
        assert "maximum iterations" in step.status
        assert controller.solver_failures == 1
        np.testing.assert_array_equal(step.dq, safe.dq)
        np.testing.assert_array_equal(step.q, safe.q)
        assert step_bounds(limits, q, DT).violation(step.dq) == 0.0


@pytest.mark.parametrize(
    "solver", [name for name in available_solvers() if name != PERSISTENT_OSQP]
)
def test_every_qpsolvers_solver_gives_the_persistent_problems_answer(
    arm: ArmModel, rng: np.random.Generator, solver: str
) -> None:
    limits = JointLimits.from_arm(arm)
    pairs = [(kind(limits), kind(limits, solver=solver)) for kind in (WeightedQP, StrictQP)]
    compared = 0
    for _ in range(15):
        q = rng.uniform(arm.lower, arm.upper)
        jacobian = arm.frame_jacobian(q, "red")
        v, dq0 = rng.normal(size=3) * 3.0, rng.normal(size=4) * 3.0  # bounds often active
        for persistent, named in pairs:
            expected = persistent.step(jacobian, v, dq0, q, DT)
            got = named.step(jacobian, v, dq0, q, DT)
            for step in (expected, got):
                assert step_bounds(limits, q, DT).violation(step.dq) <= 1e-9
                if step.solved:
                    assert step.violation <= 1e-9
            if expected.solved and got.solved:
                np.testing.assert_allclose(got.dq, expected.dq, atol=1e-5)
                compared += 1
    # a cold start far from the last problem, with several joints at bounds, can defeat the
    # tight OSQP tolerances (the step is then the safe command, counted): rarely
    failures = [c.solver_failures for pair in pairs for c in pair]
    assert compared >= 26 and sum(failures) <= 4, failures


def test_bad_solver_names_weights_and_inputs_are_refused(arm: ArmModel) -> None:
    limits = JointLimits.from_arm(arm)
    with pytest.raises(InputError, match=r"unknown QP solver 'gurobi'.*osqp-persistent.*daqp"):
        WeightedQP(limits, solver="gurobi")
    with pytest.raises(InputError, match=r"QPWeights\.primary"):
        QPWeights(primary=0.0)
    with pytest.raises(InputError, match=r"QPWeights\.secondary"):
        QPWeights(secondary=float("nan"))
    with pytest.raises(InputError, match="max_iter"):
        OSQPSettings(max_iter=0)
    q = np.full(4, 0.2)
    jacobian = arm.frame_jacobian(q, "red")
    for kind in (WeightedQP, StrictQP):
        controller = kind(limits)
        with pytest.raises(InputError, match="jacobian"):
            controller.step(jacobian.T, np.zeros(3), np.zeros(4), q, DT)
        with pytest.raises(InputError, match="task_velocity must be finite"):
            controller.step(jacobian, [np.nan, 0.0, 0.0], np.zeros(4), q, DT)
        with pytest.raises(InputError, match="q must have shape"):
            controller.step(jacobian, np.zeros(3), np.zeros(4), np.zeros(5), DT)
        with pytest.raises(InputError, match="dt"):
            controller.step(jacobian, np.zeros(3), np.zeros(4), q, -DT)
        assert controller.solver_failures == 0


@pytest.fixture(scope="module")
def panda() -> ArmModel:
    """example-robot-data's Panda with its two finger joints locked: 7 joints."""
    model = example_robot_data.load("panda").model
    fingers = [model.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
    return ArmModel.from_pinocchio(pin.buildReducedModel(model, fingers, pin.neutral(model)))


@pytest.mark.parametrize("kind", [NullSpaceProjector, WeightedQP, StrictQP])
def test_any_robot_the_panda_moves_its_elbow_without_disturbing_its_hand(
    panda: ArmModel, kind: type[NullSpaceProjector | WeightedQP | StrictQP]
) -> None:
    assert panda.nq == 7
    limits = JointLimits.from_arm(panda)
    # the Panda's links are tenths of a metre: so are its singular values
    controller = kind(limits, Damping(threshold=0.05, max_damping=0.05))
    hand = "panda_hand_tcp"
    clearance = Clearance(
        panda, ClearanceParameters(gain=1.0, activation_distance=0.6), frame="panda_link4"
    )
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    start_hand = panda.frame_position(q, hand)
    start_elbow = panda.frame_position(q, "panda_link4")
    obstacle = start_elbow + np.array([0.0, 0.2, 0.0])
    dt, worst = 0.01, 0.0
    for k in range(200):
        # a small circle of 2 cm about the starting point, at 0.5 Hz
        phase = np.pi * k * dt
        target = start_hand + 0.02 * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0])
        speed = 0.02 * np.pi * np.array([-np.sin(phase), np.cos(phase), 0.0])
        p = panda.frame_position(q, hand)
        worst = max(worst, float(np.linalg.norm(target - p)))
        dq0 = clearance.evaluate(q, obstacle).velocity
        step = controller.step(
            panda.frame_jacobian(q, hand), speed + 5.0 * (target - p), dq0, q, dt
        )
        assert step_bounds(limits, q, dt).violation(step.dq) <= 1e-9
        q = step.q
    moved = np.linalg.norm(panda.frame_position(q, "panda_link4") - start_elbow)
    assert worst < 2e-3, f"hand error {worst:.2e} m"
    assert moved > 0.03, f"elbow moved {moved:.3f} m"
    assert clearance.distance(q, obstacle) > 0.2 + 0.03
    assert getattr(controller, "solver_failures", 0) == 0
    assert getattr(controller, "fallbacks", 0) == 0
