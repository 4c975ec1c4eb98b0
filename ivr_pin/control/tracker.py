r"""Target tracking: one control step from the estimated joints and target to a joint command.

Each step, at the estimated joints :math:`\hat q` (rad) and for the target :math:`p^*` moving at
:math:`\dot p^*` (m and m/s, base frame, from the vision filter):

1. :math:`p = p(\hat q)` and :math:`J(\hat q)` of the end effector (the red sphere) from the model;
2. the task-space PID with feed-forward gives the task velocity :math:`v`
   (:mod:`ivr_pin.control.pid`);
3. damped least squares within the joint limits gives :math:`\dot q`
   (:mod:`ivr_pin.control.resolved_rate`); or, with a null-space controller, the controller
   solves the task stack (:mod:`ivr_pin.control.variants`): (1) the end effector at :math:`v`;
   (2) the whole arm's clearance from the box, when there is a box estimate
   (:mod:`ivr_pin.control.box_clearance_task`: a task level, and in the QPs a hard velocity
   damper); (3) the joints' margins from their end stops
   (:mod:`ivr_pin.control.joint_margin_task`);
4. the command is :math:`q_{cmd} = q_b + \dot q\,\Delta t`, within the joint limits, built on
   the pose :math:`q_b` the drive's reference has reached when one is given (the servos' own
   target, where the last commands have taken them; see :meth:`TargetTracker.step`), else on
   the estimate :math:`q_b = \hat q`;
5. the PID's integrator advances, unless the step was saturated and that would wind it up.

The controller sees only estimates: it never reads the simulator's ground truth.

Refusals. An estimate with a NaN or an infinity (a lost track, a failed fit), or one so large
that the task velocity comes out beyond 1e150 m/s (or overflows), is refused: the
step returns the previous command unchanged (zero velocity: no jump), flagged ``refused``, and
counts it in :attr:`TargetTracker.refusals`; the PID's state is left as it was, and the next
good step differentiates over the whole time since the last good one. Before any command exists
a refused step holds the estimated joints if they are finite, and raises :class:`InputError`
if not (there is nothing to hold: call :meth:`TargetTracker.reset` with a starting pose). A
wrong shape, type or time step is a programming error, not a lost track, and raises
:class:`InputError` at once.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.box_clearance_task import BoxClearanceRows, BoxClearanceTask
from ivr_pin.control.damping import Damping
from ivr_pin.control.joint_margin_task import JointMarginTask
from ivr_pin.control.kinematics import EndEffectorKinematics, PinocchioEndEffector
from ivr_pin.control.limits import JointLimits
from ivr_pin.control.pid import PIDGains, TaskSpacePID
from ivr_pin.control.rate_kernels import SHORTFALL, SHORTFALL_FLOOR
from ivr_pin.control.reach_detour import DetourParameters, ReachDetour
from ivr_pin.control.resolved_rate import ResolvedRate
from ivr_pin.control.task_level import LinearInequalities, TaskLevel
from ivr_pin.control.variants import NullSpaceController
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, real_array
from ivr_pin.model import ArmModel

_FLOAT64 = np.dtype(np.float64)
STACK_LEVELS = ("end effector", "box clearance", "joint margins")
"""The levels of the stack the tracker builds, highest first."""
REFERENCE_LEAD = 0.1
"""rad: the farthest, per joint, a command's base is taken ahead of the estimate towards the
drive's reference. A servo that falls further behind its reference (its effort saturated, the
arm stretched out of reach) is not fed more: the commands would wind up ahead of it."""
_MAX_TASK_SPEED = 1e150
"""m/s: a task velocity beyond this (an overflowed or absurd estimate) is refused: the
resolved-rate step would overflow in turn."""


@dataclass(frozen=True, eq=False)
class JointCommand:
    """What one control step sends to the joints, and why.

    Attributes:
        q: joint position command, ``(nq,)`` rad, within the joint limits.
        dq: the joint velocity it integrates over the step, ``(nq,)`` rad/s.
        error: the task error :math:`p^* - p(\\hat q)`, ``(3,)`` m, base frame (NaN when refused).
        task_velocity: the PID's command :math:`v`, ``(3,)`` m/s (zero when refused).
        saturated: the joints could not deliver ``task_velocity`` (out of reach, at a limit, too
            fast, or damped near a singularity); the integrator did not wind up.
        refused: the estimate was not finite and the previous command is held.
        damping: the damped-least-squares :math:`\\lambda`, m/rad (0 away from singularities).
        level_disturbance: with a null-space controller, ``(3,)``: how much the lower levels
            changed each level of the stack's task velocity (:data:`STACK_LEVELS`: the end
            effector, the clearance, the margins; NaN for a level the stack did not have this
            step, or that the controller does not measure); ``None`` without one. During a
            detour the first place is the detour's joint-space level, and the only one.
        detour: the step was a :class:`~ivr_pin.control.reach_detour.ReachDetour`'s, towards a
            pose that reaches the target, in place of the end effector's task.
    """

    q: FloatArray
    dq: FloatArray
    error: FloatArray
    task_velocity: FloatArray
    saturated: bool
    refused: bool
    damping: float
    level_disturbance: FloatArray | None = None
    detour: bool = False


class TargetTracker:
    """Task-space target tracking by PID, feed-forward and damped least squares.

    The steps are in this module's docstring; the tracker owns all the state (the PID's integral
    and derivative filter, the last command, the refusal count).

    Args:
        arm: the robot model; ``None`` loads the bundled arm.
        gains: the PID's gains; ``None`` takes :meth:`PIDGains.default`.
        frame: the end-effector frame of ``arm``.
        damping: the damped-least-squares law; ``None`` takes :class:`Damping`'s defaults.
        kinematics: where the position and Jacobian come from; ``None`` uses ``arm`` through
            Pinocchio (:class:`PinocchioEndEffector`), the same numbers as
            :class:`~ivr_pin.control.kinematics.AnalyticEndEffector` for the bundled arm.
        derivative_time_constant: the PID's velocity filter, s.
        integral_limit: the largest integral contribution per axis, m/s.
        integral_band: the integral grows only while the error is at most this, m.
        approach_acceleration: the deceleration the PID plans a large error's approach with,
            m/s² (:class:`~ivr_pin.control.pid.TaskSpacePID`; ``math.inf``: none).
        null_space: solves the task stack (a
            :class:`~ivr_pin.control.stack_projector.StackProjector`, a
            :class:`~ivr_pin.control.stack_qp.WeightedStackQP` or ``StrictStackQP``); ``None``
            tracks by damped least squares alone.
        clearance: the stack's second level: the arm kept from the box given to :meth:`step`;
            ``None`` takes :class:`BoxClearanceTask`'s defaults for ``arm`` (which needs the
            arm's URDF collision geometry) when there is a ``null_space``.
        margins: the stack's last level; ``None`` takes :class:`JointMarginTask`'s defaults
            when there is a ``null_space``.
        limits: the joint limits the commands keep to (give ``null_space`` the same);
            ``None`` takes the arm's own (:meth:`JointLimits.from_arm`).
        detour: when the arm stalls short of a target it could reach, and how it then goes
            there in joint space (:mod:`ivr_pin.control.reach_detour`); ``None`` takes
            :class:`~ivr_pin.control.reach_detour.DetourParameters`' defaults.
    """

    def __init__(
        self,
        arm: ArmModel | None = None,
        gains: PIDGains | None = None,
        *,
        frame: str = "red",
        damping: Damping | None = None,
        kinematics: EndEffectorKinematics | None = None,
        derivative_time_constant: float = 0.1,
        integral_limit: float = 0.5,
        integral_band: float = 0.1,
        approach_acceleration: float = 10.0,
        null_space: NullSpaceController | None = None,
        clearance: BoxClearanceTask | None = None,
        margins: JointMarginTask | None = None,
        limits: JointLimits | None = None,
        detour: DetourParameters | None = None,
    ) -> None:
        self.arm = ArmModel() if arm is None else arm
        self.nq = self.arm.nq
        self._q_shape = (self.nq,)
        # a command's four arrays share one buffer: q, dq, then error and task velocity
        self._error_at = 2 * self.nq
        self._command_size = 2 * self.nq + 6
        self.kinematics = (
            PinocchioEndEffector(self.arm, frame) if kinematics is None else kinematics
        )
        self.pid = TaskSpacePID(
            gains,
            derivative_time_constant=derivative_time_constant,
            integral_limit=integral_limit,
            integral_band=integral_band,
            approach_acceleration=approach_acceleration,
        )
        self.limits = JointLimits.from_arm(self.arm) if limits is None else limits
        self.rate = ResolvedRate(self.limits, damping)
        self.null_space = null_space
        self.clearance = (
            BoxClearanceTask(self.arm)
            if clearance is None and null_space is not None
            else clearance
        )
        self.margins = (
            JointMarginTask(self.limits) if margins is None and null_space is not None else margins
        )
        self.detour = ReachDetour(self.kinematics, self.limits, detour, self.clearance)
        """The way out of a stall (:mod:`ivr_pin.control.reach_detour`)."""
        self._identity = np.eye(self.nq)
        self._disturbance: FloatArray | None = None
        self.last_clearance: float = math.nan
        """The arm's clearance from the box as the last step's stack saw it, m (NaN: no box)."""
        self.refusals = 0
        """How many steps were refused for a non-finite estimate since the last reset."""
        self.last_command: JointCommand | None = None
        self._unmeasured_time = 0.0  # s since the last good step, while steps are refused

    @property
    def gains(self) -> PIDGains:
        """The PID's gains."""
        return self.pid.gains

    def reset(self, q: npt.ArrayLike | None = None) -> None:
        """Forget the PID's state, the last command and the refusals.

        Args:
            q: a starting pose (``(nq,)`` rad, finite) to hold until the first good step; ``None``
                holds nothing.
        """
        self.pid.reset()
        self.detour.reset()
        if self.null_space is not None:
            self.null_space.reset()
        self.refusals = 0
        self._unmeasured_time = 0.0
        self.last_command = None
        if q is not None:
            start = _floats(q, self.nq, "q")
            if not all(math.isfinite(x) for x in start):
                raise InputError(f"q must be finite to start from; got {q!r}")
            # the pose as the limits allow it
            self.last_command = _held(np.array(self.rate.within_limits(start)), refused=False)

    def step(
        self,
        q_estimate: npt.ArrayLike,
        target_position: npt.ArrayLike,
        target_velocity: npt.ArrayLike,
        dt: float,
        obstacle: npt.ArrayLike | None = None,
        obstacle_velocity: npt.ArrayLike | None = None,
        q_reference: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
    ) -> JointCommand:
        """One control step.

        Where the command is built. The task error, the Jacobian and the stack's tasks are
        taken at the estimate :math:`\\hat q`: the loop closes on what is seen. The joint
        velocity is integrated from ``q_reference``, where the drive's trajectory generator has
        taken the servos' target, when it is given: a servo lags its reference, so commands
        built on the estimate of a lagging arm fall short of the velocities they were solved
        for, step after step, while commands built on the reference integrate them (where the
        drive saturates, its reference stays behind the command, and where the servo cannot
        follow its reference the base stays within :data:`REFERENCE_LEAD` of the estimate: the
        commands do not wind up). The joint limits then bound the command from that pose.

        Args:
            q_estimate: the estimated joints :math:`\\hat q`, ``(nq,)`` rad.
            target_position: :math:`p^*`, ``(3,)`` m, base frame.
            target_velocity: :math:`\\dot p^*`, ``(3,)`` m/s, base frame (the vision filter's).
            dt: time since the previous step, s (> 0): the command is for ``dt`` from now.
            obstacle: the box's centre, ``(3,)`` m, base frame (its estimate); used only with
                a null-space controller. ``None`` or a non-finite point: the stack has no
                clearance level this step.
            obstacle_velocity: the box's velocity, ``(3,)`` m/s (its filter's); ``None`` or
                non-finite: taken as at rest.
            q_reference: the drive's reference now, ``(nq,)`` rad (for the World's servos,
                :class:`~ivr_pin.drive.DriveReplica` replays it from the commands sent), taken
                no further than :data:`REFERENCE_LEAD` from ``q_estimate``; ``None`` or
                non-finite: the command is built on the estimate.
            target_acceleration: :math:`\\ddot p^*`, ``(3,)`` m/s², base frame (the vision
                filter's). The command is for ``dt`` from now, over which the target moves by
                :math:`\\dot p^* \\Delta t + \\tfrac12 \\ddot p^* \\Delta t^2`: its mean velocity
                over the step, :math:`\\dot p^* + \\tfrac12 \\ddot p^* \\Delta t`, is the
                feed-forward (on a 1 m circle at 1.5 m/s the half step's turn is 1.2 mm a frame,
                3.8 mm of steady error across the path without it). ``None`` or non-finite:
                taken as zero.

        Returns:
            The command; ``refused`` when an input was not finite (see the module docstring).

        Raises:
            InputError: a wrong shape or type, a ``dt`` that is not a finite number > 0, or a
                non-finite ``q_estimate`` before any command exists.
        """
        if type(dt) is not float:
            if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating):
                raise InputError(f"dt must be a time step in seconds; got {dt!r}")
            dt = float(dt)
        if not 0.0 < dt < math.inf:
            raise InputError(f"dt must be a finite time step > 0 s; got {dt!r}")
        # the usual inputs, float64 arrays of the right shapes, are read without a conversion
        if (
            type(q_estimate) is np.ndarray
            and q_estimate.dtype is _FLOAT64
            and q_estimate.shape == self._q_shape
        ):
            q_array = q_estimate
            q: list[float] = q_estimate.tolist()
        else:
            q = _floats(q_estimate, self.nq, "q_estimate")
            q_array = np.array(q)
        target = _floats(target_position, 3, "target_position")
        target_speed = _floats(target_velocity, 3, "target_velocity")
        # a NaN or an infinity makes the sum non-finite; so can an overflow of huge finite
        # values, which the check of each value then lets through
        total = sum(q) + sum(target) + sum(target_speed)
        if not math.isfinite(total) and not all(map(math.isfinite, (*q, *target, *target_speed))):
            return self._refuse(q, dt)

        if target_acceleration is not None:
            half_step = 0.5 * dt
            ax, ay, az = _floats(target_acceleration, 3, "target_acceleration")
            if math.isfinite(ax + ay + az):
                target_speed = [
                    target_speed[0] + half_step * ax,
                    target_speed[1] + half_step * ay,
                    target_speed[2] + half_step * az,
                ]
        position, jacobian = self.kinematics(q_array)
        error = (target[0] - position[0], target[1] - position[1], target[2] - position[2])
        pid = self.pid
        v = pid.velocity(error, position, target_speed, dt + self._unmeasured_time)
        speed = abs(v[0]) + abs(v[1]) + abs(v[2])
        if not speed < _MAX_TASK_SPEED:
            # finite estimates so large that the task velocity overflowed (NaN or inf): no
            # command can be computed from them, so they are refused as a non-finite one is
            return self._refuse(q, dt)
        self._unmeasured_time = 0.0
        base = q_array if q_reference is None else self._base(q_reference, q_array)
        values = np.empty(self._command_size)
        disturbance = None
        last = self.last_command
        detour = self.detour
        searches = detour.searches
        joint_velocity = detour.velocity(
            q_array,
            position,
            target,
            last is not None and last.saturated,
            dt,
            None if self.clearance is None else obstacle,
        )
        if detour.searches != searches:
            # the pose search ran the kinematics elsewhere: the Jacobian held is not q's
            position, jacobian = self.kinematics(q_array)
        if joint_velocity is not None:
            lam, saturated = self._detour_step(
                joint_velocity, q_array, base, dt, obstacle, obstacle_velocity, values
            )
            disturbance = self._disturbance
        elif self.null_space is None:
            _, lam, saturated = self.rate.solve(jacobian, v, base, dt, values)
        else:
            lam, saturated = self._null_space_step(
                jacobian, v, q_array, base, dt, obstacle, obstacle_velocity, values
            )
            disturbance = self._disturbance
        values[self._error_at :] = (*error, *v)
        pid.integrate(error, dt, saturated)
        command = _command(values, self.nq, saturated, lam, disturbance, joint_velocity is not None)
        self.last_command = command
        return command

    def _null_space_step(
        self,
        jacobian: FloatArray,
        v: tuple[float, float, float],
        q: FloatArray,
        base: FloatArray,
        dt: float,
        obstacle: npt.ArrayLike | None,
        obstacle_velocity: npt.ArrayLike | None,
        values: FloatArray,
    ) -> tuple[float, bool]:
        """The null-space controller's step into ``values`` (command, then velocities), its
        tasks at ``q`` and its command built on ``base``: ``(damping, saturated)``."""
        assert self.null_space is not None
        n = self.nq
        levels = [TaskLevel(jacobian, np.array(v), name="end effector")]
        places = [0]
        rows = self._clearance_rows(q, obstacle, obstacle_velocity)
        damper: LinearInequalities | None = None
        if rows is not None:
            levels.append(rows.level)
            places.append(1)
            damper = rows.damper
        if self.margins is not None:
            levels.append(self.margins.level(q))
            places.append(2)
        result = self.null_space.step(levels, base, dt, damper)
        # each level's disturbance at its place in STACK_LEVELS (NaN: not in the stack)
        spread = np.full(len(STACK_LEVELS), np.nan)
        spread[places] = result.disturbance
        self._disturbance = spread
        values[:n] = result.q
        values[n : 2 * n] = result.dq
        # an estimate far beyond a limit is brought back at a speed that can overflow here: a
        # step that misses by inf or NaN is as saturated as can be
        with np.errstate(over="ignore", invalid="ignore"):
            miss = jacobian @ result.dq - v
            missed = float(np.sqrt(miss @ miss))
        wanted = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        saturated = not missed <= SHORTFALL * wanted + SHORTFALL_FLOOR
        return result.damping, saturated

    def _clearance_rows(
        self,
        q: FloatArray,
        obstacle: npt.ArrayLike | None,
        obstacle_velocity: npt.ArrayLike | None,
    ) -> BoxClearanceRows | None:
        """The clearance task's rows at ``q`` for the box's estimate (``None``: no clearance
        task, or no finite box); keeps the distance in :attr:`last_clearance`."""
        self.last_clearance = math.nan
        point = None if obstacle is None else _floats(obstacle, 3, "obstacle")
        if self.clearance is None or point is None or not all(map(math.isfinite, point)):
            return None
        speed = (
            None
            if obstacle_velocity is None
            else _floats(obstacle_velocity, 3, "obstacle_velocity")
        )
        if speed is not None and not all(map(math.isfinite, speed)):
            speed = None
        rows = self.clearance.rows(q, np.array(point), None if speed is None else np.array(speed))
        self.last_clearance = rows.distance
        return rows

    def _detour_step(
        self,
        joint_velocity: FloatArray,
        q: FloatArray,
        base: FloatArray,
        dt: float,
        obstacle: npt.ArrayLike | None,
        obstacle_velocity: npt.ArrayLike | None,
        values: FloatArray,
    ) -> tuple[float, bool]:
        r"""A step of the :class:`ReachDetour` into ``values``: ``(damping, saturated)``, always
        saturated (the end effector's own task is set aside: the PID must not integrate).

        Without a null-space controller the joint velocity :math:`\dot q_d` is taken within
        the joint limits. With one, :math:`\dot q_d` is the stack's one level (:math:`A = I`,
        in the first place), with the clearance damper hard in the QPs when there is a box:
        the QPs keep the arm off the box on the way; the projector, which has no hard rows,
        does not. A level of full rank leaves the clearance task and the joint margins nothing
        (the goal keeps the margins). Putting the end effector's motion :math:`J\dot q_d`
        first instead, with :math:`\dot q_d` last, stalled the projector in the gimbal lock
        the detour starts from, where the end effector's level is damped.
        """
        n = self.nq
        if self.null_space is None:
            values[:n] = self.rate.within_limits((base + joint_velocity * dt).tolist())
            values[n : 2 * n] = (values[:n] - base) / dt
            self._disturbance = None
            return 0.0, True
        levels = [TaskLevel(self._identity, joint_velocity, name="detour")]
        places = [0]
        rows = self._clearance_rows(q, obstacle, obstacle_velocity)
        damper = None if rows is None else rows.damper
        result = self.null_space.step(levels, base, dt, damper)
        spread = np.full(len(STACK_LEVELS), np.nan)
        spread[places] = result.disturbance
        self._disturbance = spread
        values[:n] = result.q
        values[n : 2 * n] = result.dq
        return result.damping, True

    def _base(self, q_reference: npt.ArrayLike, q: FloatArray) -> FloatArray:
        """The pose a command is built on: the drive's reference if finite, no further than
        :data:`REFERENCE_LEAD` from ``q`` per joint; else ``q``."""
        reference = (
            q_reference
            if type(q_reference) is np.ndarray
            and q_reference.dtype is _FLOAT64
            and q_reference.shape == self._q_shape
            else np.array(_floats(q_reference, self.nq, "q_reference"))
        )
        if not np.isfinite(reference).all():
            return q
        return np.clip(reference, q - REFERENCE_LEAD, q + REFERENCE_LEAD)

    @property
    def solver_failures(self) -> int:
        """Steps whose QP solve failed and fell back to the safe command (0 without a QP)."""
        failures: int = getattr(self.null_space, "solver_failures", 0)
        return failures

    def _refuse(self, q: list[float], dt: float) -> JointCommand:
        self.refusals += 1
        self._unmeasured_time += dt
        last = self.last_command
        if last is not None:
            held = last.q
        elif all(math.isfinite(x) for x in q):
            # nothing commanded yet: hold the joints where they are (within their limits)
            held = np.array(self.rate.within_limits(q))
        else:
            raise InputError(
                "q_estimate is not finite and there is no previous command to hold; "
                "call reset(q) with a starting pose first"
            )
        command = _held(held, refused=True)
        self.last_command = command
        return command


