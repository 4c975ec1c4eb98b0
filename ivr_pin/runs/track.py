r"""The closed loop: the end effector tracks the orange sphere from the two camera images alone.

Each camera frame (30 Hz): the World renders both views → :class:`Perception` estimates the
joints and the targets → :class:`~ivr_pin.control.TargetTracker` turns the estimated joints and
the filtered sphere (position and velocity) into a joint position command → the World's servos
follow it over the next frame, the physics stepping at 500 Hz. Perception is told the command
the arm was following: its joint filters predict the arm there rather than on a smooth path (a
controller's 30 Hz velocity steps are jerks that no smooth-motion model foresees; predicted
smoothly, the fit half lags them, and the loop, seeing that lag as error, rings: 0.11 m RMS
instead of 0.006 m over the first 12 s of the standard run). The controller never reads
ground truth; ``state_feedback=True`` swaps in the true joint angles (the targets still come
from the cameras), only to compare. Ground truth is read for scoring.

Timing. ``step_median_us`` is the controller's step as the loop runs it: once every 33 ms,
after rendering and vision have taken the caches, it measures 80–120 µs here, where the same
step in a tight loop (``ivr-pin bench``, control) takes 6 µs. Setting OpenCV's, OpenMP's or
llvmpipe's threads to one changes that little (measured): it is the cold start of every step
(called again at once, the same step takes 25 µs; on a copy of the tracker, cold, 100 µs).

Null space. With ``variant`` one of :data:`~ivr_pin.control.variants.VARIANTS` other than
``none``, the controller also keeps the green joint away from the box's estimate in the spare
degree of freedom; the log then also scores the true green-to-box distance.

Scoring. The tracking error is the distance from the true end effector to the true sphere. Part
of it no controller can remove: the original sphere leaves the arm's reach for about 45 % of its
orbit (:mod:`ivr_pin.workspace`), so every run also reports that floor and the error above it.
"""

import csv
import json
import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.control import JointCommand, JointLimits, PIDGains, TargetTracker
from ivr_pin.control.variants import null_space_controller
from ivr_pin.faults import FaultInjector
from ivr_pin.ground_truth import GroundTruth
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.overlay import draw_detections
from ivr_pin.runs.plots import plot_tracking
from ivr_pin.runs.video import VideoWriter, label, side_by_side
from ivr_pin.sim import World
from ivr_pin.trajectories import Scenario
from ivr_pin.vision.perception import Estimate, Image, Perception
from ivr_pin.workspace import reach_gap

CAMERA_RATE = 30.0
"""Camera frames (and control steps) per second, Hz."""
SETTLE_S = 5.0
"""Seconds at the start that the tracking metrics leave out (the approach from the start pose)."""
LIMIT_TOLERANCE = 1e-3
"""How far past a joint limit (rad) a true joint angle may be before it counts as a violation:
MuJoCo's limits are soft, and a joint driven into one fast sinks in by up to 2e-4 rad."""
GAINS = {"default": PIDGains.default, "report": PIDGains.report}
"""The named gain presets."""


