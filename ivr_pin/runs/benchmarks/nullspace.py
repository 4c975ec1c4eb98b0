"""Speed of one null-space control step, ours against pink's differential IK on the same problem.

Run: ``ivr-pin bench`` (all of them), or ``python -m ivr_pin.runs.benchmarks.nullspace [--repeats N]
[--steps N] [--variant NAME]``. Replays the states of a kinematic closed loop (the arm follows
each command exactly) that tracks the original sphere with the green joint kept from the box
(:class:`TargetTracker` with ``null_space=null_space_controller(variant, ...)``, from q = 0,
recorded after a 5 s approach, one state every 1/30 s). Each state is the estimated joints
:math:`q` (rad), the PID's task velocity :math:`v` (m/s) and the box's centre (m, base frame).

Every method times **one controller step from** :math:`(q, v, p_{box})` **to** :math:`\\dot q`:

- ours (the projector; the weighted and the strict QP with the default solver, which answers a
  stage by the active-set method from the previous tick's answer and by a persistent OSQP
  problem where that fails (:mod:`ivr_pin.control.hierarchical_qp`); and the same QPs through
  ``qpsolvers`` with ``"osqp"`` and ``"daqp"``, rebuilt each tick): Pinocchio's
  position Jacobian of the end effector (frame ``red``), the clearance task at the green frame
  (its own Pinocchio kinematics, the distance, the gradient, the secondary velocity
  :math:`\\dot q_0`), and the controller's ``step`` (bounds, solve, polish, checks, the command);
- pink: ``Configuration.update(q)`` (forward kinematics, every joint Jacobian, the frame
  placements), the clearance velocity :math:`\\dot q_0` as ours (pink has no such task), the
  targets set (a ``FrameTask("red", position_cost=1, orientation_cost=0)`` at
  :math:`p + v\\,\\Delta t` with the frame's own orientation, a ``PostureTask`` of cost
  :math:`\\sqrt{w_2/w_1} = 0.01` at :math:`q + \\dot q_0\\Delta t`), and
  ``pink.solve_ik(..., solver="daqp" | "osqp")`` (its limit check, the QP's assembly, qpsolvers,
  the solver).

So pink solves our *weighted* QP, :math:`\\min \\lVert J\\dot q - v\\rVert^2 + (w_2/w_1)
\\lVert\\dot q - \\dot q_0\\rVert^2 + (\\rho/w_1)\\lVert\\dot q\\rVert^2` (its damping set to
:math:`\\rho\\,\\Delta t^2`, its cost being on :math:`\\Delta q = \\dot q\\,\\Delta t`), within
the same step bounds (its configuration limit with gain 1, so that a joint may reach its limit
in one step as ours may, and the URDF's velocity limits). Two differences remain: our damping
near singularities, :math:`\\lambda^2\\lVert\\dot q\\rVert^2` for :math:`\\sigma_{min} < 1` m/rad,
is not in pink's problem; and pink's frame task is the SE(3) logarithm of the pose error, whose
linear rows' Jacobian (through ``Jlog6``) couples the frame's rotation in by
:math:`O(\\lVert v\\rVert\\Delta t)`, so pink's :math:`\\dot q` differs from our weighted QP's by
that order (the end effector's direction agrees to a cosine above 0.9999, which
``tests/unit/test_benchmarks.py`` checks). ``qpsolvers``' OSQP runs at pink's (loose) defaults
inside pink and at 1e-10 in ours.

Every call is timed on its own with ``perf_counter_ns``; the methods take turns pass by pass
(a pass is one method over every state, in order, so a persistent solver warm-starts from the
previous tick as in the loop); the first pass is dropped and the medians are over all
``repeats × steps`` calls, in this one process. Printed: each method's median, its ratio to
pink with daqp, and whether the goals hold.
Goals: the projector within 15 µs, each QP with the default solver (the methods labelled
"persistent OSQP") within 30 µs (median per step).
"""

import argparse
import math
import statistics
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pink  # type: ignore[import-untyped]
import pinocchio as pin
from pink.limits import ConfigurationLimit, VelocityLimit  # type: ignore[import-untyped]
from pink.tasks import FrameTask, PostureTask  # type: ignore[import-untyped]
from qpsolvers.warnings import SparseConversionWarning

