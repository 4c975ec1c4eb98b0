"""The ``ivr-pin`` command line, run as users run it: the installed console script."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import analytic
from ivr_pin.report import REPORT_FK_TABLE
from ivr_pin.runs.cli import main


def ivr_pin(*args: str) -> subprocess.CompletedProcess[str]:
    script = shutil.which("ivr-pin", path=str(Path(sys.executable).parent))
    assert script is not None, "the ivr-pin console script is not installed"
    return subprocess.run([script, *args], capture_output=True, text=True, timeout=120)


def test_help_lists_the_commands() -> None:
    result = ivr_pin("--help")
    assert result.returncode == 0
    assert "fk-table" in result.stdout
    assert ivr_pin("fk-table", "--help").returncode == 0


def test_fk_table_prints_the_reports_ten_poses() -> None:
    result = ivr_pin("fk-table", "--no-images")
    assert result.returncode == 0, result.stderr
    rows = [line for line in result.stdout.splitlines() if re.match(r"^\d+\s", line)]
    assert len(rows) == 10
    for line, row in zip(rows, REPORT_FK_TABLE, strict=True):
        cells = re.split(r"\s{2,}", line.strip())
        assert cells[1] == row.label
        numbers = [float(x) for x in " ".join(cells[2:]).split() if not x.startswith("[")]
        k, pinocchio, printed, difference = (
            numbers[0:3],
            numbers[3:6],
            numbers[6:9],
            numbers[9],
        )
        expected = analytic.fk(np.array(row.q))
        np.testing.assert_allclose(k, expected, atol=5e-4)
        np.testing.assert_allclose(pinocchio, expected, atol=5e-4)
        assert printed == list(row.fk)
        assert difference == pytest.approx(np.linalg.norm(expected - row.fk), abs=5e-4)
    assert "erratum" in result.stdout and "3.14" in result.stdout


def test_fk_table_from_images_is_within_two_centimetres(tmp_path: Path) -> None:
    import json

    result = ivr_pin("fk-table", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "from images (m)" in result.stdout
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["poses"] == 10
    assert metrics["ee_err_mean_m"] <= 0.02  # the report: 1.03 m; best 2020 submission 0.33 m
    assert (tmp_path / "fk_table.txt").read_text().startswith("#")


def test_fk_table_runs_the_users_poses(tmp_path: Path) -> None:
    poses = tmp_path / "poses.csv"
    poses.write_text("joint1,joint2,joint3,joint4\n0.2,0.3,-0.4,0.5\n0,0.8,0.2,-0.6\n")
    result = ivr_pin("fk-table", "--poses", str(poses), "--no-images")
    assert result.returncode == 0, result.stderr
    rows = [line for line in result.stdout.splitlines() if re.match(r"^\d+\s", line)]
    assert len(rows) == 2 and "report" not in result.stdout.splitlines()[0]
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\n")
    result = ivr_pin("fk-table", "--poses", str(bad))
    assert result.returncode == 2 and "bad.csv:1" in result.stderr


def test_a_bad_urdf_is_an_error_message_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "bad.urdf").write_text("<robot")
    assert main(["fk-table", "--urdf", str(tmp_path / "bad.urdf")]) == 2
    error = capsys.readouterr().err
    assert "bad.urdf" in error and "not well-formed" in error and "Traceback" not in error


def test_no_command_is_a_usage_error() -> None:
    result = ivr_pin()
    assert result.returncode == 2
    assert "usage: ivr-pin" in result.stderr
