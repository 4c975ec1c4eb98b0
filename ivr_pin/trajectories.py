r"""Target motions: the original world's sphere, box and joint sweeps, and scenario files.

A *trajectory* is any callable ``t -> p(t)`` from time (s) to a ``(3,)`` position (m) in the
arm's *base* frame: the frame of joint 1, 0.5 m above the floor, with z up. Two kinds are built
in: :class:`PeriodicTrajectory`, a sum of sinusoids per axis,

.. math::  p_k(t) = o_k + \sum_j A_{kj} \,\{\sin|\cos\}(\omega_{kj} t + \varphi_{kj}),
           \qquad k \in \{x, y, z\},

and :class:`WaypointTrajectory`, piecewise-linear through timed points. A :class:`Scenario`
holds one trajectory for each of the two targets, the orange sphere and the box; the original
world's is :meth:`Scenario.original`, any other is read from a TOML file by
:func:`load_scenario`.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError, TrajectoryError
from ivr_pin.joint_vectors import FloatArray

ORIGINAL_OMEGA = math.pi / 15
"""Angular frequency of the original sphere, box and joint 2, rad/s: a period of 30 s."""

_TAU = 2 * math.pi
_TARGETS = ("sphere", "box")
_AXES = ("x", "y", "z")
_WAYPOINT_KEYS = ("waypoints", "loop")
_AXIS_KEYS = ("offset", "terms")
_TERM_KEYS = ("sin", "cos", "period", "frequency", "phase")
_WAYPOINT_ENTRY_KEYS = ("t", "position")
_MAX_SHOWN = 120


class Trajectory(Protocol):
    """Anything that maps a time ``t`` (s) to a position ``(3,)`` (m, base frame)."""

    def __call__(self, t: float) -> FloatArray:
        """The position at time ``t``, shape ``(3,)``, metres."""


@dataclass(frozen=True)
class Sinusoid:
    r"""One term :math:`A \sin(\omega t + \varphi)` or :math:`A \cos(\omega t + \varphi)`.

    Attributes:
        amplitude: :math:`A`, m (rad when it moves a joint).
        angular_frequency: :math:`\omega = 2\pi / T`, rad/s.
        phase: :math:`\varphi`, rad.
        kind: ``"sin"`` or ``"cos"``.
    """

    amplitude: float
    angular_frequency: float
    phase: float = 0.0
    kind: Literal["sin", "cos"] = "sin"

    def __post_init__(self) -> None:
        for name in ("amplitude", "angular_frequency", "phase"):
            _require_finite(getattr(self, name), f"Sinusoid.{name}")
        if self.kind not in ("sin", "cos"):
            raise TrajectoryError(f"Sinusoid.kind must be 'sin' or 'cos'; got {self.kind!r}")

    def __call__(self, t: float) -> float:
        """The term's value at time ``t`` (s)."""
        return self._value(_as_time(t))

    def sample(self, times: npt.ArrayLike) -> FloatArray:
        """The term's values at ``times`` (s, a scalar or 1-D), shape ``(N,)``."""
        return self._values(_as_times(times))

    def _value(self, t: float) -> float:
        wave = math.sin if self.kind == "sin" else math.cos
        return self.amplitude * wave(self.angular_frequency * t + self.phase)

    def _values(self, times: FloatArray) -> FloatArray:
        wave = np.sin if self.kind == "sin" else np.cos
        values: FloatArray = self.amplitude * wave(self.angular_frequency * times + self.phase)
        return values


@dataclass(frozen=True)
class AxisMotion:
    r"""One coordinate over time: :math:`o + \sum_j s_j(t)` for sinusoids :math:`s_j`.

    Attributes:
        offset: :math:`o`, m (rad when it moves a joint).
        terms: the sinusoids; a list is stored as a tuple.
    """

    offset: float = 0.0
    terms: tuple[Sinusoid, ...] = ()

    def __post_init__(self) -> None:
        _require_finite(self.offset, "AxisMotion.offset")
        terms = tuple(self.terms)
        for i, term in enumerate(terms):
            if not isinstance(term, Sinusoid):
                raise TrajectoryError(f"AxisMotion.terms[{i}] must be a Sinusoid; got {term!r}")
        # A list would make the frozen dataclass unhashable.
        object.__setattr__(self, "terms", terms)

    def __call__(self, t: float) -> float:
        """The coordinate at time ``t`` (s)."""
        return self._value(_as_time(t))

    def sample(self, times: npt.ArrayLike) -> FloatArray:
        """The coordinate at ``times`` (s, a scalar or 1-D), shape ``(N,)``."""
        return self._values(_as_times(times))

    def _value(self, t: float) -> float:
        return self.offset + sum(term._value(t) for term in self.terms)

    def _values(self, times: FloatArray) -> FloatArray:
        values = np.full(times.shape, self.offset)
        for term in self.terms:
            values += term._values(times)
        return values


