"""The closed loop, briefly: from the upright (singular) pose to tracking the sphere by camera."""

import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from ivr_pin import ArmModel
from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.faults import Delivery
from ivr_pin.runs.cli import main
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_log import TrackingLog
from ivr_pin.runs.tracking_metrics import tracking_metrics
from ivr_pin.runs.tracking_outputs import write_tracking_outputs


@pytest.fixture(scope="module")
def log() -> TrackingLog:
    return run_tracking(2.5)


def test_from_upright_the_end_effector_reaches_the_sphere_by_camera(log: TrackingLog) -> None:
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert error[0] > 2.0  # it starts 2.5 m away, stretched upright
    # from 2 s on within 0.1 m: the approach is over, what is left is vision's error
    assert np.all(error[log.t > 2.0] < 0.1)
    assert log.refused.sum() == 0 and log.joint_limit_violations == 0
    assert np.all(np.isfinite(log.q_command))


def test_the_metrics_and_files(log: TrackingLog, tmp_path: Path) -> None:
    metrics = write_tracking_outputs(log, tmp_path)
    written = json.loads((tmp_path / "metrics.json").read_text())
    assert written.keys() == metrics.keys()
    for key, value in metrics.items():
        assert written[key] == (
            pytest.approx(value, nan_ok=True) if isinstance(value, float) else value
        )
    for key in ("tracking_rms_m", "tracking_max_m", "joint_limit_violations", "step_median_us"):
        assert key in metrics
    assert metrics["frames"] == len(log.t) == 75
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "end_effector_x", "end_effector_y", "end_effector_z"]
    assert "arm_box_clearance" in header
    # what perception left out, frame by frame, and the sphere's views
    assert header[-4:] == ["occluded", "rejected", "sphere_views", "detour"]
    assert log.occluded is not None and log.rejected is not None and log.sphere_views is not None
    assert metrics["occluded_views"] == log.occluded.sum() >= 0
    assert metrics["occluded_frames"] == np.count_nonzero(log.occluded)
    assert metrics["rejected_views"] == log.rejected.sum()
    assert metrics["sphere_one_view_frames"] == np.count_nonzero(log.sphere_views == 1)
    assert set(np.unique(log.sphere_views)) <= {0.0, 1.0, 2.0}
    assert log.detour is not None and metrics["detour_steps"] == log.detour.sum()
    assert (tmp_path / "tracking.png").stat().st_size > 10_000
    # with a settling time longer than the run every frame counts
    longest = tracking_metrics(log, settle_s=10.0)["tracking_max_m"]
    assert isinstance(longest, float) and longest > 2.0


def test_the_whole_arms_clearance_from_the_box_is_logged_and_penetration_counted(
    log: TrackingLog,
) -> None:
    clearance = ArmBoxClearance(ArmModel())
    for index in (0, 30, len(log.t) - 1):  # the true q and box, the world's box
        found = clearance.evaluate(log.q_true[index], log.box_true[index])
        assert log.arm_box_clearance[index] == found.distance
        assert log.arm_box_closest[index] == found.geometry
    metrics = tracking_metrics(log)
    assert metrics["arm_box_min_m"] == log.arm_box_clearance.min() > 0.0
    assert metrics["arm_box_min_geometry"] in clearance.geometry_names
    assert metrics["arm_box_penetration_frames"] == 0
    # the world has no contacts: an arm inside the box is counted, frame by frame, settling or not
    inside = log.arm_box_clearance.copy()
    inside[[1, 40, 41]] = [-0.2, -0.01, -0.3]
    counted = tracking_metrics(replace(log, arm_box_clearance=inside))
    assert counted["arm_box_penetration_frames"] == 3
    assert counted["arm_box_min_m"] == -0.3
    assert counted["arm_box_min_geometry"] == log.arm_box_closest[41]
    for key, value in metrics.items():  # nothing else moves
        if not key.startswith("arm_box"):
            assert counted[key] == value or (value != value and counted[key] != counted[key])


def test_the_track_command_with_a_video(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["track", "--duration", "0.5", "--out", str(tmp_path), "--video"]) == 0
    printed = capsys.readouterr().out
    assert "tracking error RMS" in printed and "out of reach" in printed
    assert "whole arm to box" in printed and "frames in penetration 0" in printed
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["frames"] == 15
    videos = sorted(tmp_path.glob("video.*"))
    assert len(videos) == 1 and videos[0].stat().st_size > 10_000
    assert str(videos[0]) in printed


