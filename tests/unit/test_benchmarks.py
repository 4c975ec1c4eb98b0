"""The benchmarks compare like with like: the same p(q), J(q), the same control commands."""

import numpy as np

from conftest import random_configurations
from ivr_pin import ArmModel
from ivr_pin.control import JointLimits, step_bounds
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


def test_the_benchmarked_stack_steps_solve_the_same_problem(arm: ArmModel) -> None:
    states = nullspace_benchmark.closed_loop_states(60, arm)
    compared = nullspace_benchmark.methods(arm)
    assert len(states) == 60
    limits = JointLimits.from_arm(arm)
    damped = 0
    for state in states:
        results = {
            name: method(state)
            for name, method in compared.items()
            if name != nullspace_benchmark.ROWS
        }
        bounds = step_bounds(limits, state.q, nullspace_benchmark.DT)
        jacobian = state.levels[0].matrix
        for name, dq in results.items():
            # pink's own OSQP runs at its loose defaults: its bounds hold to about 1e-4
            limit = 1e-3 if name == nullspace_benchmark.PINK_OSQP else 1e-9
            assert bounds.violation(dq) <= limit, name
            # every method moves the end effector along the task velocity
            assert float((jacobian @ dq) @ state.v) > 0.0, name
        for name in (nullspace_benchmark.STRICT_DAQP, nullspace_benchmark.WEIGHTED_DAQP):
            # the QPs hold the clearance damper hard (the projector has no inequalities)
            assert state.damper.violation(results[name]) <= 1e-9, name
        # OSQP's polished answers: within 1e-6 on 2955 of the stress set's 3000 stages
        # (docs/performance.md), and here up to 1.3e-6 rad/s from daqp's
        np.testing.assert_allclose(
            results[nullspace_benchmark.STRICT_OSQP],
            results[nullspace_benchmark.STRICT_DAQP],
            atol=1e-5,
        )
        np.testing.assert_allclose(
            results[nullspace_benchmark.WEIGHTED_OSQP],
            results[nullspace_benchmark.WEIGHTED_DAQP],
            atol=1e-5,
        )
        damped += bool(np.any(state.levels[1].matrix))
    # the box sweeps past: the clearance level is active in some of the states
    assert damped > 10
