r"""Scenarios: what the two targets do, and the TOML files that say it.

A :class:`Scenario` holds one trajectory (:mod:`ivr_pin.trajectories`) for each of the two
targets, the orange sphere and the box; the original world's is :meth:`Scenario.original`, any
other is read from a TOML file by :func:`load_scenario`.

Scenario files
--------------
Two optional top-level tables, ``sphere`` and ``box``; a missing one keeps that target's
original motion, and no other top-level key is allowed. Each is in one of two forms.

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

``sim/scenarios/original.toml`` is the original world in this format.
"""

import math
import numbers
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ivr_pin.errors import TrajectoryError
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
_AXES = ("x", "y", "z")
_WAYPOINT_KEYS = ("waypoints", "loop")
_AXIS_KEYS = ("offset", "terms")
_TERM_KEYS = ("sin", "cos", "period", "frequency", "phase")
_WAYPOINT_ENTRY_KEYS = ("t", "position")
_MAX_SHOWN = 120


@dataclass(frozen=True)
class Scenario:
    """What the two targets do: a trajectory for the orange sphere and one for the box.

    Attributes:
        sphere: the sphere's centre over time, m in the base frame.
        box: the box's centre over time, m in the base frame.
    """

    sphere: Trajectory
    box: Trajectory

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
    file = Path(path)
    try:
        with file.open("rb") as stream:
            data = tomllib.load(stream)
    except FileNotFoundError:
        raise TrajectoryError(f"scenario file {str(file)!r} does not exist") from None
    except OSError as error:
        raise TrajectoryError(
            f"cannot read scenario file {str(file)!r}: {error.strerror or error}"
        ) from None
    except tomllib.TOMLDecodeError as error:
        raise TrajectoryError(f"{file}: not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise TrajectoryError(f"{file}: not UTF-8 text ({error})") from None
    return parse_scenario(data, source=str(file))


def parse_scenario(data: Mapping[str, object], source: str = "<scenario>") -> Scenario:
    """A scenario from parsed TOML (or any mapping of the same shape).

    Args:
        data: the top-level table, with optional ``sphere`` and ``box`` tables.
        source: where ``data`` came from, for error messages (usually the file name).

    Returns:
        The scenario; a target without a table keeps its original motion.

    Raises:
        TrajectoryError: ``data`` is not a valid scenario; the message names ``source``, the key
            path, the value given and what was expected.
    """
    top = _KeyPath(source)
    table = _table(data, top, _TARGETS, "the scenario's top-level table")
    original = Scenario.original()
    sphere = _target(table["sphere"], top.key("sphere")) if "sphere" in table else original.sphere
    box = _target(table["box"], top.key("box")) if "box" in table else original.box
    return Scenario(sphere=sphere, box=box)


@dataclass(frozen=True)
class _KeyPath:
    """Where a value sits in a scenario: its source and a key path like ``box.waypoints[2].t``."""

    source: str
    path: str = ""

    def key(self, name: object) -> "_KeyPath":
        return _KeyPath(self.source, f"{self.path}.{name}" if self.path else str(name))

    def index(self, i: int) -> "_KeyPath":
        return _KeyPath(self.source, f"{self.path}[{i}]")

    def fail(self, problem: str) -> TrajectoryError:
        return TrajectoryError(f"{self.source}: {self.path or 'the top level'} {problem}")

    def expected(self, what: str, value: object) -> TrajectoryError:
        return self.fail(f"must be {what}; got {_describe(value)}")


def _target(value: object, at: _KeyPath) -> Trajectory:
    table = _table(value, at, _AXES + _WAYPOINT_KEYS, "a periodic or a waypoint trajectory")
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
                f"waypoints); got {_describe(table)}"
            )
        axes.append(_axis(table[axis], at.key(axis)))
    x, y, z = axes
    return PeriodicTrajectory(x=x, y=y, z=z)


def _axis(value: object, at: _KeyPath) -> AxisMotion:
    table = _table(value, at, _AXIS_KEYS, "an axis table with offset and terms")
    offset = _number(table.get("offset", 0.0), at.key("offset"), "a finite number (m)")
    terms = _array(table.get("terms", []), at.key("terms"), "an array of tables (the terms)")
    return AxisMotion(offset, tuple(_term(term, at.key("terms").index(i)) for i, term in terms))


