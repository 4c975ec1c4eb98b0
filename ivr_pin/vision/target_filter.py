r"""The targets' Kalman filter: each target's position and velocity under constant velocity.

State :math:`x = [p, v]` (base frame, m and m/s), driven by white acceleration noise of spectral
density :math:`q` (m²/s³) and observed through :math:`z = p + w`, :math:`w \sim N(0, \sigma^2 I)`:

.. math::
    F = \begin{bmatrix} I & \Delta t\, I \\ 0 & I \end{bmatrix}, \qquad
    Q = q \begin{bmatrix} \Delta t^3/3\, I & \Delta t^2/2\, I \\ \Delta t^2/2\, I & \Delta t\, I
        \end{bmatrix}, \qquad H = [I \;\; 0].

A frame without a measurement (the target hidden in a view) coasts on the prediction and is
flagged; the first measurement initialises the position with an unknown velocity. A frame in
which one camera alone sees the target gives its ray, :math:`o + s\,d`: the filter is then
corrected with the point of that ray nearest the prediction, a pseudo-measurement whose
innovation is the prediction's offset across the ray (what one view shows) and nothing along
it (what it cannot), with :data:`RAY_NOISE_FACTOR` times the noise; the frame still counts as
coasting (the position along the ray is a prediction). With the filter's isotropic covariance
the update shrinks the variance along the ray too, which makes it a little overconfident there
for the frames the ray lasts; the next two-view fix corrects that.

F, Q, H, the measurement noise and the first fix's covariance are all Kronecker products of a
2 × 2 (or 1 × 2) matrix with :math:`I_3`, so the 6 × 6 covariance stays :math:`P_2 \otimes I_3`:
the filter is three identical filters of (position, velocity), one per axis, sharing one 2 × 2
covariance. It is run that way, in Python floats (three numbers for the covariance): the same
numbers as the 6 × 6 matrices.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

RAY_NOISE_FACTOR = 2.0
"""A one-view ray's pseudo-measurement has this many times a triangulated position's noise
(one view's pixel error, at the target's depth, against two views')."""


@dataclass(frozen=True, eq=False)
class FilteredTarget:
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
        """Forget the target: the next measurement starts the filter again."""
        self._position = [math.nan] * 3
        self._velocity = [math.nan] * 3
        # the per-axis covariance of (position, velocity): [[p00, p01], [p01, p11]]
        self._p00, self._p01, self._p11 = 1.0, 0.0, 1.0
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

    @property
    def covariance(self) -> FloatArray:
        r"""(6, 6) covariance of [p, v] (m², m²/s, m²/s²): :math:`P_2 \otimes I_3`."""
        per_axis = np.array([[self._p00, self._p01], [self._p01, self._p11]])
        covariance: FloatArray = np.kron(per_axis, np.eye(3))
        return covariance

    def predict(self, t: float) -> FloatArray:
        """The predicted position at ``t`` (s), without changing the filter; NaN if never seen."""
        if self._t is None:
            return np.full(3, np.nan)
        dt = t - self._t
        return np.array([p + dt * v for p, v in zip(self._position, self._velocity, strict=True)])

    def update(
        self,
        t: float,
        measurement: npt.ArrayLike | None,
        ray: tuple[FloatArray, FloatArray] | None = None,
    ) -> FilteredTarget:
        """Advance to time ``t`` (s) and fuse ``measurement`` ((3,) m), or coast if it is None.

        Args:
            t: s.
            measurement: the triangulated position, (3,) m; None if there is none.
            ray: without a measurement, one camera's ray through the target: (origin (3,) m,
                unit direction (3,)); see the module docstring. Ignored before the first fix.

        Raises:
            InputError: ``t`` goes backwards, or the measurement is not 3 finite numbers.
        """
        z = None if measurement is None else _position(measurement)
        if self._t is not None and t < self._t:
            raise InputError(f"t must not go backwards: {t} s after {self._t} s")
        if self._t is None:
            if z is None:
                return self._estimate(t, coasting=True)
            self._position = z.tolist()
            self._velocity = [0.0] * 3
            self._p00, self._p01 = self.measurement_noise**2, 0.0
            self._p11 = self.initial_velocity_std**2
            self._t = self._last_seen = t
            return self._estimate(t, coasting=False)
        self._propagate(t - self._t)
        self._t = t
        if z is not None:
            self._correct(z.tolist(), self.measurement_noise)
            self._last_seen = t
        elif ray is not None:
            origin, direction = ray
            along = sum(
                (p - o) * d for p, o, d in zip(self._position, origin, direction, strict=True)
            )
            nearest = [o + along * d for o, d in zip(origin, direction, strict=True)]
            self._correct(nearest, RAY_NOISE_FACTOR * self.measurement_noise)
        return self._estimate(t, coasting=z is None)

    def _propagate(self, dt: float) -> None:
        """x ← F x, P ← F P Fᵀ + Q, per axis with F = [[1, dt], [0, 1]]."""
        q = self.acceleration_noise
        self._position = [p + dt * v for p, v in zip(self._position, self._velocity, strict=True)]
        p00, p01, p11 = self._p00, self._p01, self._p11
        self._p00 = p00 + 2 * dt * p01 + dt * dt * p11 + q * dt**3 / 3
        self._p01 = p01 + dt * p11 + q * dt**2 / 2
        self._p11 = p11 + q * dt

    def _correct(self, z: list[float], noise: float) -> None:
        """The Kalman update with H = [1, 0] per axis and noise ``noise`` (m); Joseph form for
        the covariance."""
        r = noise**2
        p00, p01, p11 = self._p00, self._p01, self._p11
        innovation = p00 + r
        k1, k2 = p00 / innovation, p01 / innovation  # the gain P Hᵀ S⁻¹
        residuals = [m - p for m, p in zip(z, self._position, strict=True)]
        self._position = [p + k1 * e for p, e in zip(self._position, residuals, strict=True)]
        self._velocity = [v + k2 * e for v, e in zip(self._velocity, residuals, strict=True)]
        # Joseph form (I − K H) P (I − K H)ᵀ + K R Kᵀ keeps P positive definite over long runs
        a00, a01 = (1 - k1) * p00, (1 - k1) * p01
        a10, a11 = p01 - k2 * p00, p11 - k2 * p01
        self._p00 = a00 * (1 - k1) + r * k1 * k1
        self._p01 = a01 - a00 * k2 + r * k1 * k2
        self._p11 = a11 - a10 * k2 + r * k2 * k2

    def _estimate(self, t: float, coasting: bool) -> FilteredTarget:
        return FilteredTarget(
            t=t,
            position=self.predict(t) if coasting else np.array(self._position),
            velocity=np.array(self._velocity),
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
