"""``ivr-pin soak``: the closed loop for minutes on end, chasing random targets.

A soak shows what a short run cannot: that nothing drifts, leaks or blows up over thousands of
frames. The sphere hops between random points within the arm's reach (a 1 s move, then a hold;
:func:`random_targets`), the box between random points away from them, and the loop of
:func:`~ivr_pin.runs.loop.closed_loop` runs through it all, streamed, in constant memory.

The run fails (:attr:`SoakReport.failures`) on what the soak is for:

- a command with a NaN or an infinity;
- divergence: a hold *reached* is one whose second half (the arm has had time to get there)
  has the end effector within :data:`SETTLED_TOLERANCE_M` of the sphere (median); the loop has
  diverged if it misses :data:`DIVERGED_AFTER` holds in a row, i.e. stops coming back;
- memory growing: the process's resident set size (RSS), sampled every :data:`RSS_EVERY_S`,
  grows by :data:`RSS_GROWTH_MB` or more from the first sample after a warm-up to the end.

It also reports, without failing on them, how well the arm tracks: the holds reached and the
times of those missed, the error over the holds' second halves, refused estimates, the stall
detours the controller took (:mod:`ivr_pin.control.reach_detour`) and their frames, and frames
with a true joint past its limit (MuJoCo's end stops are soft: a joint driven into one sinks in)
with the deepest overshoot. A missed hold is a local failure, not a failed run: a joint held on
an end stop by a target behind the arm (damped least squares is local), a sphere hidden from a
camera and coasting on its filter, or joint 2 at ±π/2, where the cameras cannot tell joint 1
from joint 3 (the gimbal lock of :mod:`ivr_pin.vision.joint_state`).
"""

import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import psutil

# Figure without pyplot: no global backend or display
from matplotlib.figure import Figure

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.loop import CAMERA_RATE, closed_loop, start_loop
from ivr_pin.runs.tracking_log import LIMIT_TOLERANCE
from ivr_pin.scenario import Scenario
from ivr_pin.sim import World
from ivr_pin.trajectories import WaypointTrajectory

MOVE_S = 1.0
"""s: how long the sphere takes to move from one random point to the next."""
HOLD_S = 4.0
"""s: how long it then stays there."""
SHOULDER = (0.0, 0.0, 2.5)
"""The shoulder (joints 2 and 3), m in the base frame: the centre of the arm's reach."""
REACH_M = (4.8, 6.3)
"""The shoulder distances the sphere's points are drawn from, m: inside the 4.61–6.5 m the arm
can reach, with a margin."""
ELEVATION_DEG = (30.0, 75.0)
"""The elevations above the shoulder the sphere's points are drawn from, degrees. Lower or far
to the side, reaching them takes joint 2 to ±π/2, where the cameras cannot tell joint 1 from
joint 3 (a gimbal lock, ``ivr_pin.vision.joint_state``): the estimate then slides along that
manifold and the loop with it."""
SETTLED_TOLERANCE_M = 0.05
"""m: a hold is reached when the median error over its second half is at most this."""
DIVERGED_AFTER = 3
"""Holds missed in a row that count as divergence."""
RSS_EVERY_S = 10.0
"""s of simulated time between two RSS samples."""
WARM_UP_S = 20.0
"""s: RSS is compared from the first sample after this (caches, compiled code, allocators)."""
RSS_GROWTH_MB = 50.0
"""MB: RSS may grow by less than this from the warm-up to the end."""