@dataclass(frozen=True)
class PeriodicTrajectory:
    r"""A position :math:`p(t) = (x(t), y(t), z(t))`, each axis an :class:`AxisMotion`, m.

    Attributes:
        x, y, z: the three coordinates in the base frame.
    """

    x: AxisMotion
    y: AxisMotion
    z: AxisMotion

    def __call__(self, t: float) -> FloatArray:
        """The position at time ``t`` (s), shape ``(3,)``, metres."""
        t = _as_time(t)
        return np.array([self.x._value(t), self.y._value(t), self.z._value(t)])

    def sample(self, times: npt.ArrayLike) -> FloatArray:
        """Positions at ``times`` (s, a scalar or 1-D), shape ``(N, 3)``; equal to calling at
        each time, to rounding (vectorised sine and cosine may differ in the last bit)."""
        ts = _as_times(times)
        return np.stack([self.x._values(ts), self.y._values(ts), self.z._values(ts)], axis=-1)


@dataclass(frozen=True)
class WaypointTrajectory:
    r"""Piecewise-linear motion through timed positions.

    Between waypoints :math:`t_i \le t \le t_{i+1}` the position is
    :math:`(1 - w)\,p_i + w\,p_{i+1}` with :math:`w = (t - t_i) / (t_{i+1} - t_i)`, so each
    waypoint is reached exactly. Before :math:`t_0` it holds :math:`p_0`, after :math:`t_{n-1}`
    it holds :math:`p_{n-1}`.

    With ``loop=True``, :math:`t` is first wrapped into :math:`[t_0, t_{n-1})` as
    :math:`t_0 + (t - t_0) \bmod (t_{n-1} - t_0)`, so the motion repeats with period
    :math:`t_{n-1} - t_0`. It jumps from :math:`p_{n-1}` back to :math:`p_0` unless the last
    waypoint repeats the first one: do that for a closed loop. A single waypoint is a fixed
    position, looped or not.

    Attributes:
        times: :math:`t_i`, s, finite and strictly increasing; at least one.
        positions: :math:`p_i`, m in the base frame, one ``(x, y, z)`` per time.
        loop: repeat the motion instead of holding the last position.

    Raises:
        TrajectoryError: the lengths differ, are zero, a position is not three numbers, a value
            is not finite, or the times do not increase.
    """

    times: tuple[float, ...]
    positions: tuple[tuple[float, float, float], ...]
    loop: bool = False
    _times: FloatArray = field(init=False, repr=False, compare=False)
    _points: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        times = _finite_floats(self.times, "WaypointTrajectory.times")
        points = _finite_floats(self.positions, "WaypointTrajectory.positions")
        if times.ndim != 1 or times.shape[0] == 0 or points.shape[0] != times.shape[0]:
            raise TrajectoryError(
                "WaypointTrajectory needs at least one waypoint and one position per time; got "
                f"times {self.times!r} and positions {self.positions!r}"
            )
        if points.ndim != 2 or points.shape[1] != 3:
            raise TrajectoryError(
                "WaypointTrajectory.positions must be (x, y, z) triples of numbers (m); got "
                f"{self.positions!r}"
            )
        for i in range(1, times.shape[0]):
            if not times[i] > times[i - 1]:
                raise TrajectoryError(
                    f"WaypointTrajectory.times must increase strictly; got times[{i - 1}] = "
                    f"{float(times[i - 1])!r} then times[{i}] = {float(times[i])!r}"
                )
        # Store plain tuples of floats, so that equal trajectories compare and hash equal.
        object.__setattr__(self, "times", tuple(float(t) for t in times))
        object.__setattr__(
            self, "positions", tuple((float(x), float(y), float(z)) for x, y, z in points)
        )
        times.flags.writeable = False
        points.flags.writeable = False
        object.__setattr__(self, "_times", times)
        object.__setattr__(self, "_points", points)

    def __call__(self, t: float) -> FloatArray:
        """The position at time ``t`` (s), shape ``(3,)``, metres."""
        # One code path with sample(), so that the two agree to the bit.
        position: FloatArray = self._at(np.array([_as_time(t)]))[0]
        return position

    def sample(self, times: npt.ArrayLike) -> FloatArray:
        """Positions at ``times`` (s, a scalar or 1-D), shape ``(N, 3)``; equal to calling at
        each time."""
        return self._at(_as_times(times))

    def _at(self, ts: FloatArray) -> FloatArray:
        times, points = self._times, self._points
        if times.shape[0] == 1:
            return np.repeat(points, ts.shape[0], axis=0)
        if self.loop:
            start, end = times[0], times[-1]
            # A t just below start can wrap to end itself (the remainder rounds up to the span);
            # that gives the last position, the limit from below, which is what it should be.
            ts = start + np.mod(ts - start, end - start)
        i = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, times.shape[0] - 2)
        w = np.clip((ts - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0)[:, np.newaxis]
        positions: FloatArray = (1.0 - w) * points[i] + w * points[i + 1]
        return positions


@dataclass(frozen=True)
class JointMotion:
    r"""Joint angles over time, :math:`q_i(t)`, one :class:`AxisMotion` per joint, rad.

    Attributes:
        joints: the motion of joint 1, joint 2, ... in order.
    """

    joints: tuple[AxisMotion, ...]

    def __call__(self, t: float) -> FloatArray:
        """The joint angles at time ``t`` (s), shape ``(n,)``, rad."""
        t = _as_time(t)
        return np.array([joint._value(t) for joint in self.joints])

    def sample(self, times: npt.ArrayLike) -> FloatArray:
        """Joint angles at ``times`` (s, a scalar or 1-D), shape ``(N, n)``, rad."""
        ts = _as_times(times)
        return np.stack([joint._values(ts) for joint in self.joints], axis=-1)


def original_sphere() -> PeriodicTrajectory:
    r"""The orange sphere of the original world, in the base frame, m:

    .. math::  p(t) = \bigl(0.5 + 2.5\cos(\pi t/15),\; 2.5\sin(\pi t/15),\;
               6.5 + \sin(\pi t/15)\bigr),

    an ellipse of period 30 s (z is :math:`7 + \sin(\pi t / 15)` above the floor).
    """
    return PeriodicTrajectory(
        x=AxisMotion(0.5, (Sinusoid(2.5, ORIGINAL_OMEGA, kind="cos"),)),
        y=AxisMotion(0.0, (Sinusoid(2.5, ORIGINAL_OMEGA),)),
        z=AxisMotion(6.5, (Sinusoid(1.0, ORIGINAL_OMEGA),)),
    )


def original_box() -> PeriodicTrajectory:
    r"""The box of the original world, in the base frame, m:

    .. math::  p(t) = \bigl(2 + 2\cos(\pi t/15),\; 2.5 + 1.5\sin(\pi t/15),\; 7\bigr),

    a horizontal ellipse of period 30 s, 7.5 m above the floor.
    """
    return PeriodicTrajectory(
        x=AxisMotion(2.0, (Sinusoid(2.0, ORIGINAL_OMEGA, kind="cos"),)),
        y=AxisMotion(2.5, (Sinusoid(1.5, ORIGINAL_OMEGA),)),
        z=AxisMotion(7.0),
    )


def original_joint_motion(move_joint1: bool = False) -> JointMotion:
    r"""The original world's joint sweeps, rad:

    .. math::  q(t) = \bigl(\pi \sin(\pi t/15)\ \text{or}\ 0,\; \tfrac{\pi}{2}\sin(\pi t/15),\;
               \tfrac{\pi}{2}\sin(\pi t/18),\; \tfrac{\pi}{2}\sin(\pi t/20)\bigr).

    Args:
        move_joint1: sweep joint 1 too; otherwise it stays at 0.
    """
    half_pi = math.pi / 2
    joint1 = AxisMotion(terms=(Sinusoid(math.pi, ORIGINAL_OMEGA),) if move_joint1 else ())
    return JointMotion(
        (
            joint1,
            AxisMotion(terms=(Sinusoid(half_pi, ORIGINAL_OMEGA),)),
            AxisMotion(terms=(Sinusoid(half_pi, math.pi / 18),)),
            AxisMotion(terms=(Sinusoid(half_pi, math.pi / 20),)),
        )
    )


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


def _require_finite(value: object, name: str) -> None:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not math.isfinite(float(value))
    ):
        raise TrajectoryError(f"{name} must be a finite number; got {value!r}")