@dataclass(frozen=True, eq=False)
class TrackingLog:
    """Per-frame arrays of one closed-loop run (N frames); positions in the base frame.

    Attributes:
        t: (N,) s, when the frame was taken.
        end_effector: (N, 3) the true end effector, m.
        sphere_true, sphere_estimated: (N, 3) m.
        green: (N, 3) the true green joint (joint 4), m.
        box_true: (N, 3) the true box centre, m.
        q_true, q_estimated, q_command: (N, 4) rad.
        reach_gap: (N,) how far the true sphere is outside the arm's reach, m.
        step_us: (N,) the controller's step, µs.
        vision_ms: (N,) perception per frame pair, ms.
        hidden: (N,) how many (camera, sphere or target) pairs perception did not see.
        dropped: (N,) how many cameras delivered no frame.
        faults: (N,) how many kinds of fault spoilt the frame pair (a FaultInjector's).
        red_hidden: (N,) in how many views the red sphere (the end effector) was not seen:
            tracking well puts it inside the orange sphere, which is larger.
        reprojection_rms_px: (N,) how well the fitted arm explains the sphere blobs, px.
        sphere_coasting: (N,) 1 where no camera pair saw the sphere and its filter predicted it.
        refused: (N,) 1 where the controller refused a non-finite estimate.
        saturated: (N,) 1 where the joints could not deliver the task velocity.
        joint_limit_violations: frames where a true joint angle was outside its limits (by
            more than :data:`LIMIT_TOLERANCE`).
        clipped_commands: commands the World clipped to the joint limits, over the run.
        velocity_limit_exceeded_steps: physics steps with a joint over its velocity limit.
        solver_failures: steps whose QP failed and sent the safe command (0 without a QP).
        variant: how the spare degree of freedom was spent (``none``: it was not).
        fault_frames_by_kind: frame pairs each kind of injected fault touched.
    """

    t: FloatArray
    end_effector: FloatArray
    sphere_true: FloatArray
    sphere_estimated: FloatArray
    green: FloatArray
    box_true: FloatArray
    q_true: FloatArray
    q_estimated: FloatArray
    q_command: FloatArray
    reach_gap: FloatArray
    step_us: FloatArray
    vision_ms: FloatArray
    hidden: FloatArray
    dropped: FloatArray
    faults: FloatArray
    red_hidden: FloatArray
    reprojection_rms_px: FloatArray
    sphere_coasting: FloatArray
    refused: FloatArray
    saturated: FloatArray
    joint_limit_violations: int
    clipped_commands: int
    velocity_limit_exceeded_steps: int
    solver_failures: int = 0
    variant: str = "none"
    fault_frames_by_kind: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class LoopFrame:
    """One camera frame of the closed loop: what was seen, made of it, and commanded.

    Attributes:
        images: the rendered views, by camera.
        seen: the views as perception got them (spoilt by a fault; ``None``: dropped).
        faults: the kinds of a :class:`~ivr_pin.faults.FaultInjector`'s faults active.
        estimate: perception's estimate.
        truth: the World's truth when the frame was taken (for scoring only).
        command: the controller's command, which the servos then follow for a frame.
        step_us: the controller's step, µs.
        vision_ms: perception of the frame pair, ms.
    """

    images: dict[str, Image]
    seen: Mapping[str, Image | None]
    faults: tuple[str, ...]
    estimate: Estimate
    truth: GroundTruth
    command: JointCommand
    step_us: float
    vision_ms: float


def closed_loop(
    world: World,
    perception: Perception,
    tracker: TargetTracker,
    frames: int,
    state_feedback: bool = False,
    fault: Callable[[float, dict[str, Image]], Mapping[str, Image | None]] | None = None,
) -> Iterator[LoopFrame]:
    """The loop of :func:`run_tracking`, a frame at a time, from the World's present state.

    Each frame: render, spoil (``fault``), perceive (told the last command), step the
    controller (on the estimated joints, or the true ones with ``state_feedback``), yield, and
    then let the servos follow the command for a frame (``1 / CAMERA_RATE`` s). Nothing is
    kept: a long run (``ivr-pin soak``) streams through it in constant memory.
    """
    dt = 1.0 / CAMERA_RATE
    q_command: FloatArray | None = None  # none before the first step
    for _ in range(frames):
        images = world.render()
        seen: Mapping[str, Image | None] = images
        if fault is not None:
            seen = fault(world.t, images)
        faults = fault.active(world.t) if isinstance(fault, FaultInjector) else ()
        began = time.perf_counter()
        estimate = perception.perceive(seen, world.t, q_command)
        vision_ms = (time.perf_counter() - began) * 1e3
        truth = world.truth()
        q_control = truth.q if state_feedback else estimate.q
        began = time.perf_counter_ns()
        command = tracker.step(
            q_control,
            estimate.sphere.position,
            estimate.sphere.velocity,
            dt,
            obstacle=estimate.box.position,
        )
        step_us = (time.perf_counter_ns() - began) / 1e3
        yield LoopFrame(images, seen, faults, estimate, truth, command, step_us, vision_ms)
        world.step(command.q, dt)
        q_command = command.q


def start_loop(
    world: World,
    q0: FloatArray | None = None,
    gains: PIDGains | None = None,
    variant: str = "none",
) -> tuple[Perception, TargetTracker]:
    """Put the arm at ``q0`` (default q = 0) and make the loop's perception and controller,
    both told that pose, ready for :func:`closed_loop`.

    Raises:
        InputError: an unknown ``variant``.
    """
    null_space = null_space_controller(variant, JointLimits.from_arm(world.arm))
    start = np.zeros(world.arm.nq) if q0 is None else np.asarray(q0, dtype=np.float64)
    world.reset(start)
    perception = Perception(world.camera_models(), world.arm)
    perception.reset(start)
    tracker = TargetTracker(world.arm, gains, null_space=null_space)
    tracker.reset(start)
    return perception, tracker


