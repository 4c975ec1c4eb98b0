"""``ivr-pin calibrate`` end to end: the original cameras calibrated from 20 poses of the
rendered arm to within issue 18's bounds, the camera file every command takes, and the
sightings' refinement with a camera model."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ivr_pin.camera_calibration import _camera_vector, _ellipse_centres
from ivr_pin.camera_file import load_camera_file
from ivr_pin.model import ArmModel
from ivr_pin.runs.calibrate import calibration_poses_for, run_calibration
from ivr_pin.runs.cli import main
from ivr_pin.scenario import Scenario, load_scenario
from ivr_pin.sim import World
from ivr_pin.trajectories import WaypointTrajectory
from ivr_pin.vision.calibration_sightings import refined_centre, sphere_sightings
from ivr_pin.vision.perception import SPHERE_RADII

SCENARIOS = Path(__file__).resolve().parents[2] / "sim" / "scenarios"

pytestmark = pytest.mark.slow


def test_the_original_cameras_calibrate_within_the_bounds() -> None:
    run = run_calibration(poses=20, seed=0)
    assert set(run.errors) == {"camera1", "camera2"}
    for name, error in run.errors.items():
        estimate = run.calibration.cameras[name]
        assert error.position_m < 0.02, (name, error)
        assert error.orientation_deg < 0.1, (name, error)
        assert abs(error.focal_percent) < 0.2, (name, error)
        assert estimate.reprojection_median_px < 0.3
        # the stated uncertainty is of the size of the errors, not vanishing nor vast
        assert 0.001 < estimate.position_std_m < 0.02
        assert estimate.sightings >= 40 and estimate.condition_number < 1e3
    assert len(run.poses.poses) == 20
    # the true cameras reproject the same sightings to the detections' own error
    assert max(run.truth_reprojection_median_px.values()) < 0.15


def test_refined_centres_sit_closer_to_the_ellipses_than_circles(tmp_path: Path) -> None:
    arm = ArmModel()
    parked = WaypointTrajectory((0.0,), ((0.0, 0.0, -20.0),))
    plain, refined = [], []
    with World(Scenario(parked, parked), light_sweep=False) as world:
        cameras = world.camera_models()
        for q in calibration_poses_for(12, 3).poses:
            world.reset(q, 0.0)
            placed = arm.frame_positions(q)
            for name, image in world.render().items():
                for sphere, sighting in sphere_sightings(image).items():
                    radius = SPHERE_RADII[sphere]
                    truth = _ellipse_centres(
                        _camera_vector(cameras[name]), placed[sphere][None], np.array([radius])
                    )[0]
                    better = refined_centre(sighting.blob, cameras[name], placed[sphere], radius)
                    assert better is not None
                    plain.append(np.linalg.norm(sighting.centre - truth))
                    refined.append(np.linalg.norm(better - truth))
    assert len(plain) >= 40
    assert math.sqrt(np.mean(np.square(refined))) < math.sqrt(np.mean(np.square(plain)))
    assert np.median(refined) < 0.1


def test_calibrate_writes_a_camera_file_that_estimate_takes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "calibration"
    assert main(["calibrate", "--out", str(out), "--poses", "10"]) == 0
    printed = capsys.readouterr().out
    assert "camera1" in printed and "position" in printed
    cameras = load_camera_file(out / "cameras.toml")
    assert list(cameras) == ["camera1", "camera2"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["poses"] == 10
    assert metrics["cameras"]["camera1"]["position_error_m"] < 0.05
    assert (out / "calibration.png").stat().st_size > 10_000
    estimate = tmp_path / "estimate"
    argv = ["estimate", "--duration", "1", "--out", str(estimate)]
    assert main([*argv, "--cameras", str(out / "cameras.toml")]) == 0
    scored = json.loads((estimate / "metrics.json").read_text())
    assert scored["sphere_err_median_m"] < 0.02
    # the original two cameras' file does not model the three-camera layout
    capsys.readouterr()
    three = str(SCENARIOS / "three-cameras.toml")
    status = main([*argv, "--scenario", three, "--cameras", str(out / "cameras.toml")])
    assert status == 2
    error = capsys.readouterr().err
    assert "no model of ['camera3']" in error and "Traceback" not in error
    assert load_scenario(three).cameras[2].name == "camera3"


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--poses", "25"], "--poses must be 2-20"),
        (["--poses", "1"], "--poses must be 2-20"),
        (["--noise", "-1"], "--noise must be ≥ 0"),
        (["--scenario", "nowhere.toml"], "does not exist"),
    ],
)
def test_calibrate_refuses_bad_input_with_a_message(
    args: list[str], fragment: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["calibrate", "--out", str(out), *args]) == 2
    error = capsys.readouterr().err
    assert "ivr-pin calibrate: error:" in error and fragment in error, error
    assert not out.exists()


def test_compare_takes_cameras_for_one_scenario_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["compare", "--suite", "--out", str(tmp_path / "out"), "--cameras", "c.toml"]
    assert main(argv) == 2
    assert "--cameras is for one scenario's servo runs" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[cameras.camera1]\nresolution = [800, 800]\n")
    track = ["track", "--duration", "1", "--out", str(tmp_path / "t"), "--cameras", str(bad)]
    assert main(track) == 2
    error = capsys.readouterr().err
    assert "cameras.camera1.focal_length is missing" in error and "Traceback" not in error
