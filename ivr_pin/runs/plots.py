"""Plots of runs against ground truth, written as PNG files (matplotlib, no display needed)."""

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

# Figure without pyplot: no global backend or display, figures freed with their objects
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ivr_pin.joint_vectors import FloatArray

_STYLES = ("-", "--", ":", "-.")


def plot_series_against_truth(
    path: Path,
    times: npt.ArrayLike,
    truth: npt.ArrayLike,
    estimates: Mapping[str, npt.ArrayLike],
    labels: Sequence[str],
    unit: str,
    title: str,
    truth_label: str = "true",
) -> Path:
    """One panel per column of ``truth`` (N, k): the truth in black, each estimate in colour.

    Args:
        path: the PNG to write.
        times: (N,) s.
        truth: (N, k) true values.
        estimates: name → (N, k) estimated values (NaN where there was none).
        labels: k panel titles (``joint1``, ``x``, …).
        unit: the values' unit, for the y axes.
        title: the figure's title.
        truth_label: the legend's name for the truth.
    """
    t = np.asarray(times, dtype=np.float64)
    true: FloatArray = np.asarray(truth, dtype=np.float64)
    figure = Figure(figsize=(10, 2.2 * len(labels)))
    axes = np.atleast_1d(figure.subplots(len(labels), 1, sharex=True))
    for column, (axis, label) in enumerate(zip(axes, labels, strict=True)):
        axis.plot(t, true[:, column], color="black", linewidth=2.0, label=truth_label)
        for index, (name, values) in enumerate(estimates.items()):
            series = np.asarray(values, dtype=np.float64)[:, column]
            axis.plot(t, series, _STYLES[index % len(_STYLES)], linewidth=1.2, label=name)
        axis.set_ylabel(f"{label} ({unit})")
        axis.grid(alpha=0.3)
    axes[0].legend(loc="upper right", ncols=1 + len(estimates))
    axes[-1].set_xlabel("t (s)")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path


def plot_tracking(
    path: Path,
    times: npt.ArrayLike,
    target: npt.ArrayLike,
    end_effector: npt.ArrayLike,
    reach_gap: npt.ArrayLike,
    settle_s: float,
    title: str,
) -> Path:
    """The end effector's x, y and z against the target's over time, and the distance between
    them against the part of it that no controller could remove.

    The time where the target is out of the arm's reach is shaded in every panel; the first
    ``settle_s`` seconds, which the metrics leave out, are hatched.

    Args:
        path: the PNG to write.
        times: (N,) s.
        target: (N, 3) the target's true position, m.
        end_effector: (N, 3) the end effector's true position, m.
        reach_gap: (N,) the target's distance from the arm's reachable workspace, m (0 within).
        settle_s: the settling time the metrics leave out, s.
        title: the figure's title.
    """
    t = np.asarray(times, dtype=np.float64)
    goal = np.asarray(target, dtype=np.float64)
    hand = np.asarray(end_effector, dtype=np.float64)
    gap = np.asarray(reach_gap, dtype=np.float64)
    error = np.linalg.norm(hand - goal, axis=1)
    out_of_reach = gap > 1e-3
    figure = Figure(figsize=(10, 9))
    axes = figure.subplots(4, 1, sharex=True, height_ratios=(1, 1, 1, 1.2))
    for column, axis in enumerate(axes[:3]):
        axis.plot(t, goal[:, column], color="black", linewidth=2.0, label="sphere")
        axis.plot(t, hand[:, column], linewidth=1.2, label="end effector")
        axis.set_ylabel(f"{'xyz'[column]} (m)")
    errors = axes[3]
    errors.fill_between(t, 0.0, gap, color="0.8", label="out of reach: no controller can do better")
    errors.plot(t, error, color="C3", linewidth=1.2, label="|sphere − end effector|")
    errors.set_ylabel("error (m)")
    errors.set_ylim(bottom=0.0)
    errors.set_xlabel("t (s)")
    for axis in axes:
        axis.grid(alpha=0.3)
        axis.axvspan(
            t[0],
            t[0] + settle_s,
            facecolor="none",
            edgecolor="0.7",
            hatch="//",
            lw=0,
            label="settling: not scored" if axis is errors else None,
        )
        for start, stop in _intervals(t, out_of_reach):
            axis.axvspan(start, stop, color="0.5", alpha=0.12, lw=0)
    axes[0].legend(loc="upper right", ncols=2)
    errors.legend(loc="upper right")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path


