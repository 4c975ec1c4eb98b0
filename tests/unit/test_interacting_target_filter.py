"""The interacting multiple model: two constant-jerk filters mixed by how well they predict."""

from collections.abc import Callable

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.vision.interacting_target_filter import (
    AGILE_JERK_PROCESS_NOISE,
    InteractingTargetFilter,
)
from ivr_pin.vision.target_filter import JERK_PROCESS_NOISE, TargetFilter


def _imm() -> InteractingTargetFilter:
    return InteractingTargetFilter(
        [TargetFilter("jerk"), TargetFilter("jerk", AGILE_JERK_PROCESS_NOISE)]
    )


def _slow(t: float) -> np.ndarray:
    """within-reach.toml's sphere: an ellipse of period 30 s."""
    w = 2 * np.pi / 30
    return np.array([0.5 + 2.5 * np.cos(w * t), 2.5 * np.sin(w * t), 7.3 + 0.5 * np.sin(w * t)])


def _swinging(t: float) -> np.ndarray:
    """A 3-D Lissajous at up to 3.5 m/s and 11 m/s² (0.4 and 0.55 Hz)."""
    return np.array(
        [
            3.0 + 0.6 * np.sin(0.8 * np.pi * t),
            1.0 + 0.8 * np.cos(1.1 * np.pi * t),
            6.5 + 0.5 * np.sin(1.1 * np.pi * t + 1.0),
        ]
    )


def _rms_error(
    track: TargetFilter | InteractingTargetFilter,
    path: Callable[[float], np.ndarray],
    rng: np.random.Generator,
) -> float:
    """RMS position error after 5 s of 20 s of fixes with 2 mm of noise, m."""
    errors = []
    for k in range(600):
        t = k / 30
        estimate = track.update(t, path(t) + rng.normal(0, 0.002, 3))
        if k >= 150:
            errors.append(float(np.linalg.norm(estimate.position - path(t))))
    return float(np.sqrt(np.mean(np.square(errors))))


def test_an_agile_target_moves_the_weight_to_the_agile_model_and_a_slow_one_keeps_it_smooth(
    rng: np.random.Generator,
) -> None:
    """A target swinging at 3.5 m/s: the smooth filter alone is 3 cm off, the IMM a fifth of
    that, its weight on the agile model. On a slow orbit the IMM is within 10 % of the smooth
    filter, its weight on the smooth one."""
    smooth = _rms_error(TargetFilter("jerk"), _swinging, rng)
    track = _imm()
    agile = _rms_error(track, _swinging, rng)
    assert smooth > 0.02 and agile < smooth / 4, (smooth, agile)
    assert track.probabilities[1] > 0.5
    slow_alone = _rms_error(TargetFilter("jerk"), _slow, rng)
    track = _imm()
    slow = _rms_error(track, _slow, rng)
    assert slow < 1.1 * slow_alone, (slow, slow_alone)
    assert track.probabilities[0] > 0.5
    np.testing.assert_allclose(track.probabilities.sum(), 1.0)


def test_the_estimate_is_the_models_mixture_and_models_that_agree_change_nothing(
    rng: np.random.Generator,
) -> None:
    """Two identical models: the IMM is the one filter, to rounding (the mixing of equal
    states is no change). Its prediction and predicted motion are the models' weighted by
    their probabilities."""
    track = InteractingTargetFilter([TargetFilter("jerk"), TargetFilter("jerk")])
    alone = TargetFilter("jerk")
    for k in range(200):
        z = _slow(k / 30) + rng.normal(0, 0.002, 3) if k % 40 < 35 else None
        mixed, single = track.update(k / 30, z), alone.update(k / 30, z)
        np.testing.assert_allclose(mixed.position, single.position, atol=1e-9)
        np.testing.assert_allclose(mixed.velocity, single.velocity, atol=1e-8)
        assert mixed.coasting == single.coasting
    np.testing.assert_allclose(track.probabilities, [0.5, 0.5])
    track = _imm()
    for k in range(90):
        track.update(k / 30, _swinging(k / 30) + rng.normal(0, 0.002, 3))
    mu = track.probabilities
    ahead = 90 / 30 + 0.01
    expected = mu[0] * track.models[0].predict(ahead) + mu[1] * track.models[1].predict(ahead)
    np.testing.assert_allclose(track.predict(ahead), expected, atol=1e-12)
    position, velocity, _ = track.predict_motion(ahead)
    np.testing.assert_allclose(position, expected, atol=1e-12)
    h = 1e-5
    slope = (track.predict(ahead + h) - track.predict(ahead - h)) / (2 * h)
    np.testing.assert_allclose(velocity, slope, atol=1e-5)


def test_bad_models_and_settings_are_refused() -> None:
    with pytest.raises(InputError, match="two"):
        InteractingTargetFilter([TargetFilter("jerk")])
    with pytest.raises(InputError, match="motion"):
        InteractingTargetFilter([TargetFilter("jerk"), TargetFilter("acceleration")])
    with pytest.raises(InputError, match="sojourn"):
        InteractingTargetFilter([TargetFilter("jerk"), TargetFilter("jerk")], sojourn_s=0.0)
    with pytest.raises(InputError, match="initialised"):
        TargetFilter("jerk").set_state(np.zeros(12), np.eye(12))
    model = TargetFilter("jerk")
    model.update(0.0, np.zeros(3))
    with pytest.raises(InputError, match="shaped"):
        model.set_state(np.zeros(9), np.eye(9))
    with pytest.raises(InputError, match="finite"):
        model.set_state(np.full(12, np.nan), np.eye(12))
    assert JERK_PROCESS_NOISE < AGILE_JERK_PROCESS_NOISE
