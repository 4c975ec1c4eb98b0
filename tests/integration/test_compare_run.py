"""`ivr-pin compare`: the variants run on the same scenario and are scored side by side."""

import json
from pathlib import Path

import pytest

from ivr_pin import InputError
from ivr_pin.runs.cli import main
from ivr_pin.runs.compare import BOX_NEAR_M, comparison_goals, run_comparison

ISSUE_KEYS = (
    "tracking_rms_m",
    "green_box_min_m",
    "green_box_mean_m",
    "arm_box_min_m",
    "arm_box_penetration_frames",
    "joint_limit_violations",
    "step_median_us",
    "step_p99_us",
    "solver_failures",
)


def test_the_compare_command_scores_every_variant_on_the_same_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    variants = ["none", "projector", "qp-strict"]
    argv = ["compare", "--duration", "2", "--out", str(tmp_path), "--variants", *variants]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    rows = metrics["variants"]
    assert list(rows) == variants
    for name in variants:
        assert all(key in rows[name] for key in ISSUE_KEYS)
        assert rows[name]["variant"] == name and rows[name]["frames"] == 60
        assert (tmp_path / name / "log.csv").is_file() and name in printed
        assert rows[name]["joint_limit_violations"] == 0
    assert rows["qp-strict"]["solver_failures"] == 0
    # the same start and targets: only the spare degree of freedom differs; on the original
    # orbits the box stays beyond the clearance's reach, so it may not cost anything
    for name in ("projector", "qp-strict"):
        assert rows[name]["tracking_rms_m"] <= rows["none"]["tracking_rms_m"] * 1.1
        # nearer than none's only beyond the clearance's reach (BOX_NEAR_M), where it does not act
        closest = min(rows["none"]["arm_box_min_m"], BOX_NEAR_M)
        assert rows[name]["arm_box_min_m"] >= closest - 0.01
        assert metrics["goals"][name]["arm_box_min_not_below_none"]
    assert rows["qp-strict"]["arm_box_penetration_frames"] == 0
    assert set(metrics["goals"]) == {"projector", "qp-strict"}
    assert (tmp_path / "green_box.png").stat().st_size > 10_000
    assert "arm-box min m" in printed and "penetration frames" in printed
    assert "green-box min" in printed  # the table, then a line of goals per null-space variant
    assert "\nprojector: " in printed and "\nqp-strict: " in printed


def test_compare_refuses_unknown_or_repeated_variants(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        main(["compare", "--out", str(tmp_path), "--variants", "pseudo-inverse"])
    with pytest.raises(InputError, match="distinct"):
        run_comparison(1.0, ["none", "none"])
    with pytest.raises(InputError, match="qp-weighted"):
        run_comparison(1.0, [])


def test_the_goals_are_judged_against_none() -> None:
    def row(rms: float, closest: float, violations: int = 0, inside: int = 0) -> dict[str, object]:
        return {
            "tracking_rms_m": rms,
            "arm_box_min_m": closest,
            "joint_limit_violations": violations,
            "arm_box_penetration_frames": inside,
        }

    none = row(0.40, 0.8)
    goals = comparison_goals(
        {
            "none": none,
            "projector": row(0.43, 0.795),  # within 10 %, and within 1 cm of none's: met
            "qp-weighted": row(0.45, 1.6),  # 12.5 % worse tracking: missed
            "qp-strict": row(0.40, 0.7, violations=3, inside=2),  # closer, limits, inside
        }
    )
    assert goals["projector"] == {
        "tracking_within_10_percent_of_none": True,
        "arm_box_min_not_below_none": True,
    }
    assert not goals["qp-weighted"]["tracking_within_10_percent_of_none"]
    assert goals["qp-weighted"]["no_joint_limit_violations"]
    assert goals["qp-weighted"]["no_penetration_frames"]
    assert goals["qp-strict"] == {
        "tracking_within_10_percent_of_none": True,
        "arm_box_min_not_below_none": False,
        "no_joint_limit_violations": False,
        "no_penetration_frames": False,
    }
    assert comparison_goals({"projector": row(0.4, 4.0)}) == {}
    # none far from the box (beyond the clearance's reach): a variant need only stay beyond it
    far = {"none": row(0.4, 1.7), "projector": row(0.4, 1.2), "qp-strict": row(0.4, 0.95)}
    goals = comparison_goals(far)
    assert goals["projector"]["arm_box_min_not_below_none"]
    assert not goals["qp-strict"]["arm_box_min_not_below_none"]
    assert pytest.approx(1.0) == BOX_NEAR_M