def random_targets(duration: float, seed: int = 0) -> Scenario:
    """The sphere hopping between random points within reach, the box between points away.

    The sphere's points lie on a shell around the shoulder: azimuth uniform over the full turn,
    elevation uniform in :data:`ELEVATION_DEG`, shoulder distance uniform in :data:`REACH_M`.
    The box takes a random point 1.5–3 m from each of the sphere's, at least 1 m above the
    floor.

    Args:
        duration: s to cover.
        seed: the points' seed: the same seed, the same targets.
    """
    rng = np.random.default_rng(seed)
    period = HOLD_S + MOVE_S
    times: list[float] = []
    spheres: list[tuple[float, float, float]] = []
    boxes: list[tuple[float, float, float]] = []
    for hop in range(max(1, math.ceil(duration / period)) + 1):
        azimuth = rng.uniform(-math.pi, math.pi)
        elevation = math.radians(rng.uniform(ELEVATION_DEG[0], ELEVATION_DEG[1]))
        distance = rng.uniform(*REACH_M)
        direction = np.array(
            [
                math.cos(elevation) * math.cos(azimuth),
                math.cos(elevation) * math.sin(azimuth),
                math.sin(elevation),
            ]
        )
        sphere = np.array(SHOULDER) + distance * direction
        offset = rng.normal(size=3)
        box = sphere + offset * (rng.uniform(1.5, 3.0) / np.linalg.norm(offset))
        box[2] = max(box[2], 0.5)  # 1 m above the floor, which is 0.5 m below the base frame
        # arrive at hop × period, hold for HOLD_S, then move to the next point in MOVE_S
        for t in (hop * period, hop * period + HOLD_S):
            times.append(t)
            spheres.append((float(sphere[0]), float(sphere[1]), float(sphere[2])))
            boxes.append((float(box[0]), float(box[1]), float(box[2])))
    return Scenario(
        sphere=WaypointTrajectory(tuple(times), tuple(spheres)),
        box=WaypointTrajectory(tuple(times), tuple(boxes)),
    )


@dataclass(frozen=True)
class SoakReport:
    """What a soak run saw.

    Attributes:
        minutes: simulated minutes run.
        frames: camera frames (control steps).
        wall_s: s of wall time.
        seed: the targets' seed.
        variant: the null-space controller.
        non_finite_commands: commands with a NaN or an infinity (must be 0).
        refused_steps: estimates the controller refused as non-finite.
        detours: stall detours the controller started (:mod:`ivr_pin.control.reach_detour`).
        detour_frames: frames it spent on them.
        joint_limit_violations: frames with a true joint past its limit (by more than the
            tracking run's tolerance).
        limit_overshoot_rad: the deepest a true joint went past its limit, rad (0: never).
        holds: holds judged (those whose second half the run covers; the first, reached from
            the upright start, is not).
        missed_holds: the start times of the holds not reached, s.
        longest_miss_streak: the most holds missed in a row.
        settled_frames: frames in the second half of a hold (where the error is judged).
        settled_p95_m: the 95th percentile of the end effector's distance to the sphere over
            those frames, m.
        settled_max_m: its largest, m.
        rss_mb: (simulated time s, RSS MB) samples, every :data:`RSS_EVERY_S`.
        rss_growth_mb: RSS at the end minus the first sample after :data:`WARM_UP_S`, MB.
        error_m: the end effector's distance to the sphere, every frame, m (for the plot).
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`).
    """

    minutes: float
    frames: int
    wall_s: float
    seed: int
    variant: str
    non_finite_commands: int
    refused_steps: int
    detours: int
    detour_frames: int
    joint_limit_violations: int
    limit_overshoot_rad: float
    holds: int
    missed_holds: tuple[float, ...]
    longest_miss_streak: int
    settled_frames: int
    settled_p95_m: float
    settled_max_m: float
    rss_mb: tuple[tuple[float, float], ...]
    rss_growth_mb: float
    error_m: FloatArray
    robot: str = "coloured"

    @property
    def failures(self) -> tuple[str, ...]:
        """Each check the run failed, in words (empty: it passed)."""
        failed = []
        if self.non_finite_commands:
            failed.append(f"{self.non_finite_commands} non-finite commands")
        if not self.holds:
            failed.append(
                f"no hold judged: the first hold's second half starts at "
                f"{HOLD_S + MOVE_S + HOLD_S / 2:g} s"
            )
        elif self.longest_miss_streak >= DIVERGED_AFTER:
            failed.append(
                f"diverged: {self.longest_miss_streak} holds in a row missed (>= {DIVERGED_AFTER})"
            )
        if not self.rss_growth_mb < RSS_GROWTH_MB:
            failed.append(f"RSS grew by {self.rss_growth_mb:.1f} MB (>= {RSS_GROWTH_MB})")
        return tuple(failed)


