"""``ivr-pin bench``: every row is measured against its baseline from the same run."""

import json
import math
from pathlib import Path

import pytest

from ivr_pin import InputError
from ivr_pin.runs.benchmarks.suite import BENCHMARKS, BenchRow, bench_table, run_benchmarks
from ivr_pin.runs.cli import main


@pytest.fixture(scope="module")
def rows() -> list[BenchRow]:
    return run_benchmarks(["kinematics", "control"], quick=True)


def test_every_ratio_is_to_a_baseline_timed_in_the_same_run(rows: list[BenchRow]) -> None:
    assert {r.benchmark for r in rows} == {"kinematics", "control"}
    for row in rows:
        same = [
            b
            for b in rows
            if b.benchmark == row.benchmark and b.method == row.baseline
            and (b.case == row.case or row.benchmark == "control")
        ]  # fmt: skip
        assert len(same) == 1, row
        assert row.ratio == pytest.approx(row.median / same[0].median, rel=1e-12)
        assert math.isfinite(row.median) and row.median > 0
        if row.method == row.baseline:
            assert row.ratio == 1.0
    goals = [r for r in rows if r.met is not None]
    assert {r.method for r in goals} == {"ArmModel", "J + DLS only, Pinocchio"}
    assert all(r.goal for r in goals)


def test_the_table_and_its_json(
    rows: list[BenchRow], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    table = bench_table(rows)
    assert len(table.splitlines()) == len(rows) + 3  # header, rows, blank, goals
    met = sum(bool(r.met) for r in rows if r.met is not None)
    assert table.endswith(f"goals met: {met} of 2")
    path = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--only", "kinematics", "--json", str(path)]) == 0
    written = json.loads(path.read_text(encoding="utf-8"))
    assert [r["method"] for r in written] == [r.method for r in rows if r.benchmark == "kinematics"]
    assert all(r["unit"] == "µs" for r in written)
    assert "raw Pinocchio" in capsys.readouterr().out


def test_an_unknown_benchmark_is_refused_naming_them_all() -> None:
    with pytest.raises(InputError, match="physics") as error:
        run_benchmarks(["physics"])
    assert all(name in str(error.value) for name in BENCHMARKS)
    assert main(["bench", "--only", "physics"]) == 2


def test_the_torque_benchmark_times_every_step_against_the_pinocchio_terms() -> None:
    from ivr_pin.runs.benchmarks import torque

    rows = run_benchmarks(["torque"], quick=True)
    methods = {r.method for r in rows}
    assert torque.BASELINE in methods and set(torque.GOALS_US) <= methods
    base = next(r for r in rows if r.method == torque.BASELINE)
    for row in rows:
        assert row.baseline == torque.BASELINE
        assert row.ratio == pytest.approx(row.median / base.median, rel=1e-12)
        # every step computes at least the Pinocchio terms (PlaCo its own, in its process)
        if "PlaCo" not in row.method and row.method != torque.BASELINE:
            assert row.median > base.median
    assert {r.method for r in rows if r.met is not None} == set(torque.GOALS_US)
