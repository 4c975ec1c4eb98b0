"""What a closed-loop run writes: its metrics, log and plot, its video, and its summary in words."""

import csv
import json
from dataclasses import fields
from pathlib import Path

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.loop import CAMERA_RATE, LoopFrame
from ivr_pin.runs.overlay import draw_detections
from ivr_pin.runs.plots import plot_tracking
from ivr_pin.runs.tracking_log import TrackingLog
from ivr_pin.runs.tracking_metrics import SETTLE_S, tracking_metrics
from ivr_pin.runs.video import RgbImage, VideoWriter, label, side_by_side
from ivr_pin.sim import World
from ivr_pin.vision.perception import Estimate, Image


def write_tracking_outputs(log: TrackingLog, out: Path) -> dict[str, object]:
    """Write ``metrics.json``, ``log.csv`` and ``tracking.png`` into ``out``; return the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = tracking_metrics(log)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    # every per-frame array of the log, in its order: positions as _x, _y, _z, joints _1.._4
    # (and the levels of level_disturbance, when there is one, _1.._L)
    columns: dict[str, FloatArray] = {}
    for entry in fields(log):
        values = getattr(log, entry.name)
        if not isinstance(values, np.ndarray):
            continue  # a count over the run
        if values.ndim == 1:
            columns[entry.name] = values[:, None]
            continue
        positions = values.shape[1] == 3 and entry.name != "level_disturbance"
        suffixes = "xyz" if positions else [str(j + 1) for j in range(values.shape[1])]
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


def open_tracking_video(stem: Path | None, world: World) -> VideoWriter | None:
    """A video writer for :func:`tracking_video_frame`'s frames to ``<stem>.mp4`` (or .gif),
    its parent directory created; ``None`` for no ``stem``."""
    if stem is None:
        return None
    stem.parent.mkdir(parents=True, exist_ok=True)
    cameras = world.camera_models()
    width = sum(c.width for c in cameras.values()) + 4 * (len(cameras) - 1)
    height = max(c.height for c in cameras.values())
    return VideoWriter(stem, fps=CAMERA_RATE, frame_size=(width, height))


def tracking_video_frame(
    frame: LoopFrame, cameras: dict[str, CameraModel], world: World
) -> RgbImage:
    """The views perception saw in ``frame``, each with its detections drawn and labelled with
    its camera's name, side by side in the order of ``cameras``."""
    views = [
        label(_annotated(frame.seen[n], frame.images[n], frame.estimate, c, world), n)
        for n, c in cameras.items()
    ]
    return side_by_side(views)


def _annotated(
    seen: Image | None, rendered: Image, estimate: Estimate, camera: CameraModel, world: World
) -> Image:
    """The view perception saw, with its detections drawn; a dropped frame as black."""
    shown = np.zeros_like(rendered) if seen is None else seen
    return draw_detections(shown, estimate, camera, world.arm)


def tracking_summary(metrics: dict[str, object], gains: str, state_feedback: bool) -> str:
    """The headline figures of a tracking run (:func:`tracking_metrics`), in a few lines."""
    source = "true joint angles (comparison only)" if state_feedback else "the cameras alone"
    how = f"gains {gains}, joints from {source}"
    if metrics.get("drive") == "torque":
        how = f"torque drive, {metrics['variant']}, targets from the cameras"
    how = f"the {metrics.get('robot', 'coloured')} robot, {how}"
    return "\n".join(
        [
            f"{how}; after the first {metrics['settle_s']:.0f} s:",
            f"  tracking error RMS {metrics['tracking_rms_m']:.3f} m, max "
            f"{metrics['tracking_max_m']:.3f} m",
            f"  of which out of reach (no controller can do better): RMS "
            f"{metrics['reach_floor_rms_m']:.3f} m; above that floor: RMS "
            f"{metrics['tracking_excess_rms_m']:.3f} m, "
            f"max {metrics['tracking_excess_max_m']:.3f} m",
            f"  where the sphere is within reach ({metrics['reachable_fraction']:.0%} of the "
            f"time): RMS {metrics['tracking_reachable_rms_m']:.3f} m",
            f"  joint limit violations {metrics['joint_limit_violations']}, refused estimates "
            f"{metrics['refused_steps']}; controller step median {metrics['step_median_us']:.1f} "
            f"µs, p99 {metrics['step_p99_us']:.1f} µs; vision {metrics['vision_ms_median']:.2f} ms",
            f"  null space: {metrics['variant']}; green joint to box min "
            f"{metrics['green_box_min_m']:.3f} m, mean {metrics['green_box_mean_m']:.3f} m; "
            f"solver failures {metrics['solver_failures']}",
            f"  whole arm to box (collision geometry, every frame): min "
            f"{metrics['arm_box_min_m']:.3f} m ({metrics['arm_box_min_geometry']}); frames in "
            f"penetration {metrics['arm_box_penetration_frames']} (counted: the world has no "
            "contacts)",
            *_occlusion_summary(metrics),
            *_fault_summary(metrics),
            *_torque_summary(metrics),
        ]
    )


def _torque_summary(metrics: dict[str, object]) -> list[str]:
    """Lines on a torque-driven run's torques, where the metrics have them."""
    if "torque_rms_nm" not in metrics:
        return []
    rms = ", ".join(f"{value:.0f}" for value in metrics["torque_rms_nm"])  # type: ignore[attr-defined]
    peak = ", ".join(f"{value:.0f}" for value in metrics["torque_peak_nm"])  # type: ignore[attr-defined]
    return [
        f"  torque drive: torques RMS ({rms}) N m, peak ({peak}) N m; physics steps saturated "
        f"{metrics['torque_saturated_steps']}; energy {metrics['energy_j']:.0f} J; end-effector "
        f"acceleration from the lower levels at most {metrics['secondary_acceleration_max']:.2g} "
        "m/s²"
    ]


def _occlusion_summary(metrics: dict[str, object]) -> list[str]:
    """A line on what perception left out, where the metrics have it."""
    if "occluded_views" not in metrics:
        return []
    return [
        f"  left out before the joint fit {metrics['occluded_views']} views "
        f"({metrics['occluded_frames']} frames), by its gates {metrics.get('rejected_views', 0)}"
        f"; the sphere from one view {metrics.get('sphere_one_view_frames', 0)} frames, "
        f"from none {metrics.get('sphere_unseen_frames', 0)}"
    ]


def _fault_summary(metrics: dict[str, object]) -> list[str]:
    """A line on the injected faults, if there were any."""
    if not metrics["fault_frames"]:
        return []
    kinds = metrics["fault_frames_by_kind"]
    assert isinstance(kinds, dict)
    touched = ", ".join(f"{kind} {count}" for kind, count in kinds.items() if count)
    return [
        f"  faults in {metrics['fault_frames']} frame pairs ({touched}); dropped views "
        f"{metrics['dropped_views']}, stale views {metrics['stale_views']} (left out); above the "
        "reach floor the error was RMS "
        f"{metrics['tracking_excess_rms_during_faults_m']:.3f} m during them (and "
        f"{metrics['fault_recovery_s']:g} s after), "
        f"{metrics['tracking_excess_rms_without_faults_m']:.3f} m otherwise"
    ]
