"""Speed of the vision pipeline: ``Perception.perceive`` on one frame pair, stage by stage.

Run: ``python -m ivr_pin.runs.benchmarks.vision [--frames N] [--warmup N]`` with
``MUJOCO_GL=egl`` on a machine without a display. Renders the standard run (the original joint
motion, both cameras at 30 Hz; by default all of its 30 s), then times ``perceive`` over the
same frame pairs two ways in one run:

* ``full frame`` (the baseline): every frame searched whole, no regions of interest
  (``Perception(..., regions_of_interest=False)``);
* ``regions`` (what the standard run does): regions of interest around the predicted blobs,
  the whole frame only to reacquire.

For each it prints the median time per frame pair of each stage (colour blobs, joint-sphere
centres, target classification, joint fit, triangulation; summed over both cameras where a
stage runs per camera), of the whole ``perceive`` call, and each one's ratio to the baseline.
Both ways carry what ``Perception`` keeps from frame to frame: each camera's coloured regions
of the last frame (a region that repeats keeps its blobs) and its joint spheres' centres (a
blob that repeats keeps its centre). The stage medians need not add up to the total's (each is
a median on its own), and the rest of ``perceive`` (predictions, regions, the report's
baseline, the target filters) is not a stage of its own. The total over the first 3 s alone is
printed too: the arm starts upright and the targets start close in one view, which makes those
frames the dearest. Goal: ≤ 2 ms per frame pair with regions, over the standard run (issue 17's;
it was 3 ms before).

The black-joint robot's pipeline (:func:`run_black`: the same motion, its joints fitted to its
dark outline) is timed in the same run, by stage (its outline, the joint fit, which includes
the outline, and the targets'), against the coloured pipeline with regions. Goal: ≤ 10 ms per
frame pair. Compare runs made on the same machine at the same time.
"""

import argparse
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ivr_pin.sim import World
from ivr_pin.trajectories import original_joint_motion
from ivr_pin.vision import perception, silhouette_joint_state
from ivr_pin.vision.perception import Perception

GOAL_MS = 2.0
BLACK_GOAL_MS = 10.0
BLACK = "black arm"
OUTLINE = "dark outline"
CAMERA_RATE = 30.0  # Hz
STAGES = {
    "blobs": "find_blobs",
    "spheres": "observe_spheres",
    "targets": "classify_targets",
    "triangulation": "triangulate",
}
JOINT_FIT = "joint fit"
TOTAL = "total (perceive)"
FIRST = "total, first 3 s"
FIRST_FRAMES = 90
ORDER = ("blobs", "spheres", "targets", JOINT_FIT, "triangulation", TOTAL)
BLACK_ORDER = ("blobs", "targets", OUTLINE, JOINT_FIT, "triangulation")

Frames = list[tuple[float, dict[str, npt.NDArray[np.uint8]]]]


@dataclass(frozen=True)
class Timing:
    """Median over the frame pairs of one stage's time per pair, ms."""

    method: str
    stage: str
    median_ms: float


def render_frames(count: int, robot: str = "coloured") -> tuple[World, Any, Frames]:
    """The standard run's first ``count`` frame pairs of ``robot``: the world, its motion,
    (t, images)."""
    world = World(robot=robot)
    motion = original_joint_motion()
    frames: Frames = []
    for _ in range(count):
        world.step(motion(world.t + 1 / CAMERA_RATE), 1 / CAMERA_RATE)
        images = world.render()
        frames.append((world.t, {name: np.array(image) for name, image in images.items()}))
    return world, motion, frames


