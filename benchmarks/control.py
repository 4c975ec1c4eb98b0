"""Speed of one control step: Pinocchio's Jacobian + damped least squares, and the same on numpy.

Run: ``make bench`` (or ``python benchmarks/control.py [--repeats N] [--steps N]``). Replays the
states of a kinematic closed loop on the original sphere (estimated joints, target and its
velocity, one every 1/30 s) through :meth:`TargetTracker.step`, once with the end effector's
position and Jacobian from Pinocchio (the default) and once from the report's hand-written
numpy K(q), J(q), and prints the median time per step of each, their ratio, and the time of the
kinematics call alone, all in one process.
Goal: the step with Pinocchio within 10 µs (median).
"""

import argparse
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
    TargetTracker,
)
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.trajectories import original_sphere

GOAL_US = 10.0
DT = 1.0 / 30.0
PINOCCHIO = "step, Pinocchio J + DLS"
NUMPY = "step, numpy J(q) + DLS"

State = tuple[FloatArray, FloatArray, FloatArray]
"""One step's inputs: estimated joints (rad), target position (m) and velocity (m/s)."""


@dataclass(frozen=True)
class Timing:
    """Median time of one call of one method."""

    method: str
    median_us: float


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
    """Time both steps and both kinematics calls over ``steps`` recorded states."""
    arm = ArmModel()
    states = closed_loop_states(steps, arm)

    def replay(tracker: TargetTracker) -> Callable[[], None]:
        step = tracker.step

        def work() -> None:
            for q, target, velocity in states:
                step(q, target, velocity, DT)

        return work

    def kinematics_only(kinematics: EndEffectorKinematics) -> Callable[[], None]:
        def work() -> None:
            for q, _, _ in states:
                kinematics(q)

        return work

    timings = [
        Timing(name, median_us_per_call(replay(tracker), len(states), repeats))
        for name, tracker in trackers(arm).items()
    ]
    timings += [
        Timing(name, median_us_per_call(kinematics_only(source), len(states), repeats))
        for name, source in (
            ("kinematics only, Pinocchio", PinocchioEndEffector(arm)),
            ("kinematics only, numpy", AnalyticEndEffector()),
        )
    ]
    return timings


def report(timings: list[Timing]) -> str:
    """The timings as a table, with each one's ratio to the Pinocchio step."""
    baseline = next(t.median_us for t in timings if t.method == PINOCCHIO)
    width = max(len(t.method) for t in timings)
    lines = [f"{'method':<{width}}  {'median µs':>10}  {'÷ Pinocchio step':>17}"]
    for t in timings:
        lines.append(f"{t.method:<{width}}  {t.median_us:10.2f}  {t.median_us / baseline:16.2f}x")
    verdict = "meets" if baseline <= GOAL_US else "MISSES"
    lines.append(
        f"\ncontrol step with Pinocchio: {baseline:.2f} µs median ({verdict} the goal of "
        f"{GOAL_US:.0f} µs)"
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
