r"""The joint servos' reference: a command stream followed within velocity and acceleration limits.

A position servo given a raw step saturates its motor and overshoots; real drives put a
trajectory generator in front of it. :class:`JointReference` moves each joint's reference
towards a *target* that itself moves with a known velocity :math:`u` (the command interpolated
over the control period), as fast as the limits allow, per joint:

.. math::
    v_{des} = \operatorname{clip}\Bigl(u + \operatorname{sign}(e)\,
        \min\bigl(v_{stop}(|e|),\ |e| / \Delta t\bigr),\ \pm v_{max}\Bigr),
    \qquad v \leftarrow v + \operatorname{clip}(v_{des} - v, \pm a \Delta t),
    \qquad x \leftarrow x + v\,\Delta t,

with :math:`e` the distance to the target and
:math:`v_{stop}(d) = \sqrt{2 a d + (a \Delta t / 2)^2} - a \Delta t / 2` the largest speed from
which braking at :math:`a` in steps of :math:`\Delta t` stops within :math:`d` (the discrete form
of :math:`\sqrt{2 a d}`). On a still target a step is thus a trapezoid (or triangle) in velocity
that lands on it without overshoot; on a feasible moving target the reference rides on it.
"""

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray


class JointReference:
    """Per-joint reference position, velocity and acceleration within velocity and acceleration
    limits.

    Args:
        velocity_limit: per-joint speed limit, rad/s.
        acceleration_limit: per-joint acceleration limit, rad/s².
    """

    def __init__(self, velocity_limit: npt.ArrayLike, acceleration_limit: npt.ArrayLike) -> None:
        self.velocity_limit: FloatArray = np.array(velocity_limit, dtype=np.float64)
        self.acceleration_limit: FloatArray = np.array(acceleration_limit, dtype=np.float64)
        self.position: FloatArray = np.zeros_like(self.velocity_limit)
        self.velocity: FloatArray = np.zeros_like(self.velocity_limit)
        self.acceleration: FloatArray = np.zeros_like(self.velocity_limit)

    def reset(self, position: npt.ArrayLike) -> None:
        """Stand still at ``position`` (rad)."""
        self.position = np.array(position, dtype=np.float64)
        self.velocity = np.zeros_like(self.position)
        self.acceleration = np.zeros_like(self.position)

    def advance(self, target: FloatArray, target_velocity: FloatArray, dt: float) -> FloatArray:
        """Move the reference one step ``dt`` (s) towards ``target`` (rad), which moves at
        ``target_velocity`` (rad/s); return the new position."""
        error = target - self.position
        distance = np.abs(error)
        step = self.acceleration_limit * dt
        braking = np.sqrt(2 * self.acceleration_limit * distance + (step / 2) ** 2) - step / 2
        wanted = target_velocity + np.sign(error) * np.minimum(braking, distance / dt)
        wanted = np.clip(wanted, -self.velocity_limit, self.velocity_limit)
        change = np.clip(wanted - self.velocity, -step, step)
        self.velocity = self.velocity + change
        self.acceleration = change / dt
        self.position = self.position + self.velocity * dt
        return self.position
