"""The torque loop: cameras at 30 Hz for the targets, encoders at 500 Hz for the joints."""

from pathlib import Path

import numpy as np
import pytest

from ivr_pin.control.torque_tracker import TorqueTracker
from ivr_pin.errors import InputError
from ivr_pin.resources import data_dir
from ivr_pin.runs.torque_loop import torque_closed_loop
from ivr_pin.runs.track import EncoderSettings, run_tracking
from ivr_pin.runs.tracking_outputs import write_tracking_outputs
from ivr_pin.scenario import load_scenario
from ivr_pin.sim import JointEncoders, World
from ivr_pin.vision.perception import Perception


def test_the_torque_loop_brings_the_hand_to_the_sphere_it_sees() -> None:
    scenario = load_scenario(data_dir("sim") / "scenarios" / "within-reach.toml")
    with World(scenario, actuation="torque") as world:
        world.reset(np.zeros(4))
        perception = Perception(world.camera_models(), world.arm)
        perception.reset(np.zeros(4))
        tracker = TorqueTracker(world.arm)
        encoders = JointEncoders(world, 1e-4, 1e-3, 2 * np.pi / 2**17, seed=0)
        frames = list(torque_closed_loop(world, perception, tracker, 60, encoders))
    errors = [
        np.linalg.norm(world.arm.frame_position(f.truth.q, "end_effector") - f.truth.sphere)
        for f in frames
    ]
    assert errors[0] > 0.5  # it starts away from the sphere
    assert max(errors[-15:]) < 0.02  # and is on it within two seconds
    assert sum(f.steps for f in frames) == world.torque_steps == 1000  # 2 s at 2 ms
    assert all(np.isfinite(f.command.tau).all() for f in frames)
    assert all((f.torque_rms <= 1000.0 + 1e-9).all() for f in frames)
    # the dynamically consistent null space leaves the hand alone once off the start's
    # singular pose
    assert max(f.secondary_acceleration for f in frames[-30:]) < 1e-9


def test_the_torque_loop_refuses_a_servo_world_and_an_unknown_source() -> None:
    with World(light_sweep=False) as world:
        perception = Perception(world.camera_models(), world.arm)
        tracker = TorqueTracker(world.arm)
        with pytest.raises(InputError, match="torque"):
            next(torque_closed_loop(world, perception, tracker, 1))
        with pytest.raises(InputError, match="encoders"):
            next(torque_closed_loop(world, perception, tracker, 1, joint_source="imu"))


def test_a_torque_driven_tracking_run_is_logged_and_scored(tmp_path: Path) -> None:
    scenario = load_scenario(data_dir("sim") / "scenarios" / "within-reach.toml")
    log = run_tracking(
        2.0,
        scenario=scenario,
        drive="torque",
        variant="qp-strict",
        encoders=EncoderSettings(1e-4, 1e-3),
    )
    metrics = write_tracking_outputs(log, tmp_path)
    assert metrics["drive"] == "torque" and log.variant == "osc"
    assert max(metrics["torque_peak_nm"]) <= 1000.0  # type: ignore[call-overload]
    # off the start's singular pose (where Lambda is damped) the null space leaks nothing
    assert log.secondary_acceleration is not None
    assert log.secondary_acceleration[-15:].max() < 1e-6
    assert np.isnan(log.q_command).all()  # torques, not positions, were commanded
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert {"torque_rms_1", "torque_peak_4", "energy", "secondary_acceleration"} <= set(header)
    with pytest.raises(InputError, match="drive"):
        run_tracking(0.1, drive="hydraulic")
    with pytest.raises(InputError, match="variant"):
        run_tracking(0.1, drive="torque", variant="qp")


def test_compare_drive_torque_runs_the_controllers_back_to_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ivr_pin.runs.cli import main

    scenario = str(data_dir("sim") / "scenarios" / "within-reach.toml")
    arguments = ["compare", "--drive", "torque", "--scenario", scenario, "--duration", "1"]
    controllers = ["--controllers", "osc", "osc-kinematic", "--out", str(tmp_path)]
    assert main([*arguments, *controllers]) == 0
    table = capsys.readouterr().out
    rows = {line.split()[0]: line.split() for line in table.splitlines() if line[:3] == "osc"}
    assert set(rows) == {"osc", "osc-kinematic"}
    assert (tmp_path / "tracking.png").is_file() and (tmp_path / "osc" / "log.csv").is_file()
    with pytest.raises(InputError, match="unknown torque controller"):
        from ivr_pin.runs.torque_compare import run_torque_comparison

        run_torque_comparison(1.0, ["pid"])
