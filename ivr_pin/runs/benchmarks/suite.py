"""``ivr-pin bench``: every benchmark in one process, one table of medians and ratios, as JSON.

Each benchmark measures its methods and its baseline in the same run
(:mod:`ivr_pin.runs.benchmarks`); here every measurement becomes a :class:`BenchRow`: what was
timed, its median, the baseline it is compared with, their ratio (median ÷ the baseline's
median, so < 1 is faster) and the goal, if the issue set one, met or not. The baselines are the
tools one would otherwise use: raw Pinocchio and the hand-written numpy K(q), J(q) (kinematics,
control), Pinocchio's ``computeDistances`` (the arm–box distance), pink with daqp and qpsolvers'
OSQP (null space), the Pinocchio terms alone and PlaCo's DynamicsSolver (torque), a bare
``mj_step`` and a plain render (world), whole-frame search (vision).

``quick=True`` runs every benchmark with a fraction of its repeats and frames: the same table,
noisier.
"""

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from ivr_pin.errors import InputError


@dataclass(frozen=True)
class BenchRow:
    """One measurement.

    Attributes:
        benchmark: which benchmark (``kinematics``, ``control``, ``arm_box``, ``nullspace``,
            ``world``, ``vision``).
        case: what was measured, where a benchmark has several kinds (``one q``, ``render
            800×800``, ...); the method's name otherwise.
        method: what was timed.
        median: the median over the benchmark's repeats.
        unit: ``µs``, ``ms`` or ``RTF`` (the real-time factor, simulated s per wall s).
        baseline: the method it is compared with, measured in the same run.
        ratio: median ÷ the baseline's median.
        goal: the issue's goal for it, in words (empty if none).
        met: whether the goal is met (``None`` if there is none).
    """

    benchmark: str
    case: str
    method: str
    median: float
    unit: str
    baseline: str
    ratio: float
    goal: str = ""
    met: bool | None = None


def kinematics_rows(quick: bool) -> list[BenchRow]:
    """ArmModel, raw Pinocchio and numpy K(q), J(q), against raw Pinocchio."""
    from ivr_pin.runs.benchmarks import kinematics

    timings = kinematics.run(repeats=5 if quick else 31, batch=1000 if quick else 10_000)
    base = {t.case: t for t in timings if t.method.startswith("raw Pinocchio")}
    rows = []
    for t in timings:
        ratio = t.median_us / base[t.case].median_us
        goal = t.case == "one q" and t.method == "ArmModel"
        rows.append(
            BenchRow(
                "kinematics", t.case, t.method, t.median_us, "µs", base[t.case].method, ratio,
                f"≤ {kinematics.GOAL_RATIO:g}× raw Pinocchio" if goal else "",
                ratio <= kinematics.GOAL_RATIO if goal else None,
            )
        )  # fmt: skip
    return rows


def control_rows(quick: bool) -> list[BenchRow]:
    """The controller's step and its parts, on Pinocchio and on the numpy J(q)."""
    from ivr_pin.runs.benchmarks import control

    timings = control.run(repeats=3 if quick else 31, steps=300 if quick else 900)
    base = next(t for t in timings if t.method == control.NUMPY)
    rows = []
    for t in timings:
        goal = t.method == control.CORE
        rows.append(
            BenchRow(
                "control", t.method, t.method, t.median_us, "µs", base.method,
                t.median_us / base.median_us,
                f"≤ {control.GOAL_US:g} µs" if goal else "",
                t.median_us <= control.GOAL_US if goal else None,
            )
        )  # fmt: skip
    return rows


def arm_box_rows(quick: bool) -> list[BenchRow]:
    """The arm–box distance (ArmBoxClearance), against pin.computeDistances over the same
    GeometryModel."""
    from ivr_pin.runs.benchmarks import arm_box

    timings = arm_box.run(repeats=1 if quick else 5, ticks=300 if quick else arm_box.TICKS)
    base = {t.case: t for t in timings if t.method == arm_box.BASELINE}
    rows = []
    for t in timings:
        goal = t.case == arm_box.WORLD and t.method == arm_box.EVALUATE
        rows.append(
            BenchRow(
                "arm_box", t.case, t.method, t.median_us, "µs", base[t.case].method,
                t.median_us / base[t.case].median_us,
                f"≤ {arm_box.GOAL_US:g} µs" if goal else "",
                t.median_us <= arm_box.GOAL_US if goal else None,
            )
        )  # fmt: skip
    return rows


