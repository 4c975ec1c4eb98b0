"""The vision experiment: the original joint motion watched by both cameras, scored against truth.

The world runs the original joint motion (optionally with joint 1 moving) with both targets on
their orbits and the light sweeping; every camera frame goes through :class:`Perception`, and
every estimate is compared with :meth:`World.truth`. Ground truth is read only for scoring.
"""

import csv
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.camera_file import matching_cameras
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.plots import plot_series_against_truth
from ivr_pin.runs.recording import RunRecording
from ivr_pin.scenario import Scenario
from ivr_pin.sim import World
from ivr_pin.trajectories import original_joint_motion
from ivr_pin.vision.perception import Estimate, Perception

JOINTS = ("joint1", "joint2", "joint3", "joint4")


@dataclass(frozen=True, eq=False)
class EstimationLog:
    """Per-frame arrays of one run (N frames); positions in the base frame.

    Attributes:
        t: (N,) s.
        q_true, q_model, q_baseline: (N, 4) rad.
        sphere_true, sphere_estimated, sphere_baseline, box_true, box_estimated: (N, 3) m.
        correct_classification: (N,) 1 correct, 0 wrong, NaN where a view did not show both.
        hidden: (N,) number of (camera, object) pairs hidden in the frame.
        joint1_observable: (N,) bool.
        vision_ms: (N,) perception time per frame pair, ms.
        robot: the bundled robot the run used (:data:`~ivr_pin.resources.ROBOTS`).
    """

    t: FloatArray
    q_true: FloatArray
    q_model: FloatArray
    q_baseline: FloatArray
    sphere_true: FloatArray
    sphere_estimated: FloatArray
    sphere_baseline: FloatArray
    box_true: FloatArray
    box_estimated: FloatArray
    correct_classification: FloatArray
    hidden: FloatArray
    joint1_observable: FloatArray
    vision_ms: FloatArray
    robot: str = "coloured"


def run_estimation(
    duration: float = 30.0,
    move_joint1: bool = False,
    fps: float = 30.0,
    progress: Callable[[int, int], None] | None = None,
    scenario: Scenario | None = None,
    robot: str = "coloured",
    record: RunRecording | None = None,
    cameras: Mapping[str, CameraModel] | None = None,
) -> EstimationLog:
    """Run the vision experiment for ``duration`` seconds at ``fps`` camera frames per second,
    the targets moving as ``scenario`` says (default: the original orbits), with the bundled
    ``robot`` (:data:`~ivr_pin.resources.ROBOTS`: the black one's joints come from its
    outline). With ``record``, every frame is logged into that recording as well (the views,
    the arm and the targets, true and estimated, the errors;
    :class:`~ivr_pin.runs.recording.RunRecording`). ``cameras``: the camera models perception
    is given (calibrated ones, :mod:`ivr_pin.camera_file`) instead of the world's true ones;
    :func:`~ivr_pin.camera_file.matching_cameras` checks them against the world's."""
    motion = original_joint_motion(move_joint1)
    rows: list[dict[str, object]] = []
    frames = max(1, round(duration * fps))
    with World(scenario, robot=robot) as world:
        world.reset(motion(0.0))
        models = (
            world.camera_models()
            if cameras is None
            else matching_cameras(cameras, world.resolutions)
        )
        perception = Perception(models, world.arm)
        perception.reset(motion(0.0))
        if record is not None:
            record.begin("", world.arm, perception.cameras)
        for frame in range(frames):
            if frame:
                world.step(motion(world.t + 1 / fps), 1 / fps)
            images = world.render()
            start = time.perf_counter()
            estimate = perception.perceive(images, world.t)
            elapsed = (time.perf_counter() - start) * 1e3
            rows.append(_score(world, perception, estimate, elapsed))
            if record is not None:
                truth = world.truth()
                record.log_frame(frame, world.t, images, estimate, truth.q, truth.sphere, truth.box)
            if progress is not None:
                progress(frame + 1, frames)
    columns = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
    return EstimationLog(**columns, robot=robot)


