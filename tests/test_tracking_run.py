"""The closed loop, briefly: from the upright (singular) pose to tracking the sphere by camera."""

import json
from pathlib import Path

import numpy as np
import pytest

from ivr_pin.tracking_run import TrackingLog, run_tracking, tracking_metrics, write_tracking_outputs


@pytest.fixture(scope="module")
def log() -> TrackingLog:
    return run_tracking(2.5)


def test_from_upright_the_end_effector_reaches_the_sphere_by_camera(log: TrackingLog) -> None:
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert error[0] > 2.0  # it starts 2.5 m away, stretched upright
    # measured: below 0.05 m from about 1.3 s on (vision alone errs by about 1 cm)
    assert np.all(error[log.t > 2.0] < 0.1)
    assert log.refused.sum() == 0 and log.joint_limit_violations == 0
    assert np.all(np.isfinite(log.q_command))


def test_the_metrics_and_files(log: TrackingLog, tmp_path: Path) -> None:
    metrics = write_tracking_outputs(log, tmp_path)
    assert json.loads((tmp_path / "metrics.json").read_text()) == pytest.approx(metrics)
    for key in ("tracking_rms_m", "tracking_max_m", "joint_limit_violations", "step_median_us"):
        assert key in metrics
    assert metrics["frames"] == len(log.t) == 75
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "end_effector_x", "end_effector_y", "end_effector_z"]
    assert (tmp_path / "tracking.png").stat().st_size > 10_000
    # with a settling time longer than the run every frame counts
    longest = tracking_metrics(log, settle_s=10.0)["tracking_max_m"]
    assert isinstance(longest, float) and longest > 2.0
