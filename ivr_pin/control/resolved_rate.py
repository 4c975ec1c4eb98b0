r"""Resolved-rate step: a task velocity to joint velocities by damped least squares, within limits.

Damped least squares (Wampler; Nakamura and Hanafusa) solves

.. math::  \dot q = \arg\min_{\dot q}\; \lVert J\dot q - v\rVert^2 + \lambda^2 \lVert\dot q\rVert^2
           = J^\top (J J^\top + \lambda^2 I)^{-1} v
           = \sum_i \frac{\sigma_i}{\sigma_i^2 + \lambda^2}\, v_i^\top v \; u_i ,

with :math:`J = \sum_i \sigma_i u_i v_i^\top` the SVD of the ``(3, n)`` position Jacobian (m/rad)
and :math:`v` the task velocity (m/s). Undamped (:math:`\lambda = 0`) it is the pseudo-inverse
solution :math:`J^+ v`, whose gain :math:`1/\sigma_{min}` grows without bound at a singularity;
damped, no direction gains more than :math:`1/(2\lambda)` rad/m. The damping grows only near a
singularity (:class:`~ivr_pin.control.damping.Damping`'s law :math:`\lambda^2(\sigma_{min})`),
so away from singularities the step *is* the pseudo-inverse step, and at :math:`q = 0` (the arm
stretched straight up: joint 1 turns the end effector about its own position, and nothing moves
it along z, so :math:`\sigma_{min} = 0`) the step is finite, damped by :math:`\lambda_{max}`.

Limits, in this order (the approach of saturation in the null space, Flacco et al. 2012, without
its task scaling):

1. **Position limits.** For the step :math:`q + \dot q\,\Delta t` to stay in
   :math:`[q_{lo}, q_{hi}]`, joint *j* may move at :math:`[(q_{lo,j} - q_j)/\Delta t,\;
   (q_{hi,j} - q_j)/\Delta t]`. The joint that overshoots its interval most is fixed at the
   interval's end (it lands exactly on its limit), its contribution is taken off the task
   velocity, and the others are solved for again; repeated until none overshoots. A continuous
   joint (``JointLimits.continuous``: a range of a whole turn, no end stops) has no position
   bound: its command is wrapped into the range instead.
2. **Velocity limits.** If any :math:`|\dot q_j|` exceeds its URDF limit, the whole
   :math:`\dot q` is scaled down by one factor, so the joint direction, and with it the
   direction of :math:`J\dot q`, is kept. Scaling towards zero cannot leave the position
   intervals of step 1 (they contain zero while q is within its limits).

If the estimate q is itself beyond a limit, the position bound wins over the velocity bound:
the command is brought back onto the limit even if that takes more than one step's speed.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.damping import Damping
from ivr_pin.control.inputs import jacobian_array
from ivr_pin.control.limits import JointLimits
from ivr_pin.control.rate_kernels import resolved_rate
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, real_array

_TAU = 2.0 * math.pi


def damped_least_squares(
    jacobian: npt.ArrayLike, task_velocity: npt.ArrayLike, damping: Damping | None = None
) -> FloatArray:
    r""":math:`\dot q = \sum_i \sigma_i/(\sigma_i^2 + \lambda^2)\,(u_i^\top v)\,v_i`, by SVD.

    The reference form, for any ``(m, n)`` Jacobian; :class:`ResolvedRate` computes the same
    numbers in compiled closed forms (:mod:`ivr_pin.control.rate_kernels`).

    Args:
        jacobian: ``(m, n)``, m/rad.
        task_velocity: ``(m,)``, m/s.
        damping: the damping law; ``None`` takes :class:`Damping`'s defaults. Its
            :math:`\sigma_{min}` is the smallest of the ``min(m, n)`` singular values.

    Returns:
        ``(n,)`` joint velocities, rad/s.
    """
    law = Damping() if damping is None else damping
    j = _checked_array(jacobian, None, "jacobian")
    v = _checked_array(task_velocity, None, "task_velocity")
    if j.ndim != 2 or v.shape != (j.shape[0],):
        raise InputError(
            f"jacobian must be (m, n) and task_velocity (m,); got {j.shape} and {v.shape}"
        )
    u, sigma, vt = np.linalg.svd(j, full_matrices=False)
    lam2 = law.squared(float(sigma[-1])) if sigma.size else 0.0
    # σ/(σ² + λ²) as 1/(σ + λ²/σ): no overflow of σ² for a huge σ (the gain is then tiny);
    # λ = 0 only when every σ ≥ ε > 0, so σ = 0 means λ > 0 and a zero gain.
    gain = np.zeros_like(sigma)
    positive = sigma > 0
    with np.errstate(over="ignore"):  # λ²/σ overflowing to inf is a gain of 0, as it should be
        gain[positive] = 1.0 / (sigma[positive] + lam2 / sigma[positive])
    dq: FloatArray = vt.T @ (gain * (u.T @ v))
    return dq


@dataclass(frozen=True, eq=False)
class RateStep:
    """One resolved-rate step.

    Attributes:
        dq: joint velocities, ``(n,)`` rad/s, within every limit.
        q: the joint position command :math:`q + \\dot q\\,\\Delta t`, ``(n,)`` rad, within the
            position limits (a continuous joint wrapped into its range).
        scale: the uniform velocity scaling applied, in (0, 1]; 1 when no joint was too fast.
        fixed: for each joint, whether it was stopped at a position limit.
        damping: :math:`\\lambda`, m/rad (0 away from singularities).
        sigma_min: the smallest singular value of the (free joints') Jacobian, m/rad.
        saturated: the step misses the task velocity by more than 5 % (limits, scaling or
            damping): the PID should stop integrating into the error.
    """

    dq: FloatArray
    q: FloatArray
    scale: float
    fixed: tuple[bool, ...]
    damping: float
    sigma_min: float
    saturated: bool


class ResolvedRate:
    """Damped-least-squares resolved-rate steps within joint position and velocity limits.

    The maths and the order in which the limits are applied are in this module's docstring.

    Args:
        limits: the joints' limits (``JointLimits.from_arm(arm)`` for a URDF's).
        damping: the damping law; ``None`` takes :class:`Damping`'s defaults.
    """

    def __init__(self, limits: JointLimits, damping: Damping | None = None) -> None:
        self.limits = limits
        self.damping = Damping() if damping is None else damping
        self.nq = len(limits.lower)
        self._bounded = tuple(j for j in range(self.nq) if not limits.continuous[j])
        self._wrapped = tuple(j for j in range(self.nq) if limits.continuous[j])
        self._limits = np.array(
            [limits.lower, limits.upper, limits.velocity, [float(c) for c in limits.continuous]]
        )
        self._threshold = self.damping.threshold
        self._max_damping = self.damping.max_damping
        self.fixed = np.zeros(self.nq, dtype=bool)
        """Which joints the last step stopped at a position limit (a workspace of :meth:`solve`)."""

    def step(
        self, jacobian: npt.ArrayLike, task_velocity: npt.ArrayLike, q: npt.ArrayLike, dt: float
    ) -> RateStep:
        """The joint velocities realising ``task_velocity`` at ``q`` for a step of ``dt``.

        Args:
            jacobian: ``(3, n)`` position Jacobian at ``q``, m/rad.
            task_velocity: ``(3,)`` m/s.
            q: ``(n,)`` rad, the joints now.
            dt: the step, s (> 0).
        """
        j = jacobian_array(_checked_array(jacobian, (3, self.nq), "jacobian"), (3, self.nq))
        v = _checked_array(task_velocity, (3,), "task_velocity")
        qs = _checked_array(q, (self.nq,), "q")
        if isinstance(dt, bool) or not (
            isinstance(dt, int | float) and math.isfinite(dt) and dt > 0
        ):
            raise InputError(f"dt must be a finite time step > 0 s; got {dt!r}")
        out = np.empty(2 * self.nq)
        scale, lam, saturated = self.solve(j, (float(v[0]), float(v[1]), float(v[2])), qs, dt, out)
        if not np.isfinite(out).all():
            raise InputError(
                f"the step overflows: task_velocity {v!r} or the way back onto the limits from "
                f"q {qs!r} within dt {dt!r} s is too large to compute"
            )
        fixed = tuple(bool(x) for x in self.fixed)
        free = j[:, ~self.fixed]
        sigma = float(np.linalg.svd(free, compute_uv=False)[-1]) if free.size else 0.0
        return RateStep(
            dq=out[self.nq :],
            q=out[: self.nq],
            scale=scale,
            fixed=fixed,
            damping=lam,
            sigma_min=sigma,
            saturated=saturated,
        )

    def within_limits(self, q: Sequence[float]) -> list[float]:
        """``q`` (n floats, rad) clipped into the position limits, continuous joints wrapped."""
        limits = self.limits
        q = list(q)
        for j in self._bounded:
            q[j] = min(limits.upper[j], max(limits.lower[j], q[j]))
        for j in self._wrapped:
            centre = 0.5 * (limits.lower[j] + limits.upper[j])
            q[j] = centre + math.remainder(q[j] - centre, _TAU)
        return q

    def solve(
        self,
        jacobian: FloatArray,
        v: tuple[float, float, float],
        q: FloatArray,
        dt: float,
        out: FloatArray,
    ) -> tuple[float, float, bool]:
        """:meth:`step` unchecked, in compiled code (:mod:`ivr_pin.control.rate_kernels`): the
        controllers' own path, for inputs they have checked already.

        Args:
            jacobian: ``(3, n)`` float64 position Jacobian, m/rad (any strides).
            v: the task velocity, a tuple of 3 floats, m/s.
            q: ``(n,)`` float64, the joints now, rad.
            dt: the step, s (> 0).
            out: at least ``2n`` float64: receives the command in ``out[:n]`` (rad) and the joint
                velocities in ``out[n:2n]`` (rad/s).

        Returns:
            ``(scale, damping, saturated)`` as in :class:`RateStep`; which joints were stopped at
            a limit is left in :attr:`fixed` until the next step.
        """
        return resolved_rate(
            jacobian, v, q, dt, self._limits, self._threshold, self._max_damping, out, self.fixed
        )


def _checked_array(value: npt.ArrayLike, shape: tuple[int, ...] | None, name: str) -> FloatArray:
    """``value`` as a finite float64 array of ``shape`` (any shape for ``None``)."""
    try:
        array = real_array(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a float array of shape {shape}; got {value!r}") from None
    if shape is not None and array.shape != shape:
        raise InputError(f"{name} must have shape {shape}; got an array of shape {array.shape}")
    if not np.isfinite(array).all():
        raise InputError(f"{name} must be finite; got {array!r}")
    return array
