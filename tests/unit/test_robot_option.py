"""``--robot``: every ``ivr-pin`` command that builds a world takes it; the parser's side only
(nothing here builds a world: tests/integration/test_cli_robot.py runs them)."""

import pickle

import pytest

from ivr_pin.errors import InputError
from ivr_pin.resources import ROBOTS
from ivr_pin.runs.cli import build_parser, main
from ivr_pin.runs.suite_runs import SuiteRun
from ivr_pin.runs.sweep import Episode, episodes, validate_episodes

# each command with the least it needs to parse
COMMANDS: dict[str, list[str]] = {
    "fk-table": [],
    "render": ["--out", "x"],
    "estimate": ["--out", "x"],
    "track": ["--out", "x"],
    "compare": ["--out", "x"],
    "soak": [],
    "sweep": ["--out", "x"],
}


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_that_builds_a_world_lists_robot_in_its_help(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([command, "--help"])
    assert exit_.value.code == 0
    help_text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "--robot {coloured,black}" in help_text
    assert "ivr_arm_black.urdf" in help_text and "dark outline" in help_text


@pytest.mark.parametrize("command", COMMANDS)
def test_robot_defaults_to_the_coloured_arm_and_takes_every_bundled_one(command: str) -> None:
    parser = build_parser()
    default = parser.parse_args([command, *COMMANDS[command]]).robot
    # fk-table's is None: not given, so that --urdf beside it can be refused
    assert default == (None if command == "fk-table" else "coloured")
    for robot in ROBOTS:  # every bundled one
        assert parser.parse_args([command, *COMMANDS[command], "--robot", robot]).robot == robot


@pytest.mark.parametrize("command", COMMANDS)
def test_an_unknown_robot_is_refused_by_argparse(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([command, *COMMANDS[command], "--robot", "purple"])
    assert exit_.value.code == 2
    assert "invalid choice: 'purple'" in capsys.readouterr().err


@pytest.mark.parametrize("robot", ROBOTS)
def test_fk_table_refuses_both_urdf_and_robot(
    robot: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # refused before the URDF is read: even the bundled one, even the same robot's
    assert main(["fk-table", "--urdf", "urdf/ivr_arm.urdf", "--robot", robot]) == 2
    error = capsys.readouterr().err
    assert "ivr-pin fk-table: error: give --urdf or --robot, not both" in error
    assert "Traceback" not in error


def test_a_sweeps_episodes_carry_the_robot_to_their_workers() -> None:
    grid = episodes(["none"], ["default"], [0, 1], [None], 1.0, 0.0, robot="black")
    assert [e.robot for e in grid] == ["black", "black"]
    # a worker gets the episode pickled
    assert pickle.loads(pickle.dumps(grid[0])).robot == "black"
    assert Episode("none", "default", 0, None, 1.0, 0.0).robot == "coloured"
    with pytest.raises(InputError, match="unknown robot 'purple'"):
        episodes(robot="purple")
    with pytest.raises(InputError, match="unknown robot 'purple'"):
        validate_episodes([Episode("none", "default", 0, None, 1.0, 0.0, "purple")])


def test_a_suite_run_carries_the_robot() -> None:
    run = SuiteRun("box-sweep", "/x.toml", "none", 1.0, robot="black")
    assert pickle.loads(pickle.dumps(run)).robot == "black"
    assert SuiteRun("box-sweep", "/x.toml", "none", 1.0).robot == "coloured"