def nullspace_rows(quick: bool) -> list[BenchRow]:
    """The task stack by projectors and by the QPs with each solver, against pink with daqp."""
    try:
        from ivr_pin.runs.benchmarks import nullspace
    except ImportError as error:  # pink is the bench extra
        raise InputError(
            f"the null-space benchmark needs pin-pink: pip install 'ivr-pin[bench]' ({error})"
        ) from None
    timings = nullspace.run(repeats=1 if quick else 5, steps=300 if quick else 900)
    base = next(t for t in timings if t.method == nullspace.PINK_DAQP)
    rows = []
    for t in timings:
        goal = nullspace.GOALS_US.get(t.method)
        rows.append(
            BenchRow(
                "nullspace", t.method, t.method, t.median_us, "µs", base.method,
                t.median_us / base.median_us,
                "" if goal is None else f"≤ {goal:g} µs",
                None if goal is None else t.median_us <= goal,
            )
        )  # fmt: skip
    return rows


def torque_rows(quick: bool) -> list[BenchRow]:
    """The torque-level steps against the Pinocchio terms they need, and PlaCo's (the anchor,
    where ``make anchor`` has built its environment)."""
    from ivr_pin.runs.benchmarks import torque

    timings, note = torque.run(repeats=2 if quick else 11, steps=300 if quick else 1000)
    if note:
        print(note)
    base = next(t for t in timings if t.method == torque.BASELINE)
    rows = []
    for t in timings:
        goal = torque.GOALS_US.get(t.method)
        rows.append(
            BenchRow(
                "torque", t.method, t.method, t.median_us, "µs", base.method,
                t.median_us / base.median_us,
                "" if goal is None else f"≤ {goal:g} µs",
                None if goal is None else t.median_us <= goal,
            )
        )  # fmt: skip
    return rows


def world_rows(quick: bool) -> list[BenchRow]:
    """Rendering, physics and the closed loop's real-time factor."""
    from ivr_pin.runs.benchmarks import world

    timings = world.run(
        repeats=2 if quick else 5,
        seconds=1.0 if quick else 5.0,
        render_calls=3 if quick else 10,
        step_calls=500 if quick else 2000,
    )
    rows = []
    for t in timings:
        base = next(b for b in timings if b.case == t.case and b.method in world.BASELINES)
        goal, met = "", None
        if t.method == world.PAIR and t.case.endswith(world.GOAL_SIZE):
            goal, met = f"≤ {world.GOAL_PAIR_MS:g} ms", t.median <= world.GOAL_PAIR_MS
        elif t.method == world.WORLD_FRAME_STEP:
            ratio = t.median / base.median
            goal, met = f"≤ {world.GOAL_STEP_RATIO:g}× mj_step", ratio <= world.GOAL_STEP_RATIO
        elif t.method == world.TRACK_LOOP:
            goal, met = f"≥ {world.GOAL_TRACK_RTF:g}× real time", t.median >= world.GOAL_TRACK_RTF
        elif t.method == world.PAIR_NOISE:
            # what the noise adds to the pair's render, measured against it in the same run
            pair = next(p for p in timings if p.case == t.case and p.method == world.PAIR)
            added = t.median - pair.median
            goal = f"noise ≤ {world.GOAL_NOISE_MS:g} ms (adds {added:.1f})"
            met = added <= world.GOAL_NOISE_MS
        rows.append(
            BenchRow(
                "world", t.case, t.method, t.median, t.unit, base.method, t.median / base.median,
                goal, met,
            )
        )  # fmt: skip
    return rows


