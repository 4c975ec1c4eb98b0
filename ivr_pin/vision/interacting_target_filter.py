r"""A target filter of two motion models at once: the interacting multiple model (IMM).

A single Kalman filter trades lag for noise through its process noise: tuned on the slow
orbits, the sphere's constant-jerk filter (:data:`~ivr_pin.vision.target_filter.JERK_PROCESS_NOISE`)
follows a 1.5 m/s circle, but a target that swings at 3 m/s with 10 m/s² of acceleration, or
turns a square's corner, leaves it 3 cm behind while the fixes are within 4 mm; tuned for
those, it is noisy on every slow orbit. The IMM (Blom and Bar-Shalom, 1988) runs two filters of
the same kind, a smooth and an agile one, and weighs them by how well each predicted the fixes.

Each frame, with :math:`\mu_i` the models' probabilities and :math:`\Pi` the chance of a switch
between frames, :math:`\Pi_{ij} = 1 - e^{-\Delta t/\tau}` for :math:`i \ne j`
(:data:`MODEL_SOJOURN_S` = τ, the mean time a target keeps to one kind of motion):

1. **Mixing.** :math:`c_j = \sum_i \Pi_{ij} \mu_i`, :math:`\mu_{i|j} = \Pi_{ij} \mu_i / c_j`;
   model j starts the frame from :math:`x_j^0 = \sum_i \mu_{i|j} x_i`,
   :math:`P_j^0 = \sum_i \mu_{i|j} (P_i + (x_i - x_j^0)(x_i - x_j^0)^T)`.
2. **Each model's update** (:meth:`TargetFilter.update`, its gate, manoeuvres and coasting
   included).
3. **Probabilities.** Where every model took the frame's two-view fix, with
   :math:`\Lambda_j = N(\nu_j; 0, S_j)` its likelihood
   (:attr:`TargetFilter.fix_log_likelihood`): :math:`\mu_j \propto \Lambda_j c_j`. Otherwise
   (no fix, a view, a gated fix) :math:`\mu_j = c_j`.
4. **The estimate:** :math:`\hat x = \sum_j \mu_j x_j`, its covariance
   :math:`\sum_j \mu_j (P_j + (x_j - \hat x)(x_j - \hat x)^T)`.

Replayed on the closed loop's own fixes (20 s runs; docs/design.md, "Fast targets"), the
constant-jerk models at 70 and 3000 m²/s⁷ with τ = 10 s left the slow orbits and the two fast
scenarios as the smooth filter alone had them (within 0.1 mm), and took a 3 m/s Lissajous target
from 31 to 5.5 mm RMS and a square at 1.5 m/s from 31 to 15 mm.
"""

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.target_filter import FilteredTarget, TargetFilter, TargetView

AGILE_JERK_PROCESS_NOISE = 3000.0
"""m²/s⁷: the agile constant-jerk model's white-snap density (the smooth one's is
:data:`~ivr_pin.vision.target_filter.JERK_PROCESS_NOISE`)."""
MODEL_SOJOURN_S = 10.0
"""s: τ, the mean time the target is taken to keep to one model (see the module)."""
MIN_PROBABILITY = 1e-9
"""The least probability a model is given: one ruled out for a long run can come back."""


