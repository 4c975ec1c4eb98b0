"""The clearance task: its analytic gradient against finite differences, the activation, d = 0."""

import itertools

import numpy as np
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, UnknownFrameError
from ivr_pin.control import Clearance, ClearanceParameters
from ivr_pin.control.clearance import activation


@pytest.fixture(scope="module")
def clearance(arm: ArmModel) -> Clearance:
    return Clearance(arm, ClearanceParameters(gain=0.7, activation_distance=4.0))


def test_the_gradient_is_the_central_difference_of_the_distance(
    arm: ArmModel, clearance: Clearance, rng: np.random.Generator
) -> None:
    h = 1e-6
    checked = 0
    for q in random_configurations(arm, rng, 300):
        obstacle = rng.uniform(-6.0, 6.0, size=3) + np.array([0.0, 0.0, 5.0])
        term = clearance.evaluate(q, obstacle)
        if term.distance < 0.1:
            continue  # the gradient of a norm turns fast next to its kink
        checked += 1
        numeric = np.empty(arm.nq)
        for j in range(arm.nq):
            step = np.zeros(arm.nq)
            step[j] = h
            numeric[j] = (
                clearance.distance(q + step, obstacle) - clearance.distance(q - step, obstacle)
            ) / (2 * h)
        np.testing.assert_allclose(term.gradient, numeric, atol=2e-8)
        assert term.distance == pytest.approx(clearance.distance(q, obstacle), abs=1e-12)
        np.testing.assert_allclose(term.position, arm.frame_position(q, "green"), atol=1e-12)
    assert checked > 250


def test_the_velocity_climbs_the_gradient_inside_the_activation_distance(
    arm: ArmModel, clearance: Clearance, rng: np.random.Generator
) -> None:
    for q in random_configurations(arm, rng, 200):
        green = arm.frame_position(q, "green")
        direction = rng.normal(size=3)
        obstacle = green + rng.uniform(0.05, 6.0) * direction / np.linalg.norm(direction)
        term = clearance.evaluate(q, obstacle)
        weight = activation(term.distance, 4.0)
        assert term.activation == pytest.approx(weight)
        np.testing.assert_allclose(term.velocity, 0.7 * weight * term.gradient, atol=1e-15)
        if term.distance >= 4.0:
            assert not term.velocity.any()
        # the secondary increases the distance to first order: ḋ = ∇d · q̇₀ ≥ 0
        assert float(term.gradient @ term.velocity) >= 0.0
        # the same numbers from kinematics the caller already has
        again = clearance.from_kinematics(
            arm.frame_position(q, "green"), arm.frame_jacobian(q, "green"), obstacle
        )
        np.testing.assert_allclose(again.velocity, term.velocity, atol=1e-14)


def test_the_activation_is_smooth_and_switches_off_at_the_activation_distance() -> None:
    assert activation(0.0, 2.0) == 1.0
    assert activation(2.0, 2.0) == 0.0
    assert activation(5.0, 2.0) == 0.0
    values = [activation(d, 2.0) for d in np.linspace(0.0, 2.5, 101)]
    assert all(a >= b for a, b in itertools.pairwise(values))
    # continuous with a continuous slope at d_a: the value goes as (d_a - d)², no jump, no kink
    for delta in (1e-2, 1e-3, 1e-4):
        assert activation(2.0 - delta, 2.0) == pytest.approx(3 * (delta / 2.0) ** 2, rel=0.02)
    slope_inside = (activation(2.0 - 1e-6, 2.0) - activation(2.0 - 2e-6, 2.0)) / 1e-6
    assert abs(slope_inside) < 1e-5


def test_at_the_obstacle_point_the_gradient_and_the_velocity_are_zero(
    arm: ArmModel, clearance: Clearance
) -> None:
    q = np.array([0.3, -0.4, 0.5, 0.2])
    term = clearance.evaluate(q, arm.frame_position(q, "green"))
    assert term.distance < 1e-12
    assert not term.gradient.any()
    assert not term.velocity.any()
    assert term.activation == 1.0


def test_bad_parameters_and_inputs_are_refused(arm: ArmModel, clearance: Clearance) -> None:
    for bad in (0.0, -1.0, float("nan"), float("inf"), True, "1"):
        with pytest.raises(InputError, match="gain"):
            ClearanceParameters(gain=bad)  # type: ignore[arg-type]
        with pytest.raises(InputError, match="activation_distance"):
            ClearanceParameters(activation_distance=bad)  # type: ignore[arg-type]
    with pytest.raises(UnknownFrameError, match="elbow"):
        Clearance(arm, frame="elbow")
    q = np.zeros(4)
    with pytest.raises(InputError, match="obstacle"):
        clearance.evaluate(q, [1.0, 2.0])
    with pytest.raises(InputError, match="obstacle"):
        clearance.evaluate(q, [1.0, np.nan, 2.0])
    with pytest.raises(InputError, match="q"):
        clearance.evaluate([0.0, 0.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="q"):
        clearance.evaluate([0.0, np.inf, 0.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="jacobian"):
        clearance.from_kinematics(np.zeros(3), np.zeros((3, 3)), np.ones(3))
