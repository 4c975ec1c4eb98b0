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

Scenario files, which give one trajectory to each target, are read by :mod:`ivr_pin.scenario`.
"""

import math
import numbers
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError, TrajectoryError
from ivr_pin.joint_vectors import FloatArray

ORIGINAL_OMEGA = math.pi / 15
"""Angular frequency of the original sphere, box and joint 2, rad/s: a period of 30 s."""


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
