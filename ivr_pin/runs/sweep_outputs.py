"""What ``ivr-pin sweep`` writes: its rows aggregated over seeds, as a table, JSON, CSV and plot.

The rows are :func:`~ivr_pin.runs.sweep.run_sweep`'s, one
:class:`~ivr_pin.runs.sweep.EpisodeResult` per episode; rows that differ only by seed form a
group (:data:`GroupKey`), summarised by the mean and sample standard deviation over its seeds
(:func:`sweep_summary`, :func:`sweep_table`) and plotted (:func:`plot_sweep`).
"""

import csv
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

# Figure without pyplot: no global backend or display, figures freed with their objects
from matplotlib.figure import Figure

from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import InputError
from ivr_pin.runs.sweep import TIMING_FIELDS, EpisodeResult
from ivr_pin.runs.tracking_metrics import SETTLE_S

SUMMARY_METRICS: tuple[str, ...] = (
    "tracking_rms_m",
    "tracking_excess_rms_m",
    "green_box_min_m",
    "green_box_mean_m",
    "step_median_us",
    "vision_ms_median",
    "wall_s",
)
"""The metrics the summary gives as mean and standard deviation over seeds."""
SUMMARY_COUNTS: tuple[str, ...] = ("joint_limit_violations", "solver_failures", "refused_steps")
"""The counts the summary totals over seeds."""


GroupKey = tuple[str, str, str | None, float, float]
"""(variant, gains, scenario, duration_s, image_noise_std): the rows that differ only by seed."""


def _group_key(row: EpisodeResult) -> GroupKey:
    return (row.variant, row.gains, row.scenario, row.duration_s, row.image_noise_std)


