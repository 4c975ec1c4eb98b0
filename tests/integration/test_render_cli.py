"""``ivr-pin render``: still images and videos of the simulated world, and ivr_pin.runs.video."""

import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import pytest
from PIL import Image
from PIL.GifImagePlugin import GifImageFile

from ivr_pin.errors import InputError
from ivr_pin.runs import video
from ivr_pin.runs.cli import main
from ivr_pin.runs.video import SEPARATOR_WIDTH, VideoWriter, label, side_by_side
from ivr_pin.scenario import load_scenario
from ivr_pin.sim import World
from ivr_pin.trajectories import original_joint_motion

SMALL = ("--resolution", "200", "150")

# The sphere parked at one point, away from its original orbit.
SCENARIO = """
[sphere]
waypoints = [{ t = 0.0, position = [0.0, 3.0, 4.0] }]
"""


def render(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``ivr-pin render ARGS`` in-process: exit status, stdout, stderr (argparse exits)."""
    try:
        status: Any = main(["render", *args])
    except SystemExit as exit_:
        status = exit_.code
    captured = capsys.readouterr()
    return int(status), captured.out, captured.err


def read_rgb(path: Path) -> npt.NDArray[np.uint8]:
    """A PNG read back with OpenCV (BGR), as RGB."""
    image = cv2.imread(str(path))
    assert image is not None, f"OpenCV cannot read {path}"
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def read_video(path: Path) -> list[npt.NDArray[np.uint8]]:
    """Every frame of an MP4 (OpenCV) or GIF (Pillow), RGB."""
    frames: list[npt.NDArray[np.uint8]] = []
    if path.suffix == ".gif":
        with Image.open(path) as gif:
            assert isinstance(gif, GifImageFile)
            for index in range(gif.n_frames):
                gif.seek(index)
                frames.append(np.asarray(gif.convert("RGB")))
        return frames
    capture = cv2.VideoCapture(str(path))
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(np.asarray(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB), dtype=np.uint8))
    finally:
        capture.release()
    return frames


class _UnopenableWriter:
    """Stands in for cv2.VideoWriter on a machine without an MP4 codec."""

    fourcc = staticmethod(cv2.VideoWriter.fourcc)

    def __init__(self, *args: object) -> None:
        pass

    def isOpened(self) -> bool:  # noqa: N802 (OpenCV's name)
        return False

    def release(self) -> None:
        pass


# -- the console script ------------------------------------------------------------------


def test_render_help_through_the_console_script() -> None:
    script = shutil.which("ivr-pin", path=str(Path(sys.executable).parent))
    assert script is not None, "the ivr-pin console script is not installed"
    result = subprocess.run(
        [script, "render", "--help"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    for option in ("--q", "--t", "--out", "--video", "--duration", "--fps", "--joint1"):
        assert option in result.stdout
    for option in ("--no-light-sweep", "--noise", "--seed", "--scenario", "--resolution"):
        assert option in result.stdout


# -- still images ------------------------------------------------------------------------


def test_still_images_default_to_800_by_800_at_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new" / "dir"
    status, stdout, stderr = render(capsys, "--out", str(out))
    assert status == 0, stderr
    paths = [out / "camera1.png", out / "camera2.png"]
    assert stdout.split() == [str(p) for p in paths]
    images = [read_rgb(p) for p in paths]
    for image in images:
        assert image.shape == (800, 800, 3)
        assert image.std() > 10  # a scene, not a blank frame
    assert not np.array_equal(images[0], images[1])


def test_still_images_are_the_worlds_render(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q = [0.4, -0.6, 0.8, -0.3]
    # Light sweep on and noise on: both must be reproduced from t and the seed alone.
    args = ["--q", *map(str, q), "--t", "2.5", "--noise", "4", "--seed", "7", *SMALL]
    status, _, stderr = render(capsys, *args, "--out", str(tmp_path))
    assert status == 0, stderr
    with World(image_noise_std=4.0, seed=7, resolution=(200, 150)) as world:
        world.reset(q, 2.5)
        expected = world.render()
    assert set(expected) == {"camera1", "camera2"}
    for name, image in expected.items():
        written = read_rgb(tmp_path / f"{name}.png")
        assert written.shape == (150, 200, 3)
        assert np.array_equal(written, image), name


def test_different_q_give_different_images(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    images = {}
    for q in (("0", "0", "0", "0"), ("1.2", "0.9", "-1.0", "0.7")):
        out = tmp_path / "_".join(q)
        status, _, stderr = render(capsys, "--q", *q, "--no-light-sweep", *SMALL, "--out", str(out))
        assert status == 0, stderr
        images[q] = [read_rgb(out / f"camera{i}.png") for i in (1, 2)]
    zero, moved = images.values()
    for before, after in zip(zero, moved, strict=True):
        changed = np.any(before != after, axis=2)
        assert changed.sum() > 50  # the arm moved across the image, not a pixel flicker


def test_a_scenario_file_moves_the_targets(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "parked.toml"
    scenario.write_text(SCENARIO)
    common = ["--no-light-sweep", *SMALL]
    assert render(capsys, *common, "--out", str(tmp_path / "original"))[0] == 0
    status, _, stderr = render(
        capsys, *common, "--scenario", str(scenario), "--out", str(tmp_path / "parked")
    )
    assert status == 0, stderr
    with World(load_scenario(scenario), light_sweep=False, resolution=(200, 150)) as world:
        expected = world.render()["camera1"]
    parked = read_rgb(tmp_path / "parked" / "camera1.png")
    assert np.array_equal(parked, expected)
    assert not np.array_equal(parked, read_rgb(tmp_path / "original" / "camera1.png"))


# -- video -------------------------------------------------------------------------------


def test_a_short_video_has_every_frame_side_by_side(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--video", "--duration", "1", "--fps", "10", "--resolution", "160", "120"]
    status, stdout, stderr = render(capsys, *args, "--out", str(tmp_path))
    assert status == 0, stderr
    (written,) = stdout.split()
    path = Path(written)
    assert path.parent == tmp_path and path.name in ("render.mp4", "render.gif")
    assert "10/10" in stderr  # tqdm's progress bar reached the end
    assert "10 frames of 324 × 120 px at 10 fps" in stderr
    frames = read_video(path)
    assert len(frames) == 10
    assert all(frame.shape == (120, 2 * 160 + SEPARATOR_WIDTH, 3) for frame in frames)

    # The first frame is the world at the motion's q(0), camera1 on the left: compare below
    # the label, allowing for the codec's loss.
    with World(resolution=(160, 120)) as world:
        world.reset(original_joint_motion()(0.0), 0.0)
        views = world.render()
    first = frames[0].astype(float)
    left, right = first[40:, :160], first[40:, 160 + SEPARATOR_WIDTH :]
    camera1, camera2 = (views[name][40:].astype(float) for name in ("camera1", "camera2"))
    assert np.abs(left - camera1).mean() < 4
    assert np.abs(right - camera2).mean() < 4
    assert np.abs(left - camera2).mean() > np.abs(left - camera1).mean() + 2
    # the arm moves: the last frame is not the first
    assert np.abs(frames[-1].astype(float) - first).mean() > 0.5


def test_the_video_falls_back_to_gif_without_an_mp4_writer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cv2, "VideoWriter", _UnopenableWriter)
    args = ["--video", "--duration", "0.5", "--fps", "6", "--resolution", "80", "60"]
    status, stdout, stderr = render(capsys, *args, "--joint1", "--out", str(tmp_path))
    assert status == 0, stderr
    assert stdout.split() == [str(tmp_path / "render.gif")]
    assert "animated GIF" in stderr and "could not open an MP4" in stderr
    with Image.open(tmp_path / "render.gif") as gif:
        assert isinstance(gif, GifImageFile)
        assert gif.n_frames == 3
        assert gif.size == (2 * 80 + SEPARATOR_WIDTH, 60)


# -- ivr_pin.runs.video -----------------------------------------------------------------------

COLOURS = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 0), (40, 80, 160)]


def _solid(colour: tuple[int, int, int], size: tuple[int, int] = (64, 48)) -> npt.NDArray[np.uint8]:
    width, height = size
    frame = np.empty((height, width, 3), dtype=np.uint8)
    frame[:] = colour
    return frame


def test_the_mp4_writer_keeps_frame_count_size_and_colour_order(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "clip", fps=10, frame_size=(64, 48)) as writer:
        for colour in COLOURS:
            writer.write(_solid(colour))
    if writer.format != "mp4":
        pytest.skip(f"no MP4 writer on this machine: {writer.fallback_reason}")
    assert writer.path == tmp_path / "clip.mp4" and writer.close() == writer.path
    frames = read_video(writer.path)
    assert len(frames) == len(COLOURS)
    for frame, colour in zip(frames, COLOURS, strict=True):
        assert frame.shape == (48, 64, 3)
        # RGB in, RGB out: a red frame must not come back blue
        np.testing.assert_allclose(frame.reshape(-1, 3).mean(axis=0), colour, atol=12)


def test_the_gif_fallback_keeps_frame_count_size_colours_and_timing(tmp_path: Path) -> None:
    writer = VideoWriter(tmp_path / "clip", fps=10, frame_size=(64, 48), allow_mp4=False)
    assert writer.format == "gif" and writer.fallback_reason is None
    for colour in COLOURS:
        writer.write(_solid(colour))
    assert writer.close() == tmp_path / "clip.gif"
    assert not (tmp_path / "clip.mp4").exists()
    with Image.open(tmp_path / "clip.gif") as gif:
        assert isinstance(gif, GifImageFile)
        assert gif.n_frames == len(COLOURS)
        assert gif.size == (64, 48)
        assert gif.info["loop"] == 0
        assert gif.info["duration"] == 100
    for frame, colour in zip(read_video(tmp_path / "clip.gif"), COLOURS, strict=True):
        np.testing.assert_allclose(frame.reshape(-1, 3).mean(axis=0), colour, atol=3)


def test_the_writer_falls_back_to_gif_when_opencv_cannot_open_mp4(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cv2, "VideoWriter", _UnopenableWriter)
    with VideoWriter(tmp_path / "clip", fps=5, frame_size=(32, 16)) as writer:
        assert writer.format == "gif"
        assert writer.fallback_reason is not None and "mp4v" in writer.fallback_reason
        writer.write(_solid((10, 20, 30), (32, 16)))
    assert writer.path == tmp_path / "clip.gif" and writer.path.is_file()


def test_the_writer_rejects_bad_frames_rates_and_empty_videos(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="fps"):
        VideoWriter(tmp_path / "a", fps=0, frame_size=(64, 48))
    with pytest.raises(InputError, match="frame_size"):
        VideoWriter(tmp_path / "a", fps=10, frame_size=(0, 48))
    writer = VideoWriter(tmp_path / "a", fps=10, frame_size=(64, 48), allow_mp4=False)
    with pytest.raises(InputError, match=r"\(48, 64, 3\)"):
        writer.write(_solid((0, 0, 0), (48, 64)))
    with pytest.raises(InputError, match="no frames"):
        writer.close()
    assert not (tmp_path / "a.gif").exists()
    with pytest.raises(InputError, match="closed"):
        writer.write(_solid((0, 0, 0)))


def test_an_error_inside_the_writer_block_is_not_masked(tmp_path: Path) -> None:
    with (
        pytest.raises(RuntimeError, match="render failed"),
        VideoWriter(tmp_path / "b", fps=10, frame_size=(64, 48)),
    ):
        raise RuntimeError("render failed")


def test_side_by_side_puts_views_left_to_right_with_a_separator() -> None:
    left, right = _solid((255, 0, 0), (30, 20)), _solid((0, 0, 255), (40, 20))
    joined = side_by_side([left, right])
    assert joined.shape == (20, 30 + SEPARATOR_WIDTH + 40, 3)
    assert np.array_equal(joined[:, :30], left)
    assert np.all(joined[:, 30 : 30 + SEPARATOR_WIDTH] == video.SEPARATOR_COLOUR)
    assert np.array_equal(joined[:, 30 + SEPARATOR_WIDTH :], right)
    # a taller view sets the height; the shorter ones are padded below with the separator
    tall = side_by_side([left, _solid((0, 255, 0), (10, 26))])
    assert tall.shape == (26, 30 + SEPARATOR_WIDTH + 10, 3)
    assert np.array_equal(tall[:20, :30], left)
    assert np.all(tall[20:, :30] == video.SEPARATOR_COLOUR)
    assert np.all(tall[:, 30 + SEPARATOR_WIDTH :] == (0, 255, 0))
    with pytest.raises(InputError, match="must be RGB"):
        side_by_side([left, np.zeros((20, 30), dtype=np.uint8)])


def test_a_label_changes_only_the_top_left_corner() -> None:
    image = _solid((90, 90, 90), (160, 120))
    labelled = label(image, "camera1  t = 0.00 s")
    assert np.array_equal(image, _solid((90, 90, 90), (160, 120)))  # the input is untouched
    changed = np.argwhere(np.any(labelled != image, axis=2))
    assert len(changed) > 0
    assert changed[:, 0].max() < 30 and changed[:, 1].max() < 160


# -- bad input ---------------------------------------------------------------------------

BAD_INPUTS = [
    pytest.param(["--q", "1", "2", "3"], ["--q", "expected 4 arguments"], id="three-q"),
    pytest.param(["--q", "0", "2", "0", "0"], ["outside the joint limits", "joint2"], id="limits"),
    pytest.param(["--q", "nan", "0", "0", "0"], ["--q", "finite"], id="nan-q"),
    pytest.param(["--video", "--duration", "-1"], ["--duration", "> 0"], id="negative-duration"),
    pytest.param(["--video", "--duration", "0"], ["--duration", "> 0"], id="zero-duration"),
    pytest.param(["--video", "--fps", "0"], ["--fps", "> 0"], id="zero-fps"),
    pytest.param(["--video", "--fps", "-30"], ["--fps", "> 0"], id="negative-fps"),
    pytest.param(["--video", "--fps", "fast"], ["--fps", "not a number"], id="text-fps"),
    pytest.param(["--noise", "-1"], ["--noise", "≥ 0"], id="negative-noise"),
    pytest.param(["--resolution", "5000", "100"], ["5000 × 100", "at most 4096"], id="big"),
    pytest.param(["--resolution", "0", "100"], ["--resolution", "≥ 1"], id="zero-size"),
    pytest.param(["--video", "--q", "0", "0", "0", "0"], ["--q", "without --video"], id="mix"),
    pytest.param(["--fps", "10"], ["--fps", "with --video"], id="fps-without-video"),
]


@pytest.mark.parametrize(("args", "fragments"), BAD_INPUTS)
def test_bad_input_is_exit_2_and_a_message(
    args: list[str], fragments: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    status, stdout, stderr = render(capsys, *args, "--out", str(out))
    assert status == 2
    assert "ivr-pin render: error:" in stderr and "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in stderr
    assert stdout == "" and not out.exists()


@pytest.mark.parametrize(
    ("content", "fragments"),
    [
        pytest.param(None, ["missing.toml", "does not exist"], id="missing"),
        pytest.param("[sphere\n", ["missing.toml", "not valid TOML"], id="not-toml"),
        pytest.param("sphere = 3\n", ["missing.toml", "sphere", "table"], id="not-a-scenario"),
        pytest.param("[sphere.x]\nterms = [{ sin = 1.0, period = 0 }]\n", ["period"], id="period"),
    ],
)
def test_a_bad_scenario_file_is_exit_2_and_names_the_file(
    content: str | None,
    fragments: list[str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    scenario = tmp_path / "missing.toml"
    if content is not None:
        scenario.write_text(content)
    status, _, stderr = render(capsys, "--scenario", str(scenario), "--out", str(tmp_path / "o"))
    assert status == 2
    assert "ivr-pin render: error:" in stderr and "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in stderr


def test_an_unreadable_scenario_is_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a directory cannot be read as a file, whoever runs the tests (root ignores chmod)
    status, _, stderr = render(capsys, "--scenario", str(tmp_path), "--out", str(tmp_path / "o"))
    assert status == 2
    assert "cannot read scenario file" in stderr and str(tmp_path) in stderr


def test_render_draws_what_perception_found(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q = ["0.3", "0.5", "-0.4", "0.8"]
    status, out, err = render(capsys, "--out", str(tmp_path), "--q", *q, "--t", "4", "--detections")
    assert status == 0
    assert out.split() == [str(tmp_path / f"{n}.png") for n in ("camera1", "camera2", "views")]
    joints = float(err.split("joints within ")[1].split(" rad")[0])
    sphere = float(err.split("sphere within ")[1].split(" m")[0])
    assert joints < 0.02 and sphere < 0.02  # from the two images alone
    plain = tmp_path / "plain"
    assert render(capsys, "--out", str(plain), "--q", *q, "--t", "4")[0] == 0
    drawn, bare = read_rgb(tmp_path / "camera1.png"), read_rgb(plain / "camera1.png")
    assert drawn.shape == bare.shape and 50 < np.count_nonzero((drawn != bare).any(axis=2)) < 5000
    views = read_rgb(tmp_path / "views.png")
    assert views.shape[0] == drawn.shape[0] and views.shape[1] > 2 * drawn.shape[1]
    status, _, err = render(capsys, "--out", str(tmp_path), "--video", "--detections")
    assert status == 2 and "--detections" in err
