"""Speed of the simulated world: camera renders, physics steps, the closed loop's real-time factor.

Run: ``ivr-pin bench`` (all of them), or ``python -m ivr_pin.runs.benchmarks.world [--repeats N]
[--seconds S] [--resolution W H] [--json PATH]``
with ``MUJOCO_GL=egl`` on a machine without a display (``make`` exports it). Prints medians over
the repeats, in one run:

* the render time of each camera and of both (``World.render()``) with the ambient sweep on,
  and of both at 4× multisample anti-aliasing, with its ratio to the default;
* the time of one 2 ms physics step, bare ``mujoco.mj_step`` and ``World.step(q, 0.002)``;
* the real-time factor (simulated s ÷ wall s) of physics at 500 Hz with both cameras rendered at
  30 Hz while following the original joint motion, of the same physics without rendering, and
  of the whole closed loop of ``ivr-pin track`` (render, perception, the controller, physics:
  :func:`ivr_pin.runs.loop.closed_loop` on the original orbit).

Goals: both 800×800 views rendered in ≤ 25 ms per pair; the track's loop at ≥ 2.5× real
time.
"""

import argparse
import json
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

import mujoco

from ivr_pin.runs import loop
from ivr_pin.runs.benchmarks import kinematics
from ivr_pin.sim import World
from ivr_pin.trajectories import JointMotion, original_joint_motion

GOAL_PAIR_MS = 25.0
GOAL_SIZE = "800×800"
CAMERA_RATE = 30.0  # Hz: the original world's frame rate, at which the command is updated too
AA_SAMPLES = 4
# the rendered state: mid-sweep, the arm bent at every joint and both targets in view
RENDER_TIME = 5.0
PAIR = "pair (World.render())"
PAIR_AA = f"pair, {AA_SAMPLES}× anti-aliasing"
NOISE_STD = 20.0
PAIR_NOISE = f"pair, image noise σ = {NOISE_STD:g}"
GOAL_NOISE_MS = 5.0
"""ms: the most the image noise may add to a frame pair's render."""
MJ_STEP = "mujoco.mj_step"
WORLD_STEP = "World.step(q, 0.002)"
WORLD_FRAME_STEP = "World.step(q, 1/30), per 2 ms step"
GOAL_STEP_RATIO = 3.0
"""The most a physics step may cost inside World.step's frame-long call, × a bare mj_step."""
LOOP = "physics + both cameras at 30 Hz"
PHYSICS_ONLY = "physics alone"
TRACK_LOOP = "ivr-pin track's loop (render, perception, control, physics)"
GOAL_TRACK_RTF = 2.5
"""The real-time factor ``ivr-pin track``'s loop is to reach (issue 17's goal; 3 wished for)."""


@dataclass(frozen=True)
class Timing:
    """Median over the repeats of one measured quantity of one way of running the world."""

    case: str
    method: str
    median: float
    unit: str


@dataclass(frozen=True)
class LoopRun:
    """One run of the closed simulation loop: how far it got and how long it took.

    Attributes:
        simulated_s: simulation time advanced, s.
        wall_s: wall-clock time taken, s.
        frames: camera images rendered.
    """

    simulated_s: float
    wall_s: float
    frames: int

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_s / self.wall_s


def make_world(resolution: tuple[int, int], samples: int | None = None) -> World:
    """A world with the ambient sweep on, rendering at ``resolution`` with ``samples``× MSAA.

    ``samples`` ``None`` keeps ``sim/world.xml``'s setting (no multisampling). It is set on the
    model before the first render because the renderer, and with it the multisampled offscreen
    buffer, is made on the first :meth:`World.render` and reads it only then.
    """
    world = World(light_sweep=True, resolution=resolution)
    if samples is not None:
        world.model.vis.quality.offsamples = samples
    return world


def rendered_state(world: World) -> None:
    """Put ``world`` in the state whose images are timed (the same for every world)."""
    world.reset(original_joint_motion()(RENDER_TIME), RENDER_TIME)


def median_ms_per_call(work: Callable[[], object], calls: int, repeats: int) -> float:
    """Median over ``repeats`` of the mean time of ``calls`` calls of ``work`` (warmed up), ms."""
    return kinematics.median_us_per_q(work, 1, calls, repeats) / 1e3


