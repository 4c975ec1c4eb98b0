"""Speed of the arm's kinematics: ArmModel against raw Pinocchio and the hand-written numpy K, J.

Run: ``ivr-pin bench`` (all of them), or ``python -m ivr_pin.runs.benchmarks.kinematics
[--repeats N]``. Prints the median
time per configuration of frame position + Jacobian of the end effector, for one q and for a
batch of 10 000, and each one's ratio to the raw Pinocchio calls measured in the same run.
Goal: ArmModel's one-q position + Jacobian within 3x of the raw Pinocchio calls.
"""

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ivr_pin import ArmModel, analytic

GOAL_RATIO = 3.0
FRAME = "end_effector"


@dataclass(frozen=True)
class Timing:
    """Median time per configuration of one way of computing p(q) and J(q)."""

    case: str
    method: str
    median_us: float


def median_us_per_q(
    work: Callable[[], object], qs_per_call: int, calls: int, repeats: int
) -> float:
    """Median over ``repeats`` of the mean time of ``calls`` calls of ``work``, per q, in µs."""
    work()  # warm caches and lazy imports outside the timing
    samples = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        for _ in range(calls):
            work()
        samples.append((time.perf_counter_ns() - start) / (calls * qs_per_call) / 1e3)
    return statistics.median(samples)


PositionAndJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def methods(arm: ArmModel) -> dict[str, PositionAndJacobian]:
    """The three ways of computing (p(q), J(q)) of the end effector that are compared."""
    model, data = arm.model, arm.data
    frame_id = arm.frame_id(FRAME)
    world_aligned = pin.LOCAL_WORLD_ALIGNED

    def arm_model(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return arm.frame_position(q, FRAME), arm.frame_jacobian(q, FRAME)

    def raw_pinocchio(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.forwardKinematics(model, data, q)
        position = pin.updateFramePlacement(model, data, frame_id).translation.copy()
        return position, pin.computeFrameJacobian(model, data, q, frame_id, world_aligned)[:3]

    def hand_numpy(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return analytic.fk(q), analytic.jacobian(q)

    return {"ArmModel": arm_model, "raw Pinocchio": raw_pinocchio, "numpy K(q), J(q)": hand_numpy}


def run(repeats: int = 31, batch: int = 10_000) -> list[Timing]:
    """Time every method, for one q and for a batch of ``batch`` configurations."""
    arm = ArmModel()
    rng = np.random.default_rng(0)
    q = rng.uniform(arm.lower, arm.upper)
    qs = rng.uniform(arm.lower, arm.upper, size=(batch, arm.nq))
    arm_model, raw_pinocchio, hand_numpy = methods(arm).values()

    one = {name: (lambda method=method: method(q)) for name, method in methods(arm).items()}
    many = {
        "ArmModel (loop)": lambda: [arm_model(x) for x in qs],
        "raw Pinocchio (loop)": lambda: [raw_pinocchio(x) for x in qs],
        "numpy K(q), J(q) (vectorised)": lambda: hand_numpy(qs),
    }
    timings = [
        Timing("one q", name, median_us_per_q(work, 1, 2000, repeats)) for name, work in one.items()
    ]
    timings += [
        Timing(f"batch of {batch}", name, median_us_per_q(work, batch, 1, max(5, repeats // 4)))
        for name, work in many.items()
    ]
    return timings


def report(timings: list[Timing]) -> str:
    """The timings as a table, with each one's ratio to raw Pinocchio in the same case."""
    baseline = {t.case: t.median_us for t in timings if t.method.startswith("raw Pinocchio")}
    width = max(len(t.method) for t in timings)
    lines = [f"{'case':<16}  {'method':<{width}}  {'median µs/q':>12}  {'÷ raw Pinocchio':>16}"]
    for t in timings:
        ratio = t.median_us / baseline[t.case]
        lines.append(f"{t.case:<16}  {t.method:<{width}}  {t.median_us:12.3f}  {ratio:15.2f}x")
    one_q = {t.method: t.median_us for t in timings if t.case == "one q"}
    ratio = one_q["ArmModel"] / one_q["raw Pinocchio"]
    verdict = "meets" if ratio <= GOAL_RATIO else "MISSES"
    lines.append(
        f"\nArmModel one-q position + Jacobian: {ratio:.2f}x raw Pinocchio "
        f"({verdict} the goal of {GOAL_RATIO:.0f}x)"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=31, help="timed repeats per method")
    parser.add_argument("--batch", type=int, default=10_000, help="configurations in the batch")
    args = parser.parse_args()
    print(report(run(args.repeats, args.batch)))


if __name__ == "__main__":
    main()
