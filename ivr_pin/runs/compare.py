"""``ivr-pin compare``: the same closed loop once per null-space variant, scored side by side.

Each variant (:data:`~ivr_pin.control.variants.VARIANTS`: ``none``, ``projector``,
``qp-weighted``, ``qp-strict``) runs :func:`~ivr_pin.runs.track.run_tracking` on the same
scenario from the same start: the same images and physics up to the controllers' differences.
The spare degree of freedom keeps the green joint away from the box; the comparison is how far
it kept it (``green_box_min_m``, ``green_box_mean_m``; and the whole arm, every collision
geometry: ``arm_box_min_m``, ``arm_box_penetration_frames``), at what cost to the tracking
(``tracking_rms_m``), within the limits (``joint_limit_violations``), at what speed
(``step_median_us``, ``step_p99_us``) and how often a QP failed (``solver_failures``).

Goals (issue 6): each null-space variant keeps ``tracking_rms_m`` within 10 % of ``none``'s and
raises ``green_box_min_m`` above it; the QP variants have no joint-limit violations.
"""

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ivr_pin.control import PIDGains
from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import InputError
from ivr_pin.runs.plots import plot_distances
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_log import TrackingLog
from ivr_pin.runs.tracking_metrics import SETTLE_S
from ivr_pin.runs.tracking_outputs import write_tracking_outputs
from ivr_pin.scenario import Scenario

TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("tracking_rms_m", "tracking RMS m", ".4f"),
    ("green_box_min_m", "green-box min m", ".3f"),
    ("green_box_mean_m", "green-box mean m", ".3f"),
    ("arm_box_min_m", "arm-box min m", ".3f"),
    ("arm_box_penetration_frames", "penetration frames", "d"),
    ("joint_limit_violations", "limit violations", "d"),
    ("step_median_us", "step median µs", ".1f"),
    ("step_p99_us", "step p99 µs", ".1f"),
    ("solver_failures", "solver failures", "d"),
)
"""The table's columns: metric key, heading, format."""
TRACKING_TOLERANCE = 0.10
"""A null-space variant may track this much worse than ``none`` (a fraction of its RMS)."""


def run_comparison(
    duration: float = 30.0,
    variants: Sequence[str] = VARIANTS,
    gains: PIDGains | None = None,
    scenario: Scenario | None = None,
    video_dir: Path | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, TrackingLog]:
    """Run the closed loop once per variant.

    Args:
        duration: s per run.
        variants: names from :data:`VARIANTS`, each at most once.
        gains: the PID's gains (default :meth:`PIDGains.default`), the same for every variant.
        scenario: the targets' trajectories (default the original orbits).
        video_dir: write ``<variant>.mp4`` there for each variant (both views, detections drawn).
        progress: called with (variant, frames done, frames in all) after every frame.

    Raises:
        InputError: an unknown or repeated variant.
    """
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown or len(set(variants)) != len(variants) or not variants:
        raise InputError(
            f"variants must be distinct names from {', '.join(VARIANTS)}; got {list(variants)!r}"
        )
    logs = {}
    for variant in variants:
        logs[variant] = run_tracking(
            duration,
            gains,
            scenario=scenario,
            video=None if video_dir is None else video_dir / variant,
            progress=None if progress is None else _named(progress, variant),
            variant=variant,
        )
    return logs


def _named(progress: Callable[[str, int, int], None], name: str) -> Callable[[int, int], None]:
    return lambda done, total: progress(name, done, total)


def write_comparison_outputs(logs: dict[str, TrackingLog], out: Path) -> dict[str, object]:
    """Write ``metrics.json`` (per variant, and the goals), ``green_box.png`` (the green joint's
    distance from the box over time, every variant), and each variant's own run files in
    ``<variant>/``; return the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    per_variant = {name: write_tracking_outputs(log, out / name) for name, log in logs.items()}
    metrics: dict[str, object] = {"variants": per_variant, "goals": comparison_goals(per_variant)}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    first = next(iter(logs.values()))
    plot_distances(
        out / "green_box.png",
        first.t,
        {name: np.linalg.norm(log.green - log.box_true, axis=1) for name, log in logs.items()},
        SETTLE_S,
        "The green joint's distance from the box (both true), per variant",
        "green joint to box (m)",
    )
    return metrics


def comparison_goals(per_variant: dict[str, dict[str, object]]) -> dict[str, dict[str, bool]]:
    """For each null-space variant, whether it meets each goal against ``none`` (empty when
    ``none`` was not run)."""
    if "none" not in per_variant:
        return {}
    baseline = per_variant["none"]
    rms, closest = _number(baseline, "tracking_rms_m"), _number(baseline, "green_box_min_m")
    goals = {}
    for name, metrics in per_variant.items():
        if name == "none":
            continue
        goal = {
            "tracking_within_10_percent_of_none": _number(metrics, "tracking_rms_m")
            <= rms * (1.0 + TRACKING_TOLERANCE),
            "green_box_min_above_none": _number(metrics, "green_box_min_m") > closest,
        }
        if name.startswith("qp"):
            goal["no_joint_limit_violations"] = metrics["joint_limit_violations"] == 0
        goals[name] = goal
    return goals


def comparison_table(metrics: dict[str, object]) -> str:
    """The variants' headline figures as a text table, and the goals met or missed."""
    per_variant = metrics["variants"]
    goals = metrics["goals"]
    assert isinstance(per_variant, dict) and isinstance(goals, dict)
    width = max(len("variant"), *(len(name) for name in per_variant))
    lines = [f"{'variant':<{width}}" + "".join(f"  {h:>{len(h)}}" for _, h, _ in TABLE_COLUMNS)]
    for name, row in per_variant.items():
        cells = [f"  {row[key]:>{len(h)}{fmt}}" for key, h, fmt in TABLE_COLUMNS]
        lines.append(f"{name:<{width}}" + "".join(cells))
    for name, goal in goals.items():
        missed = [key.replace("_", " ") for key, met in goal.items() if not met]
        lines.append(
            f"{name}: " + ("every goal met" if not missed else "MISSES " + "; ".join(missed))
        )
    return "\n".join(lines)


def _number(metrics: dict[str, object], key: str) -> float:
    value = metrics[key]
    assert isinstance(value, int | float), f"{key} is not a number: {value!r}"
    return float(value)
