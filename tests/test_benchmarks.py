"""The benchmarks compare like with like: the same p(q), J(q), the same control commands."""

import sys
from pathlib import Path

import numpy as np

from conftest import random_configurations
from ivr_pin import ArmModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import control as control_benchmark
import kinematics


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
