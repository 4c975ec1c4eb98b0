"""ArmModel's dynamics: M(q), h(q, v), g(q) and frame accelerations against Pinocchio's other
algorithms, energies and finite differences; bad input. (Against MuJoCo:
tests/integration/test_dynamics_against_mujoco.py.)"""

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, UnknownFrameError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import MARKER_FRAMES

STATES = 300
SPEED = 3.0
"""Joint velocities and accelerations are drawn uniformly within ±SPEED rad/s (rad/s²)."""


def random_states(
    arm: ArmModel, rng: np.random.Generator, n: int
) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    """``n`` states (q, v, a): q over the whole joint range (corners first), v and a random."""
    qs = random_configurations(arm, rng, n)
    vs = rng.uniform(-SPEED, SPEED, size=(n, arm.nq))
    accelerations = rng.uniform(-SPEED, SPEED, size=(n, arm.nq))
    return list(zip(qs, vs, accelerations, strict=True))


def close(actual: FloatArray, expected: FloatArray, rtol: float) -> bool:
    """Whether ``actual`` is within ``rtol`` of ``expected`` relative to the larger norm, with
    an absolute floor of ``rtol`` (in the quantity's SI unit) for vectors near zero."""
    scale = max(float(np.linalg.norm(actual)), float(np.linalg.norm(expected)), 1.0)
    return float(np.linalg.norm(actual - expected)) <= rtol * scale


