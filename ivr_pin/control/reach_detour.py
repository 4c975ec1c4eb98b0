r"""The way out of a stall: when the end effector stops short of a target it could reach, go
there in joint space.

Task-space control is local. Each step moves the end effector down the error's gradient within
the joint limits, and from some poses that gradient runs into an end stop: joint 1 on its stop
at :math:`+\pi` for a target a little short of that azimuth, joint 2 on its stop by the gimbal
lock for a target it could reach with the other joints. No lower level of the stack can leave
such a pose either, because the end effector's level, saturated, leaves them nothing. A soak's
strict QP stopped that way 0.40 m from a target that poses well inside the limits reach
(joint 1 on +π, joint 2 0.02 rad off π/2).

:class:`ReachDetour` notices a stall and finds a pose that reaches the target. It then gives the
tracker a joint-space velocity towards that pose, to use in place of the end effector's task
until the arm is there. Stalled means, over the last :attr:`DetourParameters.window` s: every
step saturated, the error above :attr:`~DetourParameters.stall_error`, and the end effector
(from the estimate) moved less than :attr:`~DetourParameters.stall_motion`.

**The pose** is solved by ``scipy.optimize.least_squares`` with its bounded dogleg
(``dogbox``: about 1 ms a start here, where ``trf`` took 10):

.. math::  \min_q \lVert p^* - p(q)\rVert^2 \quad\text{s.t.}\quad
           q_{lo} + m \le q \le q_{hi} - m ,

with :math:`m` the margin :attr:`~DetourParameters.margin`, from the pose now and from fixed
spread seeds. The pose kept is the one nearest the pose now (Euclidean, rad) among those within
:attr:`~DetourParameters.goal_tolerance` of the target and, when there is a box, with the whole
arm :attr:`~DetourParameters.goal_clearance` from it (a stall against the box's damper would
otherwise end at the same damper). The straight line in joint space to it
stays within the limits, since their box is convex. No pose reaches the target (it is out of
reach): no detour, and no search again until the target has moved
:attr:`~DetourParameters.stall_error` from where it failed (a target out of reach would
otherwise cost a search, about 25 ms here, every window).

**The motion** is a straight line in joint space, :math:`\dot q = u\,e` with
:math:`e = (q_g - q)/D`, :math:`D = \lVert q_g - q\rVert`, at a speed :math:`u` along it
(rad/s) that ramps up and brakes within every joint's share of the drive:

.. math::  u_k = \min\bigl(u_{k-1} + \bar a\,\Delta t,\ u_{stop}(D),\ \bar u\bigr),
           \qquad \bar a = \min_j \frac{f_a\,a_j}{|e_j|}, \qquad
           \bar u = \min_j \frac{f_v\,\bar v_j}{|e_j|} ,

:math:`u_{stop}(D) = \sqrt{(\bar a\Delta t/2)^2 + 2\bar a D} - \bar a\Delta t/2` the
fastest speed from which steps braking by :math:`\bar a\,\Delta t` stop within :math:`D`
(the discrete form of :math:`\sqrt{2\bar a D}`), :math:`a_j` the joint's acceleration limit
(``JointLimits.acceleration``; without one, :attr:`~DetourParameters.acceleration`),
:math:`\bar v_j` its velocity limit, and :math:`f_a, f_v`
:attr:`~DetourParameters.acceleration_fraction` and :attr:`~DetourParameters.speed_fraction`:
a trapezoid in time that stops on the goal, each joint within its own limits. It ends when the
end effector is within :attr:`~DetourParameters.done_error` of the target, or every joint within
:attr:`~DetourParameters.done_joint` of the goal, after which the task-space control converges
locally. It also ends after :attr:`~DetourParameters.timeout` s (blocked, say by the box's
damper), and when the target moves more than :attr:`~DetourParameters.stall_error` from the
goal's end effector and no new goal is found for it (the search is run again from the pose
now).

Plain state, no simulator: the tracker calls :meth:`ReachDetour.velocity` each step.
"""

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares  # type: ignore[import-untyped]

from ivr_pin.control.box_clearance_task import BoxClearanceTask
from ivr_pin.control.kinematics import EndEffectorKinematics
from ivr_pin.control.limits import JointLimits
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray


