"""The task-space PID: its presets, feed-forward, a derivative that does not kick, anti-windup."""

import dataclasses
import math

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.control import PIDGains, TaskSpacePID

DT = 1.0 / 30.0


def test_the_report_preset_is_the_reports_controller() -> None:
    report = PIDGains.report()
    assert report.kp == (0.5, 0.5, 0.5)
    assert report.ki == (1e-5, 1e-5, 1e-5)
    assert report.kd == (0.2, 0.2, 0.2)
    assert report.feedforward == 0.0  # q̇ = pinv(J)(Kp e + Kd ė + Ki ∫e): no feed-forward


def test_the_default_preset_feeds_the_target_velocity_forward_with_a_stiff_kp() -> None:
    default = PIDGains.default()
    assert default.feedforward == 1.0
    assert all(5.0 <= kp <= 20.0 for kp in default.kp)
    assert all(kp * DT < 1.0 for kp in default.kp)  # no overshoot in the sampled loop


def test_gains_are_frozen_per_axis_tuples_and_checked() -> None:
    gains = PIDGains(kp=[1, 2, 3], ki=np.zeros(3), kd=(0, 0, 0))  # type: ignore[arg-type]
    assert gains.kp == (1.0, 2.0, 3.0) and isinstance(gains.ki, tuple)
    assert hash(gains) == hash(PIDGains((1, 2, 3), (0, 0, 0), (0, 0, 0)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        gains.kp = (0.0, 0.0, 0.0)  # type: ignore[misc]
    with pytest.raises(InputError, match="kd"):
        PIDGains.uniform(1.0, 0.0, -1.0)
    with pytest.raises(InputError, match="kp"):
        PIDGains((1.0, 2.0), (0, 0, 0), (0, 0, 0))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="ki"):
        PIDGains((1, 1, 1), (0, float("nan"), 0), (0, 0, 0))


def test_the_command_is_feed_forward_plus_per_axis_feedback() -> None:
    pid = TaskSpacePID(PIDGains((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    v = pid.velocity((0.1, 0.2, 0.3), (0.0, 0.0, 9.0), (0.5, -0.5, 0.0), DT)
    assert v == pytest.approx((0.5 + 0.1, -0.5 + 0.4, 0.9))


def test_a_target_jump_moves_the_command_by_kp_only_no_derivative_kick() -> None:
    """The report's ė by differencing would add Kd·Δ/Δt = 0.2 · 1 m · 30/s = 6 m/s."""
    pid = TaskSpacePID(PIDGains.report())
    position = (2.0, 0.0, 6.0)
    for _ in range(30):  # at rest on the target
        pid.velocity((0.0, 0.0, 0.0), position, (0.0, 0.0, 0.0), DT)
        pid.integrate((0.0, 0.0, 0.0), DT, saturated=False)
    jumped = pid.velocity((1.0, 0.0, 0.0), position, (0.0, 0.0, 0.0), DT)
    assert jumped == pytest.approx((0.5, 0.0, 0.0))


def test_the_derivative_acts_on_the_measured_velocity_filtered() -> None:
    pid = TaskSpacePID(PIDGains.uniform(0.0, 0.0, 1.0, 0.0), derivative_time_constant=0.1)
    # the end effector moving at 1 m/s along x, the target still: D = -Kd ṗ, lagging
    commands = [pid.velocity((0, 0, 0), (k * DT, 0.0, 0.0), (0, 0, 0), DT)[0] for k in range(60)]
    assert commands[0] == 0.0  # no velocity measured from one sample
    assert -1.0 < commands[3] < commands[1] < 0.0
    assert commands[-1] == pytest.approx(-1.0, abs=1e-6)


def test_saturated_steps_never_wind_the_integrator_up() -> None:
    pid = TaskSpacePID(PIDGains.uniform(1.0, 1.0, 0.0), integral_band=10.0)
    for _ in range(10):
        pid.integrate((0.05, -0.05, 0.0), DT, saturated=False)
    wound = pid.integral
    assert wound == pytest.approx((0.5 * DT, -0.5 * DT, 0.0))
    for _ in range(100):
        pid.integrate((0.05, -0.05, 0.0), DT, saturated=True)
    assert pid.integral == wound
    # saturated, an error of the other sign still unwinds
    pid.integrate((-0.05, 0.05, 0.0), DT, saturated=True)
    assert abs(pid.integral[0]) < abs(wound[0]) and abs(pid.integral[1]) < abs(wound[1])


def test_the_integral_is_clamped_and_grows_only_inside_the_band() -> None:
    pid = TaskSpacePID(PIDGains.uniform(1.0, 2.0, 0.0), integral_limit=0.5, integral_band=0.1)
    for _ in range(100):
        pid.integrate((0.5, 0.0, 0.0), DT, saturated=False)  # 0.5 m: a transient
    assert pid.integral == (0.0, 0.0, 0.0)
    for _ in range(10_000):
        pid.integrate((0.05, 0.0, 0.0), DT, saturated=False)
    assert pid.integral[0] == pytest.approx(0.5 / 2.0)  # |Ki ∫e| ≤ 0.5 m/s
    pid.reset()
    assert pid.integral == (0.0, 0.0, 0.0)


def test_an_axis_without_ki_integrates_nothing() -> None:
    pid = TaskSpacePID(PIDGains((1, 1, 1), (1, 0, 1), (0, 0, 0)))
    for _ in range(10):
        pid.integrate((0.01, 0.01, 0.01), DT, saturated=False)
    assert pid.integral[1] == 0.0 and pid.integral[0] > 0.0


def test_the_proportional_term_approaches_no_faster_than_it_can_stop() -> None:
    """|P| = min(Kp |e|, √(2a|e|)) along the error: the P law within 2a/Kp², the braking
    speed beyond it; the feed-forward is never limited."""
    rng = np.random.default_rng(2)
    kp, a = 10.0, 10.0
    for _ in range(200):
        error = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 1)
        target_speed = rng.normal(size=3)
        pid = TaskSpacePID(PIDGains.uniform(kp, 0.0, 0.0), approach_acceleration=a)
        v = np.array(pid.velocity(tuple(error), (0.0, 0.0, 0.0), tuple(target_speed), DT))
        distance = np.linalg.norm(error)
        expected = min(kp * distance, np.sqrt(2 * a * distance)) * error / distance
        np.testing.assert_allclose(v - target_speed, expected, rtol=1e-12, atol=1e-15)
    unlimited = TaskSpacePID(PIDGains.uniform(kp, 0.0, 0.0), approach_acceleration=math.inf)
    assert unlimited.velocity((4.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0, 0, 0), DT)[0] == 40.0
    for wrong in (0.0, -1.0, math.nan, "10"):
        with pytest.raises(InputError, match="approach_acceleration"):
            TaskSpacePID(approach_acceleration=wrong)  # type: ignore[arg-type]
