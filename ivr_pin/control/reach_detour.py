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
:attr:`~DetourParameters.goal_tolerance` of the target. The straight line in joint space to it
stays within the limits, since their box is convex. No pose reaches the target (it is out of
reach): no detour, and no search again until the target has moved
:attr:`~DetourParameters.stall_error` from where it failed (a target out of reach would
otherwise cost a search, about 25 ms here, every window).

**The motion** is a straight line in joint space, :math:`\dot q = u\,(q_g - q)/d` with
:math:`d = \lVert q_g - q\rVert_\infty`, at a speed :math:`u` (of the joint with the most to go,
rad/s) that ramps up and brakes at the rate :attr:`~DetourParameters.acceleration` and stays
under :attr:`~DetourParameters.speed_fraction` of the slowest joint's limit:

.. math::  u_k = \min\bigl(u_{k-1} + a\,\Delta t,\ \sqrt{2\,a\,d},\ f\,\min_j \bar v_j\bigr) ,

a trapezoid in time that stops on the goal. It ends when the end effector is within
:attr:`~DetourParameters.done_error` of the target, or every joint within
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
from scipy.optimize import least_squares  # type: ignore[import-untyped]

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
        seeds: how many spread seeds the pose search starts from, besides the pose now.
        acceleration: :math:`a`, rad/s²: how fast the detour's speed ramps up and brakes
            (below the drive's: the World's joints accelerate at 5.5 rad/s²).
        speed_fraction: :math:`f`: the detour's top speed, as a fraction of the slowest
            joint's velocity limit.
        done_error: m: the detour ends when the end effector is this close to the target.
        done_joint: rad: or when every joint is this close to the goal.
        timeout: s: or after this long.
    """

    window: float = 0.3
    stall_error: float = 0.1
    stall_motion: float = 0.02
    margin: float = 0.1
    goal_tolerance: float = 1e-3
    seeds: int = 16
    acceleration: float = 4.0
    speed_fraction: float = 0.8
    done_error: float = 0.03
    done_joint: float = 0.05
    timeout: float = 5.0

    def __post_init__(self) -> None:
        for name in (
            "window",
            "stall_error",
            "stall_motion",
            "goal_tolerance",
            "acceleration",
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
        if self.speed_fraction > 1.0:
            raise InputError(
                f"DetourParameters.speed_fraction must be at most 1; got {self.speed_fraction!r}"
            )


class ReachDetour:
    """Stall detection, a goal pose by bounded least squares, and the joint-space motion to it.

    The maths and the rules are in this module's docstring.

    Args:
        kinematics: the end effector's position and Jacobian (the tracker's).
        limits: the joint limits the goal keeps :attr:`DetourParameters.margin` inside of (a
            continuous joint is bounded by its range too: the goal is a pose, not a turn count).
        parameters: ``None`` takes :class:`DetourParameters`' defaults.

    Raises:
        InputError: a margin that leaves a joint no room.
    """

    def __init__(
        self,
        kinematics: EndEffectorKinematics,
        limits: JointLimits,
        parameters: DetourParameters | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.parameters = DetourParameters() if parameters is None else parameters
        margin = self.parameters.margin
        self.lower = np.array(limits.lower) + margin
        self.upper = np.array(limits.upper) - margin
        if not np.all(self.lower < self.upper):
            raise InputError(
                f"DetourParameters.margin {margin!r} rad leaves a joint no room within "
                f"[{limits.lower}, {limits.upper}]"
            )
        self.top_speed = self.parameters.speed_fraction * min(limits.velocity)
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
    ) -> FloatArray | None:
        """This step's joint velocity towards the goal, rad/s, or ``None``: no detour.

        Args:
            q: the joints' estimate, ``(n,)`` rad (finite; checked by the tracker).
            position: the end effector at ``q``, 3 floats, m.
            target: the target, 3 floats, m.
            saturated: whether the last command was saturated.
            dt: s since the last call (> 0).
        """
        p = self.parameters
        self._clock += dt
        now = self._clock
        error = math.dist(position, target)
        if self.goal is not None:
            return self._heading(q, error, target, now, dt)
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
        goal = self.search(q, target)
        if goal is None:
            self._unreached = tuple(target)
            return None
        self._unreached = None
        self.goal = goal
        self.detours += 1
        self._started = now
        self._speed = 0.0
        history.clear()
        return self._heading(q, error, target, now, dt)

    def search(self, q: FloatArray, target: list[float]) -> FloatArray | None:
        """The pose nearest ``q`` (rad) that puts the end effector within
        :attr:`DetourParameters.goal_tolerance` of ``target`` (m), inside the limits by the
        margin; ``None`` if none of the searches finds one. Calls the kinematics."""
        self.searches += 1
        aim = np.asarray(target, dtype=float)
        kinematics = self.kinematics

        def residual(x: FloatArray) -> FloatArray:
            offset: FloatArray = np.asarray(kinematics(x)[0]) - aim
            return offset

        def jacobian(x: FloatArray) -> FloatArray:
            return np.array(kinematics(x)[1])

        best: FloatArray | None = None
        nearest = math.inf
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
            distance = float(np.linalg.norm(fit.x - q))
            if distance < nearest:
                best, nearest = fit.x, distance
        if best is not None:
            self._goal_position = np.asarray(kinematics(best)[0], dtype=float)
        return best

    def _heading(
        self, q: FloatArray, error: float, target: list[float], now: float, dt: float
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
            goal = self.search(q, target)
            done = goal is None
        if done or goal is None:
            self.goal = None
            self._history.clear()
            return None
        self.goal = goal
        way = goal - q
        left = float(np.max(np.abs(way)))
        speed = min(
            self._speed + p.acceleration * dt,
            math.sqrt(2.0 * p.acceleration * left),
            self.top_speed,
        )
        self._speed = speed
        velocity: FloatArray = way * (speed / left)
        return velocity
