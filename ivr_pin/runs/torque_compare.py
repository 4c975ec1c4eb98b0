"""``ivr-pin compare --drive torque``: the torque-level controllers, and PlaCo, back to back.

Each controller runs :func:`~ivr_pin.runs.track.run_tracking` with the torque drive on the same
scenario from the same start, on the same physics, cameras and encoders:
:data:`~ivr_pin.control.torque_tracker.TORQUE_CONTROLLERS` (the operational-space controller
with the dynamically consistent and with the kinematic projector, the strict and the weighted
torque QP, each with the whole stack: the end effector, the arm's clearance from the box, the
joints' margins) and the anchor, PlaCo's ``DynamicsSolver`` in its own environment
(:mod:`ivr_pin.runs.placo_tracker`; left out, and said so, where ``make anchor`` has not built
it). One table: tracking, torques, saturation, energy, the end-effector acceleration the lower
levels caused, the arm's clearance from the box, and the controller's step (for PlaCo the
round trip through its pipe, and its solve on its server's own clock).
"""

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ivr_pin.control.torque_tracker import TORQUE_CONTROLLERS
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.placo_tracker import PLACO
from ivr_pin.runs.recording import RunRecording
from ivr_pin.runs.track import EncoderSettings, run_tracking
from ivr_pin.runs.tracking_log import TrackingLog
from ivr_pin.runs.tracking_metrics import SETTLE_S
from ivr_pin.runs.tracking_outputs import write_tracking_outputs
from ivr_pin.scenario import Scenario

CONTROLLERS: tuple[str, ...] = (*TORQUE_CONTROLLERS, PLACO)
"""Every controller the comparison can run, in its order."""

COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("tracking_rms_m", "RMS m", ".4f"),
    ("tracking_max_m", "max m", ".4f"),
    ("torque_rms_max_nm", "torque RMS N m", ".0f"),
    ("torque_peak_max_nm", "peak N m", ".0f"),
    ("torque_saturated_steps", "saturated", "d"),
    ("energy_j", "energy J", ".0f"),
    ("secondary_acceleration_max", "leak m/s²", ".1e"),
    ("arm_box_min_m", "arm-box min m", ".3f"),
    ("arm_box_penetration_frames", "penetration", "d"),
    ("solver_failures", "solver fail.", "d"),
    ("step_median_us", "step med µs", ".1f"),
)
"""The table's columns: metric key, heading, format."""


def anchor_available() -> bool:
    """Whether PlaCo's environment is there (``make anchor``)."""
    from ivr_pin.runs.placo_anchor import default_venv

    return (default_venv() / "bin" / "python").is_file()


def run_torque_comparison(
    duration: float,
    controllers: Sequence[str] = CONTROLLERS,
    scenario: Scenario | None = None,
    q0: FloatArray | None = None,
    encoders: EncoderSettings | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    robot: str = "coloured",
    record: RunRecording | None = None,
) -> dict[str, TrackingLog]:
    """Run each of ``controllers`` (names in :data:`CONTROLLERS`) for ``duration`` s, with the
    bundled robot ``robot`` (:data:`~ivr_pin.resources.ROBOTS`); with ``record``, each run is
    logged into that recording under its controller's name
    (:class:`~ivr_pin.runs.recording.RunRecording`).

    PlaCo is left out where its environment is missing (see :func:`anchor_available`).

    Raises:
        InputError: an unknown controller, or none; an unknown robot.
    """
    unknown = [name for name in controllers if name not in CONTROLLERS]
    if unknown or not controllers:
        raise InputError(
            f"unknown torque controller(s) {unknown}; the controllers are {', '.join(CONTROLLERS)}"
        )
    logs = {}
    for name in controllers:
        if name == PLACO and not anchor_available():
            continue
        logs[name] = run_tracking(
            duration,
            scenario=scenario,
            q0=q0,
            drive="torque",
            torque_controller=name,
            variant="qp-strict",  # the whole stack below the end effector
            encoders=encoders,
            progress=None if progress is None else _named(progress, name),
            robot=robot,
            record=record,
            record_prefix=name,
        )
    return logs


def _named(progress: Callable[[str, int, int], None], name: str) -> Callable[[int, int], None]:
    return lambda done, total: progress(name, done, total)


def write_torque_comparison(logs: dict[str, TrackingLog], out: Path) -> dict[str, object]:
    """Each run's files in ``out/<controller>/``, ``out/metrics.json`` (every run's figures)
    and ``out/tracking.png`` (each one's error over time); returns the metrics by controller."""
    out.mkdir(parents=True, exist_ok=True)
    metrics: dict[str, object] = {}
    for name, log in logs.items():
        figures = write_tracking_outputs(log, out / name)
        metrics[name] = figures
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    _plot(logs, out / "tracking.png")
    return metrics


def torque_comparison_table(metrics: dict[str, object], anchor_missing: bool) -> str:
    """One row per controller; a note where PlaCo was left out."""
    width = max(len(name) for name in metrics)
    heads = [head for _, head, _ in COLUMNS]
    lines = ["  ".join([f"{'controller':<{width}}", *(f"{h:>{max(len(h), 8)}}" for h in heads)])]
    for name, figures in metrics.items():
        assert isinstance(figures, dict)
        cells = []
        for (key, head, fmt), _ in zip(COLUMNS, heads, strict=True):
            value = figures.get(key, math.nan)
            text = (
                "–"
                if value is None or (isinstance(value, float) and math.isnan(value))
                else (format(value, fmt))
            )
            cells.append(f"{text:>{max(len(head), 8)}}")
        lines.append("  ".join([f"{name:<{width}}", *cells]))
    lines.append(
        f"scored after {SETTLE_S:g} s; leak: the end-effector acceleration the lower levels "
        "caused (– where the controller does not separate them); PlaCo's step is the round trip "
        "through its pipe"
    )
    if anchor_missing:
        lines.append("PlaCo left out: its environment is missing (run `make anchor`)")
    return "\n".join(lines)


def _plot(logs: dict[str, TrackingLog], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, log in logs.items():
        error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
        axes[0].semilogy(log.t, np.maximum(error, 1e-6), label=name, lw=1)
        if log.secondary_acceleration is not None:
            axes[1].semilogy(log.t, np.maximum(log.secondary_acceleration, 1e-18), label=name, lw=1)
    axes[0].set_ylabel("end effector to sphere (m)")
    axes[1].set_ylabel("leak (m/s²)")
    axes[1].set_xlabel("t (s)")
    for axis in axes:
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.suptitle("Torque level: each controller on the same scenario, physics and cameras")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