def run_soak(
    minutes: float,
    seed: int = 0,
    variant: str = "none",
    progress: Callable[[int, int], None] | None = None,
    robot: str = "coloured",
    cameras: Mapping[str, CameraModel] | None = None,
) -> SoakReport:
    """Run the closed loop for ``minutes`` of simulated time on :func:`random_targets`.

    Args:
        minutes: simulated minutes (> 0).
        seed: the targets' seed.
        variant: the null-space controller (:data:`~ivr_pin.control.variants.VARIANTS`).
        progress: called with (frames done, frames in all) after every frame.
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`).
        cameras: the camera models perception is given instead of the world's true ones.

    Raises:
        InputError: ``minutes`` not a finite number > 0, an unknown variant or robot.
    """
    if isinstance(minutes, bool) or not (
        isinstance(minutes, int | float) and math.isfinite(minutes) and minutes > 0
    ):
        raise InputError(f"minutes must be a finite number > 0; got {minutes!r}")
    duration = 60.0 * minutes
    frames = max(1, round(duration * CAMERA_RATE))
    process = psutil.Process()
    began = time.perf_counter()
    error = np.empty(frames)
    settled = np.zeros(frames, dtype=bool)
    non_finite = refused = violations = detour_frames = 0
    overshoot = 0.0
    rss: list[tuple[float, float]] = []
    next_sample = 0.0
    with World(scenario=random_targets(duration, seed), robot=robot) as world:
        perception, tracker = start_loop(world, variant=variant, cameras=cameras)
        lower, upper = world.arm.lower - LIMIT_TOLERANCE, world.arm.upper + LIMIT_TOLERANCE
        for index, frame in enumerate(closed_loop(world, perception, tracker, frames)):
            truth, command = frame.truth, frame.command
            error[index] = float(np.linalg.norm(truth.joint_spheres["red"] - truth.sphere))
            phase = truth.t % (HOLD_S + MOVE_S)
            settled[index] = HOLD_S / 2 <= phase < HOLD_S and truth.t >= HOLD_S + MOVE_S
            non_finite += not bool(np.all(np.isfinite(command.q)))
            refused += command.refused
            detour_frames += command.detour
            violations += bool(np.any((truth.q < lower) | (truth.q > upper)))
            beyond = max(np.max(world.arm.lower - truth.q), np.max(truth.q - world.arm.upper))
            overshoot = max(overshoot, float(beyond))
            if truth.t >= next_sample:
                rss.append((truth.t, process.memory_info().rss / 2**20))
                next_sample += RSS_EVERY_S
            if progress is not None:
                progress(index + 1, frames)
        detours = tracker.detour.detours
    rss.append((duration, process.memory_info().rss / 2**20))
    baseline = next((mb for t, mb in rss if t >= WARM_UP_S), rss[0][1])
    judged = error[settled]
    hold = np.floor(np.arange(frames) / CAMERA_RATE / (HOLD_S + MOVE_S)).astype(int)
    reached = {
        int(h): bool(np.median(error[settled & (hold == h)]) <= SETTLED_TOLERANCE_M)
        for h in np.unique(hold[settled])
    }
    streak = longest = 0
    for h in sorted(reached):
        streak = 0 if reached[h] else streak + 1
        longest = max(longest, streak)
    return SoakReport(
        minutes=minutes,
        frames=frames,
        wall_s=time.perf_counter() - began,
        seed=seed,
        variant=variant,
        non_finite_commands=non_finite,
        refused_steps=refused,
        detours=detours,
        detour_frames=detour_frames,
        joint_limit_violations=violations,
        limit_overshoot_rad=overshoot,
        holds=len(reached),
        missed_holds=tuple(h * (HOLD_S + MOVE_S) for h, ok in sorted(reached.items()) if not ok),
        longest_miss_streak=longest,
        settled_frames=int(settled.sum()),
        settled_p95_m=float(np.percentile(judged, 95)) if judged.size else math.nan,
        settled_max_m=float(judged.max()) if judged.size else math.nan,
        rss_mb=tuple(rss),
        rss_growth_mb=rss[-1][1] - baseline,
        error_m=error,
        robot=robot,
    )


