r"""Kalman filters of joint angles and their rates, for joints the images sometimes cannot see.

Each angle q has its own filter (they are independent) under Singer's motion model: the rate
decays towards zero with correlation time τ and is driven by white acceleration noise of
spectral density σₐ² (rad²/s³),

.. math::  \dot q = \omega, \qquad \dot\omega = -\omega / \tau + w(t), \quad
    E[w(t) w(s)] = \sigma_a^2\, \delta(t - s),

so over a frame interval Δt, with :math:`a = e^{-\Delta t/\tau}`,

.. math::  \begin{bmatrix} q \\ \omega \end{bmatrix}_{k+1} =
    \begin{bmatrix} 1 & \tau (1 - a) \\ 0 & a \end{bmatrix}
    \begin{bmatrix} q \\ \omega \end{bmatrix}_k + \text{noise}, \qquad
    Q \approx \sigma_a^2 \begin{bmatrix} \Delta t^3/3 & \Delta t^2/2 \\ \Delta t^2/2 & \Delta t
    \end{bmatrix}.

Where an angle is seen, its filter follows the measurements; where it is not (an infinite
measurement variance), it coasts on its decaying rate: it travels at most :math:`\omega\,\tau`
further, instead of running on forever as a constant-velocity model would, or stopping dead as
holding the last value would. (Angles are plain numbers: a joint with end stops never wraps.)
"""

import math

import numpy as np

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray


