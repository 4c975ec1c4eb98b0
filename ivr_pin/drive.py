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

The World's servos follow such a reference (:class:`~ivr_pin.sim.World`), and the reference is a
function of the commands alone: :class:`DriveReplica` replays it from the commands sent, with the
drive's :class:`DriveProfile`, so the controller's side knows where the drive has taken the
joints without asking the simulator (the joint estimate's prediction,
:class:`~ivr_pin.vision.joint_state.JointStateEstimator`).
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.drive_kernels import advance, advance_along
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector


@dataclass(frozen=True, eq=False)
class DriveProfile:
    """A drive's trajectory generator: its limits and the rate it runs at.

    Attributes:
        velocity_limit: (n,) rad/s, the references' speed limit per joint.
        acceleration_limit: (n,) rad/s², the references' acceleration limit per joint.
        timestep: s, the interval the reference is advanced by (the physics step).
        lower, upper: (n,) rad, the joints' position limits, which the reference brakes for.

    Raises:
        InputError: limits that are not finite (speeds and accelerations > 0, lower ≤ upper)
            or of different shapes, or a timestep that is not a finite number > 0.
    """

    velocity_limit: FloatArray
    acceleration_limit: FloatArray
    timestep: float
    lower: FloatArray
    upper: FloatArray

    def __post_init__(self) -> None:
        for name in ("velocity_limit", "acceleration_limit"):
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.ndim != 1 or not (np.isfinite(value).all() and (value > 0).all()):
                raise InputError(f"{name} must be a 1-D array of finite numbers > 0; got {value}")
            object.__setattr__(self, name, value)
        for name in ("lower", "upper"):
            value = np.array(getattr(self, name), dtype=np.float64)
            if not np.isfinite(value).all():
                raise InputError(f"{name} must be finite; got {value}")
            object.__setattr__(self, name, value)
        arrays = (self.velocity_limit, self.acceleration_limit, self.lower, self.upper)
        if len({a.shape for a in arrays}) != 1:
            raise InputError(
                "velocity_limit, acceleration_limit, lower and upper must have one entry per "
                f"joint each; got shapes {[a.shape for a in arrays]}"
            )
        if (self.lower > self.upper).any():
            raise InputError(f"lower {self.lower} must not exceed upper {self.upper}")
        if not (math.isfinite(self.timestep) and self.timestep > 0):
            raise InputError(
                f"timestep must be a finite number of seconds > 0; got {self.timestep}"
            )