def write_soak_outputs(report: SoakReport, out: Path) -> None:
    """``soak.json`` (the report, without the per-frame errors) and ``soak.png`` (the error over
    time with the judged frames marked, and the RSS samples)."""
    out.mkdir(parents=True, exist_ok=True)
    summary = {
        key: value for key, value in asdict(report).items() if key not in ("error_m", "rss_mb")
    }
    summary["rss_mb"] = [list(sample) for sample in report.rss_mb]
    summary["failures"] = list(report.failures)
    summary["passed"] = not report.failures
    (out / "soak.json").write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    t = np.arange(report.frames) / CAMERA_RATE
    figure = Figure(figsize=(10, 6))
    error_axis, memory_axis = figure.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    error_axis.semilogy(t, np.maximum(report.error_m, 1e-4), linewidth=0.8)
    error_axis.axhline(SETTLED_TOLERANCE_M, color="C3", linestyle="--", label="reached within")
    for start in report.missed_holds:
        error_axis.axvspan(start, start + HOLD_S, color="C3", alpha=0.15, lw=0)
    error_axis.set_ylabel("end effector to sphere (m)")
    error_axis.legend(loc="upper right")
    times, megabytes = zip(*report.rss_mb, strict=True)
    memory_axis.plot(times, megabytes, "o-")
    memory_axis.set_ylabel("RSS (MB)")
    memory_axis.set_xlabel("t (s, simulated)")
    for axis in (error_axis, memory_axis):
        axis.grid(alpha=0.3)
    verdict = "passed" if not report.failures else "FAILED: " + "; ".join(report.failures)
    figure.suptitle(
        f"Soak, {report.minutes:g} min, seed {report.seed}, {report.variant}: {verdict}"
    )
    figure.tight_layout()
    figure.savefig(out / "soak.png", dpi=100)


def soak_summary(report: SoakReport) -> str:
    """The report in a few lines."""
    start, end = report.rss_mb[0][1], report.rss_mb[-1][1]
    lines = [
        f"soak: {report.minutes:g} simulated min ({report.frames} frames) in "
        f"{report.wall_s / 60:.1f} min, seed {report.seed}, null space {report.variant}, "
        f"the {report.robot} robot",
        f"  non-finite commands {report.non_finite_commands}, refused {report.refused_steps}, "
        f"stall detours {report.detours} ({report.detour_frames} frames); "
        f"frames past a joint limit {report.joint_limit_violations} (deepest "
        f"{report.limit_overshoot_rad:.4f} rad)",
        f"  holds reached {report.holds - len(report.missed_holds)} of {report.holds} (most "
        f"missed in a row: {report.longest_miss_streak}); missed at t = "
        + (", ".join(f"{t:g}" for t in report.missed_holds) or "none")
        + " s",
        f"  error over the holds' second halves ({report.settled_frames} frames): p95 "
        f"{report.settled_p95_m:.3f} m, max {report.settled_max_m:.3f} m",
        f"  RSS {start:.1f} MB at the start, {end:.1f} MB at the end ({report.rss_growth_mb:+.1f} "
        f"MB since the warm-up)",
        "  passed" if not report.failures else "  FAILED: " + "; ".join(report.failures),
    ]
    return "\n".join(lines)