@dataclass(frozen=True)
class DetourParameters:
    """When a detour starts and ends, and how it moves.

    Attributes:
        window: s: how long the arm must stall before a detour starts (and between searches).
        stall_error: m: the end effector's error must stay above this through the window.
        stall_motion: m: and the end effector must move less than this over it.
        margin: rad: the goal's distance from every joint limit.
        goal_tolerance: m: a pose is a goal only if its end effector is within this of the
            target.
        goal_clearance: m: and, with a box, only if the whole arm is this far from it (the
            box damper's safety distance is 0.15 m: a goal inside it stalls on the damper).
        seeds: how many spread seeds the pose search starts from, besides the pose now.
        acceleration: rad/s²: a joint's acceleration limit where the joint limits give none.
        acceleration_fraction: :math:`f_a`: the share of each joint's acceleration limit the
            detour ramps up and brakes with.
        speed_fraction: :math:`f_v`: the share of each joint's velocity limit it may reach.
        done_error: m: the detour ends when the end effector is this close to the target.
        done_joint: rad: or when every joint is this close to the goal.
        timeout: s: or after this long.
    """

    window: float = 0.2
    stall_error: float = 0.04
    stall_motion: float = 0.015
    margin: float = 0.1
    goal_tolerance: float = 1e-3
    goal_clearance: float = 0.3
    seeds: int = 16
    acceleration: float = 4.0
    acceleration_fraction: float = 0.8
    speed_fraction: float = 0.8
    done_error: float = 0.03
    done_joint: float = 0.02
    timeout: float = 5.0

    def __post_init__(self) -> None:
        for name in (
            "window",
            "stall_error",
            "stall_motion",
            "goal_tolerance",
            "goal_clearance",
            "acceleration",
            "acceleration_fraction",
            "speed_fraction",
            "done_error",
            "done_joint",
            "timeout",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int | float) and value > 0.0):
                raise InputError(f"DetourParameters.{name} must be a number > 0; got {value!r}")
        if not (isinstance(self.margin, int | float) and 0.0 <= self.margin < math.inf):
            raise InputError(
                f"DetourParameters.margin must be a finite number >= 0; got {self.margin!r}"
            )
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 0:
            raise InputError(f"DetourParameters.seeds must be an int >= 0; got {self.seeds!r}")
        for name in ("speed_fraction", "acceleration_fraction"):
            if getattr(self, name) > 1.0:
                raise InputError(
                    f"DetourParameters.{name} must be at most 1; got {getattr(self, name)!r}"
                )


