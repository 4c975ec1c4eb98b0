"""Speed of the arm–box distance: :class:`~ivr_pin.arm_clearance.ArmBoxClearance` against
Pinocchio's ``computeDistances`` over the same GeometryModel with the box added.

Run: ``ivr-pin bench`` (all of them), or ``python -m ivr_pin.runs.benchmarks.arm_box
[--repeats N]``. Two cases of 900 ticks each:

- **the world's run**: the original joint motion and the original box (the arm's true q and
  the box's centre at 30 Hz over 30 s, as ``ivr-pin track`` measures them, the box
  axis-aligned), where the closest geometry is a sphere 1.3–5 m from the box, so that coal
  measures no cylinder;
- **box near the arm**: the same configurations with a turned box of random size (half sizes
  0.1–0.4 m) centred 0.5–1.5 m from a random point of the arm's chain (about a third of them
  overlapping the arm, a cylinder the closest in three ticks of five), so that coal measures
  the cylinders the broad phase cannot rule out.

The methods, each one tick from (q, box centre, rotation) to the answer:

- ``evaluate`` (the closest geometry), ``evaluate_within`` (every geometry within 0.5 m, the
  controller's influence distance) and ``evaluate_all`` (all eight);
- the baseline, ``pin.computeDistances``: the box's placement set in the GeometryModel, every
  geometry placed and each of the eight pairs measured by coal (Pinocchio's loop, in C++), and
  the closest pair's answer read back;
- for scale, one bare ``coal.distance`` of the link-3 cylinder against the box (placed
  beforehand).

Every call is timed on its own with ``perf_counter_ns``; the methods take turns pass by pass
over the ticks; the first pass is dropped and the medians are over all ``repeats × 900`` calls,
in this one process. Goal: ``evaluate`` ≤ 10 µs median per tick in the world's run.
"""

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ivr_pin import ArmModel
from ivr_pin.arm_clearance import (
    EPA_ITERATIONS,
    EPA_TOLERANCE,
    GJK_TOLERANCE,
    ArmBoxClearance,
)
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.trajectories import original_box, original_joint_motion

GOAL_US = 10.0
WORLD = "the world's run"
NEAR = "box near the arm"
EVALUATE = "ArmBoxClearance.evaluate"
WITHIN = "ArmBoxClearance.evaluate_within (0.5 m)"
ALL = "ArmBoxClearance.evaluate_all"
COMPUTE_DISTANCES = "pin.computeDistances"
ONE_PAIR = "coal.distance, one cylinder"
BASELINE = COMPUTE_DISTANCES
INFLUENCE = 0.5  # m
RATE = 30.0  # Hz
TICKS = 900
_IDENTITY = np.eye(3)


@dataclass(frozen=True, eq=False)
class Tick:
    """One tick's inputs: joints ``q`` (4,) rad; the box's ``centre`` (3,) m, ``half_sizes``
    (3,) m and ``rotation`` (3, 3) (``None``: axis-aligned), in the base frame."""

    q: FloatArray
    centre: FloatArray
    half_sizes: tuple[float, float, float]
    rotation: FloatArray | None


@dataclass(frozen=True)
class Timing:
    """Median and 90th percentile of one method's time per tick in one case, µs."""

    case: str
    method: str
    median_us: float
    p90_us: float


def world_ticks(ticks: int = TICKS) -> list[Tick]:
    """The original joint motion and box, one tick every 1/30 s."""
    motion, box = original_joint_motion(), original_box()
    return [
        Tick(np.asarray(motion(t), dtype=np.float64), np.asarray(box(t), dtype=np.float64),
             BOX_HALF_SIZES, None)
        for t in (k / RATE for k in range(ticks))
    ]  # fmt: skip