def run_tracking(
    duration: float = 30.0,
    gains: PIDGains | None = None,
    scenario: Scenario | None = None,
    state_feedback: bool = False,
    q0: FloatArray | None = None,
    video: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    fault: Callable[[float, dict[str, Image]], Mapping[str, Image | None]] | None = None,
    variant: str = "none",
    image_noise_std: float = 0.0,
    seed: int = 0,
) -> TrackingLog:
    """Run the closed loop for ``duration`` seconds and log it.

    Args:
        duration: s.
        gains: the PID's gains (default :meth:`PIDGains.default`).
        scenario: the targets' trajectories (default the original world's orbits).
        state_feedback: control on the true joint angles instead of the estimated ones.
        q0: the starting pose, rad (default q = 0, the arm upright: a singular pose).
        video: write both camera views with the detections drawn to ``<video>.mp4`` (or .gif).
        progress: called with (frames done, frames in all) after every frame.
        fault: applied to each frame pair (time s, images by camera) before perception sees
            it, to inject a fault: a dropped or darkened view, a target painted out, ...; a
            :class:`~ivr_pin.faults.FaultInjector`'s faults are also logged frame by frame
            and counted in the metrics.
        variant: the null-space controller, by name (:func:`null_space_controller`): ``none``,
            ``projector``, ``qp-weighted`` or ``qp-strict``.
        image_noise_std: Gaussian noise on every rendered pixel, grey levels (World's).
        seed: the image noise's seed: the same seed, the same run.

    Raises:
        InputError: an unknown ``variant``.
    """
    frames = max(1, round(duration * CAMERA_RATE))
    rows: list[dict[str, object]] = []
    with World(scenario=scenario, image_noise_std=image_noise_std, seed=seed) as world:
        perception, tracker = start_loop(world, q0, gains, variant)
        cameras = perception.cameras
        writer = _video(video, world)
        try:
            for index, frame in enumerate(
                closed_loop(world, perception, tracker, frames, state_feedback, fault)
            ):
                truth, estimate, command = frame.truth, frame.estimate, frame.command
                rows.append(
                    {
                        "t": truth.t,
                        "end_effector": truth.joint_spheres["red"],
                        "sphere_true": truth.sphere,
                        "sphere_estimated": estimate.sphere.position,
                        "green": truth.joint_spheres["green"],
                        "box_true": truth.box,
                        "q_true": truth.q,
                        "q_estimated": estimate.q,
                        "q_command": command.q,
                        "step_us": frame.step_us,
                        "vision_ms": frame.vision_ms,
                        "hidden": len(estimate.hidden),
                        "dropped": len(estimate.dropped),
                        "faults": len(frame.faults),
                        "red_hidden": sum(obj == "red" for _, obj in estimate.hidden),
                        "reprojection_rms_px": estimate.reprojection_rms_px,
                        "sphere_coasting": estimate.sphere.coasting,
                        "refused": command.refused,
                        "saturated": command.saturated,
                    }
                )
                if writer is not None:
                    views = [
                        label(_annotated(frame.seen[n], frame.images[n], estimate, c, world), n)
                        for n, c in cameras.items()
                    ]
                    writer.write(side_by_side(views))
                if progress is not None:
                    progress(index + 1, frames)
        finally:
            if writer is not None:
                writer.close()
        arrays = {name: np.array([row[name] for row in rows], dtype=float) for name in rows[0]}
        q_true = arrays["q_true"]
        lower, upper = world.arm.lower - LIMIT_TOLERANCE, world.arm.upper + LIMIT_TOLERANCE
        return TrackingLog(
            **arrays,
            reach_gap=reach_gap(world.arm, arrays["sphere_true"]),
            joint_limit_violations=int(((q_true < lower) | (q_true > upper)).any(axis=1).sum()),
            clipped_commands=world.clipped_commands,
            velocity_limit_exceeded_steps=world.velocity_limit_exceeded_steps,
            solver_failures=tracker.solver_failures,
            variant=variant,
            fault_frames_by_kind=(
                dict(fault.frames_by_kind) if isinstance(fault, FaultInjector) else {}
            ),
        )


def _annotated(
    seen: Image | None, rendered: Image, estimate: Estimate, camera: CameraModel, world: World
) -> Image:
    """The view perception saw, with its detections drawn; a dropped frame as black."""
    shown = np.zeros_like(rendered) if seen is None else seen
    return draw_detections(shown, estimate, camera, world.arm)


def _video(stem: Path | None, world: World) -> VideoWriter | None:
    if stem is None:
        return None
    stem.parent.mkdir(parents=True, exist_ok=True)
    cameras = world.camera_models()
    width = sum(c.width for c in cameras.values()) + 4 * (len(cameras) - 1)
    height = max(c.height for c in cameras.values())
    return VideoWriter(stem, fps=CAMERA_RATE, frame_size=(width, height))


