r"""Scenarios: what the two targets do, where the cameras stand, and the TOML files that say it.

A :class:`Scenario` holds one trajectory (:mod:`ivr_pin.trajectories`) for each of the two
targets, the orange sphere and the box, and the cameras that watch them
(:class:`~ivr_pin.camera_placement.CameraPlacement`); the original world's is
:meth:`Scenario.original`, any other is read from a TOML file by :func:`load_scenario`.

Scenario files
--------------
Three optional top-level tables, ``sphere``, ``box`` and ``cameras``; a missing one keeps the
original world's, and no other top-level key is allowed. ``sphere`` and ``box`` are each in one
of two forms.

*Periodic form*: all three sub-tables ``x``, ``y``, ``z``, each with

* ``offset``: number, m; default 0.
* ``terms``: array of tables, default empty. A term has exactly one of ``sin`` / ``cos`` (its
  amplitude :math:`A`, m), exactly one of ``period`` (:math:`T`, s, > 0) / ``frequency``
  (:math:`f`, Hz, > 0), so that :math:`\omega = 2\pi/T = 2\pi f`, and an optional ``phase``
  (:math:`\varphi`, rad, default 0).

*Waypoint form*: ``waypoints``, an array of at least one table ``{ t = s, position = [x, y, z] }``
(m) with ``t`` strictly increasing, and an optional ``loop`` (bool, default false); see
:class:`WaypointTrajectory` for what happens before, between and after the waypoints.

Numbers are TOML integers or floats, finite (a boolean or a string is not a number). Anything
else (an unknown key, a missing axis, both forms at once, a wrong type, ``period = 0``) raises
:class:`~ivr_pin.errors.TrajectoryError` naming the file, the key path (for example
``sphere.x.terms[1].period``), the value given and what was expected. For example::

    # The sphere circles once a minute, 3 m from the base axis, bobbing 0.5 m at 0.1 Hz.
    [sphere.x]
    terms = [{ cos = 3.0, period = 60.0 }]
    [sphere.y]
    terms = [{ sin = 3.0, period = 60.0 }]
    [sphere.z]
    offset = 6.0
    terms = [{ sin = 0.5, frequency = 0.1, phase = 1.5707963267948966 }]

    # The box visits three points and comes back, every 12 s.
    [box]
    loop = true
    waypoints = [
        { t = 0.0, position = [3.0, 0.0, 6.0] },
        { t = 4.0, position = [0.0, 3.0, 6.0] },
        { t = 8.0, position = [-3.0, 0.0, 7.0] },
        { t = 12.0, position = [3.0, 0.0, 6.0] },
    ]

*Cameras*: ``cameras`` has a table per camera, named by its key, in the order the file gives
them; at least two. Each has

* ``position``: [x, y, z], m, base frame (required);
* ``look_at``: [x, y, z], m, base frame: a point in front of the camera on its optical axis
  (required);
* ``up``: [x, y, z], the direction that shows as up in the image; default [0, 0, 1];
* ``fovy``: the vertical field of view, degrees, in (0, 180); default 80;
* ``resolution``: [width, height], whole pixels; default [800, 800];
* ``radial_distortion``: OpenCV's radial coefficients [k1] to [k1, k2, k3]; default none.

A file with ``cameras`` has exactly the cameras it lists. For example, three cameras, the
third looking down from 45° with a slightly barrel-shaped lens::

    [cameras.camera1]
    position = [18.0, 0.0, 5.5]
    look_at = [0.0, 0.0, 5.5]
    [cameras.camera2]
    position = [0.0, -18.0, 5.5]
    look_at = [0.0, 0.0, 5.5]
    [cameras.overhead]
    position = [-12.0, -12.0, 16.0]
    look_at = [0.0, 0.0, 5.0]
    resolution = [1024, 768]
    radial_distortion = [-0.05]

A camera whose values are wrong (look_at at its position, up along its axis, a distortion
that folds the image) raises :class:`~ivr_pin.errors.TrajectoryError` as any other mistake.

``sim/scenarios/original.toml`` is the original world in this format.
"""

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ivr_pin import toml_fields as fields
from ivr_pin.camera_placement import ORIGINAL_CAMERAS, CameraPlacement
from ivr_pin.errors import InputError, TrajectoryError
from ivr_pin.toml_fields import KeyPath
from ivr_pin.trajectories import (
    AxisMotion,
    PeriodicTrajectory,
    Sinusoid,
    Trajectory,
    WaypointTrajectory,
    original_box,
    original_sphere,
)

_TAU = 2 * math.pi
_TARGETS = ("sphere", "box")
_TOP_KEYS = (*_TARGETS, "cameras")
_CAMERA_KEYS = ("position", "look_at", "up", "fovy", "resolution", "radial_distortion")
_AXES = ("x", "y", "z")
_WAYPOINT_KEYS = ("waypoints", "loop")
_AXIS_KEYS = ("offset", "terms")
_TERM_KEYS = ("sin", "cos", "period", "frequency", "phase")
_WAYPOINT_ENTRY_KEYS = ("t", "position")