def closed_loop(world: World, motion: JointMotion, seconds: float, render: bool) -> LoopRun:
    """Follow ``motion`` for ``seconds`` of simulation, commanding (and rendering) at 30 Hz.

    Each tick commands the motion at the tick's start and steps the physics to the next tick
    (``World.step`` runs the 2 ms steps), then renders both cameras if ``render``. The last tick
    is cut short so the run ends at exactly ``seconds``, whatever its ratio to the tick.
    """
    world.reset(motion(0.0))
    if render:
        world.render()  # the first render makes the GL context: keep it out of the timing
    ticks = math.ceil(seconds * CAMERA_RATE - 1e-9)
    start_t, frames = world.t, 0
    start = time.perf_counter()
    previous = 0.0
    for tick in range(1, ticks + 1):
        # tick times from their index, not by summing 1/30, so they end exactly at ``seconds``
        now = min(tick / CAMERA_RATE, seconds)
        world.step(motion(world.t), now - previous)
        previous = now
        if render:
            frames += len(world.render())
    wall = time.perf_counter() - start
    return LoopRun(world.t - start_t, wall, frames)


def render_timings(resolution: tuple[int, int], repeats: int, calls: int) -> list[Timing]:
    """Render time of each camera and of the pair, without and with anti-aliasing, ms."""
    case = f"render {resolution[0]}×{resolution[1]}"
    timings = []
    with make_world(resolution) as world:
        rendered_state(world)
        for name in world.camera_names:
            median = median_ms_per_call(partial(world.render, [name]), calls, repeats)
            timings.append(Timing(case, f"camera {name}", median, "ms"))
        timings.append(Timing(case, PAIR, median_ms_per_call(world.render, calls, repeats), "ms"))
    with make_world(resolution, AA_SAMPLES) as world:
        rendered_state(world)
        median = median_ms_per_call(world.render, calls, repeats)
        timings.append(Timing(case, PAIR_AA, median, "ms"))
    with World(light_sweep=True, resolution=resolution, image_noise_std=NOISE_STD) as world:
        rendered_state(world)
        world.render()  # the noise table is drawn once, with the first noisy image
        median = median_ms_per_call(world.render, calls, repeats)
        timings.append(Timing(case, PAIR_NOISE, median, "ms"))
    return timings


