"""Speed of one control step: Pinocchio's Jacobian + damped least squares, and the same on numpy.

Run: ``ivr-pin bench`` (all of them), or ``python -m ivr_pin.runs.benchmarks.control [--repeats N]
[--steps N]``. Replays the
states of a kinematic closed loop on the original sphere (estimated joints, target and its
velocity, one every 1/30 s) through :meth:`TargetTracker.step`, once with the end effector's
position and Jacobian from Pinocchio (the default) and once from the report's hand-written
numpy K(q), J(q), and prints the median time per step of each, their ratio, the time of the
kinematics call alone, and of the kinematics and the damped least squares within the limits
(``ResolvedRate.solve``) without the rest of the step (the PID, the input checks, the command
object), all in one process.
Goal: the step with Pinocchio (its Jacobian + damped least squares) within 10 µs (median).
"""

import argparse
import functools
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ivr_pin import ArmModel
from ivr_pin.control import (
    AnalyticEndEffector,
    EndEffectorKinematics,
    PinocchioEndEffector,
    ResolvedRate,
    TargetTracker,
)
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.trajectories import original_sphere

GOAL_US = 10.0
DT = 1.0 / 30.0
PINOCCHIO = "step, Pinocchio J + DLS"
NUMPY = "step, numpy J(q) + DLS"
CORE = "J + DLS only, Pinocchio"
KP = 10.0  # /s, the default gains' proportional part, for the task velocity of the core

State = tuple[FloatArray, FloatArray, FloatArray]
"""One step's inputs: estimated joints (rad), target position (m) and velocity (m/s)."""


@dataclass(frozen=True)
class Timing:
    """Median time of one call of one method, over all the states and over each kind of step.

    Attributes:
        method: what was timed.
        median_us: median over every call, µs.
        tracking_us: median over the steps that met their task velocity, µs.
        limited_us: median over the saturated steps (target out of reach: a joint on its limit,
            the velocity scaled, the damping on), µs.
    """

    method: str
    median_us: float
    tracking_us: float
    limited_us: float


def median_us_per_call(work: Callable[[], object], calls_per_work: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time of one of ``calls_per_work`` calls, in µs."""
    work()  # warm caches and lazy imports outside the timing
    samples = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        work()
        samples.append((time.perf_counter_ns() - start) / calls_per_work / 1e3)
    return statistics.median(samples)


def closed_loop_states(steps: int, arm: ArmModel) -> list[State]:
    """``steps`` inputs of a kinematic closed loop (the arm follows each command exactly) that
    tracks the original sphere from the end of a 5 s approach from q = 0."""
    sphere = original_sphere()
    tracker = TargetTracker(arm)
    q = np.zeros(arm.nq)
    states: list[State] = []
    start = round(5.0 / DT)
    for k in range(start + steps):
        t = k * DT
        target = sphere(t)
        velocity = (sphere(t + 1e-4) - sphere(t - 1e-4)) / 2e-4
        if k >= start:
            states.append((q, target, velocity))
        q = tracker.step(q, target, velocity, DT).q
    return states


def trackers(arm: ArmModel) -> dict[str, TargetTracker]:
    """The two controllers compared: the same step on two sources of the same p(q), J(q)."""
    return {
        PINOCCHIO: TargetTracker(arm),
        NUMPY: TargetTracker(arm, kinematics=AnalyticEndEffector()),
    }


def run(repeats: int = 31, steps: int = 900) -> list[Timing]:
    """Time both steps and both kinematics calls over ``steps`` recorded states.

    Every call is timed on its own (``perf_counter_ns``, whose own cost is in the figures), the
    methods take turns pass by pass (state by state, the numpy method's allocations would evict
    the other's caches), and the medians are over all ``repeats × steps`` calls: a machine busy
    with other work slows some calls, not the median.
    """
    arm = ArmModel()
    states = closed_loop_states(steps, arm)
    limited = [TargetTracker(arm).step(*state, DT).saturated for state in states]
    steppers = {name: tracker.step for name, tracker in trackers(arm).items()}
    sources: dict[str, EndEffectorKinematics] = {
        "kinematics only, Pinocchio": PinocchioEndEffector(arm),
        "kinematics only, numpy": AnalyticEndEffector(),
    }
    methods: dict[str, Callable[[State], object]] = {
        name: functools.partial(_call_step, step) for name, step in steppers.items()
    }
    methods |= {
        name: functools.partial(_call_kinematics, source) for name, source in sources.items()
    }
    rate = TargetTracker(arm).rate
    methods[CORE] = functools.partial(_call_core, PinocchioEndEffector(arm), rate)
    methods["J + DLS only, numpy"] = functools.partial(_call_core, AnalyticEndEffector(), rate)
    samples: dict[str, list[float]] = {name: [] for name in methods}
    clock = time.perf_counter_ns
    for repeat in range(repeats + 1):  # the first pass warms caches and is dropped
        for name, method in methods.items():
            times = samples[name] if repeat else []
            for state in states:
                start = clock()
                method(state)
                times.append((clock() - start) / 1e3)
    timings = []
    kinds = limited * repeats
    for name, flat in samples.items():
        timings.append(
            Timing(
                name,
                statistics.median(flat),
                statistics.median([t for t, hard in zip(flat, kinds, strict=True) if not hard]),
                statistics.median([t for t, hard in zip(flat, kinds, strict=True) if hard]),
            )
        )
    return timings


def _call_step(
    step: Callable[[FloatArray, FloatArray, FloatArray, float], object], state: State
) -> None:
    step(*state, DT)


def _call_kinematics(source: EndEffectorKinematics, state: State) -> None:
    source(state[0])


def _call_core(source: EndEffectorKinematics, rate: ResolvedRate, state: State) -> None:
    """The Jacobian and the damped least squares within the limits, for v = ṗ* + Kp (p* − p)."""
    q, target, velocity = state
    position, jacobian = source(q)
    v = (
        velocity[0] + KP * (target[0] - position[0]),
        velocity[1] + KP * (target[1] - position[1]),
        velocity[2] + KP * (target[2] - position[2]),
    )
    rate.solve(jacobian, v, q, DT, np.empty(2 * q.shape[0]))


def report(timings: list[Timing]) -> str:
    """The timings as a table, with each one's ratio to the Pinocchio step."""
    baseline = next(t.median_us for t in timings if t.method == PINOCCHIO)
    width = max(len(t.method) for t in timings)
    lines = [
        f"{'method':<{width}}  {'median µs':>10}  {'÷ Pinocchio step':>17}  "
        f"{'tracking µs':>12}  {'at a limit µs':>14}"
    ]
    for t in timings:
        lines.append(
            f"{t.method:<{width}}  {t.median_us:10.2f}  {t.median_us / baseline:16.2f}x  "
            f"{t.tracking_us:12.2f}  {t.limited_us:14.2f}"
        )
    core = next((t.median_us for t in timings if t.method == CORE), float("nan"))
    lines.append(
        f"\nPinocchio's Jacobian + damped least squares: {core:.2f} µs median "
        f"({'meets' if core <= GOAL_US else 'MISSES'} the goal of {GOAL_US:.0f} µs); the whole "
        f"controller step (also the PID, the input checks, the command): {baseline:.2f} µs "
        f"({'within' if baseline <= GOAL_US else 'over'} {GOAL_US:.0f} µs)"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=31, help="timed passes per method")
    parser.add_argument("--steps", type=int, default=900, help="recorded states per pass")
    args = parser.parse_args()
    print(report(run(args.repeats, args.steps)))


if __name__ == "__main__":
    main()