def test_mass_matrix_is_symmetric_positive_definite(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    smallest = np.inf
    for q in random_configurations(arm, rng, STATES):
        mass = arm.mass_matrix(q)
        assert mass.shape == (arm.nq, arm.nq) and mass.dtype == np.float64
        np.testing.assert_array_equal(mass, mass.T)
        np.linalg.cholesky(mass)  # raises LinAlgError unless positive definite
        smallest = min(smallest, float(np.linalg.eigvalsh(mass).min()))
    # the link-1 column keeps M definite even in the gimbal lock (joint 3 along joint 1)
    assert smallest > 1.0, f"smallest eigenvalue of M over the range: {smallest:.3g} kg m²"


def test_mass_matrix_columns_are_inverse_dynamics_of_unit_accelerations(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    model, data = arm.model, pin.Data(arm.model)
    zero = np.zeros(arm.nq)
    for q in random_configurations(arm, rng, STATES):
        gravity = pin.rnea(model, data, q, zero, zero).copy()
        columns = np.column_stack(
            [pin.rnea(model, data, q, zero, e) - gravity for e in np.eye(arm.nq)]
        )
        mass = arm.mass_matrix(q)
        assert close(mass, columns, 1e-12), np.abs(mass - columns).max()


def test_mass_matrix_gives_the_kinetic_energy(arm: ArmModel, rng: np.random.Generator) -> None:
    model, data = arm.model, pin.Data(arm.model)
    for q, v, _ in random_states(arm, rng, STATES):
        energy = pin.computeKineticEnergy(model, data, q, v)
        np.testing.assert_allclose(0.5 * v @ arm.mass_matrix(q) @ v, energy, rtol=1e-12)


def test_gravity_is_the_gradient_of_the_potential_energy(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    # V(q) = -sum m_i g . c_i(q), summed by Pinocchio from the link masses and centres: an
    # algorithm independent of the one behind g(q)
    np.testing.assert_array_equal(arm.model.gravity.linear, [0.0, 0.0, -9.81])
    model, data = arm.model, pin.Data(arm.model)
    step = 1e-6

    def potential(q: FloatArray) -> float:
        return float(pin.computePotentialEnergy(model, data, q))

    for q in random_configurations(arm, rng, STATES):
        numeric = np.array(
            [(potential(q + step * e) - potential(q - step * e)) / (2 * step) for e in np.eye(4)]
        )
        assert close(arm.gravity_torque(q), numeric, 1e-7), arm.gravity_torque(q) - numeric


def test_nonlinear_effects_are_inverse_dynamics_at_zero_acceleration(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    model, data = arm.model, pin.Data(arm.model)
    zero = np.zeros(arm.nq)
    for q, v, _ in random_states(arm, rng, STATES):
        bias = arm.nonlinear_effects(q, v)
        assert bias.shape == (arm.nq,)
        assert close(bias, pin.rnea(model, data, q, v, zero), 1e-12)
        np.testing.assert_allclose(arm.nonlinear_effects(q, zero), arm.gravity_torque(q), atol=0)


def test_coriolis_torques_follow_from_the_mass_matrix(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    # Lagrange: C(q, v) v = dM/dt v - 1/2 d(v' M v)/dq, with dM/dt = sum_k dM/dq_k v_k; both
    # from central differences of M(q) alone
    step = 1e-6
    for q, v, _ in random_states(arm, rng, STATES):
        derivatives = [
            (arm.mass_matrix(q + step * e) - arm.mass_matrix(q - step * e)) / (2 * step)
            for e in np.eye(arm.nq)
        ]
        mass_rate = sum(dm * vk for dm, vk in zip(derivatives, v, strict=True))
        coriolis = mass_rate @ v - 0.5 * np.array([v @ dm @ v for dm in derivatives])
        expected = coriolis + arm.gravity_torque(q)
        assert close(arm.nonlinear_effects(q, v), expected, 1e-7)
        # h is quadratic in v: h(q, s v) - g = s² (h(q, v) - g)
        np.testing.assert_allclose(
            arm.nonlinear_effects(q, 2 * v) - arm.gravity_torque(q),
            4 * coriolis,
            atol=1e-6,
        )


@pytest.mark.parametrize("frame", MARKER_FRAMES)
def test_frame_acceleration_is_jacobian_times_acceleration_plus_drift(
    arm: ArmModel, rng: np.random.Generator, frame: str
) -> None:
    zero = np.zeros(arm.nq)
    for q, v, a in random_states(arm, rng, STATES):
        acceleration = arm.frame_acceleration(q, v, a, frame)
        assert acceleration.shape == (3,)
        drift = arm.frame_acceleration(q, v, zero, frame)
        jacobian = arm.frame_jacobian(q, frame)
        assert close(acceleration, jacobian @ a + drift, 1e-12)
        # at rest only J a is left; the drift is quadratic in v
        assert close(arm.frame_acceleration(q, zero, a, frame), jacobian @ a, 1e-12)
        assert close(arm.frame_acceleration(q, -2 * v, zero, frame), 4 * drift, 1e-12)


@pytest.mark.parametrize("frame", MARKER_FRAMES)
def test_drift_is_the_time_derivative_of_the_jacobian_along_the_motion(
    arm: ArmModel, rng: np.random.Generator, frame: str
) -> None:
    # q(t) = q + v t: d/dt J(q(t)) at t = 0, by central differences, applied to v
    step = 1e-6
    zero = np.zeros(arm.nq)
    for q, v, _ in random_states(arm, rng, STATES):
        jacobian_rate = (
            arm.frame_jacobian(q + step * v, frame) - arm.frame_jacobian(q - step * v, frame)
        ) / (2 * step)
        assert close(arm.frame_acceleration(q, v, zero, frame), jacobian_rate @ v, 1e-7)


@pytest.mark.parametrize("frame", MARKER_FRAMES)
def test_frame_acceleration_is_the_second_derivative_of_the_position(
    arm: ArmModel, rng: np.random.Generator, frame: str
) -> None:
    # q(t) = q + v t + a t²/2 has q'(0) = v and q''(0) = a; p''(0) of p(t) = p(q(t)) by the
    # five-point stencil, whose error is O(step⁴)
    step = 2e-3

    def position(q: FloatArray, v: FloatArray, a: FloatArray, t: float) -> FloatArray:
        return arm.frame_position(q + v * t + 0.5 * a * t**2, frame)

    worst = 0.0
    for q, v, a in random_states(arm, rng, STATES):
        p = [position(q, v, a, k * step) for k in (-2, -1, 0, 1, 2)]
        numeric = (-p[0] + 16 * p[1] - 30 * p[2] + 16 * p[3] - p[4]) / (12 * step**2)
        difference = float(np.linalg.norm(arm.frame_acceleration(q, v, a, frame) - numeric))
        worst = max(worst, difference)
    assert worst <= 1e-5, f"largest |p'' - finite differences| = {worst:.2e} m/s²"


def test_results_are_copies_not_views_into_the_workspace(arm: ArmModel) -> None:
    q1, v1, a1 = np.array([0.3, -0.4, 0.5, 0.2]), np.array([1.0, -2.0, 0.5, 3.0]), np.ones(4)
    q2, v2, a2 = -q1[::-1], -v1[::-1], -a1
    first = (
        arm.mass_matrix(q1),
        arm.nonlinear_effects(q1, v1),
        arm.gravity_torque(q1),
        arm.frame_acceleration(q1, v1, a1, "red"),
    )
    saved = tuple(result.copy() for result in first)
    arm.mass_matrix(q2), arm.nonlinear_effects(q2, v2), arm.gravity_torque(q2)
    arm.frame_acceleration(q2, v2, a2, "red")
    for result, copy in zip(first, saved, strict=True):
        np.testing.assert_array_equal(result, copy)
    first[0][0, 0] = 1e6  # writing to a result touches nothing else
    np.testing.assert_array_equal(arm.mass_matrix(q1), saved[0])


def test_lists_are_accepted(arm: ArmModel) -> None:
    q, v, a = [0.1, 0.2, 0.3, 0.4], [0.5, -0.5, 1.0, -1.0], [1.0, 2.0, 3.0, 4.0]
    np.testing.assert_array_equal(arm.mass_matrix(q), arm.mass_matrix(np.array(q)))
    np.testing.assert_array_equal(
        arm.nonlinear_effects(q, v), arm.nonlinear_effects(np.array(q), np.array(v))
    )
    np.testing.assert_array_equal(
        arm.frame_acceleration(q, v, a, "green"),
        arm.frame_acceleration(np.array(q), np.array(v), np.array(a), "green"),
    )


Call = Callable[[ArmModel, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike], object]
CALLS: dict[str, tuple[Call, tuple[str, ...]]] = {
    "mass_matrix": (lambda arm, q, v, a: arm.mass_matrix(q), ("q",)),
    "gravity_torque": (lambda arm, q, v, a: arm.gravity_torque(q), ("q",)),
    "nonlinear_effects": (
        lambda arm, q, v, a: arm.nonlinear_effects(q, v),
        ("q", "v"),
    ),
    "frame_acceleration": (
        lambda arm, q, v, a: arm.frame_acceleration(q, v, a, "red"),
        ("q", "v", "a"),
    ),
}


@pytest.mark.parametrize("method", CALLS)
@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros(3), r"must have shape \(4,\)"),
        (np.zeros((1, 4)), r"must have shape \(4,\)"),
        (np.array([0.0, np.nan, 0.0, 0.0]), "must be finite; got nan at index 1"),
        (np.array([0.0, 0.0, np.inf, 0.0]), "must be finite; got inf at index 2"),
        ("abcd", "must be an array of joint angles"),
    ],
)
def test_bad_vectors_raise_input_error_naming_the_argument(
    arm: ArmModel, method: str, bad: npt.ArrayLike, message: str
) -> None:
    call, arguments = CALLS[method]
    good = np.zeros(arm.nq)
    for name in arguments:
        given: dict[str, npt.ArrayLike] = {
            argument: (bad if argument == name else good) for argument in ("q", "v", "a")
        }
        with pytest.raises(InputError, match=rf"^{name} {message}"):
            call(arm, given["q"], given["v"], given["a"])


def test_frame_acceleration_of_an_unknown_frame(arm: ArmModel) -> None:
    zero = np.zeros(arm.nq)
    with pytest.raises(UnknownFrameError) as raised:
        arm.frame_acceleration(zero, zero, zero, "purple")
    assert "'purple'" in str(raised.value) and "'end_effector'" in str(raised.value)
    with pytest.raises(UnknownFrameError):
        arm.frame_acceleration(zero, zero, zero, ["red"])  # type: ignore[arg-type]
    # the frame is checked after the vectors, as in frame_position
    with pytest.raises(InputError):
        arm.frame_acceleration(zero[:3], zero, zero, "purple")