def _groups(rows: Sequence[EpisodeResult]) -> dict[GroupKey, list[EpisodeResult]]:
    """The rows by :data:`GroupKey`, in the order each group first appears."""
    groups: dict[GroupKey, list[EpisodeResult]] = {}
    for row in rows:
        groups.setdefault(_group_key(row), []).append(row)
    return groups


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1; 0 for a single value)."""
    array = np.asarray(values, dtype=np.float64)
    std = float(array.std(ddof=1)) if array.size > 1 else 0.0
    return float(array.mean()), std


def sweep_summary(rows: Sequence[EpisodeResult]) -> list[dict[str, object]]:
    """Per variant × gains × scenario (× duration × noise): the seeds, the mean and sample
    standard deviation over them of each of :data:`SUMMARY_METRICS` (``<metric>_mean``,
    ``<metric>_std``, in the metric's unit), and the total of each of :data:`SUMMARY_COUNTS`."""
    summary = []
    for (variant, gains, scenario, duration_s, noise), group in _groups(rows).items():
        entry: dict[str, object] = {
            "variant": variant,
            "gains": gains,
            "scenario": scenario,
            "duration_s": duration_s,
            "image_noise_std": noise,
            "seeds": [row.seed for row in group],
        }
        for key in SUMMARY_METRICS:
            mean, std = _mean_std([float(getattr(row, key)) for row in group])
            entry[f"{key}_mean"], entry[f"{key}_std"] = mean, std
        for key in SUMMARY_COUNTS:
            entry[f"{key}_total"] = sum(int(getattr(row, key)) for row in group)
        summary.append(entry)
    return summary


_TABLE_STATS: tuple[tuple[str, str, str], ...] = (
    ("tracking_rms_m", "tracking RMS m", ".4f"),
    ("tracking_excess_rms_m", "above reach floor m", ".4f"),
    ("green_box_min_m", "green-box min m", ".3f"),
    ("step_median_us", "step µs", ".0f"),
    ("wall_s", "wall s", ".1f"),
)
"""The table's mean ± std columns: metric, heading, format."""
_TABLE_COUNTS: tuple[tuple[str, str], ...] = (
    ("joint_limit_violations", "limit viol."),
    ("solver_failures", "QP fails"),
    ("refused_steps", "refused"),
)
"""The table's totals over seeds: metric, heading."""


def sweep_table(rows: Sequence[EpisodeResult]) -> str:
    """The rows aggregated over seeds as a text table: one line per variant × gains × scenario
    (× duration and noise where those vary), mean ± sample std of the headline metrics and
    the totals of the failure counts; then a note on what was scored."""
    groups = _groups(rows)
    settings = {(key[3], key[4]) for key in groups}
    labels: list[list[str]] = []
    for variant, gains, scenario, duration_s, noise in groups:
        name = "original" if scenario is None else Path(scenario).stem
        label = [variant, gains, name]
        if len(settings) > 1:
            label += [f"{duration_s:g} s", f"noise {noise:g}"]
        labels.append(label)
    heads = ["variant", "gains", "scenario"] + (["duration", "noise"] if len(settings) > 1 else [])
    cells: list[list[str]] = []
    for label, group in zip(labels, groups.values(), strict=True):
        line = [*label, str(len(group))]
        for key, _, fmt in _TABLE_STATS:
            mean, std = _mean_std([float(getattr(row, key)) for row in group])
            line.append(f"{mean:{fmt}} ± {std:{fmt}}")
        line += [str(sum(int(getattr(row, key)) for row in group)) for key, _ in _TABLE_COUNTS]
        cells.append(line)
    heads += ["seeds"] + [h for _, h, _ in _TABLE_STATS] + [h for _, h in _TABLE_COUNTS]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    text_columns = len(heads) - len(_TABLE_STATS) - len(_TABLE_COUNTS) - 1

    def render(values: Sequence[str]) -> str:
        return "  ".join(
            f"{v:<{w}}" if i < text_columns else f"{v:>{w}}"
            for i, (v, w) in enumerate(zip(values, widths, strict=True))
        ).rstrip()

    scored = _scored(rows)
    note = (
        f"{len(rows)} episodes; mean ± sample std over seeds, counts totalled; {scored}; "
        "timings (step, wall) are measured, not reproducible"
    )
    return "\n".join([render(heads), *(render(c) for c in cells), note])


def _scored(rows: Sequence[EpisodeResult]) -> str:
    """Which frames the metrics score, in words."""
    if min(row.duration_s for row in rows) > SETTLE_S:
        return f"scored after the first {SETTLE_S:g} s"
    return f"episodes of at most {SETTLE_S:g} s are scored over every frame, approach included"


def write_sweep_outputs(rows: Sequence[EpisodeResult], out: Path) -> dict[str, object]:
    """Write ``sweep.csv`` (a row per episode, :meth:`EpisodeResult.record`), ``metrics.json``
    (the rows and :func:`sweep_summary`) and ``sweep.png`` into ``out``; return the metrics."""
    if not rows:
        raise InputError("no rows to write: a sweep has at least one episode")
    out.mkdir(parents=True, exist_ok=True)
    records = [row.record() for row in rows]
    with (out / "sweep.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    metrics: dict[str, object] = {
        "episodes": records,
        "summary": sweep_summary(rows),
        "settle_s": SETTLE_S,
        "timing_fields": list(TIMING_FIELDS),
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    plot_sweep(out / "sweep.png", rows)
    return metrics


_PANELS: tuple[tuple[str, str], ...] = (
    ("tracking_rms_m", "tracking error RMS (m)\nend effector to sphere, lower is better"),
    ("green_box_min_m", "green joint to box, closest (m)\nhigher is better"),
)


def plot_sweep(path: Path, rows: Sequence[EpisodeResult]) -> Path:
    """The tracking error and the green joint's closest approach to the box, per variant: a
    dot per seed, and the mean ± sample std beside them, a colour per gains × scenario
    (× duration × noise) group."""
    variants = [v for v in VARIANTS if any(row.variant == v for row in rows)]
    series: dict[tuple[str, str | None, float, float], list[EpisodeResult]] = {}
    for row in rows:
        series.setdefault(_group_key(row)[1:], []).append(row)
    settings = {(key[2], key[3]) for key in series}
    figure = Figure(figsize=(5 + 1.6 * len(variants), 7.5))
    axes = figure.subplots(len(_PANELS), 1, sharex=True)
    slot = min(0.8 / len(series), 0.4)  # each group's share of a variant's width on the x axis
    for axis, (metric, ylabel) in zip(axes, _PANELS, strict=True):
        for index, ((gains, scenario, duration_s, noise), group) in enumerate(series.items()):
            name = "original" if scenario is None else Path(scenario).stem
            label = f"gains {gains}, {name}"
            if len(settings) > 1:
                label += f", {duration_s:g} s, noise {noise:g}"
            colour = f"C{index % 10}"
            labelled = False
            for position, variant in enumerate(variants):
                values = [float(getattr(r, metric)) for r in group if r.variant == variant]
                if not values:
                    continue
                x = position - 0.4 + slot * (index + 0.5)
                axis.scatter(
                    np.full(len(values), x - slot * 0.12), values, s=14, color=colour, alpha=0.6
                )
                mean, std = _mean_std(values)
                axis.errorbar(
                    x + slot * 0.12,
                    mean,
                    yerr=std,
                    fmt="o",
                    color=colour,
                    capsize=3,
                    label=None if labelled else label,
                )
                labelled = True
        axis.set_ylabel(ylabel)
        axis.set_ylim(bottom=0.0)
        axis.grid(alpha=0.3, axis="y")
    axes[0].legend(loc="best", fontsize="small", title="mean ± std; dots: seeds")
    axes[-1].set_xticks(range(len(variants)), variants)
    axes[-1].set_xlim(-0.5, len(variants) - 0.5)
    axes[-1].set_xlabel("null-space variant")
    seeds = sorted({row.seed for row in rows})
    figure.suptitle(
        f"{len(rows)} episodes, {len(seeds)} seed{'s' if len(seeds) > 1 else ''} each; "
        f"{_scored(rows)}",
        fontsize="medium",
    )
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=100)
    return path