def _term(value: object, at: _KeyPath) -> Sinusoid:
    table = _table(value, at, _TERM_KEYS, "a term {sin or cos, period or frequency, phase}")
    _exactly_one(table, at, ("sin", "cos"), "the amplitude, m")
    _exactly_one(table, at, ("period", "frequency"), "period in s or frequency in Hz")
    kind: Literal["sin", "cos"] = "sin" if "sin" in table else "cos"
    amplitude = _number(table[kind], at.key(kind), "a finite number (the amplitude, m)")
    if "period" in table:
        rate = _positive(table["period"], at.key("period"), "a finite number > 0 (seconds)")
        omega, rate_key = _TAU / rate, "period"
    else:
        rate = _positive(table["frequency"], at.key("frequency"), "a finite number > 0 (Hz)")
        omega, rate_key = _TAU * rate, "frequency"
    if not math.isfinite(omega):
        raise at.key(rate_key).expected("a value giving a finite 2π/T or 2πf (rad/s)", rate)
    phase = _number(table.get("phase", 0.0), at.key("phase"), "a finite number (radians)")
    return Sinusoid(amplitude, omega, phase, kind)


def _waypoints(table: Mapping[str, object], at: _KeyPath) -> WaypointTrajectory:
    if "waypoints" not in table:
        raise at.key("waypoints").fail(
            f"is missing: the waypoint form needs waypoints (loop is optional); got "
            f"{_describe(table)}"
        )
    loop = table.get("loop", False)
    if not isinstance(loop, bool):
        raise at.key("loop").expected("a boolean (true or false)", loop)
    entries = _array(table["waypoints"], at.key("waypoints"), "an array of {t, position} tables")
    if not entries:
        raise at.key("waypoints").expected("at least one {t, position} table", [])
    times: list[float] = []
    positions: list[tuple[float, float, float]] = []
    for i, entry in entries:
        here = at.key("waypoints").index(i)
        waypoint = _table(entry, here, _WAYPOINT_ENTRY_KEYS, "a waypoint {t, position}")
        for key in _WAYPOINT_ENTRY_KEYS:
            if key not in waypoint:
                raise here.key(key).fail(
                    f"is missing: a waypoint needs t (s) and position (m); got {_describe(entry)}"
                )
        t = _number(waypoint["t"], here.key("t"), "a finite number (seconds)")
        if times and not t > times[-1]:
            raise here.key("t").expected(
                f"greater than the previous waypoint's t = {times[-1]!r} (t must increase "
                "strictly)",
                waypoint["t"],
            )
        times.append(t)
        positions.append(_position(waypoint["position"], here.key("position")))
    return WaypointTrajectory(tuple(times), tuple(positions), loop)


def _position(value: object, at: _KeyPath) -> tuple[float, float, float]:
    coordinates = _array(value, at, "an array of 3 numbers [x, y, z] (m)")
    if len(coordinates) != 3:
        raise at.expected("an array of 3 numbers [x, y, z] (m)", value)
    x, y, z = (_number(c, at.index(i), "a finite number (m)") for i, c in coordinates)
    return (x, y, z)


def _table(
    value: object, at: _KeyPath, allowed: tuple[str, ...], what: str
) -> Mapping[str, object]:
    if not isinstance(value, Mapping):
        raise at.expected(f"a table ({what})", value)
    for key, item in value.items():
        if key not in allowed:
            raise at.key(key).fail(
                f"is not a known key (= {_describe(item)}); "
                f"{at.path or 'the top level'} allows {', '.join(allowed)}"
            )
    return value


def _array(value: object, at: _KeyPath, what: str) -> list[tuple[int, object]]:
    if not isinstance(value, list | tuple):
        raise at.expected(what, value)
    return list(enumerate(value))


def _exactly_one(
    table: Mapping[str, object], at: _KeyPath, keys: tuple[str, str], what: str
) -> None:
    given = [key for key in keys if key in table]
    if len(given) != 1:
        raise at.fail(
            f"needs exactly one of {' or '.join(keys)} ({what}); got "
            f"{'both' if given else 'neither'} in {_describe(table)}"
        )


def _number(value: object, at: _KeyPath, what: str) -> float:
    # bool is an int subclass, but `offset = true` is a mistake, not 1 m
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise at.expected(what, value)
    try:
        number = float(value)
    except OverflowError:
        raise at.expected(what, value) from None
    if not math.isfinite(number):
        raise at.expected(what, value)
    return number


def _positive(value: object, at: _KeyPath, what: str) -> float:
    number = _number(value, at, what)
    if not number > 0.0:
        raise at.expected(what, value)
    return number


def _describe(value: object) -> str:
    """``value``'s repr, shortened, with its TOML type where the repr alone could mislead."""
    text = repr(dict(value)) if isinstance(value, Mapping) else repr(value)
    if len(text) > _MAX_SHOWN:
        text = text[: _MAX_SHOWN - 3] + "..."
    if isinstance(value, bool):
        return f"{text} (a boolean)"
    if isinstance(value, str):
        return f"{text} (a string)"
    if isinstance(value, Mapping):
        return f"{text} (a table)"
    if isinstance(value, list | tuple):
        return f"{text} (an array)"
    return text