def _finite_floats(values: object, name: str) -> FloatArray:
    """``values`` (numbers, or sequences of them) as a finite float64 array, or a
    TrajectoryError naming ``name``."""
    # numpy would turn True into 1.0 and "2" into 2.0 without a word.
    if not _all_numbers(values):
        raise TrajectoryError(f"{name} must be finite numbers; got {values!r}")
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        # ragged, e.g. positions of different lengths
        raise TrajectoryError(
            f"{name} must be equal-length sequences of finite numbers; got {values!r}"
        ) from None
    if not np.isfinite(array).all():
        raise TrajectoryError(f"{name} must be finite numbers; got {values!r}")
    return array


def _all_numbers(values: object) -> bool:
    if isinstance(values, np.ndarray):
        return values.dtype.kind in "iuf"
    if isinstance(values, list | tuple):
        return all(_all_numbers(v) for v in values)
    return isinstance(values, numbers.Real) and not isinstance(values, bool | np.bool_)


def _as_time(t: float) -> float:
    if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
        raise InputError(f"t must be a finite time in seconds; got {t!r}")
    return float(t)


def _as_times(times: npt.ArrayLike) -> FloatArray:
    try:
        array = np.asarray(times, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"times must be an array of times in seconds; got {times!r}") from None
    if array.ndim > 1:
        raise InputError(f"times must be a scalar or 1-D; got an array of shape {array.shape}")
    if not np.isfinite(array).all():
        raise InputError(f"times must be finite (seconds); got {array!r}")
    return array.reshape(-1)