def _score(
    world: World, perception: Perception, estimate: Estimate, elapsed_ms: float
) -> dict[str, object]:
    truth = world.truth()
    correct = []
    for name, camera in perception.cameras.items():
        view = estimate.views[name]
        if view.sphere_centre is None or view.box_centre is None:
            continue
        to_sphere = np.linalg.norm(view.sphere_centre - camera.project(truth.sphere))
        to_box = np.linalg.norm(view.sphere_centre - camera.project(truth.box))
        correct.append(float(to_sphere < to_box))
    return {
        "t": truth.t,
        "q_true": truth.q,
        "q_model": estimate.q,
        "q_baseline": estimate.q_baseline,
        "sphere_true": truth.sphere,
        "sphere_estimated": estimate.sphere.position,
        "sphere_baseline": estimate.sphere_baseline,
        "box_true": truth.box,
        "box_estimated": estimate.box.position,
        "correct_classification": min(correct) if correct else math.nan,
        "hidden": len(estimate.hidden),
        "joint1_observable": estimate.joint1_observable,
        "vision_ms": elapsed_ms,
    }


def estimation_metrics(log: EstimationLog) -> dict[str, object]:
    """The run's figures: per-joint RMS and max error per method, target errors, and more."""
    metrics: dict[str, object] = {"robot": log.robot}
    for key, estimate in (("model", log.q_model), ("baseline", log.q_baseline)):
        error = _wrap(estimate - log.q_true)
        metrics.setdefault("joint_rms_rad", {})[key] = dict(  # type: ignore[index]
            zip(JOINTS, _nan_rms(error), strict=True)
        )
        metrics.setdefault("joint_max_rad", {})[key] = dict(  # type: ignore[index]
            zip(JOINTS, _nan_max(error), strict=True)
        )
    sphere_error = np.linalg.norm(log.sphere_estimated - log.sphere_true, axis=1)
    baseline_error = np.linalg.norm(log.sphere_baseline - log.sphere_true, axis=1)
    box_error = np.linalg.norm(log.box_estimated - log.box_true, axis=1)
    classified = log.correct_classification[np.isfinite(log.correct_classification)]
    metrics.update(
        sphere_err_median_m=_nan_stat(np.median, sphere_error),
        sphere_err_p95_m=_nan_stat(lambda e: np.percentile(e, 95), sphere_error),
        sphere_baseline_err_median_m=_nan_stat(np.median, baseline_error),
        box_err_median_m=_nan_stat(np.median, box_error),
        classification_accuracy=float(classified.mean()) if classified.size else math.nan,
        classified_frames=int(classified.size),
        frames=len(log.t),
        occluded_frames=int(np.count_nonzero(log.hidden)),
        joint1_unobservable_frames=int(np.count_nonzero(log.joint1_observable == 0)),
        vision_ms_median=float(np.median(log.vision_ms)),
        vision_ms_p95=float(np.percentile(log.vision_ms, 95)),
    )
    return metrics