from ivr_pin import ArmModel
from ivr_pin.control import (
    PERSISTENT_OSQP,
    Clearance,
    JointLimits,
    NullSpaceProjector,
    PinocchioEndEffector,
    QPWeights,
    StrictQP,
    TargetTracker,
    WeightedQP,
)
from ivr_pin.control.variants import null_space_controller
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.trajectories import original_box, original_sphere

DT = 1.0 / 30.0
PROJECTOR = "projector"
WEIGHTED = "weighted QP, persistent OSQP"
STRICT = "strict QP, persistent OSQP"
PINK_DAQP = "pink, daqp"
PINK_OSQP = "pink, osqp"
GOALS_US = {PROJECTOR: 15.0, WEIGHTED: 30.0, STRICT: 30.0}
APPROACH = 5.0  # s from q = 0 before recording


@dataclass(frozen=True, eq=False)
class State:
    """One step's inputs.

    Attributes:
        q: the joints, ``(4,)`` rad.
        v: the primary task velocity (the tracker's PID command), ``(3,)`` m/s.
        obstacle: the box's centre, ``(3,)`` m, base frame.
    """

    q: FloatArray
    v: FloatArray
    obstacle: FloatArray


Method = Callable[[State], FloatArray]
"""One controller step: a state to the joint velocities :math:`\\dot q`, ``(4,)`` rad/s."""


def closed_loop_states(steps: int, arm: ArmModel, variant: str = "qp-strict") -> list[State]:
    """``steps`` states of a kinematic closed loop with ``variant``'s null-space controller on
    the original sphere and box, from the end of a 5 s approach from q = 0."""
    sphere, box = original_sphere(), original_box()
    tracker = TargetTracker(
        arm, null_space=null_space_controller(variant, JointLimits.from_arm(arm))
    )
    q = np.zeros(arm.nq)
    states: list[State] = []
    start = round(APPROACH / DT)
    for k in range(start + steps):
        t = k * DT
        velocity = (sphere(t + 1e-4) - sphere(t - 1e-4)) / 2e-4
        obstacle = np.asarray(box(t), dtype=np.float64)
        command = tracker.step(q, sphere(t), velocity, DT, obstacle=obstacle)
        if k >= start:
            states.append(State(q, command.task_velocity.copy(), obstacle))
        q = command.q.copy()
    return states


class OurStep:
    """Ours: the end effector's Jacobian, the clearance velocity, the controller's step.

    Args:
        arm: the model (its ``Data`` is this method's workspace).
        controller: a :class:`NullSpaceProjector`, :class:`WeightedQP` or :class:`StrictQP`.
    """

    def __init__(self, arm: ArmModel, controller: NullSpaceProjector | WeightedQP | StrictQP):
        self.kinematics = PinocchioEndEffector(arm)
        self.clearance = Clearance(arm)
        self.controller = controller

    def __call__(self, state: State) -> FloatArray:
        """:math:`\\dot q` for ``state``, rad/s."""
        q = state.q
        _, jacobian = self.kinematics(q)  # a fresh array: the clearance's kinematics keep it
        dq0 = self.clearance.evaluate(q, state.obstacle).velocity
        return self.controller.step(jacobian, state.v, dq0, q, DT).dq


class PinkStep:
    """pink's differential IK on our weighted QP's problem (see the module docstring).

    Args:
        arm: the model (pink's ``Configuration`` gets its own ``Data``).
        solver: the QP solver pink calls through qpsolvers (``"daqp"``, ``"osqp"``).
    """

    def __init__(self, arm: ArmModel, solver: str) -> None:
        weights = QPWeights()
        model = arm.model
        self.solver = solver
        self.configuration = pink.Configuration(model, model.createData(), np.zeros(arm.nq))
        self.frame = "red"
        self.task = FrameTask(self.frame, position_cost=1.0, orientation_cost=0.0)
        self.posture = PostureTask(cost=math.sqrt(weights.secondary / weights.primary))
        self.tasks = [self.task, self.posture]
        self.limits = [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)]
        self.damping = weights.regularisation / weights.primary * DT * DT
        # the clearance on a model Data of its own: pink reads its Data after update()
        self.clearance = Clearance(ArmModel.from_pinocchio(model))

    def __call__(self, state: State) -> FloatArray:
        """:math:`\\dot q` for ``state``, rad/s."""
        q = state.q
        configuration = self.configuration
        dq0 = self.clearance.evaluate(q, state.obstacle).velocity
        configuration.update(q)
        pose = configuration.get_transform_frame_to_world(self.frame)
        self.task.set_target(pin.SE3(pose.rotation, pose.translation + state.v * DT))
        self.posture.set_target(q + dq0 * DT)
        with warnings.catch_warnings():
            # qpsolvers' OSQP backend warns on every call with osqp 1.1 (see qp_by_name),
            # and again for pink's dense matrices, which it converts to sparse ones (timed)
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            warnings.simplefilter("ignore", SparseConversionWarning)
            velocity: FloatArray = pink.solve_ik(
                configuration,
                self.tasks,
                DT,
                solver=self.solver,
                damping=self.damping,
                limits=self.limits,
            )
        return velocity


