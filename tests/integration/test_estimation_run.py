"""The vision experiment end to end: World → images → Perception → scores, files and plots."""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from ivr_pin.runs.cli import main
from ivr_pin.runs.estimate import (
    EstimationLog,
    estimation_metrics,
    run_estimation,
    write_estimation_outputs,
)


@pytest.fixture(scope="module")
def log() -> EstimationLog:
    return run_estimation(duration=4.0, fps=10.0)


def test_a_short_run_meets_the_accuracy_goals(log: EstimationLog) -> None:
    metrics = estimation_metrics(log)
    assert metrics["frames"] == 40
    for joint, rms in metrics["joint_rms_rad"]["model"].items():  # type: ignore[index]
        assert rms <= 0.02, joint
    assert max(metrics["joint_max_rad"]["model"].values()) <= 0.15  # type: ignore[index]
    assert metrics["sphere_err_median_m"] <= 0.03  # type: ignore[operator]
    assert metrics["sphere_err_p95_m"] <= 0.10  # type: ignore[operator]
    assert metrics["classification_accuracy"] >= 0.99  # type: ignore[operator]
    # the report's pipeline on the same frames is an order of magnitude worse
    baseline, ours = metrics["sphere_baseline_err_median_m"], metrics["sphere_err_median_m"]
    assert baseline > 5 * ours  # type: ignore[operator]


def test_outputs_are_written(log: EstimationLog, tmp_path: Path) -> None:
    metrics = write_estimation_outputs(log, tmp_path)
    stored = json.loads((tmp_path / "metrics.json").read_text())
    for key in (
        "joint_rms_rad",
        "joint_max_rad",
        "sphere_err_median_m",
        "sphere_err_p95_m",
        "box_err_median_m",
        "classification_accuracy",
        "frames",
        "occluded_frames",
        "vision_ms_median",
    ):
        assert key in stored
    assert stored["frames"] == metrics["frames"] == 40
    assert set(stored["joint_rms_rad"]) == {"model", "baseline"}
    with (tmp_path / "log.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 40
    np.testing.assert_allclose(float(rows[-1]["t"]), 3.9, atol=1e-9)
    for plot in ("joints.png", "sphere.png"):
        image = cv2.imread(str(tmp_path / plot))
        assert image is not None and image.shape[0] > 300 and image.std() > 10


def test_the_estimate_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["estimate", "--duration", "1", "--fps", "5", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "model RMS" in out and "metrics.json" in out
    assert json.loads((tmp_path / "metrics.json").read_text())["frames"] == 5