def _held(q: FloatArray, refused: bool) -> JointCommand:
    q = q.copy()
    q.flags.writeable = False
    nan = np.full(3, np.nan) if refused else np.zeros(3)
    return JointCommand(
        q=q,
        dq=np.zeros(q.shape),
        error=nan,
        task_velocity=np.zeros(3),
        saturated=False,
        refused=refused,
        damping=0.0,
    )


def _floats(value: npt.ArrayLike, n: int, name: str) -> list[float]:
    """``value`` as a list of ``n`` floats (not checked for finiteness); InputError for a wrong
    shape or type."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (n,):
        floats: list[float] = value.tolist()
        return floats
    try:
        array = real_array(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be {n} numbers; got {value!r}") from None
    if array.shape != (n,):
        raise InputError(
            f"{name} must have shape ({n},); got an array of shape {array.shape}: {value!r}"
        )
    floats = array.tolist()
    return floats


def _command(
    values: FloatArray,
    n: int,
    saturated: bool,
    damping: float,
    level_disturbance: FloatArray | None,
    detour: bool,
) -> JointCommand:
    """A JointCommand whose four arrays are views of ``values`` (``q``, ``dq``, the error and the
    task velocity, end to end): one allocation for the four."""
    # the fields in their order, positionally: the hot path's cheapest call of __init__
    return JointCommand(
        values[:n],  # q
        values[n : 2 * n],  # dq
        values[2 * n : 2 * n + 3],  # error
        values[2 * n + 3 :],  # task_velocity
        saturated,
        False,  # refused
        damping,
        level_disturbance,
        detour,
    )
