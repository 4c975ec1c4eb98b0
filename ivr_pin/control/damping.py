r"""The damping law of damped least squares: λ² from the smallest singular value σ_min.

Damped least squares (:mod:`ivr_pin.control.resolved_rate`) adds :math:`\lambda^2\lVert\dot q
\rVert^2` to the task's least-squares cost. The damping grows only near a singularity
(Chiaverini's singular-value filter, also Maciejewski and Klein):

.. math::  \lambda^2 = \begin{cases} 0 & \sigma_{min} \ge \varepsilon \\
           \lambda_{max}^2 \bigl(1 - (\sigma_{min}/\varepsilon)^2\bigr) & \sigma_{min} < \varepsilon
           \end{cases}

with :math:`\sigma_{min}` the smallest singular value of the task Jacobian (m/rad). Away from
singularities the step is therefore the pseudo-inverse step; at one it is finite, damped by
:math:`\lambda_{max}`: no direction gains more than :math:`1/(2\lambda_{max})` rad per m of task
motion. Every controller of this package (resolved rate, the null-space projector, both QPs)
takes its primary's damping from this law; the compiled kernels call its compiled form,
:func:`ivr_pin.control.rate_kernels.damping_squared`.
"""

from dataclasses import dataclass

from ivr_pin.control.inputs import MAX_JACOBIAN_ENTRY
from ivr_pin.errors import InputError


@dataclass(frozen=True)
class Damping:
    r"""The damping law :math:`\lambda^2(\sigma_{min})` of damped least squares.

    Attributes:
        threshold: :math:`\varepsilon`, m/rad: below this smallest singular value the step is
            damped. The arm's links are metres long, its singular values metres per radian;
            1 m/rad leaves the original orbits undamped.
        max_damping: :math:`\lambda_{max}`, m/rad, the damping at an exact singularity: no
            direction gains more than :math:`1/(2\lambda_{max})` rad per m of task motion.
    """

    threshold: float = 1.0
    max_damping: float = 0.5

    def __post_init__(self) -> None:
        for name in ("threshold", "max_damping"):
            value = getattr(self, name)
            # the law squares both: beyond 1e150 m/rad that overflows, below 1e-150 it
            # underflows to no damping at all (and singular steps come out NaN)
            if isinstance(value, bool) or not (
                isinstance(value, int | float)
                and 1 / MAX_JACOBIAN_ENTRY <= value <= MAX_JACOBIAN_ENTRY
            ):
                raise InputError(
                    f"Damping.{name} must be a number in [{1 / MAX_JACOBIAN_ENTRY:g}, "
                    f"{MAX_JACOBIAN_ENTRY:g}] (m/rad); got {value!r}"
                )

    def squared(self, sigma_min: float) -> float:
        r""":math:`\lambda^2` (m²/rad²) for the smallest singular value ``sigma_min`` (m/rad)."""
        if sigma_min >= self.threshold:
            return 0.0
        ratio = sigma_min / self.threshold
        return self.max_damping * self.max_damping * (1.0 - ratio * ratio)
