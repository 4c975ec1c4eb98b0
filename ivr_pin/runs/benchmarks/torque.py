"""Speed of one torque-level control step, against the Pinocchio calls it is made of and PlaCo.

Run: ``ivr-pin bench --only torque``, or ``python -m ivr_pin.runs.benchmarks.torque``. Records
the states of a torque loop on Pinocchio's own dynamics (the operational-space controller on
the within-reach orbit, integrated by ABA at 2 ms) and replays them through each method, the
methods taking turns pass by pass, every call timed on its own:

- the Pinocchio terms a step needs (``crba``, ``nonLinearEffects``, the frame's Jacobian and
  classical acceleration), alone: the baseline, what no controller on Pinocchio can undercut;
- :class:`~ivr_pin.control.operational_space.OperationalSpaceController.step`, the end effector
  alone and with the joint margins as a lower level;
- :class:`~ivr_pin.control.torque_qp.TorqueQP.step`, strict and weighted with daqp and strict
  with OSQP, with the joint margins as a lower level;
- :class:`~ivr_pin.control.torque_tracker.TorqueTracker.step`, the whole stack (the clearance
  task measured against a box near the arm, the margins);
- PlaCo's ``DynamicsSolver`` (the anchor, in its own environment, ``make anchor``): its solve
  time as its server measures it, and the round trip through the pipe; left out, and said so,
  where the anchor's environment is missing.

Goals (issue 15): the operational-space step ≤ 20 µs and the torque QP ≤ 50 µs median.
"""

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ivr_pin.control.operational_space import OperationalSpaceController, frame_dynamics
from ivr_pin.control.torque_qp import TorqueQP
from ivr_pin.control.torque_tracker import TorqueTracker
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

GOALS_US = {
    "operational space, end effector": 20.0,
    "torque QP strict (daqp), + joint margins": 50.0,
}
"""The issue's goals by method, µs (median)."""
BASELINE = "Pinocchio terms alone (M, h, J, J̇q̇)"
STEP_S = 0.002

State = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
"""One step's inputs: q (rad), v (rad/s), the target's position (m), velocity, acceleration."""


@dataclass(frozen=True)
class Timing:
    """Median time of one method per call.

    Attributes:
        method: what was timed.
        median_us: median over every call, µs.
        p99_us: 99th percentile, µs.
    """

    method: str
    median_us: float
    p99_us: float


def recorded_states(steps: int, arm: ArmModel) -> list[State]:
    """``steps`` states of the operational-space controller tracking the within-reach orbit on
    Pinocchio's dynamics (ABA, semi-implicit Euler at 2 ms), from q = (0.3, 0.5, -0.4, 0.8)."""
    from ivr_pin.resources import data_dir
    from ivr_pin.scenario import load_scenario

    sphere = load_scenario(data_dir("sim") / "scenarios" / "within-reach.toml").sphere
    controller = OperationalSpaceController(arm)
    data = arm.model.createData()
    q = np.array([0.3, 0.5, -0.4, 0.8])
    v = np.zeros(arm.nq)
    states: list[State] = []
    h = 1e-4
    for k in range(steps):
        t = k * STEP_S
        target = np.asarray(sphere(t), dtype=np.float64)
        velocity = (np.asarray(sphere(t + h)) - np.asarray(sphere(t - h))) / (2 * h)
        acceleration = (np.asarray(sphere(t + h)) - 2 * target + np.asarray(sphere(t - h))) / h**2
        states.append((q.copy(), v.copy(), target, velocity, acceleration))
        tau = controller.step(q, v, target, velocity, acceleration).tau
        v = v + STEP_S * pin.aba(arm.model, data, q, v, tau)
        q = q + STEP_S * v
    return states


def _pinocchio_terms(arm: ArmModel) -> Callable[[State], object]:
    """The Pinocchio pass both torque-level controllers start with
    (:func:`~ivr_pin.control.operational_space.frame_dynamics`), alone."""
    model, data = arm.model, arm.model.createData()
    frame = arm.frame_id("end_effector")
    return lambda state: frame_dynamics(model, data, frame, state[0], state[1])


