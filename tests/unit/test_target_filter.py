"""The targets' constant-velocity Kalman filter."""

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.trajectories import original_sphere
from ivr_pin.vision.target_filter import ConstantVelocityFilter


def test_a_constant_velocity_track_is_recovered_from_noisy_fixes() -> None:
    rng = np.random.default_rng(0)
    track = ConstantVelocityFilter(measurement_noise=0.02)
    start, velocity = np.array([1.0, -2.0, 6.0]), np.array([0.3, 0.1, -0.2])
    errors = []
    for k in range(300):
        t = k / 30
        estimate = track.update(t, start + velocity * t + rng.normal(0, 0.02, 3))
        if k >= 100:
            errors.append(np.linalg.norm(estimate.position - (start + velocity * t)))
    # a single fix errs by 0.035 m (0.02 m per axis); the filter by far less
    assert np.median(errors) < 0.015
    np.testing.assert_allclose(estimate.velocity, velocity, atol=0.05)
    assert not estimate.coasting and estimate.seconds_since_seen == 0


def test_the_original_orbit_is_tracked_with_its_velocity() -> None:
    rng = np.random.default_rng(1)
    sphere = original_sphere()
    track = ConstantVelocityFilter()
    errors, velocity_errors = [], []
    h = 1e-4
    for k in range(900):
        t = k / 30
        estimate = track.update(t, sphere(t) + rng.normal(0, 0.02, 3))
        if t > 5:
            errors.append(np.linalg.norm(estimate.position - sphere(t)))
            true_velocity = (sphere(t + h) - sphere(t - h)) / (2 * h)
            velocity_errors.append(np.linalg.norm(estimate.velocity - true_velocity))
    assert np.median(errors) < 0.02
    assert np.median(velocity_errors) < 0.08  # the orbit's speed is about 0.55 m/s


def test_a_hidden_target_coasts_on_the_prediction_and_is_flagged() -> None:
    track = ConstantVelocityFilter(measurement_noise=0.001)
    velocity = np.array([0.5, 0.0, 0.0])
    for k in range(60):
        track.update(k / 30, velocity * k / 30)
    hidden = [track.update(k / 30, None) for k in range(60, 90)]  # one second out of sight
    assert all(h.coasting for h in hidden)
    assert hidden[-1].seconds_since_seen == pytest.approx(30 / 30 - 1 / 30 + 1 / 30, abs=1e-9)
    np.testing.assert_allclose(hidden[-1].position, velocity * 89 / 30, atol=0.01)
    seen = track.update(90 / 30, velocity * 90 / 30)
    assert not seen.coasting and seen.seconds_since_seen == 0


def test_one_view_corrects_across_its_ray_and_coasts_along_it() -> None:
    """Seen by one camera for 2 s of the original orbit: the estimate stays on the ray (what the
    view shows) and is better than coasting; along the ray it is the prediction."""
    sphere = original_sphere()
    camera = np.array([0.0, -18.0, 5.5])  # camera2, base frame: it looks along +y
    rayed, coasted = ConstantVelocityFilter(), ConstantVelocityFilter()
    for k in range(300):  # 10 s of two-view fixes at 30 Hz
        t = k / 30
        for track in (rayed, coasted):
            track.update(t, sphere(t))
    across, along, coast = [], [], []
    for k in range(300, 360):
        t = k / 30
        direction = sphere(t) - camera
        direction /= np.linalg.norm(direction)
        estimate = rayed.update(t, None, ray=(camera, direction))
        assert estimate.coasting  # partly a prediction
        offset = estimate.position - sphere(t)
        along.append(abs(offset @ direction))
        across.append(float(np.linalg.norm(offset - (offset @ direction) * direction)))
        coast.append(float(np.linalg.norm(coasted.update(t, None).position - sphere(t))))
    assert max(across) < 0.01  # on the ray, to a centimetre
    # never worse than coasting: along the ray (here most of the orbit's acceleration) it is one
    assert np.all(np.hypot(across, along) <= np.array(coast) + 1e-9)
    assert rayed.update(12.1, sphere(12.1)).coasting is False  # two views again: a fix


def test_before_any_fix_the_position_is_unknown() -> None:
    track = ConstantVelocityFilter()
    estimate = track.update(0.0, None)
    assert estimate.coasting and np.all(np.isnan(estimate.position))
    assert not track.initialised and np.all(np.isnan(track.predict(1.0)))


@pytest.mark.parametrize(
    "measurement", [np.array([0.0, np.nan, 0.0]), np.zeros(2), "here"], ids=["nan", "2d", "str"]
)
def test_bad_measurements_are_refused(measurement: object) -> None:
    track = ConstantVelocityFilter()
    with pytest.raises(InputError, match="3 finite numbers"):
        track.update(0.0, measurement)  # type: ignore[arg-type]


def test_time_must_not_go_backwards_and_settings_must_be_positive() -> None:
    track = ConstantVelocityFilter()
    track.update(1.0, np.zeros(3))
    with pytest.raises(InputError, match="backwards"):
        track.update(0.5, np.zeros(3))
    with pytest.raises(InputError, match="measurement_noise"):
        ConstantVelocityFilter(measurement_noise=0.0)


def test_the_per_axis_filter_is_the_six_by_six_kalman_filter() -> None:
    """Three 2 × 2 filters sharing a covariance give what the full 6 × 6 matrices give."""
    rng = np.random.default_rng(7)
    q, sigma, velocity_std = 0.05, 0.03, 1.5
    track = ConstantVelocityFilter(q, sigma, velocity_std)
    t, x, P = 0.0, np.zeros(6), np.eye(6)
    started = False
    for _ in range(300):
        t += rng.choice([1 / 30, 1 / 15, 0.2])
        z = rng.normal(0.0, 3.0, 3) if rng.random() > 0.3 else None
        estimate = track.update(t, z)
        if not started:
            if z is None:
                continue
            started, last = True, t
            x = np.concatenate([z, np.zeros(3)])
            P = np.diag([sigma**2] * 3 + [velocity_std**2] * 3)
            continue
        dt, last = t - last, t
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        Q = q * np.kron([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]], np.eye(3))
        x, P = F @ x, F @ P @ F.T + Q
        if z is not None:
            H = np.hstack([np.eye(3), np.zeros((3, 3))])
            R = sigma**2 * np.eye(3)
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
            x = x + K @ (z - H @ x)
            P = (np.eye(6) - K @ H) @ P @ (np.eye(6) - K @ H).T + K @ R @ K.T
        np.testing.assert_allclose(estimate.position, x[:3], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(estimate.velocity, x[3:], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(track.covariance, P, rtol=1e-10, atol=1e-15)