class ReachDetour:
    """Stall detection, a goal pose by bounded least squares, and the joint-space motion to it.

    The maths and the rules are in this module's docstring.

    Args:
        kinematics: the end effector's position and Jacobian (the tracker's).
        limits: the joint limits the goal keeps :attr:`DetourParameters.margin` inside of (a
            continuous joint is bounded by its range too: the goal is a pose, not a turn count).
        parameters: ``None`` takes :class:`DetourParameters`' defaults.
        clearance: the arm's clearance from the box, to keep goals clear of it; ``None``:
            goals ignore the box.

    Raises:
        InputError: a margin that leaves a joint no room.
    """

    def __init__(
        self,
        kinematics: EndEffectorKinematics,
        limits: JointLimits,
        parameters: DetourParameters | None = None,
        clearance: BoxClearanceTask | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.clearance = clearance
        self.parameters = DetourParameters() if parameters is None else parameters
        margin = self.parameters.margin
        self.lower = np.array(limits.lower) + margin
        self.upper = np.array(limits.upper) - margin
        if not np.all(self.lower < self.upper):
            raise InputError(
                f"DetourParameters.margin {margin!r} rad leaves a joint no room within "
                f"[{limits.lower}, {limits.upper}]"
            )
        self.speeds = self.parameters.speed_fraction * np.array(limits.velocity)
        """Each joint's top speed on a detour, rad/s."""
        accelerations = (
            limits.acceleration
            if limits.acceleration is not None
            else (self.parameters.acceleration,) * len(limits.lower)
        )
        self.accelerations = self.parameters.acceleration_fraction * np.array(accelerations)
        """Each joint's acceleration on a detour, rad/s²."""
        # spread seeds, fixed: the same stall, the same goal
        rng = np.random.default_rng(0)
        self._seeds = rng.uniform(
            self.lower, self.upper, size=(self.parameters.seeds, len(self.lower))
        )
        self.goal: FloatArray | None = None
        """The pose the detour is heading for (``None``: no detour)."""
        self.detours = 0
        """How many detours have started since the last reset."""
        self.searches = 0
        """How many pose searches have run since the last reset (each calls the kinematics,
        which may invalidate a Jacobian the caller holds from them)."""
        self._goal_position = np.zeros(3)
        self._unreached: tuple[float, ...] | None = None  # the target a search last failed for
        self._history: deque[tuple[float, float, float, float]] = deque()  # t, end effector
        self._speed = 0.0
        self._clock = 0.0
        self._started = 0.0
        self._next_search = 0.0

    def reset(self) -> None:
        """Forget the stall history and any detour under way."""
        self._history.clear()
        self.goal = None
        self.detours = self.searches = 0
        self._unreached = None
        self._clock = self._started = self._next_search = self._speed = 0.0

    def velocity(
        self,
        q: FloatArray,
        position: list[float],
        target: list[float],
        saturated: bool,
        dt: float,
        box: npt.ArrayLike | None = None,
    ) -> FloatArray | None:
        """This step's joint velocity towards the goal, rad/s, or ``None``: no detour.

        Args:
            q: the joints' estimate, ``(n,)`` rad (finite; checked by the tracker).
            position: the end effector at ``q``, 3 floats, m.
            target: the target, 3 floats, m.
            saturated: whether the last command was saturated.
            dt: s since the last call (> 0).
            box: the box's centre, ``(3,)`` m, for a goal clear of it (with a
                ``clearance``); ``None`` or not finite: no box. Read only by a search.
        """
        p = self.parameters
        self._clock += dt
        now = self._clock
        error = math.dist(position, target)
        if self.goal is not None:
            return self._heading(q, error, target, now, dt, box)
        history = self._history
        if not saturated or error <= p.stall_error:
            history.clear()
            return None
        history.append((now, position[0], position[1], position[2]))
        while history and history[0][0] < now - p.window:
            history.popleft()
        first = history[0]
        if now - first[0] < p.window - 0.5 * dt or now < self._next_search:
            return None
        if math.dist(first[1:], position) >= p.stall_motion:
            return None
        self._next_search = now + p.window
        if self._unreached is not None and math.dist(self._unreached, target) <= p.stall_error:
            return None
        goal = self.search(q, target, box)
        if goal is None:
            self._unreached = tuple(target)
            return None
        self._unreached = None
        self.goal = goal
        self.detours += 1
        self._started = now
        self._speed = 0.0
        history.clear()
        return self._heading(q, error, target, now, dt, box)

    def search(
        self, q: FloatArray, target: list[float], box: npt.ArrayLike | None = None
    ) -> FloatArray | None:
        """The pose nearest ``q`` (rad) that puts the end effector within
        :attr:`DetourParameters.goal_tolerance` of ``target`` (m), inside the limits by the
        margin and, with a ``box`` (its centre, m) and a ``clearance``, the arm at least
        :attr:`DetourParameters.goal_clearance` from it; ``None`` if none of the searches
        finds one. Calls the kinematics (and the clearance's)."""
        self.searches += 1
        aim = np.asarray(target, dtype=float)
        centre = None if box is None else np.asarray(box, dtype=float).reshape(3)
        if centre is not None and not np.isfinite(centre).all():
            centre = None
        kinematics = self.kinematics

        def residual(x: FloatArray) -> FloatArray:
            offset: FloatArray = np.asarray(kinematics(x)[0]) - aim
            return offset

        def jacobian(x: FloatArray) -> FloatArray:
            return np.array(kinematics(x)[1])

        found: list[tuple[float, FloatArray]] = []
        start = np.clip(q, self.lower, self.upper)
        for seed in (start, *self._seeds):
            fit = least_squares(
                residual,
                seed,
                jac=jacobian,
                bounds=(self.lower, self.upper),
                method="dogbox",
                xtol=1e-10,
                ftol=1e-12,
                gtol=1e-12,
                max_nfev=50,
            )
            if not np.linalg.norm(fit.fun) <= self.parameters.goal_tolerance:
                continue
            found.append((float(np.linalg.norm(fit.x - q)), fit.x))
        found.sort(key=lambda pair: pair[0])
        for _, pose in found:
            if (
                centre is None
                or self.clearance is None
                or (not self.clearance.rows(pose, centre).distance < self.parameters.goal_clearance)
            ):
                self._goal_position = np.asarray(kinematics(pose)[0], dtype=float)
                return pose
        return None

    def _heading(
        self,
        q: FloatArray,
        error: float,
        target: list[float],
        now: float,
        dt: float,
        box: npt.ArrayLike | None,
    ) -> FloatArray | None:
        p = self.parameters
        goal = self.goal
        assert goal is not None
        done = (
            error <= p.done_error
            or float(np.max(np.abs(goal - q))) <= p.done_joint
            or now - self._started >= p.timeout
        )
        if not done and math.dist(self._goal_position, target) > p.stall_error:
            # the target moved on: aim again, from the goal's neighbourhood
            goal = self.search(q, target, box)
            done = goal is None
        if done or goal is None:
            self.goal = None
            self._history.clear()
            return None
        self.goal = goal
        way = goal - q
        left = float(np.linalg.norm(way))
        share = np.abs(way) / left  # |e_j|
        with np.errstate(divide="ignore"):
            rate = float(np.min(self.accelerations / share))
            top = float(np.min(self.speeds / share))
        # the fastest speed from which braking by rate·dt a step still stops within the way left
        half_step = 0.5 * rate * dt
        braking = math.sqrt(half_step * half_step + 2.0 * rate * left) - half_step
        speed = min(self._speed + rate * dt, braking, top)
        self._speed = speed
        velocity: FloatArray = way * (speed / left)
        return velocity
