"""The scenario file's cameras: the docstring's example, the defaults, the order, and every way
a camera table can be wrong (a TrajectoryError naming the file, the key path and the value)."""

import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ivr_pin.scenario as scenario_module
from ivr_pin import TrajectoryError
from ivr_pin.camera_placement import ORIGINAL_CAMERAS, CameraPlacement
from ivr_pin.errors import InputError
from ivr_pin.scenario import Scenario, load_scenario, parse_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "sim" / "scenarios"
TWO = """
[cameras.a]
position = [18.0, 0.0, 5.5]
look_at = [0.0, 0.0, 5.5]
[cameras.b]
position = [0.0, -18.0, 5.5]
look_at = [0.0, 0.0, 5.5]
"""


def test_the_docstring_example_gives_its_three_cameras_in_order() -> None:
    doc = scenario_module.__doc__
    assert doc is not None
    example = doc.split("third looking down from 45° with a slightly barrel-shaped lens::\n", 1)[1]
    example = example.split("\n\nA camera whose", 1)[0]
    cameras = parse_scenario(tomllib.loads(textwrap.dedent(example))).cameras
    assert [c.name for c in cameras] == ["camera1", "camera2", "overhead"]
    assert cameras[:2] == ORIGINAL_CAMERAS
    overhead = cameras[2]
    assert overhead.resolution == (1024, 768) and overhead.radial_distortion == (-0.05,)
    assert overhead.up == (0.0, 0.0, 1.0) and overhead.fovy_deg == 80.0
    np.testing.assert_array_equal(overhead.model().distortion, [-0.05, 0, 0, 0, 0])


def test_without_cameras_the_original_two_watch(tmp_path: Path) -> None:
    file = tmp_path / "targets.toml"
    file.write_text("[box]\nwaypoints = [{ t = 0, position = [1, 2, 3] }]\n")
    assert load_scenario(file).cameras == ORIGINAL_CAMERAS
    assert Scenario.original().cameras == ORIGINAL_CAMERAS


def test_the_bundled_layouts_parse_with_their_cameras() -> None:
    three = load_scenario(SCENARIOS / "three-cameras.toml").cameras
    assert [c.name for c in three] == ["camera1", "camera2", "camera3"]
    assert three[2].radial_distortion == (-0.05, 0.01) and three[2].resolution == (1024, 768)
    angled = load_scenario(SCENARIOS / "cameras-45.toml").cameras
    assert [c.name for c in angled] == ["front", "side"]
    axes = [c.model().R[2] for c in angled]
    horizontal = [a[:2] / np.linalg.norm(a[:2]) for a in axes]
    # the two optical axes, seen from above, meet at 45 degrees
    assert math.degrees(math.acos(horizontal[0] @ horizontal[1])) == pytest.approx(45, abs=2)


BAD = {
    "one camera": (TWO.split("[cameras.b]")[0], "cameras", "needs at least two cameras"),
    "not a table": ("cameras = [1, 2]\n", "cameras", "must be a table of cameras"),
    "no look_at": (
        TWO.replace("look_at = [0.0, 0.0, 5.5]\n[cameras.b]", "[cameras.b]"),
        "cameras.a.look_at",
        "is missing",
    ),
    "unknown key": (TWO + "focus = 3\n", "cameras.b.focus", "is not a known key"),
    "position of 2": (
        TWO.replace("[18.0, 0.0, 5.5]", "[18.0, 0.0]"),
        "cameras.a.position",
        "[18.0, 0.0]",
    ),
    "fovy 180": (TWO + "fovy = 180\n", "cameras.b.fovy", "in (0, 180)"),
    "fovy a string": (TWO + 'fovy = "wide"\n', "cameras.b.fovy", "(a string)"),
    "resolution floats": (
        TWO + "resolution = [800.0, 600.0]\n",
        "cameras.b.resolution",
        "2 whole numbers",
    ),
    "resolution zero": (TWO + "resolution = [0, 600]\n", "cameras.b.resolution", "[0, 600]"),
    "resolution of 3": (TWO + "resolution = [8, 6, 1]\n", "cameras.b.resolution", "[8, 6, 1]"),
    "four coefficients": (
        TWO + "radial_distortion = [0.1, 0.0, 0.0, 0.0]\n",
        "cameras.b.radial_distortion",
        "1 to 3 numbers",
    ),
    "a boolean coefficient": (
        TWO + "radial_distortion = [true]\n",
        "cameras.b.radial_distortion[0]",
        "(a boolean)",
    ),
    "a folding lens": (
        TWO + "radial_distortion = [-0.4]\n",
        "cameras.b",
        "folds the image",
    ),
    "looking at itself": (
        TWO.replace("[0.0, -18.0, 5.5]", "[0.0, 0.0, 5.5]"),
        "cameras.b",
        "is the camera's own position",
    ),
    "up along the axis": (TWO + "up = [0.0, 1.0, 0.0]\n", "cameras.b", "along the optical axis"),
}


@pytest.mark.parametrize(("text", "path", "what"), BAD.values(), ids=BAD.keys())
def test_a_bad_camera_names_the_file_key_and_problem(
    text: str, path: str, what: str, tmp_path: Path
) -> None:
    file = tmp_path / "cameras.toml"
    file.write_text(text)
    with pytest.raises(TrajectoryError) as raised:
        load_scenario(file)
    message = str(raised.value)
    assert message.startswith(f"{file}: {path} "), message
    assert what in message, message


def test_any_bad_value_in_a_camera_gives_a_trajectory_error_and_nothing_else() -> None:
    base = tomllib.loads(TWO + "up = [0, 0, 1]\nfovy = 70\nresolution = [640, 480]\n")
    base["cameras"]["b"]["radial_distortion"] = [-0.02, 0.001]
    bad_values: list[object] = [None, "x", [], {}, [[]], True, math.nan, -1.0, 0, [1.0] * 4]
    refused = 0
    keys = [(name, key) for name, table in base["cameras"].items() for key in table]
    for name, key in keys:
        for value in bad_values:
            data = {"cameras": {n: dict(t) for n, t in base["cameras"].items()}}
            data["cameras"][name][key] = value
            try:
                parse_scenario(data)
            except TrajectoryError:
                refused += 1
    assert refused > len(keys) * len(bad_values) // 2


def test_a_scenario_built_in_code_needs_two_cameras_of_distinct_names() -> None:
    original = Scenario.original()
    with pytest.raises(InputError, match="at least two cameras"):
        Scenario(original.sphere, original.box, ORIGINAL_CAMERAS[:1])
    twin = CameraPlacement("camera1", (0.0, -18.0, 5.5), (0.0, 0.0, 5.5))
    with pytest.raises(InputError, match="distinct names"):
        Scenario(original.sphere, original.box, (ORIGINAL_CAMERAS[0], twin))