@dataclass(frozen=True)
class Scenario:
    """What the two targets do (a trajectory for the orange sphere and one for the box) and
    the cameras that watch them.

    Attributes:
        sphere: the sphere's centre over time, m in the base frame.
        box: the box's centre over time, m in the base frame.
        cameras: the cameras, two or more with distinct names; the original world's two by
            default.

    Raises:
        InputError: fewer than two cameras, or two with one name.
    """

    sphere: Trajectory
    box: Trajectory
    cameras: tuple[CameraPlacement, ...] = ORIGINAL_CAMERAS

    def __post_init__(self) -> None:
        cameras = tuple(self.cameras)
        names = [camera.name for camera in cameras]
        if len(cameras) < 2:
            raise InputError(f"a scenario needs at least two cameras; got {names}")
        if len(set(names)) != len(names):
            raise InputError(f"the scenario's cameras need distinct names; got {names}")
        object.__setattr__(self, "cameras", cameras)

    @classmethod
    def original(cls) -> "Scenario":
        """The original world: :func:`original_sphere` and :func:`original_box`."""
        return cls(sphere=original_sphere(), box=original_box())


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read a scenario TOML file (the format is in this module's docstring).

    Raises:
        TrajectoryError: the file is missing, unreadable, not UTF-8, not valid TOML (with the
            line and column) or not a valid scenario; the message names the file.
    """
    data = fields.read_toml(path, "scenario file", TrajectoryError)
    return parse_scenario(data, source=str(Path(path)))


def parse_scenario(data: Mapping[str, object], source: str = "<scenario>") -> Scenario:
    """A scenario from parsed TOML (or any mapping of the same shape).

    Args:
        data: the top-level table, with optional ``sphere``, ``box`` and ``cameras`` tables.
        source: where ``data`` came from, for error messages (usually the file name).

    Returns:
        The scenario; a target without a table keeps its original motion, and without a
        ``cameras`` table the original cameras watch.

    Raises:
        TrajectoryError: ``data`` is not a valid scenario; the message names ``source``, the key
            path, the value given and what was expected.
    """
    top = KeyPath(source)
    table = fields.table(data, top, _TOP_KEYS, "the scenario's top-level table")
    original = Scenario.original()
    sphere = _target(table["sphere"], top.key("sphere")) if "sphere" in table else original.sphere
    box = _target(table["box"], top.key("box")) if "box" in table else original.box
    cameras = (
        _cameras(table["cameras"], top.key("cameras")) if "cameras" in table else ORIGINAL_CAMERAS
    )
    return Scenario(sphere=sphere, box=box, cameras=cameras)


def _cameras(value: object, at: KeyPath) -> tuple[CameraPlacement, ...]:
    if not isinstance(value, Mapping):
        raise at.expected("a table of cameras, one table per camera name", value)
    if len(value) < 2:
        raise at.fail(f"needs at least two cameras; got {fields.describe(value)}")
    return tuple(_camera(str(name), entry, at.key(name)) for name, entry in value.items())


def _camera(name: str, value: object, at: KeyPath) -> CameraPlacement:
    table = fields.table(value, at, _CAMERA_KEYS, "a camera {position, look_at, ...}")
    for key in ("position", "look_at"):
        if key not in table:
            raise at.key(key).fail(
                f"is missing: a camera needs position and look_at (m, base frame); got "
                f"{fields.describe(value)}"
            )
    position = fields.position(table["position"], at.key("position"))
    look_at = fields.position(table["look_at"], at.key("look_at"))
    up = fields.position(table.get("up", [0.0, 0.0, 1.0]), at.key("up"))
    fovy = fields.number(table.get("fovy", 80.0), at.key("fovy"), "a number of degrees")
    if not 0.0 < fovy < 180.0:
        raise at.key("fovy").expected("a number of degrees in (0, 180)", table["fovy"])
    resolution = _resolution(table.get("resolution", [800, 800]), at.key("resolution"))
    entries = fields.array(
        table.get("radial_distortion", []),
        at.key("radial_distortion"),
        "an array of 1 to 3 numbers [k1, k2, k3]",
    )
    if len(entries) > 3:
        raise at.key("radial_distortion").expected(
            "an array of 1 to 3 numbers [k1, k2, k3]", table["radial_distortion"]
        )
    radial = tuple(
        fields.number(k, at.key("radial_distortion").index(i), "a finite number")
        for i, k in entries
    )
    try:
        placement = CameraPlacement(name, position, look_at, up, fovy, resolution, radial)
    except InputError as error:
        raise at.fail(f"is not a usable camera: {error}") from None
    return placement


def _resolution(value: object, at: KeyPath) -> tuple[int, int]:
    entries = fields.array(value, at, "an array of 2 whole numbers [width, height] (px)")
    if len(entries) != 2 or not all(
        isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 4096 for _, v in entries
    ):
        raise at.expected("an array of 2 whole numbers [width, height] in 1..4096 (px)", value)
    width, height = (int(v) for _, v in entries)  # type: ignore[call-overload]
    return (width, height)


def _target(value: object, at: KeyPath) -> Trajectory:
    table = fields.table(value, at, _AXES + _WAYPOINT_KEYS, "a periodic or a waypoint trajectory")
    periodic = [key for key in _AXES if key in table]
    waypoint = [key for key in _WAYPOINT_KEYS if key in table]
    if periodic and waypoint:
        raise at.fail(
            f"mixes the periodic form ({', '.join(periodic)}) with the waypoint form "
            f"({', '.join(waypoint)}); give either all of x, y, z or waypoints (and loop)"
        )
    if waypoint:
        return _waypoints(table, at)
    axes: list[AxisMotion] = []
    # axis by axis, so that a mistake inside x is reported before a missing y
    for axis in _AXES:
        if axis not in table:
            raise at.key(axis).fail(
                "is missing: the periodic form needs all of x, y, z (the waypoint form needs "
                f"waypoints); got {fields.describe(table)}"
            )
        axes.append(_axis(table[axis], at.key(axis)))
    x, y, z = axes
    return PeriodicTrajectory(x=x, y=y, z=z)


def _axis(value: object, at: KeyPath) -> AxisMotion:
    table = fields.table(value, at, _AXIS_KEYS, "an axis table with offset and terms")
    offset = fields.number(table.get("offset", 0.0), at.key("offset"), "a finite number (m)")
    terms = fields.array(table.get("terms", []), at.key("terms"), "an array of tables (the terms)")
    return AxisMotion(offset, tuple(_term(term, at.key("terms").index(i)) for i, term in terms))


def _term(value: object, at: KeyPath) -> Sinusoid:
    table = fields.table(value, at, _TERM_KEYS, "a term {sin or cos, period or frequency, phase}")
    fields.exactly_one(table, at, ("sin", "cos"), "the amplitude, m")
    fields.exactly_one(table, at, ("period", "frequency"), "period in s or frequency in Hz")
    kind: Literal["sin", "cos"] = "sin" if "sin" in table else "cos"
    amplitude = fields.number(table[kind], at.key(kind), "a finite number (the amplitude, m)")
    if "period" in table:
        rate = fields.positive(table["period"], at.key("period"), "a finite number > 0 (seconds)")
        omega, rate_key = _TAU / rate, "period"
    else:
        rate = fields.positive(table["frequency"], at.key("frequency"), "a finite number > 0 (Hz)")
        omega, rate_key = _TAU * rate, "frequency"
    if not math.isfinite(omega):
        raise at.key(rate_key).expected("a value giving a finite 2π/T or 2πf (rad/s)", rate)
    phase = fields.number(table.get("phase", 0.0), at.key("phase"), "a finite number (radians)")
    return Sinusoid(amplitude, omega, phase, kind)


def _waypoints(table: Mapping[str, object], at: KeyPath) -> WaypointTrajectory:
    if "waypoints" not in table:
        raise at.key("waypoints").fail(
            f"is missing: the waypoint form needs waypoints (loop is optional); got "
            f"{fields.describe(table)}"
        )
    loop = table.get("loop", False)
    if not isinstance(loop, bool):
        raise at.key("loop").expected("a boolean (true or false)", loop)
    entries = fields.array(
        table["waypoints"], at.key("waypoints"), "an array of {t, position} tables"
    )
    if not entries:
        raise at.key("waypoints").expected("at least one {t, position} table", [])
    times: list[float] = []
    positions: list[tuple[float, float, float]] = []
    for i, entry in entries:
        here = at.key("waypoints").index(i)
        waypoint = fields.table(entry, here, _WAYPOINT_ENTRY_KEYS, "a waypoint {t, position}")
        for key in _WAYPOINT_ENTRY_KEYS:
            if key not in waypoint:
                raise here.key(key).fail(
                    "is missing: a waypoint needs t (s) and position (m); got "
                    f"{fields.describe(entry)}"
                )
        t = fields.number(waypoint["t"], here.key("t"), "a finite number (seconds)")
        if times and not t > times[-1]:
            raise here.key("t").expected(
                f"greater than the previous waypoint's t = {times[-1]!r} (t must increase "
                "strictly)",
                waypoint["t"],
            )
        times.append(t)
        positions.append(fields.position(waypoint["position"], here.key("position")))
    return WaypointTrajectory(tuple(times), tuple(positions), loop)