def physics_timings(repeats: int, calls: int) -> list[Timing]:
    """Time of one 2 ms physics step, bare MuJoCo and through World.step, µs."""
    case = "physics step (2 ms)"
    with World(light_sweep=True, resolution=(1, 1)) as world:
        rendered_state(world)
        model, data = world.model, world.data
        bare = kinematics.median_us_per_q(lambda: mujoco.mj_step(model, data), 1, calls, repeats)
        # the bare steps moved data.time past World's own end time: start it afresh, or the
        # wrapper would find it has no step left to take
        rendered_state(world)
        q = world.truth().q
        wrapped = kinematics.median_us_per_q(lambda: world.step(q, 0.002), 1, calls, repeats)
        # the loop's call: a camera frame's 16 or 17 steps, per step
        rendered_state(world)
        frames = max(1, calls // 17)
        per_frame = kinematics.median_us_per_q(
            lambda: world.step(q, 1 / CAMERA_RATE), 1, frames, repeats
        )
        in_frame = per_frame * world.timestep * CAMERA_RATE  # ÷ the 16.7 steps of a frame
    return [
        Timing(case, MJ_STEP, bare, "µs"),
        Timing(case, WORLD_STEP, wrapped, "µs"),
        Timing(case, WORLD_FRAME_STEP, in_frame, "µs"),
    ]


def loop_timings(resolution: tuple[int, int], seconds: float, repeats: int) -> list[Timing]:
    """Real-time factor of the closed loop, with both cameras at 30 Hz and without rendering."""
    case = f"closed loop, {seconds:g} s"
    motion = original_joint_motion()
    timings = []
    with make_world(resolution) as world:
        for method, render in ((LOOP, True), (PHYSICS_ONLY, False)):
            runs = [closed_loop(world, motion, seconds, render) for _ in range(repeats)]
            median = statistics.median(run.real_time_factor for run in runs)
            timings.append(Timing(case, method, median, "RTF"))
        runs = [track_loop(world, seconds) for _ in range(repeats)]
        median = statistics.median(run.real_time_factor for run in runs)
        timings.append(Timing(case, TRACK_LOOP, median, "RTF"))
    return timings


def track_loop(world: World, seconds: float) -> LoopRun:
    """``seconds`` of ``ivr-pin track``'s closed loop on ``world`` (the original orbit, the
    default gains, joints from the cameras): everything a frame of the command does, timed."""
    perception, tracker = loop.start_loop(world)
    world.render()  # the first render makes the GL context: keep it out of the timing
    frames = round(seconds * CAMERA_RATE)
    start_t, start = world.t, time.perf_counter()
    for _ in loop.closed_loop(world, perception, tracker, frames):
        pass
    wall = time.perf_counter() - start
    return LoopRun(world.t - start_t, wall, len(world.camera_names) * frames)


def run(
    repeats: int = 5,
    seconds: float = 5.0,
    resolution: tuple[int, int] = (800, 800),
    render_calls: int = 10,
    step_calls: int = 2000,
) -> list[Timing]:
    """Every timing: renders, physics steps, closed-loop real-time factors.

    Args:
        repeats: timed repeats of every measurement (each loop repeat is a whole run).
        seconds: simulated seconds of each closed-loop run.
        resolution: (width, height) of the rendered images, px.
        render_calls: renders averaged in one repeat.
        step_calls: physics steps averaged in one repeat.
    """
    return (
        render_timings(resolution, repeats, render_calls)
        + physics_timings(repeats, step_calls)
        + loop_timings(resolution, seconds, repeats)
    )


# Each case's ratios are to its one method among these, measured in the same run.
BASELINES = (PAIR, MJ_STEP, PHYSICS_ONLY)


def _baseline(timings: list[Timing], case: str) -> float:
    return next(t.median for t in timings if t.case == case and t.method in BASELINES)


def report(timings: list[Timing]) -> str:
    """The timings as a table, with ratios within each case and the goal's verdict."""
    case_width = max(len(t.case) for t in timings)
    width = max(len(t.method) for t in timings)
    header = (
        f"{'case':<{case_width}}  {'method':<{width}}  {'median':>10}  {'unit':<4}  {'ratio':>7}"
    )
    lines = [header]
    for t in timings:
        ratio = t.median / _baseline(timings, t.case)
        lines.append(
            f"{t.case:<{case_width}}  {t.method:<{width}}  {t.median:10.3f}  {t.unit:<4}  "
            f"{ratio:6.2f}x"
        )
    lines.append(
        f"\nratio: each line's median ÷ its case's {PAIR!r}, {MJ_STEP!r} or {PHYSICS_ONLY!r}"
    )
    by_method = {t.method: t for t in timings}
    pair, pair_aa = by_method[PAIR], by_method[PAIR_AA]
    lines.append(
        f"{AA_SAMPLES}× anti-aliasing: {pair_aa.median / pair.median:.2f}x the default pair's "
        f"render time ({pair_aa.median:.1f} ms against {pair.median:.1f} ms)"
    )
    bare, wrapped = by_method[MJ_STEP], by_method[WORLD_STEP]
    lines.append(f"World.step: {wrapped.median / bare.median:.2f}x a bare mj_step")
    verdict = "meets" if pair.median <= GOAL_PAIR_MS else "MISSES"
    size = pair.case.removeprefix("render ")
    # the goal is set at 800×800: say so when another size was measured against it
    measured = "" if size == GOAL_SIZE else f" (measured at {size})"
    lines.append(
        f"Goal: both {GOAL_SIZE} views in ≤ {GOAL_PAIR_MS:g} ms per pair: {pair.median:.1f} ms"
        f"{measured}: {verdict} it"
    )
    track = by_method[TRACK_LOOP]
    verdict = "meets" if track.median >= GOAL_TRACK_RTF else "MISSES"
    lines.append(
        f"Goal: ivr-pin track's loop at ≥ {GOAL_TRACK_RTF:g}× real time: {track.median:.2f}×"
        f"{measured}: {verdict} it"
    )
    return "\n".join(lines)


def write_json(timings: list[Timing], path: Path) -> None:
    """Write ``timings`` to ``path`` as a JSON list of {case, method, median, unit}."""
    # utf-8 whatever the locale: the cases and units hold × and µ
    text = json.dumps([asdict(t) for t in timings], ensure_ascii=False, indent=2)
    path.write_text(text + "\n", encoding="utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per measurement")
    parser.add_argument(
        "--seconds", type=float, default=5.0, help="simulated seconds of each closed-loop run"
    )
    parser.add_argument(
        "--resolution",
        type=int,
        nargs=2,
        default=(800, 800),
        metavar=("W", "H"),
        help="rendered image size, px",
    )
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the results here")
    args = parser.parse_args()
    if args.repeats < 1 or not (math.isfinite(args.seconds) and args.seconds > 0):
        parser.error("--repeats must be ≥ 1 and --seconds > 0")
    timings = run(args.repeats, args.seconds, tuple(args.resolution))
    print(report(timings))
    if args.json is not None:
        write_json(timings, args.json)


if __name__ == "__main__":
    main()