def methods(arm: ArmModel, states: list[State]) -> dict[str, Callable[[State], object]]:
    """Every method timed, by name (the anchor's apart: :func:`anchor_timings`). The joint
    margins' level of each state is made beforehand: the controllers' rows time the step on
    the levels it is given (the tracker's row times building them too)."""
    osc = OperationalSpaceController(arm)
    margins = TorqueTracker(arm).margins
    assert margins is not None
    levels = {id(state[0]): [margins.level(state[0])] for state in states}
    stack = TorqueTracker(arm)
    # a box 1.2 m above the green sphere of the start pose: the clearance task is measured
    box = arm.frame_position(np.array([0.3, 0.5, -0.4, 0.8]), "green") + np.array([0, 0, 1.2])

    def with_margins(state: State) -> object:
        return osc.step(*state, levels[id(state[0])])

    strict, weighted = TorqueQP(arm), TorqueQP(arm, strict=False)
    osqp = TorqueQP(arm, solver="osqp")

    def qp(controller: TorqueQP) -> Callable[[State], object]:
        return lambda state: controller.step(*state, levels[id(state[0])])

    def whole_stack(state: State) -> object:
        return stack.step(*state, obstacle=box)

    return {
        BASELINE: _pinocchio_terms(arm),
        "operational space, end effector": lambda state: osc.step(*state),
        "operational space, + joint margins": with_margins,
        "torque QP strict (daqp), + joint margins": qp(strict),
        "torque QP weighted (daqp), + joint margins": qp(weighted),
        "torque QP strict (OSQP), + joint margins": qp(osqp),
        "torque tracker, whole stack (clearance, margins)": whole_stack,
    }


def anchor_timings(states: list[State]) -> tuple[list[Timing], str]:
    """PlaCo's solve time (its server's clock) and the pipe's round trip over ``states``; none,
    with the reason, where the anchor's environment is missing."""
    from ivr_pin.runs.placo_anchor import AnchorUnavailable, PlacoAnchor

    try:
        anchor = PlacoAnchor()
    except AnchorUnavailable as error:
        return [], f"PlaCo left out: {error}"
    solves, trips = [], []
    with anchor:
        for state in states:
            began = time.perf_counter_ns()
            solution = anchor.solve(*state)
            trips.append((time.perf_counter_ns() - began) / 1e3)
            solves.append(solution.solve_s * 1e6)
    return [
        Timing("PlaCo DynamicsSolver, solve (its server's clock)", *_stats(solves)),
        Timing("PlaCo DynamicsSolver, round trip through the pipe", *_stats(trips)),
    ], ""


def _stats(values: list[float]) -> tuple[float, float]:
    return statistics.median(values), float(np.percentile(values, 99))


def run(repeats: int = 11, steps: int = 1000) -> tuple[list[Timing], str]:
    """Time every method over ``steps`` recorded states, ``repeats`` passes each (the first
    pass warms caches and is dropped); the anchor once over the states. Returns the timings and a
    note (why the anchor is missing, or empty)."""
    arm = ArmModel()
    states = recorded_states(steps, arm)
    timed = methods(arm, states)
    samples: dict[str, list[float]] = {name: [] for name in timed}
    clock = time.perf_counter_ns
    # pass by pass, as the control benchmark does: a method's pass over the states, then the
    # next's (state by state, the whole stack's coal calls and allocations would evict the
    # others' caches between every two calls)
    for repeat in range(repeats + 1):
        for name, method in timed.items():
            for state in states:
                start = clock()
                method(state)
                if repeat:
                    samples[name].append((clock() - start) / 1e3)
    timings = [Timing(name, *_stats(values)) for name, values in samples.items()]
    anchor, note = anchor_timings(states)
    return timings + anchor, note


def report(timings: list[Timing], note: str) -> str:
    """The timings as a table, each against the Pinocchio terms alone."""
    base = next(t.median_us for t in timings if t.method == BASELINE)
    width = max(len(t.method) for t in timings)
    lines = [f"{'method':<{width}}  {'median µs':>10}  {'p99 µs':>8}  {'÷ Pinocchio':>12}"]
    for t in timings:
        goal = GOALS_US.get(t.method)
        verdict = (
            ""
            if goal is None
            else f"  goal ≤ {goal:g} µs: " + ("met" if t.median_us <= goal else "MISSED")
        )
        lines.append(
            f"{t.method:<{width}}  {t.median_us:10.2f}  {t.p99_us:8.2f}  "
            f"{t.median_us / base:11.2f}x{verdict}"
        )
    if note:
        lines.append(note)
    return "\n".join(lines)


def main() -> None:
    timings, note = run()
    print(report(timings, note))


if __name__ == "__main__":
    main()