def write_estimation_outputs(log: EstimationLog, out: Path) -> dict[str, object]:
    """Write ``metrics.json``, ``log.csv`` and the PNG plots into ``out``; return the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = estimation_metrics(log)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    with (out / "log.csv").open("w", newline="") as file:
        writer = csv.writer(file)
        columns = {
            "t": log.t[:, None],
            **_columns("q_true", log.q_true, JOINTS),
            **_columns("q_model", log.q_model, JOINTS),
            **_columns("q_baseline", log.q_baseline, JOINTS),
            **_columns("sphere_true", log.sphere_true, "xyz"),
            **_columns("sphere_estimated", log.sphere_estimated, "xyz"),
            **_columns("sphere_baseline", log.sphere_baseline, "xyz"),
            **_columns("box_true", log.box_true, "xyz"),
            **_columns("box_estimated", log.box_estimated, "xyz"),
            "hidden": log.hidden[:, None],
            "vision_ms": log.vision_ms[:, None],
        }
        writer.writerow(list(columns))
        table = np.hstack([np.atleast_2d(v).reshape(len(log.t), -1) for v in columns.values()])
        writer.writerows(table.tolist())
    plot_series_against_truth(
        out / "joints.png",
        log.t,
        log.q_true,
        {"model fit": log.q_model, "report (arctan2)": log.q_baseline},
        JOINTS,
        "rad",
        "Joint angles from the two cameras against the truth",
    )
    plot_series_against_truth(
        out / "sphere.png",
        log.t,
        log.sphere_true,
        {
            "calibrated + filtered": log.sphere_estimated,
            "report (orthographic)": log.sphere_baseline,
        },
        ("x", "y", "z"),
        "m",
        "The orange sphere from the two cameras against the truth (base frame)",
    )
    return metrics


def estimation_summary(metrics: dict[str, object]) -> str:
    """The headline figures of an estimation run (:func:`estimation_metrics`), as a short table."""
    rms = metrics["joint_rms_rad"]
    peak = metrics["joint_max_rad"]
    assert isinstance(rms, dict) and isinstance(peak, dict)
    lines = [f"{'joint':<8}{'model RMS':>12}{'model max':>12}{'report RMS':>12}{'report max':>12}"]
    for joint in rms["model"]:
        lines.append(
            f"{joint:<8}{rms['model'][joint]:12.4f}{peak['model'][joint]:12.4f}"
            f"{rms['baseline'][joint]:12.4f}{peak['baseline'][joint]:12.4f}"
        )
    fusion = float(metrics["sphere_baseline_err_median_m"])  # type: ignore[arg-type]
    lines.append(
        "(rad; the report's method assumes joint 1 = 0"
        + (", and needs the joints' colours: none for the black robot)"
        if metrics.get("robot") == "black"
        else ", and the original two cameras: none with these)" if math.isnan(fusion)
        else ")")
    )  # fmt: skip
    report = "none" if math.isnan(fusion) else f"median {fusion:.3f} m"
    lines.append(
        f"sphere: median {metrics['sphere_err_median_m']:.3f} m, p95 "
        f"{metrics['sphere_err_p95_m']:.3f} m (report's orthographic fusion: {report}); box "
        f"median {metrics['box_err_median_m']:.3f} m"
    )
    lines.append(
        f"sphere/box told apart in {100 * float(metrics['classification_accuracy']):.1f} % of "  # type: ignore[arg-type]
        f"{metrics['classified_frames']} frames; {metrics['frames']} frames, "
        f"{metrics['occluded_frames']} with something hidden; vision "
        f"{metrics['vision_ms_median']:.2f} ms median per frame pair"
    )
    return "\n".join(lines)


def _columns(
    prefix: str, values: FloatArray, names: tuple[str, ...] | str
) -> dict[str, FloatArray]:
    return {f"{prefix}_{name}": values[:, i : i + 1] for i, name in enumerate(names)}


def _wrap(angles: FloatArray) -> FloatArray:
    wrapped: FloatArray = (angles + np.pi) % (2 * np.pi) - np.pi
    return wrapped


def _nan_rms(error: FloatArray) -> list[float]:
    return [
        float(np.sqrt(np.nanmean(column**2))) if np.isfinite(column).any() else math.nan
        for column in error.T
    ]


def _nan_max(error: FloatArray) -> list[float]:
    return [
        float(np.nanmax(np.abs(column))) if np.isfinite(column).any() else math.nan
        for column in error.T
    ]


def _nan_stat(statistic: Callable[[FloatArray], object], values: FloatArray) -> float:
    finite = values[np.isfinite(values)]
    return float(statistic(finite)) if finite.size else math.nan  # type: ignore[arg-type]
