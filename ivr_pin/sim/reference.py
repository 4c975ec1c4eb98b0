r"""The joint servos' reference: commands followed within the velocity and acceleration limits.

A position servo given a raw step saturates its motor and overshoots; real drives put a
trajectory generator in front of it. :class:`JointReference` moves each joint's reference
towards its commanded position as fast as the limits allow, per joint and independently:

.. math::
    v_{des} = \operatorname{sign}(e)\,\min\bigl(v_{max},\ v_{stop}(|e|),\ |e| / \Delta t\bigr),
    \qquad v \leftarrow v + \operatorname{clip}(v_{des} - v, \pm a \Delta t),
    \qquad x \leftarrow x + v\,\Delta t,

with :math:`e` the distance left to the command and
:math:`v_{stop}(d) = \sqrt{2 a d + (a \Delta t / 2)^2} - a \Delta t / 2` the largest speed from
which braking at :math:`a` in steps of :math:`\Delta t` stops within :math:`d` (the discrete form
of :math:`\sqrt{2 a d}`). A step command is thus a trapezoid (or triangle) in velocity that
lands on the command without overshoot.
"""

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray


class JointReference:
    """Per-joint reference position and velocity under velocity and acceleration limits.

    Args:
        velocity_limit: per-joint speed limit, rad/s.
        acceleration_limit: per-joint acceleration limit, rad/s².
    """

    def __init__(self, velocity_limit: npt.ArrayLike, acceleration_limit: npt.ArrayLike) -> None:
        self.velocity_limit: FloatArray = np.array(velocity_limit, dtype=np.float64)
        self.acceleration_limit: FloatArray = np.array(acceleration_limit, dtype=np.float64)
        self.position: FloatArray = np.zeros_like(self.velocity_limit)
        self.velocity: FloatArray = np.zeros_like(self.velocity_limit)

    def reset(self, position: npt.ArrayLike) -> None:
        """Stand still at ``position`` (rad)."""
        self.position = np.array(position, dtype=np.float64)
        self.velocity = np.zeros_like(self.position)

    def advance(self, command: FloatArray, dt: float) -> FloatArray:
        """Move the reference one time step ``dt`` (s) towards ``command``; return the position."""
        error = command - self.position
        distance = np.abs(error)
        step = self.acceleration_limit * dt
        braking = np.sqrt(2 * self.acceleration_limit * distance + (step / 2) ** 2) - step / 2
        speed = np.minimum(np.minimum(self.velocity_limit, braking), distance / dt)
        self.velocity = self.velocity + np.clip(np.sign(error) * speed - self.velocity, -step, step)
        self.position = self.position + self.velocity * dt
        return self.position
