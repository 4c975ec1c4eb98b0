"""Camera-model files (ivr_pin.camera_file): what is written reads back to the bit, every way a
file can be wrong is a CameraFileError naming the file and the key, and models are checked
against the world's cameras."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ivr_pin.camera_file as camera_file_module
from ivr_pin.camera import CameraModel
from ivr_pin.camera_file import (
    camera_file_text,
    load_camera_file,
    matching_cameras,
    parse_cameras,
)
from ivr_pin.camera_placement import ORIGINAL_CAMERAS, CameraPlacement
from ivr_pin.errors import CameraFileError, InputError


def random_cameras(rng: np.random.Generator, count: int = 3) -> dict[str, CameraModel]:
    cameras = {}
    for i in range(count):
        placement = CameraPlacement(
            f"cam-{i}",
            tuple(rng.uniform(-20, 20, 3)),
            tuple(rng.uniform(-1, 1, 3)),
            fovy_deg=float(rng.uniform(40, 90)),
            resolution=(int(rng.integers(100, 1500)), int(rng.integers(100, 1500))),
        )
        model = placement.model()
        K = model.K.copy()
        K[0, 0] *= 1 + rng.uniform(-0.01, 0.01)
        K[:2, 2] += rng.uniform(-5, 5, 2)
        cameras[placement.name] = CameraModel(
            model.name, model.width, model.height, K, model.R, model.t, rng.normal(0, 0.01, 5)
        )
    return cameras


def test_written_cameras_read_back_to_the_bit(rng: np.random.Generator, tmp_path: Path) -> None:
    cameras = random_cameras(rng)
    file = tmp_path / "cameras.toml"
    notes: dict[str, dict[str, float | int | str]] = {
        "cam-0": {"poses": 20, "reprojection_rms_px": 0.05, "method": "test"}
    }
    file.write_text(camera_file_text(cameras, notes, header="a test\nof two lines"))
    back = load_camera_file(file)
    assert list(back) == list(cameras)
    for name, camera in cameras.items():
        got = back[name]
        assert (got.width, got.height) == (camera.width, camera.height)
        np.testing.assert_array_equal(got.K, camera.K)
        np.testing.assert_array_equal(got.R, camera.R)
        np.testing.assert_array_equal(got.distortion, camera.distortion)
        # t is recomputed from the written position, -R (-Rᵀ t): to rounding
        np.testing.assert_allclose(got.t, camera.t, atol=1e-13)
    text = file.read_text()
    assert text.startswith("# a test\n# of two lines\n")
    assert tomllib.loads(text)["cameras"]["cam-0"]["calibration"]["method"] == "test"


def test_the_docstring_example_is_a_camera_file() -> None:
    doc = camera_file_module.__doc__
    assert doc is not None
    example = doc.split("camera of that name is the one it models), in OpenCV's conventions")[1]
    example = example.split("::\n", 1)[1].split("\n\n``rotation``", 1)[0]
    lines = [line[4:] for line in example.splitlines()]
    (camera,) = parse_cameras(tomllib.loads("\n".join(lines))).values()
    original = ORIGINAL_CAMERAS[0].model()
    np.testing.assert_allclose(camera.R, original.R, atol=1e-15)
    np.testing.assert_allclose(camera.position, original.position)
    np.testing.assert_allclose(camera.K, original.K, atol=0.01)


GOOD = {
    "resolution": [800, 600],
    "focal_length": [500.0, 500.0],
    "principal_point": [399.5, 299.5],
    "position": [18.0, 0.0, 5.5],
    "rotation": [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]],
}
BAD = {
    "no cameras": ({}, "cameras", "is missing"),
    "empty cameras": ({"cameras": {}}, "cameras", "must be a table of cameras"),
    "unknown top key": ({"cameras": {"a": GOOD}, "lens": 1}, "lens", "is not a known key"),
    "missing rotation": (
        {"cameras": {"a": {k: v for k, v in GOOD.items() if k != "rotation"}}},
        "cameras.a.rotation",
        "is missing",
    ),
    "unknown key": ({"cameras": {"a": {**GOOD, "skew": 0.0}}}, "cameras.a.skew", "not a known"),
    "negative focal": (
        {"cameras": {"a": {**GOOD, "focal_length": [-500.0, 500.0]}}},
        "cameras.a.focal_length",
        "> 0",
    ),
    "float resolution": (
        {"cameras": {"a": {**GOOD, "resolution": [800.0, 600]}}},
        "cameras.a.resolution",
        "whole numbers",
    ),
    "four coefficients": (
        {"cameras": {"a": {**GOOD, "distortion": [0.0] * 4}}},
        "cameras.a.distortion",
        "5 numbers",
    ),
    "a sheared rotation": (
        {"cameras": {"a": {**GOOD, "rotation": [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0, 0, 1]]}}},
        "cameras.a.rotation",
        "is not a rotation",
    ),
    "a reflection": (
        {"cameras": {"a": {**GOOD, "rotation": [[-1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]}}},
        "cameras.a.rotation",
        "is not a rotation",
    ),
    "a NaN position": (
        {"cameras": {"a": {**GOOD, "position": [math.nan, 0.0, 0.0]}}},
        "cameras.a.position[0]",
        "finite",
    ),
    "calibration not a table": (
        {"cameras": {"a": {**GOOD, "calibration": 3}}},
        "cameras.a.calibration",
        "a table",
    ),
}


@pytest.mark.parametrize(("data", "path", "what"), BAD.values(), ids=BAD.keys())
def test_a_bad_camera_file_names_the_key(data: dict[str, object], path: str, what: str) -> None:
    with pytest.raises(CameraFileError) as raised:
        parse_cameras(data, source="cams.toml")
    message = str(raised.value)
    assert message.startswith(f"cams.toml: {path} "), message
    assert what in message, message


def test_unreadable_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(CameraFileError, match="does not exist"):
        load_camera_file(tmp_path / "none.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[cameras.a\n")
    with pytest.raises(CameraFileError, match="not valid TOML"):
        load_camera_file(broken)


def test_models_must_match_the_worlds_cameras(rng: np.random.Generator) -> None:
    cameras = random_cameras(rng, 2)
    sizes = {name: (c.width, c.height) for name, c in reversed(cameras.items())}
    assert list(matching_cameras(cameras, sizes)) == list(sizes)  # in the world's order
    with pytest.raises(CameraFileError, match=r"no model of \['extra'\]"):
        matching_cameras(cameras, {**sizes, "extra": (10, 10)})
    first = next(iter(sizes))
    with pytest.raises(CameraFileError, match=r"no such camera as \['" + first):
        matching_cameras(cameras, {k: v for k, v in sizes.items() if k != first})
    with pytest.raises(CameraFileError, match="is modelled at"):
        matching_cameras(cameras, {k: (v[0] + 1, v[1]) for k, v in sizes.items()})


def test_names_that_are_not_bare_keys_are_refused(rng: np.random.Generator) -> None:
    camera = next(iter(random_cameras(rng, 1).values()))
    with pytest.raises(InputError, match="not a bare TOML key"):
        camera_file_text({"my camera": camera})
