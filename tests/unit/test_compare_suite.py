"""The suite's goals, table and figures, on synthetic metrics (no world, no run)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.runs.compare import (
    BOX_NEAR_M,
    TRACKING_GOAL_M,
    scenario_result,
    suite_goals,
    suite_summary,
    suite_table,
)
from ivr_pin.runs.plots import plot_scenario_runs, plot_suite
from ivr_pin.runs.scenario_suite import SuiteScenario
from ivr_pin.runs.tracking_log import level_disturbance_array
from ivr_pin.runs.tracking_metrics import GIMBAL_LOCK_MARGIN_RAD, gimbal_lock_frames


def metrics(
    rms: float,
    closest: float,
    penetration: int = 0,
    reachable: float = 1.0,
    levels: list[float] | None = None,
) -> dict[str, object]:
    return {
        "tracking_rms_m": rms,
        "tracking_excess_rms_m": rms,
        "reachable_fraction": reachable,
        "arm_box_min_m": closest,
        "arm_box_penetration_frames": penetration,
        "joint_limit_violations": 0,
        "gimbal_lock_frames": 3,
        "solver_failures": 0,
        "step_median_us": 50.0,
        "step_p99_us": 120.0,
        "level_disturbance_max": levels,
    }


def suite_entry(
    name: str, within_reach: bool | None = True, box_near: bool | None = True
) -> SuiteScenario:
    return SuiteScenario(name, Path(f"{name}.toml"), 12.0, within_reach, box_near, "a test")


RUNS = {
    "none": metrics(0.010, 0.30, penetration=12),
    "projector": metrics(0.015, 0.45),  # every goal met
    "qp-weighted": metrics(0.030, 0.50),  # tracks too badly
    "qp-strict": metrics(0.012, 0.20, penetration=2),  # goes into the box, closer than none
}


def test_the_goals_on_a_scenario_within_reach_with_the_box_near() -> None:
    goals = suite_goals(RUNS, within_reach=True, box_near=True)
    verdicts = {v: {k: g["met"] for k, g in goal.items()} for v, goal in goals.items()}
    assert verdicts == {
        "none": {"tracking_rms_at_most_2cm": True},
        "projector": {"tracking_rms_at_most_2cm": True, "arm_box_min_above_none": True},
        "qp-weighted": {
            "tracking_rms_at_most_2cm": False,
            "no_penetration": True,
            "arm_box_min_above_none": True,
        },
        "qp-strict": {
            "tracking_rms_at_most_2cm": True,
            "no_penetration": False,
            "arm_box_min_above_none": False,
        },
    }
    missed = goals["qp-strict"]["arm_box_min_above_none"]
    assert (missed["value"], missed["target"]) == (0.20, 0.30)
    assert goals["qp-weighted"]["tracking_rms_at_most_2cm"]["target"] == TRACKING_GOAL_M
    # exactly 2 cm meets it; equal to none's clearance does not raise it
    edge = {"none": metrics(0.02, 0.3), "projector": metrics(0.02, 0.3)}
    goals = suite_goals(edge, within_reach=True, box_near=True)
    assert goals["projector"]["tracking_rms_at_most_2cm"]["met"]
    assert not goals["projector"]["arm_box_min_above_none"]["met"]


def test_the_goals_apply_only_within_reach_and_the_clearance_only_with_the_box_near() -> None:
    assert suite_goals(RUNS, within_reach=False, box_near=True) == {}
    far = suite_goals(RUNS, within_reach=True, box_near=False)
    assert all("arm_box_min_above_none" not in goal for goal in far.values())
    assert set(far["qp-strict"]) == {"tracking_rms_at_most_2cm", "no_penetration"}
    # without none there is nothing to be above
    alone = suite_goals({"projector": RUNS["projector"]}, within_reach=True, box_near=True)
    assert set(alone["projector"]) == {"tracking_rms_at_most_2cm"}


def test_a_scenario_says_what_it_is_or_the_run_judges_it() -> None:
    said = scenario_result(suite_entry("said", within_reach=True, box_near=False), RUNS)
    assert said["within_reach"] and not said["box_near"] and said["notes"] == []
    variants = said["variants"]
    assert isinstance(variants, dict)
    assert variants["projector"]["over_none_m"] == pytest.approx(0.005)
    assert variants["none"]["over_none_m"] == 0.0
    out = {name: {**m, "reachable_fraction": 0.6} for name, m in RUNS.items()}
    judged = scenario_result(suite_entry("judged", None, None), out)
    assert not judged["within_reach"] and judged["goals"] == {}
    assert judged["box_near"] == (BOX_NEAR_M > 0.30)  # none's minimum
    wrong = scenario_result(suite_entry("wrong", within_reach=True), out)
    assert wrong["within_reach"] and not wrong["within_reach_measured"]
    assert wrong["notes"] == ["said within reach, but the run had the sphere out of reach"]
    with pytest.raises(InputError, match="no variant"):
        scenario_result(suite_entry("empty"), {})


def test_one_table_of_scenario_by_variant_with_the_goals_counted() -> None:
    results = [
        scenario_result(suite_entry("box-sweep"), RUNS),
        scenario_result(suite_entry("out-of-reach", within_reach=False), RUNS),
    ]
    summary = suite_summary(results)
    assert summary["goals_judged"] == 9 and summary["goals_met"] == 6
    assert "box-sweep/qp-strict/no_penetration" in summary["goals_missed"]  # type: ignore[operator]
    json.dumps(summary, allow_nan=True)  # plain data
    table = suite_table(summary)
    lines = table.splitlines()
    header = lines[0]
    for heading in ("scenario", "variant", "RMS m", "over none m", "arm-box min m", "penetration"):
        assert heading in header
    assert "gimbal" in header and "limit viol." in header and "step p99 µs" in header
    assert "disturb." not in header  # no level figures: no columns
    rows = [line for line in lines[1:9]]
    assert [row.split()[:2] for row in rows] == [
        [scenario, variant] for scenario in ("box-sweep", "out-of-reach") for variant in RUNS
    ]
    assert rows[0].split()[3] == "–"  # none over none
    assert "+0.0050" in rows[1] and rows[1].rstrip().endswith("met")
    assert rows[3].rstrip().endswith("MISSED 2 of 3")
    assert rows[4].rstrip().endswith("–")  # out of reach: no goals
    assert "out-of-reach: no goals (the sphere leaves the reach)" in table
    assert "box-sweep / qp-strict: MISSES no penetration frames (2 against 0); arm-box" in table
    assert "box-sweep / projector: every goal met" in table
    assert lines[-1] == "goals: 6 of 9 met; 3 MISSED (above)"


def test_the_table_grows_a_column_per_level_when_the_controller_logged_them() -> None:
    runs = {
        "none": metrics(0.01, 0.3),
        "qp-strict": metrics(0.01, 0.5, levels=[0.25, math.nan, 1.5e-3]),
    }
    table = suite_table(suite_summary([scenario_result(suite_entry("s"), runs)]))
    header, none_row, strict_row = table.splitlines()[:3]
    assert "L1 disturb. max" in header and "L3 disturb. max" in header
    assert "L4" not in header
    assert none_row.count("–") >= 4  # over none and its three levels
    assert "0.25" in strict_row and "0.0015" in strict_row


def test_level_disturbance_is_nan_where_a_frame_has_none() -> None:
    assert level_disturbance_array([None, None]) is None
    table = level_disturbance_array([None, [1.0, 2.0], [3.0]])
    assert table is not None and table.shape == (3, 2)
    np.testing.assert_array_equal(table[1], [1.0, 2.0])
    assert np.isnan(table[0]).all() and table[2, 0] == 3.0 and np.isnan(table[2, 1])
    with pytest.raises(InputError, match="frame 1"):
        level_disturbance_array([None, [[1.0]]])
    with pytest.raises(InputError, match="frame 0"):
        level_disturbance_array(["a lot"])


def test_frames_near_the_gimbal_lock_count_q2_within_the_margin_of_pi_over_2() -> None:
    half = math.pi / 2
    q = np.zeros((5, 4))
    q[:, 1] = [0.0, half - 0.2, half - 0.05, -half, -(half - GIMBAL_LOCK_MARGIN_RAD)]
    assert gimbal_lock_frames(q) == 3
    assert gimbal_lock_frames(q, margin=0.3) == 4
    q[:, 2] = half  # joint 3 at π/2 is no gimbal lock
    assert gimbal_lock_frames(q, margin=0.0) == 1
    with pytest.raises(InputError, match="shape"):
        gimbal_lock_frames(np.zeros(4))
    with pytest.raises(InputError, match="margin"):
        gimbal_lock_frames(q, margin=-0.1)


def test_the_suite_figures_are_written(tmp_path: Path) -> None:
    t = np.linspace(0.0, 12.0, 361)
    runs = {name: np.abs(np.sin(t + k)) for k, name in enumerate(RUNS)}
    path = plot_scenario_runs(
        tmp_path / "runs.png", t, runs, runs, runs, np.zeros_like(t), 5.0, 0.1, "test"
    )
    assert path.stat().st_size > 10_000
    overview = plot_suite(
        tmp_path / "suite.png",
        ["box-sweep", "out-of-reach"],
        list(RUNS),
        {"box-sweep": RUNS, "out-of-reach": {"none": RUNS["none"]}},
        "test",
    )
    assert overview.stat().st_size > 10_000