def near_ticks(arm: ArmModel, ticks: int = TICKS, seed: int = 0) -> list[Tick]:
    """The world's configurations, each with a turned box of random size centred 0.5–1.5 m
    from a random point of the arm's chain."""
    rng = np.random.default_rng(seed)
    found = []
    for tick in world_ticks(ticks):
        frames = arm.frame_positions(tick.q)
        chain = [np.zeros(3), frames["blue"], frames["green"], frames["red"]]
        link = int(rng.integers(3))
        point = chain[link] + rng.uniform() * (chain[link + 1] - chain[link])
        direction = rng.normal(size=3)
        centre = point + rng.uniform(0.5, 1.5) * direction / np.linalg.norm(direction)
        half = tuple(float(h) for h in rng.uniform(0.1, 0.4, size=3))
        rotation, upper = np.linalg.qr(rng.normal(size=(3, 3)))
        rotation = rotation * np.sign(np.diag(upper))
        if np.linalg.det(rotation) < 0:
            rotation = -rotation
        found.append(Tick(tick.q, centre, (half[0], half[1], half[2]), rotation))
    return found


class ComputeDistances:
    """The baseline: Pinocchio's ``computeDistances`` over the arm's GeometryModel with the box
    added (a ``coal.Box`` on the universe, paired with every geometry), the closest pair's
    (distance, arm point, box point, normal) read back.

    Args:
        clearance: whose arm and GeometryModel to use.
    """

    def __init__(self, clearance: ArmBoxClearance) -> None:
        self.arm = clearance.arm
        self.data = self.arm.model.createData()
        self.geometry = clearance.geometry_model.clone()
        self._halves: tuple[float, float, float] | None = None
        self._results: list[coal.DistanceResult] = []
        self.box = self.geometry.addGeometryObject(
            pin.GeometryObject("box", 0, pin.SE3.Identity(), coal.Box(1.0, 1.0, 1.0))
        )
        for index in range(self.box):
            self.geometry.addCollisionPair(pin.CollisionPair(index, self.box))
        self.geometry_data = self.geometry.createData()
        self._box_object = self.geometry.geometryObjects[self.box]

    def _new_box(self, half_sizes: tuple[float, float, float]) -> None:
        # a new size is a new shape: the data's distance functors are made for the shapes
        self._box_object.geometry = coal.Box(*(2.0 * h for h in half_sizes))
        self.geometry_data = self.geometry.createData()
        for request in self.geometry_data.distanceRequests:
            request.enable_signed_distance = True
            request.gjk_tolerance = GJK_TOLERANCE
            request.epa_tolerance = EPA_TOLERANCE
            request.epa_max_iterations = EPA_ITERATIONS
        self._results = list(self.geometry_data.distanceResults)
        self._halves = half_sizes

    def __call__(self, tick: Tick) -> tuple[float, FloatArray, FloatArray, FloatArray]:
        if tick.half_sizes != self._halves:
            self._new_box(tick.half_sizes)
        rotation = _IDENTITY if tick.rotation is None else tick.rotation
        self._box_object.placement = pin.SE3(rotation, tick.centre)
        pin.computeDistances(self.arm.model, self.data, self.geometry, self.geometry_data, tick.q)
        distances = [r.min_distance for r in self._results]
        closest = self._results[distances.index(min(distances))]
        return (
            closest.min_distance,
            closest.getNearestPoint1(),
            closest.getNearestPoint2(),
            np.array(closest.normal),
        )


