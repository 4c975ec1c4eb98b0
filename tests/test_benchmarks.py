"""The kinematics benchmark compares like with like: every method computes the same p(q), J(q)."""

import sys
from pathlib import Path

import numpy as np

from conftest import random_configurations
from ivr_pin import ArmModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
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