def test_off_a_terminal_the_track_command_writes_a_progress_line_not_a_bar(
    tmp_path: Path,
) -> None:
    # `ivr-pin track ... 2> log`: stderr is a file, not a terminal
    script = shutil.which("ivr-pin", path=str(Path(sys.executable).parent))
    assert script is not None, "the ivr-pin console script is not installed"
    argv = [script, "track", "--duration", "2", "--out", str(tmp_path / "run")]
    with (tmp_path / "log").open("w") as log:
        result = subprocess.run(argv, stdout=subprocess.PIPE, stderr=log, timeout=300)
    written = (tmp_path / "log").read_text()
    assert result.returncode == 0, written
    assert "\r" not in written  # no bar redrawn in place
    progress = [line for line in written.splitlines() if line.startswith("track:")]
    # one line at the end, and one every 10 s of wall time before it (a slow machine)
    assert 1 <= len(progress) <= 3, written
    assert re.fullmatch(r"track: 60/60 frames in \d+\.\d s", progress[-1]), written


def test_track_refuses_a_bad_scenario_and_unknown_gains(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nowhere.toml"
    assert main(["track", "--out", str(tmp_path), "--scenario", str(missing)]) == 2
    assert "nowhere.toml" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["track", "--out", str(tmp_path), "--gains", "fast"])


def test_the_sphere_hidden_for_a_second_is_coasted_through() -> None:
    # a grey disc painted over the orange sphere in both views from t = 3 to 4 s: perception
    # coasts on its filter and says so, the arm keeps following the prediction, and tracking
    # is back within a second of the sphere reappearing
    import cv2

    from ivr_pin.sim import World
    from ivr_pin.trajectories import original_sphere

    with World() as world:
        cameras = world.camera_models()
    orbit = original_sphere()

    def paint_out(t: float, images: dict[str, np.ndarray]) -> Delivery:
        taken = dict.fromkeys(images, t)
        if not 3.0 <= t < 4.0:
            return Delivery(images, taken)
        painted: dict[str, npt.NDArray[np.uint8] | None] = {}
        for name, image in images.items():
            camera = cameras[name]
            centre = orbit(t)
            u, v = camera.project(centre)
            depth = float((camera.R @ centre + camera.t)[2])
            radius = round(1.5 * camera.K[1, 1] * 0.4 / depth)
            disc = cv2.circle(image.copy(), (round(u), round(v)), radius, (90, 90, 90), -1)
            painted[name] = np.asarray(disc, dtype=np.uint8)
        return Delivery(painted, taken)

    log = run_tracking(6.0, fault=paint_out)
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    hidden = (log.t >= 3.0) & (log.t < 4.0)
    assert log.sphere_coasting[hidden].mean() > 0.9
    # before, seen all along: by both views, or by one where the approaching arm passes in
    # front of it in the other or the box in front touches it there (its filter then takes
    # the one view's pixel, and coasts along that view's ray)
    assert log.sphere_views is not None
    assert np.all(log.sphere_views[log.t < 3.0] >= 1)
    assert np.all(log.sphere_views[hidden] == 0)
    # the orbit moves about 0.5 m in that second and curves away from the filter's straight
    # line, which the coasting estimate follows
    assert error[hidden].max() < 0.15
    assert np.all(error[log.t > 5.0] < 0.05)
    assert log.refused.sum() == 0


def test_a_users_scenario_and_the_state_feedback_comparison(tmp_path: Path) -> None:
    # a still sphere within reach (and the box out of the way): the arm settles on it whether
    # the joints come from the cameras or, for comparison, from the simulator
    scenario = tmp_path / "still.toml"
    scenario.write_text(
        "[sphere.x]\noffset = 3.0\n[sphere.y]\noffset = 2.0\n[sphere.z]\noffset = 6.5\n"
        "[box.x]\noffset = -3.0\n[box.y]\noffset = -3.0\n[box.z]\noffset = 7.0\n"
    )
    out = tmp_path / "run"
    assert main(["track", "--duration", "2.5", "--out", str(out), "--scenario", str(scenario)]) == 0
    from_cameras = json.loads((out / "metrics.json").read_text())
    assert (
        main(
            [
                "track",
                "--duration",
                "2.5",
                "--out",
                str(out),
                "--scenario",
                str(scenario),
                "--state-feedback",
            ]
        )
        == 0
    )
    from_truth = json.loads((out / "metrics.json").read_text())
    for metrics in (from_cameras, from_truth):
        assert metrics["reachable_fraction"] == 1.0
    rows = (out / "log.csv").read_text().splitlines()
    header = rows[0].split(",")
    last = dict(zip(header, map(float, rows[-1].split(",")), strict=True))
    reached = np.array([last[f"end_effector_{a}"] for a in "xyz"])
    np.testing.assert_allclose(reached, [3.0, 2.0, 6.5], atol=0.02)
