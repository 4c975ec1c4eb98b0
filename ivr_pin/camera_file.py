r"""Camera-model files: calibrated cameras written by ``ivr-pin calibrate``, read by every
command's ``--cameras FILE``.

A TOML file with one table per camera under ``cameras``, named by the camera (the world's
camera of that name is the one it models), in OpenCV's conventions (:mod:`ivr_pin.camera`)::

    [cameras.camera1]
    resolution = [800, 800]             # width, height, px
    focal_length = [476.70, 476.70]     # fx, fy, px
    principal_point = [399.5, 399.5]    # cx, cy, px
    distortion = [0.0, 0.0, 0.0, 0.0, 0.0]  # k1, k2, p1, p2, k3 (optional; default none)
    position = [18.0, 0.0, 5.5]         # the camera centre, base frame, m
    rotation = [[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]  # base frame to camera

    [cameras.camera1.calibration]       # optional, informative: how it was found
    reprojection_rms_px = 0.05

``rotation`` must be a rotation to 1e-6 (orthonormal, determinant +1). Any other mistake (an
unknown key, a missing one, a wrong shape or type, a focal length ≤ 0) raises
:class:`~ivr_pin.errors.CameraFileError` naming the file, the key path and the value.
"""

import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ivr_pin import toml_fields as fields
from ivr_pin.camera import CameraModel
from ivr_pin.errors import CameraFileError, InputError
from ivr_pin.toml_fields import KeyPath

_KEYS = (
    "resolution",
    "focal_length",
    "principal_point",
    "distortion",
    "position",
    "rotation",
    "calibration",
)
_REQUIRED = ("resolution", "focal_length", "principal_point", "position", "rotation")
ROTATION_TOLERANCE = 1e-6


def load_camera_file(path: str | os.PathLike[str]) -> dict[str, CameraModel]:
    """The camera models of a camera-model file (the module's format), by name, in its order.

    Raises:
        CameraFileError: the file is missing, unreadable, not TOML or not a valid camera file.
    """
    data = fields.read_toml(path, "camera file", CameraFileError)
    return parse_cameras(data, source=str(Path(path)))


def parse_cameras(data: Mapping[str, object], source: str = "<cameras>") -> dict[str, CameraModel]:
    """The camera models of parsed TOML of the module's format (see :func:`load_camera_file`).

    Raises:
        CameraFileError: not a valid camera file; the message names ``source`` and the key.
    """
    top = KeyPath(source, error=CameraFileError)
    table = fields.table(data, top, ("cameras",), "a camera file's top level")
    if "cameras" not in table:
        raise top.key("cameras").fail("is missing: a camera file has a table per camera")
    cameras = table["cameras"]
    at = top.key("cameras")
    if not isinstance(cameras, Mapping) or not cameras:
        raise at.expected("a table of cameras, one table per camera name", cameras)
    return {str(name): _camera(str(name), entry, at.key(name)) for name, entry in cameras.items()}


def _camera(name: str, value: object, at: KeyPath) -> CameraModel:
    table = fields.table(value, at, _KEYS, "a camera model")
    for key in _REQUIRED:
        if key not in table:
            raise at.key(key).fail(f"is missing: a camera model needs {', '.join(_REQUIRED)}")
    width, height = _whole_pair(table["resolution"], at.key("resolution"))
    fx, fy = _pair(table["focal_length"], at.key("focal_length"), "[fx, fy] in px, > 0")
    if not (fx > 0 and fy > 0):
        raise at.key("focal_length").expected("[fx, fy] in px, > 0", table["focal_length"])
    cx, cy = _pair(table["principal_point"], at.key("principal_point"), "[cx, cy] in px")
    distortion = [0.0] * 5
    if "distortion" in table:
        entries = fields.array(table["distortion"], at.key("distortion"), "5 numbers")
        if len(entries) != 5:
            raise at.key("distortion").expected(
                "5 numbers [k1, k2, p1, p2, k3]", table["distortion"]
            )
        distortion = [
            fields.number(k, at.key("distortion").index(i), "a finite number") for i, k in entries
        ]
    position = np.array(fields.position(table["position"], at.key("position")))
    rows = fields.array(table["rotation"], at.key("rotation"), "3 rows of 3 numbers")
    if len(rows) != 3:
        raise at.key("rotation").expected("3 rows of 3 numbers", table["rotation"])
    rotation = np.array(
        [fields.position(row, at.key("rotation").index(i)) for i, row in rows], dtype=np.float64
    )
    if (
        np.abs(rotation @ rotation.T - np.eye(3)).max() > ROTATION_TOLERANCE
        or np.linalg.det(rotation) < 0
    ):
        raise at.key("rotation").fail(
            f"is not a rotation (orthonormal to {ROTATION_TOLERANCE:g}, determinant +1); got "
            f"{fields.describe(table['rotation'])}"
        )
    if "calibration" in table and not isinstance(table["calibration"], Mapping):
        raise at.key("calibration").expected("a table", table["calibration"])
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    try:
        return CameraModel(
            name, width, height, K, rotation, -rotation @ position, np.array(distortion)
        )
    except InputError as error:
        raise at.fail(f"is not a usable camera: {error}") from None


