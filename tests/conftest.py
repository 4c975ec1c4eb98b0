"""Shared fixtures: the arm model, random configurations across the full joint range.

tests/unit holds the tests that need neither a MuJoCo world nor the command line; tests/integration
holds those that do, and every test there is marked ``slow`` (``pytest -m "not slow"`` is the
inner loop).
"""

import os

# MuJoCo picks its GL backend at import; the machines here have no display.
os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path

import numpy as np
import pytest

from ivr_pin import ArmModel
from ivr_pin.joint_vectors import FloatArray

INTEGRATION = Path(__file__).resolve().parent / "integration"


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Everything under tests/integration builds a MuJoCo world or runs the command line: slow."""
    for item in items:
        if item.path.is_relative_to(INTEGRATION):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def arm() -> ArmModel:
    return ArmModel()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20201204)


def random_configurations(arm: ArmModel, rng: np.random.Generator, n: int) -> FloatArray:
    """``n`` configurations drawn uniformly over the whole joint range, limits included."""
    qs = rng.uniform(arm.lower, arm.upper, size=(n, arm.nq))
    # the corners of the range are where sign and axis mistakes show most
    qs[:4] = [arm.lower, arm.upper, np.zeros(arm.nq), (arm.lower + arm.upper) / 2]
    return qs