class JointReference:
    """Per-joint reference position, velocity and acceleration within velocity and acceleration
    limits, and within position limits when given.

    Args:
        velocity_limit: per-joint speed limit, rad/s.
        acceleration_limit: per-joint acceleration limit, rad/s².
        lower, upper: per-joint position limits, rad: the reference's speed towards each is
            bounded by :math:`v_{stop}` of the room left, so it brakes to a stop on the limit
            instead of riding a target that stops there past it (at 4.85 rad/s, 2 rad past).
    """

    def __init__(
        self,
        velocity_limit: npt.ArrayLike,
        acceleration_limit: npt.ArrayLike,
        lower: npt.ArrayLike | None = None,
        upper: npt.ArrayLike | None = None,
    ) -> None:
        self.velocity_limit: FloatArray = np.array(velocity_limit, dtype=np.float64)
        self.acceleration_limit: FloatArray = np.array(acceleration_limit, dtype=np.float64)
        self.lower = None if lower is None else np.array(lower, dtype=np.float64)
        self.upper = None if upper is None else np.array(upper, dtype=np.float64)
        self.position: FloatArray = np.zeros_like(self.velocity_limit)
        self.velocity: FloatArray = np.zeros_like(self.velocity_limit)
        self.acceleration: FloatArray = np.zeros_like(self.velocity_limit)
        self._target = np.zeros_like(self.velocity_limit)  # advance_along's work array

    def reset(self, position: npt.ArrayLike) -> None:
        """Stand still at ``position`` (rad)."""
        self.position = np.array(position, dtype=np.float64)
        self.velocity = np.zeros_like(self.position)
        self.acceleration = np.zeros_like(self.position)

    def advance(self, target: FloatArray, target_velocity: FloatArray, dt: float) -> FloatArray:
        r"""Move the reference one step ``dt`` (s) towards ``target`` (rad), which moves at
        ``target_velocity`` (rad/s); return the new position.

        Per joint, with the error :math:`e` to the target, :math:`s = a\,dt` and
        :math:`v_b = \sqrt{2 a |e| + (s/2)^2} - s/2` (the speed from which the joint stops on
        the target in whole steps): the wanted speed is :math:`\dot x^* + \mathrm{sign}(e)
        \min(v_b, |e|/dt)`, clipped to the velocity limit and, with position limits, to the
        braking speed of the room left towards each; the velocity changes towards it by at
        most :math:`s`, and the position moves by the new velocity (clipped into the limits).
        Computed by the compiled :func:`~ivr_pin.drive_kernels.advance`."""
        position = np.empty_like(self.position)
        velocity = np.empty_like(self.position)
        acceleration = np.empty_like(self.position)
        bounded = self.lower is not None and self.upper is not None
        advance(
            self.position,
            self.velocity,
            np.asarray(target, dtype=np.float64),
            np.asarray(target_velocity, dtype=np.float64),
            float(dt),
            self.velocity_limit,
            self.acceleration_limit,
            self.lower if self.lower is not None else self.velocity_limit,
            self.upper if self.upper is not None else self.velocity_limit,
            bounded,
            position,
            velocity,
            acceleration,
        )
        self.position, self.velocity, self.acceleration = position, velocity, acceleration
        return self.position

    def advance_along(
        self, start: FloatArray, span: FloatArray, fraction: float, target_velocity: FloatArray,
        dt: float,
    ) -> FloatArray:  # fmt: skip
        """:meth:`advance` towards ``start + span · fraction`` (rad), the reference's arrays
        changed in place rather than made anew: the World's servos take this step every
        physics step. Returns :attr:`position` (the array itself, not a copy)."""
        lower = self.velocity_limit if self.lower is None else self.lower
        upper = self.velocity_limit if self.upper is None else self.upper
        bounded = self.lower is not None and self.upper is not None
        advance_along(
            start, span, float(fraction), target_velocity, float(dt), self.velocity_limit,
            self.acceleration_limit, lower, upper, bounded, self._target, self.position,
            self.velocity, self.acceleration,
        )  # fmt: skip
        return self.position


class DriveReplica:
    """The drive's reference replayed from the commands sent to it.

    A drive fed a position command at the control rate moves its servos' target linearly from
    the previous command to this one over the control period, one :attr:`DriveProfile.timestep`
    at a time, and its reference follows that target (:class:`JointReference`). Given the same
    commands and the same start, the replica's reference is the drive's, step for step; a
    replica started elsewhere (a cold start) converges to it wherever the commands hold still
    long enough for both to reach them.

    Args:
        profile: the drive's limits and step.
        position: (n,) rad, where the drive stands still at first.
    """

    def __init__(self, profile: DriveProfile, position: npt.ArrayLike) -> None:
        self.profile = profile
        self._reference = JointReference(
            profile.velocity_limit, profile.acceleration_limit, profile.lower, profile.upper
        )
        self._command = np.zeros_like(profile.velocity_limit)
        self.reset(position)

    @property
    def position(self) -> FloatArray:
        """(n,) rad: the reference's position; a copy."""
        return self._reference.position.copy()

    @property
    def velocity(self) -> FloatArray:
        """(n,) rad/s: the reference's velocity; a copy."""
        return self._reference.velocity.copy()

    def reset(self, position: npt.ArrayLike) -> None:
        """Stand still at ``position`` (rad), commanded to stay there.

        Raises:
            InputError: ``position`` of the wrong shape or not finite.
        """
        n = self.profile.velocity_limit.shape[0]
        start = as_joint_vector(position, n, "position")
        self._reference.reset(start)
        self._command = start.copy()

    def follow(self, command: npt.ArrayLike, interval: float) -> FloatArray:
        """The reference's position (n,) rad after ``interval`` s of following ``command``.

        The drive runs ``round(interval / timestep)`` steps (none for an interval shorter than
        half a step), as a drive clocked by the physics does.

        Raises:
            InputError: ``command`` of the wrong shape or not finite, or ``interval`` not a
                finite number.
        """
        n = self.profile.velocity_limit.shape[0]
        end = as_joint_vector(command, n, "command")
        if not math.isfinite(interval):
            raise InputError(f"interval must be a finite number of seconds; got {interval}")
        h = self.profile.timestep
        steps = round(interval / h)
        start, self._command = self._command, end
        if steps > 0:
            velocity = (end - start) / (steps * h)
            for k in range(1, steps + 1):
                self._reference.advance(start + (end - start) * (k / steps), velocity, h)
        return self.position