def tracking_metrics(log: TrackingLog, settle_s: float = SETTLE_S) -> dict[str, object]:
    """The run's figures, after the first ``settle_s`` seconds where it says so.

    ``tracking_rms_m`` and ``tracking_max_m`` are the true end effector's distance to the true
    sphere; ``reach_floor_rms_m`` is what no controller can do better than (the sphere's
    distance from the reachable workspace), ``tracking_excess_rms_m`` the error above it, and
    ``tracking_reachable_rms_m`` the error over the frames where the sphere is within reach.
    ``green_box_min_m`` and ``green_box_mean_m`` are the true green joint's distance from the
    true box centre.
    """
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    settled = log.t >= log.t[0] + settle_s
    if not settled.any():
        settled = np.ones_like(settled)
    reachable = settled & (log.reach_gap < 1e-3)
    excess = np.maximum(error - log.reach_gap, 0.0)
    green_box = np.linalg.norm(log.green - log.box_true, axis=1)[settled]
    return {
        "variant": log.variant,
        "tracking_rms_m": _rms(error[settled]),
        "tracking_max_m": float(error[settled].max()),
        "reach_floor_rms_m": _rms(log.reach_gap[settled]),
        "tracking_excess_rms_m": _rms(excess[settled]),
        "tracking_excess_max_m": float(excess[settled].max()),
        "tracking_reachable_rms_m": _rms(error[reachable]) if reachable.any() else math.nan,
        "reachable_fraction": float(reachable.sum() / settled.sum()),
        "green_box_min_m": float(green_box.min()),
        "green_box_mean_m": float(green_box.mean()),
        "joint_limit_violations": log.joint_limit_violations,
        "solver_failures": log.solver_failures,
        "clipped_commands": log.clipped_commands,
        "velocity_limit_exceeded_steps": log.velocity_limit_exceeded_steps,
        "refused_steps": int(log.refused.sum()),
        "red_hidden_frames": int(np.count_nonzero(log.red_hidden[settled] == 2)),
        "saturated_steps": int(log.saturated.sum()),
        **_fault_metrics(log, settled, excess),
        "step_median_us": float(np.median(log.step_us)),
        "step_p99_us": float(np.percentile(log.step_us, 99)),
        "vision_ms_median": float(np.median(log.vision_ms)),
        "frames": len(log.t),
        "settle_s": settle_s,
    }


def write_tracking_outputs(log: TrackingLog, out: Path) -> dict[str, object]:
    """Write ``metrics.json``, ``log.csv`` and ``tracking.png`` into ``out``; return the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = tracking_metrics(log)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    # every per-frame array of the log, in its order: positions as _x, _y, _z, joints _1.._4
    columns: dict[str, FloatArray] = {}
    for entry in fields(log):
        values = getattr(log, entry.name)
        if not isinstance(values, np.ndarray):
            continue  # a count over the run
        if values.ndim == 1:
            columns[entry.name] = values[:, None]
            continue
        suffixes = "xyz" if values.shape[1] == 3 else [str(j + 1) for j in range(values.shape[1])]
        for i, suffix in enumerate(suffixes):
            columns[f"{entry.name}_{suffix}"] = values[:, i : i + 1]
    with (out / "log.csv").open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(list(columns))
        writer.writerows(np.hstack(list(columns.values())).tolist())
    plot_tracking(
        out / "tracking.png",
        log.t,
        log.sphere_true,
        log.end_effector,
        log.reach_gap,
        SETTLE_S,
        "The end effector against the orange sphere (both true, base frame)\n"
        f"RMS error after {SETTLE_S:g} s: {metrics['tracking_rms_m']:.3f} m; "
        f"out of reach alone: {metrics['reach_floor_rms_m']:.3f} m",
    )
    return metrics


RECOVERY_S = 1.0
"""Seconds after a fault that still count as its frames in the degradation figures."""


def _fault_metrics(
    log: TrackingLog, settled: npt.NDArray[np.bool_], excess: FloatArray
) -> dict[str, object]:
    """What the faults touched, and the tracking error above the reach floor during each
    fault and the :data:`RECOVERY_S` after it, against the rest of the scored frames."""
    faulted = log.faults > 0
    times = log.t[faulted]
    last = np.searchsorted(times, log.t, side="right") - 1
    recent = (
        (last >= 0) & (log.t - times[np.maximum(last, 0)] <= RECOVERY_S) if times.size else faulted
    )
    during, clean = settled & recent, settled & ~recent
    return {
        "fault_frames": int(faulted.sum()),
        "fault_frames_by_kind": dict(log.fault_frames_by_kind),
        "fault_recovery_s": RECOVERY_S,
        "dropped_views": int(log.dropped.sum()),
        "hidden_views": int(log.hidden.sum()),
        "tracking_excess_rms_during_faults_m": _rms(excess[during]) if during.any() else math.nan,
        "tracking_excess_rms_without_faults_m": _rms(excess[clean]) if clean.any() else math.nan,
    }


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))
