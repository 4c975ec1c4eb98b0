"""The ambient-light sweep of the original world: a disturbance for colour thresholds."""

from dataclasses import dataclass


@dataclass(frozen=True)
class AmbientSweep:
    """Ambient light going up and down between ``low`` and ``high`` as a triangle wave in time.

    The original world stepped the ambient light by 0.001 per rendered frame at 30 Hz, i.e.
    0.03 per second; here it is a function of simulation time, so a still at time t and a run
    that reaches t see the same light. It starts at ``low``, rising.

    Attributes:
        low: darkest ambient level (0..1).
        high: brightest ambient level (0..1).
        rate: change per second.
    """

    low: float = 0.1
    high: float = 0.7
    rate: float = 0.03

    @property
    def period(self) -> float:
        """Seconds for one rise and fall."""
        return 2 * (self.high - self.low) / self.rate

    def __call__(self, t: float) -> float:
        """The ambient level at time ``t`` (s)."""
        phase = (t % self.period) * self.rate
        span = self.high - self.low
        return self.low + (phase if phase <= span else 2 * span - phase)
