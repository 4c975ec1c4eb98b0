"""The joints' Kalman filters: Singer's damped-rate model, corrections, the seam at ±π."""

import math

import numpy as np
import pytest

from ivr_pin.errors import InputError
from ivr_pin.vision.angle_filter import DampedRateFilter


def expm(matrix: np.ndarray) -> np.ndarray:
    """The matrix exponential by its Taylor series (small matrices of small norm here)."""
    term, total = np.eye(len(matrix)), np.eye(len(matrix))
    for k in range(1, 30):
        term = term @ matrix / k
        total = total + term
    return total


def covariance(f: DampedRateFilter, i: int) -> np.ndarray:
    return np.array(
        [
            [f.angle_variance[i], f.covariance_angle_rate[i]],
            [f.covariance_angle_rate[i], f.rate_variance[i]],
        ]
    )


def test_prediction_is_the_singer_model(rng: np.random.Generator) -> None:
    for _ in range(50):
        sigma, tau, dt = rng.uniform(0.05, 2.0), rng.uniform(0.2, 10.0), rng.uniform(1e-3, 0.1)
        f = DampedRateFilter(sigma, tau, 0.5, 0.7)
        f.reset(np.array([0.2]))
        f.rate = np.array([rng.uniform(-1, 1)])
        before = (f.angle[0], f.rate[0], covariance(f, 0))
        f.predict(dt)
        # the exact transition of q̇ = ω, ω̇ = −ω/τ
        transition = expm(np.array([[0.0, 1.0], [0.0, -1.0 / tau]]) * dt)
        mean = transition @ np.array(before[:2])
        np.testing.assert_allclose([f.angle[0], f.rate[0]], mean, rtol=1e-12, atol=1e-14)
        propagated = transition @ before[2] @ transition.T
        # the noise term: σ² [[dt³/3, dt²/2], [dt²/2, dt]], what the exact one is to O(dt/τ)
        noise = covariance(f, 0) - propagated
        expected = sigma**2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        np.testing.assert_allclose(noise, expected, rtol=1e-9, atol=1e-15)


def test_an_unseen_rate_carries_the_angle_at_most_rate_times_tau() -> None:
    f = DampedRateFilter(0.1, 2.0, 0.1, 0.1)
    f.reset(np.array([0.0]))
    f.rate = np.array([0.5])
    for _ in range(3000):
        f.predict(1 / 30)
        f.correct(np.array([123.0]), np.array([math.inf]))  # nothing seen
    assert f.angle[0] == pytest.approx(0.5 * 2.0, rel=1e-6)
    assert abs(f.rate[0]) < 1e-12


def test_correction_follows_the_kalman_update(rng: np.random.Generator) -> None:
    for _ in range(50):
        f = DampedRateFilter(0.3, 2.0, rng.uniform(0.01, 1), rng.uniform(0.01, 1))
        f.reset(rng.uniform(-1, 1, 3))
        f.predict(0.05)
        prior_mean = np.column_stack([f.angle, f.rate])
        prior_cov = [covariance(f, i) for i in range(3)]
        z, r = f.angle + rng.normal(0, 0.1, 3), rng.uniform(1e-4, 1e-1, 3)
        f.correct(z, r)
        for i in range(3):
            h = np.array([1.0, 0.0])
            gain = prior_cov[i] @ h / (h @ prior_cov[i] @ h + r[i])
            mean = prior_mean[i] + gain * (z[i] - prior_mean[i][0])
            cov = prior_cov[i] - np.outer(gain, h @ prior_cov[i])
            np.testing.assert_allclose([f.angle[i], f.rate[i]], mean, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(covariance(f, i), cov, rtol=1e-10, atol=1e-16)
            assert f.angle_variance[i] < prior_cov[i][0, 0]


def test_correct_to_a_fused_estimate_is_the_same_update(rng: np.random.Generator) -> None:
    # a fit that combined the prediction with the measurement z lands at the Kalman posterior;
    # handing that posterior to correct_to must leave the filter as correct(z) does
    for _ in range(50):
        a, b = DampedRateFilter(0.3, 2.0, 0.2, 0.5), DampedRateFilter(0.3, 2.0, 0.2, 0.5)
        start = rng.uniform(-3, 3, 4)
        a.reset(start)
        b.reset(start)
        a.predict(0.1)
        b.predict(0.1)
        z, r = a.angle + rng.normal(0, 0.3, 4), rng.uniform(1e-4, 1.0, 4)
        posterior = a.angle + a.angle_variance / (a.angle_variance + r) * (z - a.angle)
        a.correct(z, r)
        b.correct_to(posterior, r)
        for name in ("angle", "rate", "angle_variance", "covariance_angle_rate", "rate_variance"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-12)


def test_a_repeated_frame_changes_nothing() -> None:
    f = DampedRateFilter()
    f.reset(np.array([0.3]))
    f.rate = np.array([1.0])
    assert f.predict(0.0)[0] == 0.3 and f.predict(-1.0)[0] == 0.3
    assert f.angle_variance[0] == 1.0


@pytest.mark.parametrize("field", [0, 1, 2, 3])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_bad_settings_are_refused(field: int, bad: float) -> None:
    settings = [0.5, 2.0, 1.0, 1.0]
    settings[field] = bad
    with pytest.raises(InputError, match="must be a finite number > 0"):
        DampedRateFilter(*settings)


def test_a_known_destination_replaces_the_models_prediction() -> None:
    free, told = DampedRateFilter(), DampedRateFilter()
    for f in (free, told):
        f.reset(np.array([0.1, -0.2]))
        f.rate = np.array([0.5, 0.0])
    free.predict(0.1)
    predicted = told.predict(0.1, towards=np.array([0.3, -0.25]))
    np.testing.assert_allclose(predicted, [0.3, -0.25])
    np.testing.assert_allclose(told.rate, [(0.3 - 0.1) / 0.1, (-0.25 + 0.2) / 0.1])
    for name in ("angle_variance", "covariance_angle_rate", "rate_variance"):
        np.testing.assert_array_equal(getattr(told, name), getattr(free, name))


def test_a_commands_spread_bounds_an_unseen_angles_variance() -> None:
    """Unseen for 10 s, an angle's variance grows without bound on the model alone; at a
    command with a spread it stays within that spread (and each 2 × 2 covariance stays
    positive definite), while an angle the bound does not reach keeps the model's."""
    free, bounded = DampedRateFilter(), DampedRateFilter()
    for joints in (free, bounded):
        joints.reset(np.zeros(2))
    spread = np.array([0.003, 10.0])
    for k in range(300):
        command = np.full(2, 0.001 * k)
        free.predict(1 / 30, command)
        bounded.predict(1 / 30, command, spread)
    assert free.angle_variance[0] > 1.0
    assert bounded.angle_variance[0] == pytest.approx(0.003**2)
    assert bounded.angle_variance[1] == pytest.approx(free.angle_variance[1])
    determinant = bounded.angle_variance * bounded.rate_variance - bounded.covariance_angle_rate**2
    assert np.all(determinant > 0)
    np.testing.assert_allclose(bounded.angle, 0.299)