class OnePair:
    """For scale: one bare ``coal.distance`` of the link-3 cylinder (placed at q beforehand)
    against the box, with the request :class:`ArmBoxClearance` uses."""

    def __init__(self, clearance: ArmBoxClearance, ticks: list[Tick]) -> None:
        index = clearance.geometry_names.index("link3_0")
        self.shape = clearance.geometry_model.geometryObjects[index].geometry
        data = clearance.arm.model.createData()
        geometry_data = clearance.geometry_model.createData()
        self.placements = {}
        for tick in ticks:
            pin.updateGeometryPlacements(
                clearance.arm.model, data, clearance.geometry_model, geometry_data, tick.q
            )
            placed = geometry_data.oMg[index]
            self.placements[id(tick)] = coal.Transform3s(placed.rotation, placed.translation)
        self.request = clearance._request
        self.result = coal.DistanceResult()
        self.boxes: dict[tuple[float, float, float], coal.Box] = {}

    def __call__(self, tick: Tick) -> float:
        box = self.boxes.get(tick.half_sizes)
        if box is None:
            box = self.boxes[tick.half_sizes] = coal.Box(*(2.0 * h for h in tick.half_sizes))
        self.result.clear()
        rotation = _IDENTITY if tick.rotation is None else tick.rotation
        placement = coal.Transform3s(rotation, tick.centre)
        return float(
            coal.distance(
                self.shape, self.placements[id(tick)], box, placement, self.request, self.result
            )
        )


def methods(arm: ArmModel, ticks: list[Tick]) -> dict[str, Callable[[Tick], object]]:
    """Every method timed, by name, for ``ticks``."""
    clearance = ArmBoxClearance(arm)
    return {
        EVALUATE: lambda t: clearance.evaluate(t.q, t.centre, t.half_sizes, t.rotation),
        WITHIN: lambda t: clearance.evaluate_within(
            t.q, t.centre, t.half_sizes, t.rotation, within=INFLUENCE
        ),
        ALL: lambda t: clearance.evaluate_all(t.q, t.centre, t.half_sizes, t.rotation),
        COMPUTE_DISTANCES: ComputeDistances(clearance),
        ONE_PAIR: OnePair(clearance, ticks),
    }


def run(repeats: int = 5, ticks: int = TICKS) -> list[Timing]:
    """Time every method in both cases, ``repeats`` passes of ``ticks`` ticks each after a
    warm-up pass (see the module docstring)."""
    arm = ArmModel()
    timings = []
    clock = time.perf_counter_ns
    for case, recorded in ((WORLD, world_ticks(ticks)), (NEAR, near_ticks(arm, ticks))):
        compared = methods(arm, recorded)
        samples: dict[str, list[float]] = {name: [] for name in compared}
        for repeat in range(repeats + 1):  # the first pass warms caches and is dropped
            for name, method in compared.items():
                times = samples[name] if repeat else []
                for tick in recorded:
                    start = clock()
                    method(tick)
                    times.append((clock() - start) / 1e3)
        timings += [
            Timing(case, name, statistics.median(flat), statistics.quantiles(flat, n=10)[-1])
            for name, flat in samples.items()
        ]
    return timings


def report(timings: list[Timing]) -> str:
    """The timings as a table, each with its ratio to ``pin.computeDistances`` in its case, and
    the goal."""
    base = {t.case: t.median_us for t in timings if t.method == BASELINE}
    case_width = max(len(t.case) for t in timings)
    width = max(len(t.method) for t in timings)
    lines = [
        f"{'case':<{case_width}}  {'method':<{width}}  {'median µs':>10}  {'p90 µs':>8}  "
        f"{'÷ computeDistances':>18}"
    ]
    for t in timings:
        lines.append(
            f"{t.case:<{case_width}}  {t.method:<{width}}  {t.median_us:10.2f}  {t.p90_us:8.2f}  "
            f"{t.median_us / base[t.case]:17.3f}x"
        )
    goal = next(t for t in timings if t.case == WORLD and t.method == EVALUATE)
    verdict = "meets" if goal.median_us <= GOAL_US else "MISSES"
    lines.append(
        f"\nGoal: {EVALUATE} ≤ {GOAL_US:g} µs median per tick in {WORLD}: "
        f"{goal.median_us:.2f} µs: {verdict} it"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed passes per method")
    parser.add_argument("--ticks", type=int, default=TICKS, help="ticks per case")
    args = parser.parse_args()
    if args.repeats < 1 or args.ticks < 10:
        parser.error("--repeats must be ≥ 1 and --ticks ≥ 10")
    print(report(run(args.repeats, args.ticks)))


if __name__ == "__main__":
    main()
