"""`ivr-pin compare` on several scenarios: one table of scenario × variant, and its files."""

import json
from pathlib import Path

import pytest

from ivr_pin.resources import data_dir
from ivr_pin.runs.cli import main

SCENARIOS = data_dir("sim") / "scenarios"
KEYS = (
    "tracking_rms_m",
    "over_none_m",
    "tracking_excess_rms_m",
    "arm_box_min_m",
    "arm_box_penetration_frames",
    "joint_limit_violations",
    "gimbal_lock_frames",
    "solver_failures",
    "step_median_us",
    "step_p99_us",
    "level_disturbance_max",
)


def test_two_scenarios_make_one_table_and_each_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = [str(SCENARIOS / "box-sweep.toml"), str(SCENARIOS / "out-of-reach.toml")]
    variants = ["none", "qp-strict"]
    argv = ["compare", "--duration", "2", "--out", str(tmp_path), "--variants", *variants]
    assert main([*argv, "--scenario", *files]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "suite.json").read_text())
    names = [result["name"] for result in summary["scenarios"]]
    assert names == ["box-sweep", "out-of-reach"]
    assert summary["duration_override_s"] == 2.0
    for result in summary["scenarios"]:
        name = result["name"]
        assert list(result["variants"]) == variants
        for variant, row in result["variants"].items():
            assert all(key in row for key in KEYS), name
            assert row["frames"] == 60 and row["variant"] == variant
            disturbance = row["level_disturbance_max"]
            if variant == "none":
                assert disturbance is None  # damped least squares has no stack
            else:
                # the stack's three levels (end effector, clearance, margins); the strict QP
                # keeps the end effector exactly
                assert len(disturbance) == 3 and disturbance[0] <= 1e-6, disturbance
            assert (tmp_path / name / variant / "log.csv").is_file()
        assert result["variants"]["none"]["over_none_m"] == 0.0
        on_disk = json.loads((tmp_path / name / "metrics.json").read_text())
        assert on_disk["variants"].keys() == result["variants"].keys()
        assert (tmp_path / name / "runs.png").stat().st_size > 10_000
    box_sweep, out_of_reach = summary["scenarios"]
    assert box_sweep["scenario"]["start_q"] == [-0.3, 0.25, 0.9, -0.9]
    # the goals: within reach on box-sweep (judged, met or not), none out of reach
    assert set(box_sweep["goals"]) == set(variants)
    assert set(box_sweep["goals"]["qp-strict"]) == {
        "tracking_rms_at_most_2cm",
        "no_penetration",
        "arm_box_min_above_none",
    }
    assert out_of_reach["goals"] == {} and not out_of_reach["within_reach"]
    assert summary["goals_judged"] == 4
    assert (tmp_path / "suite.png").stat().st_size > 10_000
    # one table: a row per scenario × variant, then the goals in words and their count
    rows = [line.split()[:2] for line in printed.splitlines() if line.startswith(tuple(names))]
    assert [r for r in rows if r[1] in variants] == [[n, v] for n in names for v in variants]
    assert "gimbal" in printed and "penetration" in printed and "over none m" in printed
    assert "out-of-reach: no goals (the sphere leaves the reach)" in printed
    assert f"goals: {summary['goals_met']} of 4 met" in printed
    assert str(tmp_path / "suite.json") in printed


def test_the_suite_refuses_bad_input_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    box_sweep, gimbal = str(SCENARIOS / "box-sweep.toml"), str(SCENARIOS / "gimbal-lock.toml")
    for extra, message in (
        (["--suite", "--scenario", box_sweep], "either --suite or --scenario"),
        (["--scenario", box_sweep, "x.toml"], "no scenario file 'x.toml'"),
        (["--scenario", "x.toml"], "no scenario file 'x.toml'"),
        (["--scenario", gimbal, "--scenario", gimbal], "distinct names"),
    ):
        assert main(["compare", "--out", str(out), *extra]) == 2
        assert message in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())  # nothing ran


def test_the_torque_level_runs_beside_the_velocity_level_in_one_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = [str(SCENARIOS / "box-sweep.toml"), str(SCENARIOS / "within-reach.toml")]
    variants = ["qp-strict", "torque/osc", "torque/torque-qp-strict"]
    argv = ["compare", "--duration", "1.5", "--out", str(tmp_path), "--variants", *variants]
    assert main([*argv, "--scenario", *files, "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((tmp_path / "suite.json").read_text())
    for result in summary["scenarios"]:
        rows = result["variants"]
        assert rows["qp-strict"]["drive"] == "servo"
        for name in variants[1:]:
            assert rows[name]["drive"] == "torque" and rows[name]["torque_peak_max_nm"] <= 1000
            assert (tmp_path / result["name"] / name / "log.csv").is_file()
    goals = summary["scenarios"][0]["goals"]
    # the torque QP keeps the damper hard: judged for penetration as the velocity QPs are
    assert "no_penetration" in goals["torque/torque-qp-strict"]
    assert "no_penetration" not in goals["torque/osc"]
    assert "torque RMS N m" in printed and "peak N m" in printed and "leak m/s²" in printed
