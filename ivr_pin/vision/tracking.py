r"""Targets over time: a constant-velocity Kalman filter per target.

State :math:`x = [p, v]` (base frame, m and m/s), driven by white acceleration noise of spectral
density :math:`q` (m²/s³) and observed through :math:`z = p + w`, :math:`w \sim N(0, \sigma^2 I)`:

.. math::
    F = \begin{bmatrix} I & \Delta t\, I \\ 0 & I \end{bmatrix}, \qquad
    Q = q \begin{bmatrix} \Delta t^3/3\, I & \Delta t^2/2\, I \\ \Delta t^2/2\, I & \Delta t\, I
        \end{bmatrix}, \qquad H = [I \;\; 0].

A frame without a measurement (the target hidden in a view) coasts on the prediction and is
flagged; the first measurement initialises the position with an unknown velocity.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray


@dataclass(frozen=True, eq=False)
class TrackedTarget:
    """A target's filtered state at time ``t``.

    Attributes:
        t: time of the estimate, s.
        position: (3,) m, base frame; NaN before the first measurement.
        velocity: (3,) m/s.
        coasting: True when this frame had no measurement (the position is a prediction).
        seconds_since_seen: time since the last measurement, s (inf before the first).
    """

    t: float
    position: FloatArray
    velocity: FloatArray
    coasting: bool
    seconds_since_seen: float


class ConstantVelocityFilter:
    """Kalman filter of one target's position and velocity.

    Args:
        acceleration_noise: spectral density q of the white acceleration, m²/s³. The default
            suits the original orbits (accelerations about 0.1 m/s²): smaller values smooth
            more but lag manoeuvres, larger ones follow them with noisier velocities.
        measurement_noise: standard deviation σ of a triangulated position, m.
        initial_velocity_std: standard deviation of the unknown velocity at the first fix, m/s.
    """

    def __init__(
        self,
        acceleration_noise: float = 0.02,
        measurement_noise: float = 0.02,
        initial_velocity_std: float = 2.0,
    ) -> None:
        for name, value in (
            ("acceleration_noise", acceleration_noise),
            ("measurement_noise", measurement_noise),
            ("initial_velocity_std", initial_velocity_std),
        ):
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite number > 0; got {value}")
        self.acceleration_noise = acceleration_noise
        self.measurement_noise = measurement_noise
        self.initial_velocity_std = initial_velocity_std
        self.reset()

    def reset(self) -> None:
        """Forget the target: the next measurement starts the track again."""
        self._state = np.full(6, np.nan)
        self._covariance = np.eye(6)
        self._t: float | None = None
        self._last_seen = -math.inf

    @property
    def t(self) -> float | None:
        """Time of the last update, s; None before the first measurement."""
        return self._t

    @property
    def initialised(self) -> bool:
        """Whether the filter has had a measurement since the last reset."""
        return self._t is not None

    def predict(self, t: float) -> FloatArray:
        """The predicted position at ``t`` (s), without changing the filter; NaN if never seen."""
        if self._t is None:
            return np.full(3, np.nan)
        position: FloatArray = self._state[:3] + (t - self._t) * self._state[3:]
        return position

    def update(self, t: float, measurement: npt.ArrayLike | None) -> TrackedTarget:
        """Advance to time ``t`` (s) and fuse ``measurement`` ((3,) m), or coast if it is None.

        Raises:
            InputError: ``t`` goes backwards, or the measurement is not 3 finite numbers.
        """
        z = None if measurement is None else _position(measurement)
        if self._t is not None and t < self._t:
            raise InputError(f"t must not go backwards: {t} s after {self._t} s")
        if self._t is None:
            if z is None:
                return self._estimate(t, coasting=True)
            self._state = np.concatenate([z, np.zeros(3)])
            self._covariance = np.diag(
                [self.measurement_noise**2] * 3 + [self.initial_velocity_std**2] * 3
            )
            self._t = self._last_seen = t
            return self._estimate(t, coasting=False)
        self._propagate(t - self._t)
        self._t = t
        if z is not None:
            self._correct(z)
            self._last_seen = t
        return self._estimate(t, coasting=z is None)

    def _propagate(self, dt: float) -> None:
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.acceleration_noise
        Q = np.zeros((6, 6))
        Q[:3, :3] = q * dt**3 / 3 * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = q * dt**2 / 2 * np.eye(3)
        Q[3:, 3:] = q * dt * np.eye(3)
        self._state = F @ self._state
        self._covariance = F @ self._covariance @ F.T + Q

    def _correct(self, z: FloatArray) -> None:
        P = self._covariance
        S = P[:3, :3] + self.measurement_noise**2 * np.eye(3)
        gain = np.linalg.solve(S, P[:3, :]).T  # P Hᵀ S⁻¹, S symmetric
        self._state = self._state + gain @ (z - self._state[:3])
        # Joseph form keeps P symmetric positive definite over long runs
        I_KH = np.eye(6)
        I_KH[:, :3] -= gain
        R = self.measurement_noise**2 * np.eye(3)
        self._covariance = I_KH @ P @ I_KH.T + gain @ R @ gain.T

    def _estimate(self, t: float, coasting: bool) -> TrackedTarget:
        return TrackedTarget(
            t=t,
            position=self.predict(t) if coasting else self._state[:3].copy(),
            velocity=self._state[3:].copy(),
            coasting=coasting,
            seconds_since_seen=t - self._last_seen,
        )


def _position(measurement: npt.ArrayLike) -> FloatArray:
    try:
        z = np.asarray(measurement, dtype=np.float64)
    except (TypeError, ValueError):
        z = np.full(0, np.nan)
    if z.shape != (3,) or not np.all(np.isfinite(z)):
        raise InputError(f"measurement must be 3 finite numbers (m); got {measurement!r}")
    return z