def _timed(work: Callable[..., Any], spent: dict[str, float], stage: str) -> Callable[..., Any]:
    def timed(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter_ns()
        try:
            return work(*args, **kwargs)
        finally:
            spent[stage] = spent.get(stage, 0.0) + (time.perf_counter_ns() - start) / 1e6

    return timed


@contextmanager
def _instrumented(vision: Perception, spent: dict[str, float]) -> Iterator[None]:
    """Time the stages: wrap the functions ``perceive`` calls by the names it calls them."""
    saved = {name: getattr(perception, name) for name in STAGES.values()}
    outline = getattr(silhouette_joint_state, "find_dark_outline")  # noqa: B009 (patched below)
    update = vision.joint_state.update
    try:
        for stage, name in STAGES.items():
            setattr(perception, name, _timed(saved[name], spent, stage))
        setattr(silhouette_joint_state, "find_dark_outline", _timed(outline, spent, OUTLINE))  # noqa: B010
        vision.joint_state.update = _timed(update, spent, JOINT_FIT)  # type: ignore[method-assign]
        yield
    finally:
        for name, work in saved.items():
            setattr(perception, name, work)
        setattr(silhouette_joint_state, "find_dark_outline", outline)  # noqa: B010
        del vision.joint_state.update


def run(frames: int = 890, warmup: int = 10) -> list[Timing]:
    """Time ``perceive`` on the standard run's frames, full frame and with regions."""
    world, motion, pairs = render_frames(warmup + frames)
    timings = []
    for method, regions in (("full frame", False), ("regions", True)):
        vision = Perception(world.camera_models(), world.arm, regions_of_interest=regions)
        vision.reset(motion(0.0))
        samples: dict[str, list[float]] = {stage: [] for stage in ORDER}
        for index, (t, images) in enumerate(pairs):
            spent: dict[str, float] = {}
            with _instrumented(vision, spent):
                start = time.perf_counter_ns()
                vision.perceive(images, t)
                spent[TOTAL] = (time.perf_counter_ns() - start) / 1e6
            if index >= warmup:  # the first frames search whole images to find the targets
                for stage in ORDER:
                    samples[stage].append(spent.get(stage, 0.0))
        # the instrumentation's own cost stays out of the total: time it bare as well
        bare = []
        vision.reset(motion(0.0))
        for index, (t, images) in enumerate(pairs):
            start = time.perf_counter_ns()
            vision.perceive(images, t)
            if index >= warmup:
                bare.append((time.perf_counter_ns() - start) / 1e6)
        samples[TOTAL] = bare
        timings += [Timing(method, stage, statistics.median(samples[stage])) for stage in ORDER]
        timings.append(Timing(method, FIRST, statistics.median(bare[:FIRST_FRAMES])))
    return timings


def run_black(frames: int = 890, warmup: int = 10) -> list[Timing]:
    """Time ``perceive`` on the black arm's standard run, by stage and in all (see the
    module); the method of every timing is :data:`BLACK`."""
    world, motion, pairs = render_frames(warmup + frames, robot="black")
    vision = Perception(world.camera_models(), world.arm)
    samples: dict[str, list[float]] = {stage: [] for stage in (*BLACK_ORDER, TOTAL)}
    vision.reset(motion(0.0))
    for index, (t, images) in enumerate(pairs):
        spent: dict[str, float] = {}
        with _instrumented(vision, spent):
            vision.perceive(images, t)
        if index >= warmup:
            for stage in BLACK_ORDER:
                samples[stage].append(spent.get(stage, 0.0))
    vision.reset(motion(0.0))
    for index, (t, images) in enumerate(pairs):
        start = time.perf_counter_ns()
        vision.perceive(images, t)
        if index >= warmup:
            samples[TOTAL].append((time.perf_counter_ns() - start) / 1e6)
    return [Timing(BLACK, stage, statistics.median(values)) for stage, values in samples.items()]


def report(timings: list[Timing]) -> str:
    """The timings as a table, with each one's ratio to the full-frame baseline."""
    baseline = {t.stage: t.median_ms for t in timings if t.method == "full frame"}
    width = max(len(stage) for stage in (*ORDER, FIRST))
    lines = [f"{'method':<10}  {'stage':<{width}}  {'median ms/pair':>14}  {'÷ full frame':>12}"]
    for t in timings:
        ratio = t.median_ms / baseline[t.stage] if baseline[t.stage] > 0 else float("nan")
        lines.append(f"{t.method:<10}  {t.stage:<{width}}  {t.median_ms:14.3f}  {ratio:11.2f}x")
    total = next(t.median_ms for t in timings if t.method == "regions" and t.stage == TOTAL)
    verdict = "meets" if total <= GOAL_MS else "MISSES"
    lines.append(f"\n≤ {GOAL_MS:.0f} ms per frame pair: {verdict} ({total:.2f} ms with regions)")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--frames", type=int, default=890, help="timed frame pairs (default: the rest of 30 s)"
    )
    parser.add_argument("--warmup", type=int, default=10, help="frame pairs before the timing")
    args = parser.parse_args()
    print(report(run(args.frames, args.warmup)))
    for timing in run_black(args.frames, args.warmup):
        print(f"{timing.method:<10}  {timing.stage:<18}  {timing.median_ms:14.3f}")


if __name__ == "__main__":
    main()
