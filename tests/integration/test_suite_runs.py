"""The suite's runs give the same logs in this process and side by side on a local cluster."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.errors import TrajectoryError
from ivr_pin.resources import data_dir
from ivr_pin.runs.suite_runs import SuiteRun, run_suite_runs
from ivr_pin.runs.tracking_log import TrackingLog

SCENARIOS = data_dir("sim") / "scenarios"
TIMINGS = ("step_us", "vision_ms")


def runs() -> list[SuiteRun]:
    box_sweep = str(SCENARIOS / "box-sweep.toml")
    return [
        SuiteRun("box-sweep", box_sweep, "none", 0.5, start_q=(-0.3, 0.25, 0.9, -0.9)),
        SuiteRun("box-sweep", box_sweep, "qp-strict", 0.5, start_q=(-0.3, 0.25, 0.9, -0.9)),
        SuiteRun("joint-limits", str(SCENARIOS / "joint-limits.toml"), "projector", 0.5),
    ]


def arrays(log: TrackingLog) -> dict[str, np.ndarray]:
    """The log's per-frame float arrays but the timings."""
    return {
        f.name: getattr(log, f.name)
        for f in dataclasses.fields(log)
        if isinstance(getattr(log, f.name), np.ndarray)
        and getattr(log, f.name).dtype.kind == "f"
        and f.name not in TIMINGS
    }


def test_two_workers_give_the_logs_of_one_in_the_runs_order() -> None:
    here_progress: list[tuple[str, int, int]] = []
    here = run_suite_runs(runs(), 1, lambda r, d, n: here_progress.append((r.variant, d, n)))
    finished: list[str] = []
    cluster_progress: list[tuple[str, int, int]] = []
    on_cluster = run_suite_runs(
        runs(),
        2,
        lambda r, d, n: cluster_progress.append((r.variant, d, n)),
        lambda r, log: finished.append(r.variant),
    )
    # here: a call every frame, 15 per run; on the cluster: one as each run ends
    assert len(here_progress) == 45 and here_progress[-1] == ("projector", 15, 15)
    assert sorted(cluster_progress) == [
        ("none", 15, 15),
        ("projector", 15, 15),
        ("qp-strict", 15, 15),
    ]
    assert sorted(finished) == ["none", "projector", "qp-strict"]
    assert [log.variant for log in on_cluster] == ["none", "qp-strict", "projector"]
    for a, b in zip(here, on_cluster, strict=True):
        first, second = arrays(a), arrays(b)
        assert first.keys() == second.keys() and "q_true" in first
        for name in first:
            np.testing.assert_allclose(second[name], first[name], rtol=0, atol=1e-9, err_msg=name)
    # the runs differ from each other: a run swapped for another would fail the comparison
    assert np.abs(here[0].q_command - here[2].q_command).max() > 0.1


def test_a_run_that_fails_on_a_worker_raises_its_own_error(tmp_path: Path) -> None:
    broken = tmp_path / "broken.toml"
    broken.write_text("[sphere]\nkind = 'nothing-known'\n")
    bad = SuiteRun("broken", str(broken), "none", 0.5)
    with pytest.raises(TrajectoryError):
        run_suite_runs([runs()[0], bad], 2)


@pytest.mark.parametrize("workers", [0, -1, 1.5, True, "2"])
def test_workers_must_be_a_count(workers: object) -> None:
    with pytest.raises(InputError, match="workers must be an integer ≥ 1"):
        run_suite_runs(runs(), workers)  # type: ignore[arg-type]
