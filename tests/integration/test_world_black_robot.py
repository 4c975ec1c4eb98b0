"""The black-joint robot in the World: the same motion, no joint colour left in the images."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from ivr_pin.errors import InputError
from ivr_pin.runs.cli import main
from ivr_pin.sim import World

Q = np.array([0.3, 0.5, -0.4, 0.8])


def _joint_colour_pixels(image: np.ndarray) -> int:
    """Pixels of the joint spheres' hues (yellow, green, blue; saturated and bright)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    hue, saturation, value = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    vivid = (saturation > 150) & (value > 80)
    # OpenCV's hue is 0-180: yellow about 30, green 60, blue 120 (orange, the targets', 10-20)
    joint_hues = (hue >= 25) & (hue <= 130)
    return int((vivid & joint_hues).sum())


def test_the_black_robot_moves_as_the_coloured_one_and_shows_no_joint_colour() -> None:
    with World(light_sweep=False) as coloured, World(light_sweep=False, robot="black") as black:
        for world in (coloured, black):
            world.reset(Q, 2.0)
            world.step(Q + 0.1, 0.5)
        assert np.abs(black.truth().q - coloured.truth().q).max() < 1e-6
        for a, b in zip(
            black.truth().joint_spheres.values(),
            coloured.truth().joint_spheres.values(),
            strict=True,
        ):
            assert np.abs(a - b).max() < 1e-5
        for name in coloured.camera_names:
            assert _joint_colour_pixels(coloured.render([name])[name]) > 500
            assert _joint_colour_pixels(black.render([name])[name]) < 20
    with pytest.raises(InputError, match="robot or a urdf"):
        World(robot="black", urdf="urdf/ivr_arm.urdf")


def test_render_draws_the_black_robot_and_its_detections(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(["render", "--robot", "black", "--out", str(tmp_path), "--resolution", "320", "240"])
        == 0
    )
    assert (tmp_path / "camera1.png").is_file()
    # its joints fitted to its dark outline, drawn as for the coloured arm
    drawn = tmp_path / "drawn"
    q = ["0.3", "0.5", "-0.4", "0.8"]
    args = ["render", "--robot", "black", "--detections", "--q", *q, "--t", "4"]
    assert main([*args, "--out", str(drawn)]) == 0
    err = capsys.readouterr().err
    joints = float(err.split("joints within ")[1].split(" rad")[0])
    sphere = float(err.split("sphere within ")[1].split(" m")[0])
    assert joints < 0.02 and sphere < 0.02  # from the two images alone
    assert (drawn / "views.png").is_file()