def _intervals(t: FloatArray, flags: npt.NDArray[np.bool_]) -> list[tuple[float, float]]:
    """The (start, stop) times of each run of True in ``flags``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([False], flags, [False])).astype(np.int8)))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def plot_distances(
    path: Path,
    times: npt.ArrayLike,
    distances: Mapping[str, npt.ArrayLike],
    settle_s: float,
    title: str,
    ylabel: str,
) -> Path:
    """Several runs' distance over time on one axis, the first ``settle_s`` seconds hatched.

    Args:
        path: the PNG to write.
        times: (N,) s, shared by every run.
        distances: run name → (N,) distance, m.
        settle_s: the settling time the metrics leave out, s.
        title: the figure's title.
        ylabel: the y axis's label, with its unit.
    """
    t = np.asarray(times, dtype=np.float64)
    figure = Figure(figsize=(10, 4.5))
    axis = figure.subplots()
    for index, (name, values) in enumerate(distances.items()):
        series = np.asarray(values, dtype=np.float64)
        closest = float(series[t >= t[0] + settle_s].min()) if t[-1] >= settle_s else math.nan
        axis.plot(
            t,
            series,
            _STYLES[index % len(_STYLES)],
            linewidth=1.4,
            label=f"{name} (closest {closest:.3f} m)",
        )
    axis.axvspan(
        t[0], t[0] + settle_s, facecolor="none", edgecolor="0.7", hatch="//", lw=0,
        label="settling: not scored",
    )  # fmt: skip
    axis.set_xlabel("t (s)")
    axis.set_ylabel(ylabel)
    axis.grid(alpha=0.3)
    axis.legend(loc="best")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path


def plot_scenario_runs(
    path: Path,
    times: npt.ArrayLike,
    errors: Mapping[str, npt.ArrayLike],
    clearances: Mapping[str, npt.ArrayLike],
    q2: Mapping[str, npt.ArrayLike],
    reach_gap: npt.ArrayLike,
    settle_s: float,
    gimbal_margin: float,
    title: str,
) -> Path:
    """One scenario's runs, every variant on the same three panels over time: the tracking
    error (the part no controller could remove, the sphere's distance from the reach, shaded),
    the whole arm's signed distance from the box (below 0: inside it) and |q2| against the
    gimbal lock (π/2, with the band within ``gimbal_margin`` of it). The first ``settle_s``
    seconds, which the tracking metrics leave out, are hatched.

    Args:
        path: the PNG to write.
        times: (N,) s, shared by every run.
        errors: run name → (N,) tracking error, m.
        clearances: run name → (N,) arm–box signed distance, m.
        q2: run name → (N,) joint 2's angle, rad.
        reach_gap: (N,) the sphere's distance from the reach, m (the same in every run).
        settle_s: the settling time the metrics leave out, s.
        gimbal_margin: rad.
        title: the figure's title.
    """
    t = np.asarray(times, dtype=np.float64)
    gap = np.asarray(reach_gap, dtype=np.float64)
    figure = Figure(figsize=(10, 9))
    error_axis, clearance_axis, q2_axis = figure.subplots(3, 1, sharex=True)
    error_axis.fill_between(t, 0.0, gap, color="0.8", label="out of reach: the floor")
    for index, name in enumerate(errors):
        style = _STYLES[index % len(_STYLES)]
        error_axis.plot(t, np.asarray(errors[name], dtype=np.float64), style, lw=1.2, label=name)
        clearance_axis.plot(t, np.asarray(clearances[name], dtype=np.float64), style, lw=1.2)
        q2_axis.plot(t, np.abs(np.asarray(q2[name], dtype=np.float64)), style, lw=1.2)
    error_axis.set_yscale("symlog", linthresh=0.01)
    error_axis.set_ylim(bottom=0.0)
    error_axis.set_ylabel("tracking error (m)")
    clearance_axis.axhline(0.0, color="C3", lw=1.0, label="touching the box")
    clearance_axis.set_ylabel("arm to box (m)")
    band = f"within {gimbal_margin:g} rad of the gimbal lock"
    q2_axis.axhspan(
        math.pi / 2 - gimbal_margin, math.pi / 2, color="C3", alpha=0.15, lw=0, label=band
    )
    q2_axis.set_ylabel("|q2| (rad)")
    q2_axis.set_ylim(0.0, math.pi / 2 + 0.05)
    q2_axis.set_xlabel("t (s)")
    for axis in (error_axis, clearance_axis, q2_axis):
        axis.grid(alpha=0.3)
        axis.axvspan(t[0], t[0] + settle_s, facecolor="none", edgecolor="0.7", hatch="//", lw=0)
    error_axis.legend(loc="upper right", ncols=3, fontsize="small")
    clearance_axis.legend(loc="upper right", fontsize="small")
    q2_axis.legend(loc="lower right", fontsize="small")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path


def plot_suite(
    path: Path,
    scenarios: Sequence[str],
    variants: Sequence[str],
    metrics: Mapping[str, Mapping[str, Mapping[str, object]]],
    title: str,
) -> Path:
    """The suite at a glance: per scenario a group of bars, one per variant, for the tracking
    RMS (m, log scale, the 2 cm goal drawn) and the arm–box minimum (m, below 0: inside the
    box; a bar's label gives its penetration frames where there were any).

    Args:
        path: the PNG to write.
        scenarios: the scenarios, in order.
        variants: the variants, in order (a missing one is left out of its group).
        metrics: scenario → variant → its metrics (``tracking_rms_m``, ``arm_box_min_m``,
            ``arm_box_penetration_frames``).
        title: the figure's title.
    """
    figure = Figure(figsize=(max(8.0, 1.6 * len(scenarios) + 3.0), 7))
    rms_axis, clearance_axis = figure.subplots(2, 1, sharex=True)
    width = 0.8 / max(1, len(variants))
    centres = np.arange(len(scenarios), dtype=np.float64)
    for index, variant in enumerate(variants):
        offset = centres - 0.4 + width * (index + 0.5)
        rms, closest, frames = [], [], []
        for scenario in scenarios:
            row = metrics.get(scenario, {}).get(variant)
            rms.append(_as_float(row, "tracking_rms_m"))
            closest.append(_as_float(row, "arm_box_min_m"))
            frames.append(_as_float(row, "arm_box_penetration_frames"))
        rms_axis.bar(offset, rms, width, label=variant, color=f"C{index}")
        bars = clearance_axis.bar(offset, closest, width, color=f"C{index}")
        for bar, count in zip(bars, frames, strict=True):
            if count > 0:
                where = (bar.get_x() + bar.get_width() / 2, 0.0)
                clearance_axis.annotate(
                    f"{count:.0f}", where, ha="center", va="bottom", fontsize="x-small", color="C3"
                )
    rms_axis.axhline(0.02, color="C3", lw=1.0, ls="--", label="goal: 2 cm")
    rms_axis.set_yscale("log")
    rms_axis.set_ylabel("tracking RMS (m)")
    rms_axis.legend(loc="upper left", ncols=len(variants) + 1, fontsize="small")
    clearance_axis.axhline(0.0, color="C3", lw=1.0)
    clearance_axis.set_yscale("symlog", linthresh=1.0)
    clearance_axis.set_ylabel("arm–box min (m)\n(red: frames inside)")
    clearance_axis.set_xticks(centres, list(scenarios), rotation=15)
    for axis in (rms_axis, clearance_axis):
        axis.grid(alpha=0.3, axis="y")
    figure.suptitle(title)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path


def _as_float(row: Mapping[str, object] | None, key: str) -> float:
    value = None if row is None else row.get(key)
    return float(value) if isinstance(value, int | float) else math.nan


def plot_reprojection(
    path: Path,
    cameras: Mapping[str, tuple[tuple[int, int], FloatArray, FloatArray]],
    scale: float,
    title: str,
) -> Path:
    """One panel per camera: its image's frame, each sighting where it was seen and its
    reprojection error as an arrow ``scale`` times as long.

    Args:
        path: the PNG to write.
        cameras: name → ((width, height) px, seen (N, 2) px, predicted minus seen (N, 2) px).
        scale: how many times the errors are drawn longer than they are.
        title: the figure's title.
    """
    figure = Figure(figsize=(4.2 * len(cameras), 4.4))
    axes = np.atleast_1d(figure.subplots(1, len(cameras)))
    for axis, (name, ((width, height), seen, error)) in zip(axes, cameras.items(), strict=True):
        axis.add_patch(_frame(width, height))
        axis.quiver(
            seen[:, 0],
            seen[:, 1],
            scale * error[:, 0],
            scale * error[:, 1],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            color="tab:red",
            width=0.004,
        )
        axis.plot(seen[:, 0], seen[:, 1], ".", color="black", markersize=3)
        lengths = np.linalg.norm(error, axis=1)
        axis.set_title(
            f"{name}: median {np.median(lengths):.3f} px, max {lengths.max():.3f} px",
            fontsize=9,
        )
        axis.set_xlim(-0.02 * width, 1.02 * width)
        axis.set_ylim(1.02 * height, -0.02 * height)  # v grows downwards, as in the image
        axis.set_aspect("equal")
        axis.set_xlabel("u (px)")
        axis.set_ylabel("v (px)")
    figure.suptitle(f"{title} (errors drawn {scale:g}× as long)")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path


def _frame(width: int, height: int) -> Rectangle:
    return Rectangle((0, 0), width, height, fill=False, edgecolor="grey", linewidth=1.0)
