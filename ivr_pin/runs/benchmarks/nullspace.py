"""Speed of one task-stack step, the three formulations and their solvers, against pink.

Run: ``ivr-pin bench`` (all of them), or ``python -m ivr_pin.runs.benchmarks.nullspace
[--repeats N] [--steps N]``. Replays the states of a kinematic closed loop (the arm follows each
command exactly) with the strict QP on ``sim/scenarios/box-sweep.toml``: the sphere circles within
reach in front of the arm while the box sweeps through the elbow's space, so that the clearance
level and its damper are active much of the time. States are recorded after a 3 s approach, one
every 1/30 s; each holds the joints :math:`q` (rad) and the shipped three-level stack at
:math:`q` as the tracker builds it (:class:`~ivr_pin.control.tracker.TargetTracker`): (1) the end
effector at the PID's velocity, (2) the whole arm's clearance from the box (a row per collision
geometry) with its velocity damper, (3) the joints' margins.

Every method times **one controller step from the stack to** :math:`\\dot q` (the rows are
built once per state, outside the timing; what building them costs is the row
``"clearance rows"``: the arm–box distances of every geometry by coal, their gradients and the
damper, :meth:`BoxClearanceTask.rows <ivr_pin.control.box_clearance_task.BoxClearanceTask.rows>`):

- the projector stack (:class:`~ivr_pin.control.stack_projector.StackProjector`, one compiled
  kernel);
- the strict QP (one stage per level) and the weighted QP, each with daqp (persistent workspaces,
  its C solver called from compiled code: :mod:`ivr_pin.control.daqp_native`; the strict QP's
  whole tick in one compiled call, :mod:`ivr_pin.control.strict_tick`) and with the persistent
  OSQP problem (:mod:`ivr_pin.control.stage_solvers`);
- pink, the reference: ``pink.solve_ik`` with daqp and with OSQP on a two-task weighted problem of
  the same size, the end effector (``FrameTask("red", position_cost=1, orientation_cost=0)`` at
  :math:`p + v\\,\\Delta t`) and a posture (``PostureTask``, cost :math:`\\sqrt{w_2}`), within the
  same step bounds (its configuration limit with gain 1 and the URDF's velocity limits), timed
  with its ``Configuration.update(q)``. pink has no clearance task or damper, so its problem is
  the stack's first level and a posture: the speed of a maintained differential-IK library on a
  problem of this size, not the same answer.

Every call is timed on its own with ``perf_counter_ns``; the methods take turns pass by pass (a
pass is one method over every state, in order, so a persistent solver warm-starts from the
previous tick as in the loop); the first pass is dropped and the medians are over all
``repeats × steps`` calls, in this one process. Printed: each method's median, its ratio to pink
with daqp, and whether the goals hold.
Goals (issue 14): the three-level projector within 20 µs, the three-level strict QP with daqp
within 40 µs (median per step); OSQP's figures beside them.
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
    BoxClearanceTask,
    JointLimits,
    JointMarginTask,
    LinearInequalities,
    PinocchioEndEffector,
    StackProjector,
    StrictStackQP,
    TargetTracker,
    TaskLevel,
    WeightedStackQP,
)
from ivr_pin.control.variants import null_space_controller
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.resources import data_dir
from ivr_pin.scenario import load_scenario

DT = 1.0 / 30.0
PROJECTOR = "projector, 3 levels"
STRICT_DAQP = "strict QP, daqp, 3 levels"
STRICT_OSQP = "strict QP, osqp, 3 levels"
WEIGHTED_DAQP = "weighted QP, daqp, 3 levels"
WEIGHTED_OSQP = "weighted QP, osqp, 3 levels"
ROWS = "clearance rows"
PINK_DAQP = "pink, daqp, 2 tasks"
PINK_OSQP = "pink, osqp, 2 tasks"
GOALS_US = {PROJECTOR: 20.0, STRICT_DAQP: 40.0}
APPROACH = 3.0  # s before recording
SCENARIO = "box-sweep"
POSTURE_WEIGHT = 1e-4  # pink's posture task's w₂


@dataclass(frozen=True, eq=False)
class State:
    """One step's inputs.

    Attributes:
        q: the joints, ``(4,)`` rad.
        v: the end effector's task velocity (the tracker's PID command), ``(3,)`` m/s.
        box: the box's centre, ``(3,)`` m, base frame.
        box_velocity: its velocity, ``(3,)`` m/s.
        levels: the stack at ``q``: end effector, clearance, margins.
        damper: the clearance damper's inequalities at ``q``.
    """

    q: FloatArray
    v: FloatArray
    box: FloatArray
    box_velocity: FloatArray
    levels: tuple[TaskLevel, ...]
    damper: LinearInequalities


Method = Callable[[State], FloatArray]
"""One controller step: a state to the joint velocities :math:`\\dot q`, ``(4,)`` rad/s."""


def closed_loop_states(steps: int, arm: ArmModel) -> list[State]:
    """``steps`` states of a kinematic closed loop with the strict QP on the box-sweep scenario,
    from the end of a 3 s approach from q = 0."""
    scenario = load_scenario(data_dir("sim") / "scenarios" / f"{SCENARIO}.toml")
    limits = JointLimits.from_arm(arm)
    tracker = TargetTracker(arm, null_space=null_space_controller("qp-strict", limits))
    clearance = BoxClearanceTask(arm)
    margins = JointMarginTask(limits)
    kinematics = PinocchioEndEffector(arm)
    q = np.zeros(arm.nq)
    tracker.reset(q)
    states: list[State] = []
    start = round(APPROACH / DT)
    h = 1e-4
    for k in range(start + steps):
        t = k * DT
        sphere = scenario.sphere(t)
        sphere_velocity = (scenario.sphere(t + h) - scenario.sphere(t - h)) / (2 * h)
        box = np.asarray(scenario.box(t), dtype=np.float64)
        box_velocity = (np.asarray(scenario.box(t + h)) - np.asarray(scenario.box(t - h))) / (2 * h)
        command = tracker.step(q, sphere, sphere_velocity, DT, box, box_velocity)
        if k >= start:
            _, jacobian = kinematics(q)
            v = command.task_velocity.copy()
            rows = clearance.rows(q, box, box_velocity)
            levels = (
                TaskLevel(jacobian.copy(), v, name="end effector"),
                rows.level,
                margins.level(q),
            )
            states.append(State(q, v, box, box_velocity, levels, rows.damper))
        q = command.q.copy()
    return states


class PinkStep:
    """pink's differential IK on the end effector and a posture (see the module docstring).

    Args:
        arm: the model (pink's ``Configuration`` gets its own ``Data``).
        solver: the QP solver pink calls through qpsolvers (``"daqp"``, ``"osqp"``).
    """

    def __init__(self, arm: ArmModel, solver: str) -> None:
        model = arm.model
        self.solver = solver
        self.configuration = pink.Configuration(model, model.createData(), np.zeros(arm.nq))
        self.frame = "red"
        self.task = FrameTask(self.frame, position_cost=1.0, orientation_cost=0.0)
        self.posture = PostureTask(cost=math.sqrt(POSTURE_WEIGHT))
        self.tasks = [self.task, self.posture]
        self.limits = [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)]

    def __call__(self, state: State) -> FloatArray:
        """:math:`\\dot q` for ``state``, rad/s."""
        configuration = self.configuration
        configuration.update(state.q)
        pose = configuration.get_transform_frame_to_world(self.frame)
        self.task.set_target(pin.SE3(pose.rotation, pose.translation + state.v * DT))
        self.posture.set_target(state.q)
        with warnings.catch_warnings():
            # qpsolvers' OSQP backend warns on every call with osqp 1.1, and again for pink's
            # dense matrices, which it converts to sparse ones (timed)
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            warnings.simplefilter("ignore", SparseConversionWarning)
            velocity: FloatArray = pink.solve_ik(
                configuration, self.tasks, DT, solver=self.solver, limits=self.limits
            )
        return velocity


def methods(arm: ArmModel) -> dict[str, Method]:
    """Every method timed, by name, each with its own solver state."""
    limits = JointLimits.from_arm(arm)
    projector = StackProjector(limits)
    stacks: dict[str, StrictStackQP | WeightedStackQP] = {
        STRICT_DAQP: StrictStackQP(limits, solver="daqp"),
        STRICT_OSQP: StrictStackQP(limits, solver="osqp"),
        WEIGHTED_DAQP: WeightedStackQP(limits, solver="daqp"),
        WEIGHTED_OSQP: WeightedStackQP(limits, solver="osqp"),
    }
    clearance = BoxClearanceTask(arm)

    def rows(state: State) -> FloatArray:
        return clearance.rows(state.q, state.box, state.box_velocity).level.target

    def qp(controller: StrictStackQP | WeightedStackQP) -> Method:
        return lambda state: controller.step(state.levels, state.q, DT, state.damper).dq

    compared: dict[str, Method] = {
        PROJECTOR: lambda state: projector.step(state.levels, state.q, DT).dq,
    }
    compared.update({name: qp(controller) for name, controller in stacks.items()})
    compared[ROWS] = rows
    compared[PINK_DAQP] = PinkStep(arm, "daqp")
    compared[PINK_OSQP] = PinkStep(arm, "osqp")
    return compared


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


def run(repeats: int = 5, steps: int = 900) -> list[Timing]:
    """Time every method on ``steps`` recorded states, ``repeats`` passes each after a warm-up
    pass (see the module docstring)."""
    arm = ArmModel()
    states = closed_loop_states(steps, arm)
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
    args = parser.parse_args()
    print(report(run(args.repeats, args.steps)))


if __name__ == "__main__":
    main()
