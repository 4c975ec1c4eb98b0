r"""Task-space PID with feed-forward: the end effector's velocity command from its position error.

With :math:`e = p^* - p` the error of the end effector (m, base frame) from the target
:math:`p^*`, and :math:`\dot p^*` the target's velocity (m/s, from the vision filter), each axis
:math:`k \in \{x, y, z\}` gets

.. math::  v_k = f\,\dot p^*_k + K_{p,k}\, e_k + K_{i,k} \int e_k\,dt
           + K_{d,k}\,\bigl(\dot p^*_k - \hat{\dot p}_k\bigr),

where :math:`f` weighs the feed-forward (1 tracks a moving target without lag, 0 is the 2020
report's controller) and :math:`\hat{\dot p}` is the end effector's measured velocity, low-pass
filtered with time constant :math:`\tau`. The derivative :math:`\dot e = \dot p^* - \dot p` is
thus taken from velocities, never by differencing the error: a target that jumps (a new fix, a
re-acquired track) moves :math:`e` but kicks nothing through the derivative.

Units: :math:`K_p` in 1/s, :math:`K_i` in 1/s², :math:`K_d` dimensionless.

Approach. The proportional term is limited in norm to
:math:`\sqrt{2 a \lVert e \rVert}`: the speed from which the end effector can still stop
within :math:`\lVert e \rVert` at the deceleration :math:`a` (``approach_acceleration``,
m/s²) that the joints' drives allow. The proportional law asks for :math:`K_p \lVert e \rVert`,
more than that beyond :math:`\lVert e \rVert = 2a/K_p^2` (0.2 m for the defaults); a velocity
asked for there cannot be taken off in time, the arm overshoots by the stopping distance
:math:`v^2/2a`, and the next approach overshoots again (a limit cycle of metres: the servos here
brake at 5.5 rad/s², 2.1 rad from full speed). Within that error the law is the PID's; the
integral and the derivative are never limited (the derivative brakes a moving arm at zero error).

Anti-windup, by conditional integration: the integrator is advanced after the command is known,
and while the command is saturated (the joints could not deliver the task velocity: a target
out of reach, joints at their limits or speed) or the error is larger than ``integral_band``
(m; a transient, not a steady offset) an axis integrates only if that shrinks its integral.
The integral's contribution :math:`|K_{i,k} \int e_k|` is also clamped to ``integral_limit``
(m/s), so no history can build a command larger than that. The band matters as much as the
saturation: a large error that the proportional term removes in a few frames would otherwise
leave an integral that takes :math:`K_p / K_i` seconds to unwind.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ivr_pin.errors import InputError

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class PIDGains:
    """Per-axis gains of :class:`TaskSpacePID` (x, y, z of the base frame).

    Attributes:
        kp: proportional gains, 1/s.
        ki: integral gains, 1/s².
        kd: derivative gains (on :math:`\\dot p^* - \\dot p`), dimensionless.
        feedforward: weight of the target's velocity in the command, usually 0 or 1.
    """

    kp: Vector3
    ki: Vector3
    kd: Vector3
    feedforward: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            try:
                if isinstance(value, str):  # "123" would be read as (1, 2, 3)
                    raise TypeError(name)
                gains = tuple(float(x) for x in value)
            except (TypeError, ValueError):
                raise InputError(
                    f"PIDGains.{name} must be 3 numbers (x, y, z); got {value!r}"
                ) from None
            if len(gains) != 3 or not all(math.isfinite(g) and g >= 0 for g in gains):
                raise InputError(f"PIDGains.{name} must be 3 finite numbers >= 0; got {value!r}")
            # a list or an array would make the frozen dataclass unhashable and mutable
            object.__setattr__(self, name, gains)
        if isinstance(self.feedforward, bool | str) or not (
            isinstance(self.feedforward, int | float) and math.isfinite(self.feedforward)
        ):
            raise InputError(
                f"PIDGains.feedforward must be a finite number; got {self.feedforward!r}"
            )

    @classmethod
    def uniform(cls, kp: float, ki: float, kd: float, feedforward: float = 1.0) -> "PIDGains":
        """The same gains on every axis."""
        return cls((kp, kp, kp), (ki, ki, ki), (kd, kd, kd), feedforward)

    @classmethod
    def report(cls) -> "PIDGains":
        """The 2020 report's controller: Kp = 0.5, Ki = 1e-5, Kd = 0.2 per axis, no feed-forward.

        Its first-order lag behind a target moving at speed s is about s / Kp: 1 m for the
        original sphere (0.5 m/s).
        """
        return cls.uniform(kp=0.5, ki=1e-5, kd=0.2, feedforward=0.0)

    @classmethod
    def default(cls) -> "PIDGains":
        """Tuned for kinematic tracking at a 30 Hz camera rate: feed-forward, Kp = 10/s.

        - Feed-forward of the target's velocity carries the motion; the feedback only corrects
          what the velocity estimate and the discretisation miss.
        - Kp = 10/s: the error halves in about 2 frames (Kp Δt = 1/3 at 30 Hz) and the loop keeps
          a margin of 6 for lag (Kp Δt = 2 is the stability limit of the sampled loop).
        - Ki = 2/s², well below Kp²/4: removes a steady offset (servo sag, a biased estimate)
          with a time constant of Kp/Ki = 5 s, without overshoot. It integrates only within
          ``integral_band`` (0.1 m) of the target, so a transient leaves no integral behind.
        - Kd = 0: the arm is commanded in velocity, so the loop is first order already; a
          derivative would only feed velocity-estimate noise into the command.
        """
        return cls.uniform(kp=10.0, ki=2.0, kd=0.0, feedforward=1.0)


class TaskSpacePID:
    """The task-space PID of this module's docstring, with its state (integral, derivative filter).

    Call :meth:`velocity` for the command, then :meth:`integrate` once the command's saturation is
    known (the anti-windup needs it): the integral used at step k is that of steps before k.

    Args:
        gains: the per-axis gains; ``None`` takes :meth:`PIDGains.default`.
        derivative_time_constant: :math:`\\tau` of the measured velocity's low-pass filter, s.
        integral_limit: the largest :math:`|K_i \\int e|` per axis, m/s.
        integral_band: the integral only grows while :math:`\\lVert e \\rVert` is at most this, m.
    """

    def __init__(
        self,
        gains: PIDGains | None = None,
        *,
        derivative_time_constant: float = 0.1,
        integral_limit: float = 0.5,
        integral_band: float = 0.1,
        approach_acceleration: float = 10.0,
    ) -> None:
        if isinstance(approach_acceleration, bool) or not (
            isinstance(approach_acceleration, int | float) and approach_acceleration > 0
        ):
            raise InputError(
                f"approach_acceleration must be a number > 0 (m/s², inf for no limit); "
                f"got {approach_acceleration!r}"
            )
        for name, value in (
            ("derivative_time_constant", derivative_time_constant),
            ("integral_limit", integral_limit),
            ("integral_band", integral_band),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a finite number >= 0; got {value!r}")
        self.gains = PIDGains.default() if gains is None else gains
        self.derivative_time_constant = float(derivative_time_constant)
        self.integral_limit = float(integral_limit)
        self.integral_band = float(integral_band)
        self.approach_acceleration = float(approach_acceleration)
        self._twice_acceleration = 2.0 * self.approach_acceleration
        # the largest |∫e| per axis, m·s; zero where Ki = 0 (nothing is integrated there)
        bounds = [self.integral_limit / ki if ki > 0 else 0.0 for ki in self.gains.ki]
        self._integral_bound = (bounds[0], bounds[1], bounds[2])
        self._band_squared = self.integral_band * self.integral_band
        # with every Kd zero nothing reads the measured velocity: its filter is skipped
        self._derivative = any(kd > 0 for kd in self.gains.kd)
        self.reset()

    def reset(self) -> None:
        """Forget the integral and the measured velocity (the arm is taken to be at rest)."""
        self.integral: Vector3 = (0.0, 0.0, 0.0)
        """∫e dt per axis, m·s."""
        self.measured_velocity: Vector3 = (0.0, 0.0, 0.0)
        """The end effector's filtered velocity, m/s (kept only when some Kd > 0)."""
        self._last_position: Vector3 | None = None

    def velocity(
        self,
        error: Sequence[float],
        position: Sequence[float],
        target_velocity: Sequence[float],
        dt: float,
    ) -> Vector3:
        """The task velocity command, m/s, and the derivative filter advanced by ``dt``.

        Args:
            error: :math:`p^* - p`, 3 floats, m.
            position: the end effector's measured position :math:`p`, 3 floats, m (its finite
                difference is the derivative's measurement).
            target_velocity: :math:`\\dot p^*`, 3 floats, m/s.
            dt: time since the previous measured position, s (> 0).
        """
        gains = self.gains
        vx, vy, vz = target_velocity[0], target_velocity[1], target_velocity[2]
        dx = dy = dz = 0.0
        if self._derivative:
            last = self._last_position
            px, py, pz = position[0], position[1], position[2]
            mx, my, mz = self.measured_velocity
            if last is not None:
                alpha = dt / (self.derivative_time_constant + dt)
                mx += alpha * ((px - last[0]) / dt - mx)
                my += alpha * ((py - last[1]) / dt - my)
                mz += alpha * ((pz - last[2]) / dt - mz)
                self.measured_velocity = (mx, my, mz)
            self._last_position = (px, py, pz)
            kd = gains.kd
            dx, dy, dz = kd[0] * (vx - mx), kd[1] * (vy - my), kd[2] * (vz - mz)
        kp, ki, ff = gains.kp, gains.ki, gains.feedforward
        ix, iy, iz = self.integral
        ex, ey, ez = error[0], error[1], error[2]
        kx, ky, kz = kp[0] * ex, kp[1] * ey, kp[2] * ez
        # the approach: no faster than the end effector can stop from within the error
        asked = kx * kx + ky * ky + kz * kz
        allowed = self._twice_acceleration * math.sqrt(ex * ex + ey * ey + ez * ez)
        if asked > allowed:  # |P|² against (√(2a|e|))²
            scale = math.sqrt(allowed / asked)
            kx, ky, kz = scale * kx, scale * ky, scale * kz
        fx, fy, fz = kx + ki[0] * ix + dx, ky + ki[1] * iy + dy, kz + ki[2] * iz + dz
        return (ff * vx + fx, ff * vy + fy, ff * vz + fz)

    def integrate(self, error: Sequence[float], dt: float, saturated: bool) -> None:
        """Advance :math:`\\int e\\,dt` by ``error`` (m) over ``dt`` (s), with anti-windup.

        Args:
            error: this step's error, 3 floats, m.
            dt: the step, s.
            saturated: this step's command could not be delivered: integrate an axis only if that
                shrinks its integral.
        """
        ex, ey, ez = error[0], error[1], error[2]
        ix, iy, iz = self.integral
        bx, by, bz = self._integral_bound
        if saturated or ex * ex + ey * ey + ez * ez > self._band_squared:
            self.integral = (
                _advance(ix, ex * dt, bx, hold=True),
                _advance(iy, ey * dt, by, hold=True),
                _advance(iz, ez * dt, bz, hold=True),
            )
            return
        ix += ex * dt
        iy += ey * dt
        iz += ez * dt
        if ix * ix > bx * bx or iy * iy > by * by or iz * iz > bz * bz:
            ix, iy, iz = (min(bx, max(-bx, ix)), min(by, max(-by, iy)), min(bz, max(-bz, iz)))
        self.integral = (ix, iy, iz)


def _advance(old: float, increment: float, bound: float, hold: bool) -> float:
    """One axis of the integral: ``old + increment`` within ``±bound``; held, it may only
    shrink."""
    value = old + increment
    if hold and abs(value) > abs(old):
        return old
    if value > bound:
        return bound
    if value < -bound:
        return -bound
    return value
