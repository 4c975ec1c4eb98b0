"""`ivr-pin sweep`: episodes are reproducible from their seeds, serially and on Dask alike."""

import csv
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.errors import TrajectoryError
from ivr_pin.model import ArmModel
from ivr_pin.runs.cli import main
from ivr_pin.runs.sweep import (
    SERIAL,
    START_FRACTION,
    TIMING_FIELDS,
    Episode,
    EpisodeError,
    EpisodeResult,
    episodes,
    run_sweep,
    start_pose,
)
from ivr_pin.runs.sweep_outputs import sweep_summary, sweep_table

VARIANTS = ("none", "qp-strict")


def grid() -> list[Episode]:
    """Two variants × two seeds, short and slightly noisy (the noise's seed then matters too)."""
    return episodes(VARIANTS, ["default"], [0, 1], [None], duration_s=0.5, image_noise_std=1.0)


def reproducible(row: EpisodeResult) -> dict[str, object]:
    """The row without its measured times."""
    return {k: v for k, v in row.record().items() if k not in TIMING_FIELDS}


@pytest.fixture(scope="module")
def serial_rows() -> list[EpisodeResult]:
    return run_sweep(grid(), scheduler=SERIAL)


def test_two_dask_workers_give_the_serial_results(serial_rows: list[EpisodeResult]) -> None:
    finished: list[tuple[int, int]] = []
    rows = run_sweep(grid(), workers=2, progress=lambda done, n, _: finished.append((done, n)))
    assert [row.episode for row in rows] == grid()  # the episodes' order, not the finishing order
    assert finished == [(1, 4), (2, 4), (3, 4), (4, 4)]
    for on_dask, serial in zip(rows, serial_rows, strict=True):
        # every figure but the timings, exactly (NaN equal to NaN)
        np.testing.assert_equal(reproducible(on_dask), reproducible(serial))


def test_the_seed_sets_the_start_and_the_noise(serial_rows: list[EpisodeResult]) -> None:
    by_seed = {(row.variant, row.seed): row for row in serial_rows}
    for variant in VARIANTS:
        first, second = by_seed[(variant, 0)], by_seed[(variant, 1)]
        assert first.q0 != second.q0
        assert first.tracking_rms_m != second.tracking_rms_m
    # the same seed starts every variant from the same pose
    assert by_seed[("none", 1)].q0 == by_seed[("qp-strict", 1)].q0
    assert all(row.frames == 15 for row in serial_rows)


def test_start_poses_lie_within_half_the_joint_range(arm: ArmModel) -> None:
    poses = np.array([start_pose(seed, arm.lower, arm.upper) for seed in range(200)])
    assert np.all(poses >= START_FRACTION * arm.lower) and np.all(
        poses <= START_FRACTION * arm.upper
    )
    # spread over the whole interval, not clustered near 0
    assert np.all(poses.max(axis=0) > 0.8 * START_FRACTION * arm.upper)
    np.testing.assert_array_equal(start_pose(7, arm.lower, arm.upper), poses[7])


def test_episodes_are_the_cartesian_product_seeds_innermost() -> None:
    grid = episodes(["none", "projector"], ["default", "report"], [3, 5], [None], 2.0, 0.0)
    assert len(grid) == 8
    assert [(e.variant, e.gains, e.seed) for e in grid[:3]] == [
        ("none", "default", 3),
        ("none", "default", 5),
        ("none", "report", 3),
    ]
    assert grid[0].describe() == "none, gains default, seed 3, original, 2 s, noise 0"
    # a worker may run elsewhere: scenario paths are made absolute
    (one,) = episodes(["none"], seeds=[0], scenarios=["sim/scenarios/within-reach.toml"])
    assert one.scenario is not None and Path(one.scenario).is_absolute()
    assert one.scenario_name == "within-reach"


@pytest.mark.parametrize(
    ("build", "named"),
    [
        (lambda: episodes(["none", "fastest"]), "'fastest'"),
        (lambda: episodes(gains=["quick"]), "'quick'"),
        (lambda: episodes(seeds=[-1]), "got -1"),
        (lambda: episodes(seeds=[]), "seeds must be a non-empty list"),
        (lambda: episodes(seeds=[2, 2]), "got [2, 2]"),
        (lambda: episodes(duration_s=0.0), "duration_s"),
        (lambda: episodes(image_noise_std=float("nan")), "image_noise_std"),
        (lambda: run_sweep(episodes(), workers=0), "workers must be an integer ≥ 1; got 0"),
        (lambda: run_sweep([]), "at least one episode"),
    ],
)
def test_bad_values_are_refused_before_anything_runs(
    build: Callable[[], object], named: str
) -> None:
    with pytest.raises(InputError) as raised:
        build()
    assert named in str(raised.value)


