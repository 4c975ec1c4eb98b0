"""The closed loop, briefly: from the upright (singular) pose to tracking the sphere by camera."""

import json
from pathlib import Path

import numpy as np
import pytest

from ivr_pin.cli import main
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


def test_the_track_command_with_a_video(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["track", "--duration", "0.5", "--out", str(tmp_path), "--video"]) == 0
    printed = capsys.readouterr().out
    assert "tracking error RMS" in printed and "out of reach" in printed
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["frames"] == 15
    videos = sorted(tmp_path.glob("video.*"))
    assert len(videos) == 1 and videos[0].stat().st_size > 10_000
    assert str(videos[0]) in printed


def test_track_refuses_a_bad_scenario_and_unknown_gains(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nowhere.toml"
    assert main(["track", "--out", str(tmp_path), "--scenario", str(missing)]) == 2
    assert "nowhere.toml" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["track", "--out", str(tmp_path), "--gains", "fast"])