class InteractingTargetFilter:
    """Two (or more) :class:`TargetFilter` of one motion model, mixed by the IMM (see the
    module); the same calls as one :class:`TargetFilter` (update, predict, predict_motion,
    reset, t, initialised).

    Args:
        models: the filters, smoothest first (the estimate's flags, coasting and views, are
            the most probable one's); at least two, of the same motion model, fresh or reset.
        sojourn_s: τ, s (> 0).

    Raises:
        InputError: fewer than two filters, filters of different motion models, or a
            ``sojourn_s`` that is not a finite number > 0.
    """

    def __init__(self, models: Sequence[TargetFilter], sojourn_s: float = MODEL_SOJOURN_S):
        filters = list(models)
        if len(filters) < 2 or not all(isinstance(f, TargetFilter) for f in filters):
            raise InputError(f"an IMM needs two TargetFilters or more; got {models!r}")
        if len({f.motion for f in filters}) != 1:
            raise InputError(
                f"the models must share a motion model; got {[f.motion for f in filters]}"
            )
        if not (isinstance(sojourn_s, int | float) and math.isfinite(sojourn_s) and sojourn_s > 0):
            raise InputError(f"sojourn_s must be a finite number > 0 s; got {sojourn_s!r}")
        self.models = filters
        self.sojourn_s = float(sojourn_s)
        self.reset()

    def reset(self) -> None:
        """Forget the target: every model, and the models' probabilities back to equal."""
        for model in self.models:
            model.reset()
        self._mu = np.full(len(self.models), 1.0 / len(self.models))

    @property
    def probabilities(self) -> FloatArray:
        """(n,) each model's probability after the last update, smoothest first; a copy."""
        return self._mu.copy()

    @property
    def t(self) -> float | None:
        """Time of the last update, s; None before the first measurement."""
        return self.models[0].t

    @property
    def initialised(self) -> bool:
        """Whether the filter has had a measurement since the last reset."""
        return self.models[0].initialised

    @property
    def motion(self) -> str:
        """The models' motion model."""
        return self.models[0].motion

    def predict(self, t: float) -> FloatArray:
        """The predicted position at ``t`` (s), m; NaN if never seen."""
        return _mixture(self._mu, [model.predict(t) for model in self.models])

    def predict_motion(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The predicted position (m), velocity (m/s) and acceleration (m/s²) at ``t`` (s),
        ``(3,)`` each, the models' weighted by their probabilities; NaN if never seen."""
        parts = [model.predict_motion(t) for model in self.models]
        position, velocity, acceleration = (
            _mixture(self._mu, [part[k] for part in parts]) for k in range(3)
        )
        return position, velocity, acceleration

    def update(
        self,
        t: float,
        measurement: npt.ArrayLike | None = None,
        views: Sequence[TargetView] = (),
    ) -> FilteredTarget:
        """Advance to ``t`` (s) and fuse this frame's measurement: :meth:`TargetFilter.update`
        of every model, mixed and weighed (see the module).

        Raises:
            InputError: as :meth:`TargetFilter.update`.
        """
        models, mu = self.models, self._mu
        previous = models[0].t
        if previous is not None and all(m.initialised for m in models) and t > previous:
            switch = 1.0 - math.exp(-(t - previous) / self.sojourn_s)
            n = len(models)
            transition = np.full((n, n), switch / (n - 1))
            np.fill_diagonal(transition, 1.0 - switch)
            predicted = transition.T @ mu  # c_j
            mixing = transition * mu[:, None] / predicted[None, :]  # μ_{i|j}
            states = [m.state for m in models]
            for j, model in enumerate(models):
                model.set_state(*_moments(mixing[:, j], states))
        else:
            predicted = mu
        estimates = [model.update(t, measurement, views) for model in models]
        likelihoods = [model.fix_log_likelihood for model in models]
        if all(value is not None for value in likelihoods):
            logs = np.array(likelihoods, dtype=np.float64)
            weights = predicted * np.exp(logs - logs.max())
        else:
            weights = predicted.copy()
        weights = np.maximum(weights / weights.sum(), MIN_PROBABILITY)
        self._mu = weights / weights.sum()
        return self._combined(estimates)

    def _combined(self, estimates: list[FilteredTarget]) -> FilteredTarget:
        mu = self._mu
        likeliest = estimates[int(np.argmax(mu))]
        if not self.initialised:
            return likeliest
        position, covariance = _moments(
            mu, [(e.position, e.position_covariance) for e in estimates]
        )
        return FilteredTarget(
            t=likeliest.t,
            position=position,
            velocity=_mixture(mu, [e.velocity for e in estimates]),
            coasting=likeliest.coasting,
            seconds_since_seen=likeliest.seconds_since_seen,
            views=likeliest.views,
            gated=likeliest.gated,
            position_covariance=covariance,
            acceleration=_mixture(mu, [e.acceleration for e in estimates]),
        )


def _mixture(weights: FloatArray, values: Sequence[FloatArray]) -> FloatArray:
    """Σ_i w_i v_i of same-shaped arrays."""
    total: FloatArray = sum(
        (w * v for w, v in zip(weights, values, strict=True)), np.zeros_like(values[0])
    )
    return total


def _moments(
    weights: FloatArray, states: Sequence[tuple[FloatArray, FloatArray]]
) -> tuple[FloatArray, FloatArray]:
    """The mean and covariance of a mixture of Gaussians (x_i, P_i) weighted w_i:
    x = Σ w_i x_i, P = Σ w_i (P_i + (x_i − x)(x_i − x)ᵀ)."""
    mean = _mixture(weights, [x for x, _ in states])
    spread = [p + np.outer(x - mean, x - mean) for x, p in states]
    return mean, _mixture(weights, spread)