def test_a_missing_scenario_file_is_refused_before_anything_runs(tmp_path: Path) -> None:
    missing = str(tmp_path / "nowhere.toml")
    with pytest.raises(TrajectoryError, match=r"nowhere\.toml"):
        run_sweep([Episode("none", "default", 0, missing, 1.0, 0.0)], scheduler=SERIAL)


def test_a_failed_episode_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("the servos caught fire")

    monkeypatch.setattr("ivr_pin.runs.sweep.run_tracking", broken)
    grid = [
        Episode("none", "default", 0, None, 1.0, 0.0),
        Episode("none", "report", 4, None, 1.0, 0.0),
    ]
    with pytest.raises(EpisodeError, match=r"episode 1 of 2 \(none, gains default, seed 0.*fire"):
        run_sweep(grid, scheduler=SERIAL)


def test_a_failed_episode_is_exit_status_one_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("the servos caught fire")

    monkeypatch.setattr("ivr_pin.runs.sweep.run_tracking", broken)
    argv = ["sweep", "--out", str(tmp_path), "--variants", "qp-weighted", "--seeds", "1"]
    assert main([*argv, "--scheduler", "serial"]) == 1  # the run failed: not bad input
    error = capsys.readouterr().err
    assert "episode 1 of 1 (qp-weighted, gains default, seed 0" in error and "fire" in error


def test_the_table_and_summary_aggregate_over_seeds(serial_rows: list[EpisodeResult]) -> None:
    more = [dataclasses.replace(row, seed=row.seed + 2, tracking_rms_m=1.0) for row in serial_rows]
    summary = sweep_summary([*serial_rows, *more])
    assert [(s["variant"], s["seeds"]) for s in summary] == [
        ("none", [0, 1, 2, 3]),
        ("qp-strict", [0, 1, 2, 3]),
    ]
    none = [row.tracking_rms_m for row in serial_rows if row.variant == "none"] + [1.0, 1.0]
    assert summary[0]["tracking_rms_m_mean"] == pytest.approx(np.mean(none))
    assert summary[0]["tracking_rms_m_std"] == pytest.approx(np.std(none, ddof=1))
    table = sweep_table(serial_rows).splitlines()
    assert table[0].split()[:4] == ["variant", "gains", "scenario", "seeds"]
    assert table[1].split()[:4] == ["none", "default", "original", "2"]
    assert "±" in table[1] and "every frame" in table[-1]


def test_the_command_writes_the_csv_json_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "--out", str(tmp_path), "--variants", "none", "--seed-list", "4"]
    argv += ["--duration", "0.2", "--scheduler", "serial"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[1].split()[:4] == ["none", "default", "original", "1"]
    with (tmp_path / "sweep.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 1 and rows[0]["seed"] == "4" and rows[0]["variant"] == "none"
    assert float(rows[0]["tracking_rms_m"]) > 0 and rows[0]["scenario"] == ""
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["episodes"][0]["seed"] == 4 and metrics["summary"][0]["seeds"] == [4]
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    for name in ("sweep.csv", "metrics.json", "sweep.png"):
        assert str(tmp_path / name) in printed


@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--variants", "none", "sideways"], "'sideways'"),
        (["--gains", "quick"], "'quick'"),
        (["--seeds", "0"], "--seeds must be ≥ 1; got 0"),
        (["--scenarios", "nowhere.toml"], "nowhere.toml"),
        (["--workers", "0"], "--workers must be ≥ 1; got 0"),
    ],
)
def test_bad_input_is_exit_status_two_naming_the_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], named: str
) -> None:
    assert main(["sweep", "--out", str(tmp_path / "out"), *options]) == 2
    error = capsys.readouterr().err
    assert error.startswith("ivr-pin sweep: error:") and named in error
    assert not (tmp_path / "out").exists()  # refused before anything was written