class DampedRateFilter:
    r"""Independent Kalman filters of n angles q (rad) and their rates ω (rad/s), Singer's model.

    Args:
        acceleration_noise: σₐ, rad/s^(3/2): how fast a rate may change unseen.
        rate_time_constant: τ, s: how long an unseen rate persists.
        initial_angle_std: each angle's standard deviation after :meth:`reset`, rad.
        initial_rate_std: each rate's standard deviation after :meth:`reset`, rad/s.

    Raises:
        InputError: a setting that is not a finite number > 0.
    """

    def __init__(
        self,
        acceleration_noise: float = 0.3,
        rate_time_constant: float = 2.0,
        initial_angle_std: float = 1.0,
        initial_rate_std: float = 1.0,
    ) -> None:
        for label, value in (
            ("acceleration_noise", acceleration_noise),
            ("rate_time_constant", rate_time_constant),
            ("initial_angle_std", initial_angle_std),
            ("initial_rate_std", initial_rate_std),
        ):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"{label} must be a finite number > 0; got {value!r}")
        self.acceleration_noise = float(acceleration_noise)
        self.rate_time_constant = float(rate_time_constant)
        self.initial_angle_std = float(initial_angle_std)
        self.initial_rate_std = float(initial_rate_std)
        self.angle: FloatArray = np.zeros(0)
        self.rate: FloatArray = np.zeros(0)
        # each filter's 2 × 2 covariance as its three distinct entries, (n,) each
        self.angle_variance: FloatArray = np.zeros(0)
        self.covariance_angle_rate: FloatArray = np.zeros(0)
        self.rate_variance: FloatArray = np.zeros(0)

    def reset(
        self,
        angles: FloatArray,
        angle_std: float | None = None,
    ) -> None:
        """Start again at ``angles`` (n,) rad, at rest, with the initial uncertainties.

        Args:
            angles: where each angle starts, rad.
            angle_std: the angles' standard deviation, rad, when not the initial one (a
                guess that is hardly a belief).
        """
        size = len(angles)
        self.angle = np.array(angles, dtype=np.float64)
        self.rate = np.zeros(size)
        std = self.initial_angle_std if angle_std is None else angle_std
        self.angle_variance = np.full(size, std**2)
        self.covariance_angle_rate = np.zeros(size)
        self.rate_variance = np.full(size, self.initial_rate_std**2)

    def predict(
        self,
        dt: float,
        towards: FloatArray | None = None,
        towards_std: FloatArray | None = None,
    ) -> FloatArray:
        """Move every belief ``dt`` seconds on and return the predicted angles (n,), rad.

        Args:
            dt: s. A ``dt`` ≤ 0 (a repeated or out-of-order frame) leaves the beliefs as they
                are.
            towards: (n,) rad, where the angles are known to be by then (a servo's command,
                reached within the interval): the predicted angles are these, and the rates the
                ones that take the angles there, instead of the model's. The uncertainties
                grow as the model says, unless ``towards_std`` bounds them.
            towards_std: (n,) rad, with ``towards``: how far from it each angle can be (the
                servo's tracking error). Each angle's predicted variance is then at most its
                square, whatever the model says: a servo that reaches its command puts the
                joint there however unsure the last estimate was, so an angle the images have
                not seen for a while is still known to that error (its covariance with the
                rate is scaled with it, which keeps each 2 × 2 covariance positive definite).
        """
        if not dt > 0:
            return self.angle.copy()
        if towards is not None:
            self.rate = (np.asarray(towards, dtype=np.float64) - self.angle) / dt
        tau = self.rate_time_constant
        decay = math.exp(-dt / tau)
        reach = tau * (1.0 - decay)  # the angle's change per unit of rate over dt
        density = self.acceleration_noise**2
        pqq, pqv, pvv = self.angle_variance, self.covariance_angle_rate, self.rate_variance
        # F P Fᵀ + Q with F = [[1, reach], [0, decay]]
        self.angle_variance = pqq + 2 * reach * pqv + reach**2 * pvv + density * dt**3 / 3
        self.covariance_angle_rate = decay * (pqv + reach * pvv) + density * dt**2 / 2
        self.rate_variance = decay**2 * pvv + density * dt
        if towards is not None and towards_std is not None:
            bound = np.square(np.asarray(towards_std, dtype=np.float64))
            capped = np.minimum(self.angle_variance, bound)
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(self.angle_variance > 0, np.sqrt(capped / self.angle_variance), 1)
            self.covariance_angle_rate = self.covariance_angle_rate * scale
            self.angle_variance = capped
        if towards is None:
            self.angle = self.angle + reach * self.rate
            self.rate = self.rate * decay
        else:
            self.angle = np.array(towards, dtype=np.float64)
        return self.angle.copy()

    def correct(self, measured: FloatArray, variance: FloatArray) -> None:
        """Fold in one measurement of each angle (n,) rad with variances (n,) rad².

        An infinite variance leaves that filter alone.
        """
        self._apply(np.asarray(measured, dtype=np.float64) - self.angle, variance)

    def correct_to(self, posterior: FloatArray, variance: FloatArray) -> None:
        r"""Take on ``posterior`` (n,) rad: estimates that already combined the predictions with
        measurements of the given variances (n,) rad², e.g. a fit with the predictions as a
        prior.

        Such a fit moved each angle by :math:`\Delta = P/(P + R)\,(z - \hat q)` for the
        measurement z it saw, so the innovation was :math:`\Delta\,(P + R)/P`; rates and
        covariances are corrected with it as by :meth:`correct`, and the angles become
        ``posterior`` (also where the variance is infinite).
        """
        posterior = np.asarray(posterior, dtype=np.float64)
        change = posterior - self.angle
        prior = self.angle_variance
        with np.errstate(invalid="ignore"):  # inf/inf where nothing was seen: not applied
            innovation = change * (prior + variance) / prior
        self._apply(innovation, variance)
        self.angle = posterior.copy()

    def _apply(self, innovation: FloatArray, variance: FloatArray) -> None:
        seen = np.isfinite(variance)
        if not seen.any():
            return
        pqq, pqv, pvv = self.angle_variance, self.covariance_angle_rate, self.rate_variance
        total = pqq + np.where(seen, variance, 1.0)
        gain_angle = np.where(seen, pqq / total, 0.0)
        gain_rate = np.where(seen, pqv / total, 0.0)
        innovation = np.where(seen, innovation, 0.0)
        self.angle = self.angle + gain_angle * innovation
        self.rate = self.rate + gain_rate * innovation
        # P − K H P with H = [1, 0]
        self.angle_variance = pqq - gain_angle * pqq
        self.covariance_angle_rate = pqv - gain_angle * pqv
        self.rate_variance = pvv - gain_rate * pqv
