"""The torque QP in the torque loop: the simulated arm driven by the strict QP over q̈."""

import numpy as np

from ivr_pin.resources import data_dir
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_metrics import tracking_metrics
from ivr_pin.scenario import load_scenario


def test_a_torque_run_with_the_strict_qp_stays_within_the_effort_limits() -> None:
    scenario = load_scenario(data_dir("sim") / "scenarios" / "within-reach.toml")
    log = run_tracking(
        2.0,
        scenario=scenario,
        drive="torque",
        torque_controller="torque-qp-strict",
        variant="qp-strict",
    )
    assert log.drive == "torque" and log.variant == "torque-qp-strict"
    assert log.torque_peak is not None
    assert np.isfinite(log.torque_peak).all()
    assert log.torque_peak.max() <= 1000.0
    metrics = tracking_metrics(log)
    assert max(metrics["torque_peak_nm"]) <= 1000.0  # type: ignore[call-overload]
    # the hand reaches the sphere it is shown: within 5 cm over the run's last half second
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert error[-15:].max() < 0.05
