"""A run written as a rerun recording and read back: what the README says is in it, is."""

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rerun_chunk

from ivr_pin.errors import InputError
from ivr_pin.runs.cli import main
from ivr_pin.runs.recording import RunRecording

CAMERAS = ("camera1", "camera2")


def _read(path: Path) -> tuple[Counter[str], dict[str, list[float]], int]:
    """Rows per entity, every scalar series, and the blueprints in a recording."""
    reader = rerun_chunk.RrdReader(str(path))
    rows: Counter[str] = Counter()
    series: dict[str, list[float]] = {}
    for chunk in reader.stream():
        rows[chunk.entity_path] += chunk.num_rows
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            values = batch.column("Scalars:scalars").to_pylist()
            series.setdefault(chunk.entity_path, []).extend(v[0] for v in values)
    return rows, series, len(reader.blueprints())


def test_track_record_writes_the_views_the_arm_the_targets_and_the_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record = tmp_path / "run.rrd"
    status = main(["track", "--duration", "1", "--out", str(tmp_path), "--record", str(record)])
    assert status == 0
    assert f"rerun {record}" in capsys.readouterr().out
    rows, series, blueprints = _read(record)
    frames = 30
    assert blueprints == 1  # the viewer's layout
    for name in CAMERAS:
        assert rows[f"/world/cameras/{name}"] == 1  # its pose, static
        assert rows[f"/world/cameras/{name}/image"] == frames + 1  # + the pinhole
        for part in ("detections/sphere", "detections/box", "estimated_arm"):
            assert rows[f"/world/cameras/{name}/image/{part}"] == frames
    for entity in (
        "world/arm/true/spheres", "world/arm/true/links", "world/arm/estimated/spheres",
        "world/arm/estimated/links", "world/sphere/true", "world/sphere/estimated",
        "world/box/true", "world/box/estimated",
    ):  # fmt: skip
        assert rows[f"/{entity}"] == frames, entity
    log = [row for row in (tmp_path / "log.csv").read_text().splitlines()[1:]]
    assert len(log) == frames
    # the series are the run's own figures, frame by frame
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    table = np.array([[float(v) for v in row.split(",")] for row in log])
    column = {name: table[:, header.index(name)] for name in header}
    clearance = column["arm_box_clearance"]
    np.testing.assert_allclose(series["/clearance/arm_box"], clearance, rtol=0, atol=1e-9)
    for joint in range(1, 5):
        error = column[f"q_estimated_{joint}"] - column[f"q_true_{joint}"]
        np.testing.assert_allclose(series[f"/errors/joints/joint{joint}"], error, atol=1e-9)
    tracking = np.linalg.norm(
        np.column_stack([column[f"end_effector_{c}"] - column[f"sphere_true_{c}"] for c in "xyz"]),
        axis=1,
    )
    np.testing.assert_allclose(series["/errors/tracking"], tracking, atol=1e-6)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["frames"] == frames


def test_compare_records_each_variant_under_its_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    record = tmp_path / "compare.rrd"
    args = ["compare", "--duration", "0.2", "--variants", "none", "qp-strict"]
    assert main([*args, "--out", str(tmp_path), "--record", str(record)]) == 0
    rows, series, _ = _read(record)
    for variant in ("none", "qp-strict"):
        assert rows[f"/{variant}/world/arm/true/spheres"] == 6
        assert len(series[f"/{variant}/errors/tracking"]) == 6
    # the suite runs in processes of their own: refused, by name
    assert main(["compare", "--suite", "--out", str(tmp_path), "--record", str(record)]) == 2
    assert "--record" in capsys.readouterr().err


def test_estimate_records_and_a_bad_file_name_is_refused(tmp_path: Path) -> None:
    record = tmp_path / "estimate.rrd"
    args = ["estimate", "--duration", "0.2", "--out", str(tmp_path), "--record", str(record)]
    assert main(args) == 0
    rows, series, _ = _read(record)
    assert rows["/world/arm/estimated/spheres"] == 6 and len(series["/errors/sphere"]) == 6
    with pytest.raises(InputError, match=r"\.rrd"):
        RunRecording(tmp_path / "run.mp4")
