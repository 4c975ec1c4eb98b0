"""Plots of runs against ground truth, written as PNG files (matplotlib, no display needed)."""

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

# Figure without pyplot: no global backend or display, figures freed with their objects
from matplotlib.figure import Figure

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