def matching_cameras(
    cameras: Mapping[str, CameraModel], sizes: Mapping[str, tuple[int, int]], source: str = ""
) -> dict[str, CameraModel]:
    """``cameras`` in the order of ``sizes`` (the world's cameras and their image sizes),
    checked to model exactly those cameras at those sizes.

    Raises:
        CameraFileError: a camera missing from ``cameras`` or one the world does not have, or
            a camera modelled at another image size than the world's.
    """
    where = f"{source}: " if source else ""
    missing = [name for name in sizes if name not in cameras]
    extra = [name for name in cameras if name not in sizes]
    if missing or extra:
        raise CameraFileError(
            f"{where}the camera models are of {list(cameras)}, the world's cameras are "
            f"{list(sizes)}"
            + (f"; no model of {missing}" if missing else "")
            + (f"; no such camera as {extra}" if extra else "")
        )
    for name, (width, height) in sizes.items():
        camera = cameras[name]
        if (camera.width, camera.height) != (width, height):
            raise CameraFileError(
                f"{where}camera {name!r} is modelled at {camera.width} × {camera.height} px; "
                f"the world's is {width} × {height}"
            )
    return {name: cameras[name] for name in sizes}


def _pair(value: object, at: KeyPath, what: str) -> tuple[float, float]:
    entries = fields.array(value, at, what)
    if len(entries) != 2:
        raise at.expected(what, value)
    first, second = (fields.number(v, at.index(i), "a finite number") for i, v in entries)
    return first, second


def _whole_pair(value: object, at: KeyPath) -> tuple[int, int]:
    what = "[width, height], whole numbers of pixels ≥ 1"
    entries = fields.array(value, at, what)
    if len(entries) != 2 or not all(
        isinstance(v, int) and not isinstance(v, bool) and v >= 1 for _, v in entries
    ):
        raise at.expected(what, value)
    width, height = (int(v) for _, v in entries)  # type: ignore[call-overload]
    return width, height


def camera_file_text(
    cameras: Mapping[str, CameraModel],
    notes: Mapping[str, Mapping[str, float | int | str]] | None = None,
    header: str = "",
) -> str:
    """The camera-model file of ``cameras`` (the module's format), with each camera's
    ``notes`` as its ``calibration`` table and ``header`` as comment lines on top; every
    number written to 17 significant digits, so that reading it back gives the same models."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")
    for name, camera in cameras.items():
        if not _bare_key(name):
            raise InputError(f"camera name {name!r} is not a bare TOML key (letters, digits, _-)")
        lines += [
            f"[cameras.{name}]",
            f"resolution = [{camera.width}, {camera.height}]",
            f"focal_length = [{_number(camera.K[0, 0])}, {_number(camera.K[1, 1])}]",
            f"principal_point = [{_number(camera.K[0, 2])}, {_number(camera.K[1, 2])}]",
            f"distortion = [{', '.join(_number(k) for k in camera.distortion)}]",
            f"position = [{', '.join(_number(v) for v in camera.position)}]",
            "rotation = ["
            + ", ".join("[" + ", ".join(_number(v) for v in row) + "]" for row in camera.R)
            + "]",
        ]
        if notes and name in notes:
            lines += ["", f"[cameras.{name}.calibration]"]
            for key, value in notes[name].items():
                shown = f'"{value}"' if isinstance(value, str) else _number(value)
                lines.append(f"{key} = {shown}")
        lines.append("")
    return "\n".join(lines)


def _number(value: float | int) -> str:
    if isinstance(value, int | np.integer) and not isinstance(value, bool):
        return str(int(value))
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"cannot write {number} to a camera file")
    text = repr(number)
    return text if any(c in text for c in ".en") else text + ".0"


def _bare_key(name: str) -> bool:
    return bool(name) and all(c.isalnum() or c in "_-" for c in name) and name.isascii()
