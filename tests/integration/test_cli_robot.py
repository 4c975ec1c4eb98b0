"""``--robot black`` reaches the World of every command that builds one: short real runs, each
world's URDF recorded as it is built, and the robot named in what the run writes."""

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from ivr_pin.runs.cli import main
from ivr_pin.sim import World

BLACK = "ivr_arm_black.urdf"
SHORT = ("--duration", "0.1")
SCENARIOS = Path(__file__).resolve().parents[2] / "sim" / "scenarios"


@pytest.fixture
def built(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The URDF file name of every World built while the test runs (the real World, built as
    it always is; only its name is noted down)."""
    names: list[str] = []
    original = World.__init__

    def noting(self: World, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        names.append(self.arm.urdf_path.name)

    monkeypatch.setattr(World, "__init__", noting)
    return names


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    """``ivr-pin ARGS`` in-process: the exit status and stdout."""
    status = main(list(args))
    return status, capsys.readouterr().out


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _track(out: Path) -> list[object]:
    return [_json(out / "metrics.json")["robot"]]


def _compare(out: Path) -> list[object]:
    return [m["robot"] for m in _json(out / "metrics.json")["variants"].values()]


def _torque_compare(out: Path) -> list[object]:
    return [m["robot"] for m in _json(out / "metrics.json").values()]


def _suite(out: Path) -> list[object]:
    scenarios = _json(out / "suite.json")["scenarios"]
    return [m["robot"] for s in scenarios for m in s["variants"].values()]


def _soak(out: Path) -> list[object]:
    return [_json(out / "soak.json")["robot"]]


def _sweep(out: Path) -> list[object]:
    return [row["robot"] for row in _json(out / "metrics.json")["episodes"]]


def _estimate(out: Path) -> list[object]:
    return [_json(out / "metrics.json")["robot"]]


def _nothing(out: Path) -> list[object]:
    return []


# command line (before --out), the exit status, the worlds it builds, where it names the robot
RUNS: dict[str, tuple[list[str], int, int, Callable[[Path], list[object]]]] = {
    "track": (["track", *SHORT], 0, 1, _track),
    "track-torque": (["track", *SHORT, "--drive", "torque"], 0, 1, _track),
    "estimate": (["estimate", *SHORT], 0, 1, _estimate),
    "compare": (["compare", *SHORT, "--variants", "none"], 0, 1, _compare),
    "compare-torque": (
        ["compare", *SHORT, "--drive", "torque", "--controllers", "osc"],
        0,
        1,
        _torque_compare,
    ),
    "compare-suite": (
        [
            "compare",
            *SHORT,
            "--variants",
            "none",
            "torque/osc",
            "--workers",
            "1",
            "--scenario",
            str(SCENARIOS / "box-sweep.toml"),
            str(SCENARIOS / "gimbal-lock.toml"),
        ],
        0,
        4,
        _suite,
    ),
    # too short to judge a hold: the soak fails (1), but it ran and wrote its report
    "soak": (["soak", "--minutes", "0.003"], 1, 1, _soak),
    "sweep": (
        ["sweep", *SHORT, "--variants", "none", "--seeds", "1", "--scheduler", "serial"],
        0,
        1,
        _sweep,
    ),
    "render": (["render", "--resolution", "160", "120"], 0, 1, _nothing),
}


@pytest.mark.parametrize("name", RUNS)
def test_robot_black_builds_every_world_of_the_run_black(
    name: str, tmp_path: Path, built: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    args, expected_status, worlds, named = RUNS[name]
    status, out = run(capsys, *args, "--robot", "black", "--out", str(tmp_path))
    assert status == expected_status, out
    assert built == [BLACK] * worlds
    assert named(tmp_path) == ["black"] * len(named(tmp_path))
    if name.startswith("track") or name == "soak":
        assert "the black robot" in out  # the printed summary says so
    if name == "estimate":
        assert "needs the joints' colours" in out  # why the report's columns are NaN


def test_the_coloured_robot_stays_the_default(
    tmp_path: Path, built: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    status, out = run(capsys, "track", *SHORT, "--out", str(tmp_path))
    assert status == 0
    assert built == ["ivr_arm.urdf"]
    assert _track(tmp_path) == ["coloured"] and "the coloured robot" in out


def _table(text: str) -> list[str]:
    return [line for line in text.splitlines() if re.match(r"^\d+\s", line)]


def test_fk_table_of_the_black_robot_is_the_coloured_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    status, black = run(capsys, "fk-table", "--robot", "black", "--no-images")
    assert status == 0
    status, coloured = run(capsys, "fk-table", "--no-images")
    assert status == 0
    assert len(_table(black)) == 10
    assert black == coloured  # the same kinematics, K(q) and FK alike


def test_fk_table_from_images_builds_the_black_world(
    tmp_path: Path, built: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    poses = tmp_path / "poses.csv"
    poses.write_text("joint1,joint2,joint3,joint4\n0.2,0.3,-0.4,0.5\n")
    status, out = run(
        capsys, "fk-table", "--robot", "black", "--poses", str(poses), "--out", str(tmp_path)
    )
    assert status == 0
    assert built == [BLACK]
    assert "from images (m)" in out
    assert _json(tmp_path / "metrics.json")["ee_err_max_m"] < 0.02  # its outline fitted