def methods(arm: ArmModel) -> dict[str, Method]:
    """Every method timed, by name, each with its own model ``Data`` and solver state."""
    limits = JointLimits.from_arm(arm)

    def ours(kind: type[WeightedQP | StrictQP], solver: str) -> OurStep:
        return OurStep(ArmModel.from_pinocchio(arm.model), kind(limits, solver=solver))

    return {
        PROJECTOR: OurStep(ArmModel.from_pinocchio(arm.model), NullSpaceProjector(limits)),
        WEIGHTED: ours(WeightedQP, PERSISTENT_OSQP),
        STRICT: ours(StrictQP, PERSISTENT_OSQP),
        "weighted QP, qpsolvers osqp": ours(WeightedQP, "osqp"),
        "strict QP, qpsolvers osqp": ours(StrictQP, "osqp"),
        "weighted QP, qpsolvers daqp": ours(WeightedQP, "daqp"),
        "strict QP, qpsolvers daqp": ours(StrictQP, "daqp"),
        PINK_DAQP: PinkStep(arm, "daqp"),
        PINK_OSQP: PinkStep(arm, "osqp"),
    }


@dataclass(frozen=True)
class Timing:
    """One method's times.

    Attributes:
        method: what was timed.
        median_us: median over every call, µs.
        p90_us: the 90th percentile, µs.
    """

    method: str
    median_us: float
    p90_us: float


def run(repeats: int = 5, steps: int = 900, variant: str = "qp-strict") -> list[Timing]:
    """Time every method on ``steps`` recorded states, ``repeats`` passes each after a warm-up
    pass (see the module docstring)."""
    arm = ArmModel()
    states = closed_loop_states(steps, arm, variant)
    compared = methods(arm)
    samples: dict[str, list[float]] = {name: [] for name in compared}
    clock = time.perf_counter_ns
    for repeat in range(repeats + 1):  # the first pass warms caches and is dropped
        for name, method in compared.items():
            times = samples[name] if repeat else []
            for state in states:
                start = clock()
                method(state)
                times.append((clock() - start) / 1e3)
    return [
        Timing(name, statistics.median(flat), statistics.quantiles(flat, n=10)[-1])
        for name, flat in samples.items()
    ]


def report(timings: list[Timing]) -> str:
    """The timings as a table with each one's ratio to pink with daqp, and the goals."""
    baseline = next(t.median_us for t in timings if t.method == PINK_DAQP)
    width = max(len(t.method) for t in timings)
    lines = [f"{'method':<{width}}  {'median µs':>10}  {'p90 µs':>8}  {'÷ pink, daqp':>13}  goal"]
    for t in timings:
        goal = GOALS_US.get(t.method)
        verdict = (
            "" if goal is None else f"≤ {goal:.0f} µs: {'met' if t.median_us <= goal else 'MISSED'}"
        )
        lines.append(
            f"{t.method:<{width}}  {t.median_us:10.2f}  {t.p90_us:8.2f}  "
            f"{t.median_us / baseline:12.3f}x  {verdict}"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed passes per method")
    parser.add_argument("--steps", type=int, default=900, help="recorded states per pass")
    parser.add_argument(
        "--variant", default="qp-strict", help="the controller of the recorded closed loop"
    )
    args = parser.parse_args()
    print(report(run(args.repeats, args.steps, args.variant)))


if __name__ == "__main__":
    main()