def vision_rows(quick: bool) -> list[BenchRow]:
    """Perception per frame pair, by stage, with regions of interest against whole frames."""
    from ivr_pin.runs.benchmarks import vision

    timings = vision.run(frames=90 if quick else 890)
    base = {t.stage: t for t in timings if t.method == "full frame"}
    rows = []
    for t in timings:
        baseline = base[t.stage].median_ms
        goal = t.method == "regions" and t.stage == vision.TOTAL
        rows.append(
            BenchRow(
                "vision", t.stage, t.method, t.median_ms, "ms", "full frame",
                t.median_ms / baseline if baseline > 0 else math.nan,
                f"≤ {vision.GOAL_MS:g} ms" if goal else "",
                t.median_ms <= vision.GOAL_MS if goal else None,
            )
        )  # fmt: skip
    # the black arm's pipeline, against the coloured one's with regions
    coloured = {t.stage: t.median_ms for t in timings if t.method == "regions"}
    for t in vision.run_black(frames=90 if quick else 890):
        baseline = coloured.get(t.stage, math.nan)
        goal = t.stage == vision.TOTAL
        rows.append(
            BenchRow(
                "vision", t.stage, vision.BLACK, t.median_ms, "ms", "regions",
                t.median_ms / baseline if baseline > 0 else math.nan,
                f"≤ {vision.BLACK_GOAL_MS:g} ms" if goal else "",
                t.median_ms <= vision.BLACK_GOAL_MS if goal else None,
            )
        )  # fmt: skip
    return rows


BENCHMARKS: dict[str, Callable[[bool], list[BenchRow]]] = {
    "kinematics": kinematics_rows,
    "control": control_rows,
    "arm_box": arm_box_rows,
    "nullspace": nullspace_rows,
    "torque": torque_rows,
    "world": world_rows,
    "vision": vision_rows,
}
"""Every benchmark by name, in the order ``ivr-pin bench`` runs them."""


def run_benchmarks(
    names: Sequence[str] = tuple(BENCHMARKS),
    quick: bool = False,
    progress: Callable[[str], None] | None = None,
) -> list[BenchRow]:
    """Run the named benchmarks in turn, in this process.

    Args:
        names: from :data:`BENCHMARKS`.
        quick: fewer repeats and frames (see the module docstring).
        progress: called with each benchmark's name before it runs.

    Raises:
        InputError: an unknown name (the message lists them), or pink missing for ``nullspace``.
    """
    unknown = [name for name in names if name not in BENCHMARKS]
    if unknown or not names:
        raise InputError(
            f"unknown benchmark(s) {unknown or list(names)}; the benchmarks are "
            f"{', '.join(BENCHMARKS)}"
        )
    rows: list[BenchRow] = []
    for name in dict.fromkeys(names):
        if progress is not None:
            progress(name)
        rows += BENCHMARKS[name](quick)
    return rows


def bench_table(rows: Sequence[BenchRow]) -> str:
    """The rows as one text table, grouped by benchmark, with the goals at the end."""
    header = ("benchmark", "case", "method", "median", "unit", "÷ baseline", "baseline", "goal")
    cells = [
        (
            r.benchmark,
            "" if r.case == r.method else r.case,
            r.method,
            f"{r.median:.3f}" if r.median < 100 else f"{r.median:.1f}",
            r.unit,
            f"{r.ratio:.2f}x",
            r.baseline,
            "" if r.met is None else f"{r.goal}: {'met' if r.met else 'MISSED'}",
        )
        for r in rows
    ]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(header)]
    right = {3, 5}  # the numbers
    lines = []
    for row in (header, *cells):
        lines.append(
            "  ".join(
                cell.rjust(w) if i in right else cell.ljust(w)
                for i, (cell, w) in enumerate(zip(row, widths, strict=True))
            ).rstrip()
        )
    goals = [r for r in rows if r.met is not None]
    met = sum(bool(r.met) for r in goals)
    lines.append(f"\ngoals met: {met} of {len(goals)}")
    return "\n".join(lines)


def write_bench_json(rows: Sequence[BenchRow], path: Path) -> None:
    """Write the rows to ``path`` as JSON: a list of :class:`BenchRow`'s fields."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # utf-8 whatever the locale: the units hold µ and the cases ×
    text = json.dumps([asdict(r) for r in rows], ensure_ascii=False, indent=2, allow_nan=True)
    path.write_text(text + "\n", encoding="utf-8")
