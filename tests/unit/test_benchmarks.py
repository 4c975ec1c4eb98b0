"""The benchmarks compare like with like: the same p(q), J(q), the same control commands."""

import numpy as np

from conftest import random_configurations
from ivr_pin import ArmModel
from ivr_pin.control import Clearance, Damping, JointLimits, QPWeights, step_bounds
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.benchmarks import control as control_benchmark
from ivr_pin.runs.benchmarks import kinematics
from ivr_pin.runs.benchmarks import nullspace as nullspace_benchmark


def test_every_benchmarked_method_gives_the_same_answer(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    compared = kinematics.methods(ArmModel())
    assert len(compared) == 3
    for q in random_configurations(arm, rng, 100):
        results = [method(q) for method in compared.values()]
        for position, jacobian in results[1:]:
            np.testing.assert_allclose(position, results[0][0], atol=1e-12)
            np.testing.assert_allclose(jacobian, results[0][1], atol=1e-12)


def test_both_benchmarked_control_steps_give_the_same_commands(arm: ArmModel) -> None:
    states = control_benchmark.closed_loop_states(60, arm)
    compared = control_benchmark.trackers(arm)
    assert len(compared) == 2 and len(states) == 60
    for q, target, velocity in states:
        pinocchio, numpy_ = (
            tracker.step(q, target, velocity, control_benchmark.DT) for tracker in compared.values()
        )
        for field in ("q", "dq", "error", "task_velocity"):
            np.testing.assert_allclose(
                getattr(pinocchio, field), getattr(numpy_, field), rtol=1e-9, atol=1e-12
            )
        assert pinocchio.saturated == numpy_.saturated


def test_the_benchmarked_null_space_steps_solve_the_same_problem(arm: ArmModel) -> None:
    states = nullspace_benchmark.closed_loop_states(90, arm)
    compared = nullspace_benchmark.methods(arm)
    assert len(compared) == 9 and len(states) == 90
    limits = JointLimits.from_arm(arm)
    clearance = Clearance(ArmModel())
    undamped = 0
    for state in states:
        jacobian = arm.frame_jacobian(state.q, "red")
        results = {name: method(state) for name, method in compared.items()}
        bounds = step_bounds(limits, state.q, nullspace_benchmark.DT)
        for name, dq in results.items():
            # pink's own OSQP runs at its loose defaults: its bounds hold to about 1e-4
            limit = 1e-3 if name == nullspace_benchmark.PINK_OSQP else 1e-9
            assert bounds.violation(dq) <= limit, name
            # every method moves the end effector along the task velocity
            assert float((jacobian @ dq) @ state.v) > 0.0, name
        for kind in ("weighted", "strict"):
            persistent = results[f"{kind} QP, persistent OSQP"]
            for solver in ("osqp", "daqp"):
                np.testing.assert_allclose(
                    results[f"{kind} QP, qpsolvers {solver}"], persistent, atol=1e-6
                )
        if np.linalg.svd(jacobian, compute_uv=False)[-1] < Damping().threshold:
            continue  # our damping is on: a term pink's problem lacks
        undamped += 1
        # pink solves the weighted QP within the same bounds, but its SE(3)-log task Jacobian
        # differs from dp/dq by O(|v| Δt): it must agree on the direction of the end effector
        # and cannot beat ours on our problem's cost (ours is that problem's optimum)
        pink_dq, ours = (
            results[nullspace_benchmark.PINK_DAQP],
            results[nullspace_benchmark.WEIGHTED],
        )
        pink_v, our_v = jacobian @ pink_dq, jacobian @ ours
        assert pink_v @ our_v >= 0.9999 * np.linalg.norm(pink_v) * np.linalg.norm(our_v)
        dq0 = clearance.evaluate(state.q, state.obstacle).velocity
        assert weighted_cost(jacobian, state.v, dq0, ours) <= weighted_cost(
            jacobian, state.v, dq0, pink_dq
        ) * (1 + 1e-9)
    assert undamped > 45


def weighted_cost(jacobian: FloatArray, v: FloatArray, dq0: FloatArray, dq: FloatArray) -> float:
    """The weighted QP's cost over w₁ without damping: ‖J q̇ − v‖² + (w₂‖q̇ − q̇₀‖² + ρ‖q̇‖²)/w₁."""
    weights = QPWeights()
    residual = jacobian @ dq - v
    return float(
        residual @ residual
        + (weights.secondary * (dq - dq0) @ (dq - dq0) + weights.regularisation * dq @ dq)
        / weights.primary
    )
