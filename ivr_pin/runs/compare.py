"""``ivr-pin compare``: the same closed loop once per null-space variant, scored side by side.

Each variant (:data:`~ivr_pin.control.variants.VARIANTS`: ``none``, ``projector``,
``qp-weighted``, ``qp-strict``) runs :func:`~ivr_pin.runs.track.run_tracking` on the same
scenario from the same start: the same images and physics up to the controllers' differences.
The spare degree of freedom keeps the green joint away from the box; the comparison is how far
it kept it (``green_box_min_m``, ``green_box_mean_m``; and the whole arm, every collision
geometry: ``arm_box_min_m``, ``arm_box_penetration_frames``), at what cost to the tracking
(``tracking_rms_m``), within the limits (``joint_limit_violations``), at what speed
(``step_median_us``, ``step_p99_us``) and how often a QP failed (``solver_failures``).

Goals: each null-space variant keeps ``tracking_rms_m`` within 10 % of ``none``'s and the whole
arm's ``arm_box_min_m`` no lower than ``none``'s (to 1 cm) or, where ``none`` stays farther than
:data:`BOX_NEAR_M` (the clearance task's reach), than that; the QP variants have no joint-limit
violations and no frame inside the box (:func:`comparison_goals`). Where the box comes near the
arm the suite asks more (:func:`suite_goals`).

The suite (``ivr-pin compare --suite``, or several ``--scenario`` files): :func:`run_suite` runs
every scenario (:mod:`ivr_pin.runs.scenario_suite`) × variant, writes each scenario's files as it
finishes, and :func:`suite_table` prints one table of scenario × variant; the goals of issue 14
(point 6) are :func:`suite_goals`, on the scenarios where the sphere stays within reach.
"""

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.control import PIDGains
from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import InputError
from ivr_pin.resources import robot_urdf_path
from ivr_pin.runs.local_cluster import check_workers
from ivr_pin.runs.plots import plot_distances, plot_scenario_runs, plot_suite
from ivr_pin.runs.recording import RunRecording
from ivr_pin.runs.scenario_suite import SuiteScenario
from ivr_pin.runs.suite_runs import TORQUE_PREFIX, TORQUE_VARIANTS, SuiteRun, run_suite_runs
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_log import TrackingLog
from ivr_pin.runs.tracking_metrics import GIMBAL_LOCK_JOINT, GIMBAL_LOCK_MARGIN_RAD, SETTLE_S
from ivr_pin.runs.tracking_outputs import write_tracking_outputs
from ivr_pin.scenario import Scenario, load_scenario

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
CLEARANCE_TOLERANCE = 0.01
"""m: a null-space variant's least arm–box clearance may fall this far below ``none``'s (where
the box never comes within the clearance task's reach the variants differ by vision's noise)."""


def run_comparison(
    duration: float = 30.0,
    variants: Sequence[str] = VARIANTS,
    gains: PIDGains | None = None,
    scenario: Scenario | None = None,
    video_dir: Path | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    q0: Sequence[float] | None = None,
    robot: str = "coloured",
    record: RunRecording | None = None,
    cameras: Mapping[str, CameraModel] | None = None,
) -> dict[str, TrackingLog]:
    """Run the closed loop once per variant.

    Args:
        duration: s per run.
        variants: names from :data:`VARIANTS`, each at most once.
        gains: the PID's gains (default :meth:`PIDGains.default`), the same for every variant.
        scenario: the targets' trajectories (default the original orbits).
        video_dir: write ``<variant>.mp4`` there for each variant (both views, detections drawn).
        progress: called with (variant, frames done, frames in all) after every frame.
        q0: the arm's start pose, rad, the same for every variant (default upright, q = 0).
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`).
        record: a recording to log each run into, under its name
            (:class:`~ivr_pin.runs.recording.RunRecording`).
        cameras: the camera models perception is given instead of the world's true ones.

    Raises:
        InputError: an unknown or repeated variant, or an unknown robot.
    """
    _check_variants(variants)
    logs = {}
    for variant in variants:
        logs[variant] = run_tracking(
            duration,
            gains,
            scenario=scenario,
            video=None if video_dir is None else video_dir / variant,
            progress=None if progress is None else _named(progress, variant),
            variant=variant,
            q0=None if q0 is None else np.asarray(q0, dtype=np.float64),
            robot=robot,
            record=record,
            record_prefix=variant,
            cameras=cameras,
        )
    return logs


def _check_variants(variants: Sequence[str], torque: bool = False) -> None:
    known = (*VARIANTS, *TORQUE_VARIANTS) if torque else VARIANTS
    unknown = [v for v in variants if v not in known]
    if unknown or len(set(variants)) != len(variants) or not variants:
        raise InputError(
            f"variants must be distinct names from {', '.join(known)}; got {list(variants)!r}"
        )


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
    ``none`` was not run): tracking within :data:`TRACKING_TOLERANCE` of ``none``'s, the whole
    arm's least clearance from the box no more than :data:`CLEARANCE_TOLERANCE` below
    ``none``'s or :data:`BOX_NEAR_M`, whichever is less (beyond it the clearance task does not
    act, and a variant that tracks differently may pass nearer a box it never needs to avoid),
    and for the QPs no joint-limit violation and no frame inside the box."""
    if "none" not in per_variant:
        return {}
    baseline = per_variant["none"]
    rms = _number(baseline, "tracking_rms_m")
    closest = min(_number(baseline, "arm_box_min_m"), BOX_NEAR_M)
    goals = {}
    for name, metrics in per_variant.items():
        if name == "none":
            continue
        goal = {
            "tracking_within_10_percent_of_none": _number(metrics, "tracking_rms_m")
            <= rms * (1.0 + TRACKING_TOLERANCE),
            "arm_box_min_not_below_none": _number(metrics, "arm_box_min_m")
            >= closest - CLEARANCE_TOLERANCE,
        }
        if name.startswith("qp"):
            goal["no_joint_limit_violations"] = metrics["joint_limit_violations"] == 0
            goal["no_penetration_frames"] = metrics["arm_box_penetration_frames"] == 0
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


# ---------------------------------------------------------------------------------------------
# The scenario suite: every scenario × variant, one table, goals per scenario (issue 14, 5–6)

TRACKING_GOAL_M = 0.02
"""Suite goal: every variant tracks the sphere within this RMS, m, on a scenario where the sphere
stays within reach (after the approach, ``SETTLE_S``)."""
BOX_NEAR_M = 1.0
"""Where a scenario does not say whether the box comes near the arm, it does when ``none``'s
arm–box minimum is under this, m: then the clearance goal applies."""
REACHABLE_FRACTION = 1.0
"""Where a scenario does not say whether the sphere stays within reach, it does when this
fraction of the scored frames has it within 1 mm of the reach (``reachable_fraction``)."""

SUITE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("tracking_rms_m", "RMS m", ".4f"),
    ("over_none_m", "over none m", "+.4f"),
    ("tracking_excess_rms_m", "above reach m", ".4f"),
    ("arm_box_min_m", "arm-box min m", ".3f"),
    ("arm_box_penetration_frames", "penetration", "d"),
    ("joint_limit_violations", "limit viol.", "d"),
    ("gimbal_lock_frames", "gimbal", "d"),
    ("detour_steps", "detour", "d"),
    ("solver_failures", "solver fail.", "d"),
    ("step_median_us", "step med µs", ".1f"),
    ("step_p99_us", "step p99 µs", ".1f"),
)
"""The suite table's columns after scenario and variant: metric key, heading, format.
``over_none_m`` is the variant's tracking RMS minus ``none``'s on the same scenario; the rest
are :func:`~ivr_pin.runs.tracking_metrics.tracking_metrics`' (``penetration``: frames with the
arm inside the box; ``gimbal``: frames with |q2| within ``GIMBAL_LOCK_MARGIN_RAD`` of π/2;
``detour``: steps on a stall detour, :mod:`ivr_pin.control.reach_detour`).
When any run logged ``level_disturbance``, a column per level follows: its largest figure;
when any ran on the torque drive, :data:`TORQUE_COLUMNS` follow."""

TORQUE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("torque_rms_max_nm", "torque RMS N m", ".0f"),
    ("torque_peak_max_nm", "peak N m", ".0f"),
    ("torque_saturated_steps", "saturated", "d"),
    ("energy_j", "energy J", ".0f"),
    ("secondary_acceleration_max", "leak m/s²", ".1e"),
)
"""The suite table's torque columns (the torque-level runs'; – for the others): the largest
joint's RMS torque after the approach, the largest torque applied, the physics steps with one
clipped, the energy, and the largest end-effector acceleration the lower levels caused after
the approach."""

SuiteProgress = Callable[[str, str, int, int], None]
"""Called with (scenario, variant, frames done in that run, frames in that run)."""


def run_suite(
    scenarios: Sequence[SuiteScenario],
    out: Path,
    variants: Sequence[str] = VARIANTS,
    gains: PIDGains | None = None,
    duration: float | None = None,
    video: bool = False,
    progress: SuiteProgress | None = None,
    workers: int = 1,
    robot: str = "coloured",
) -> dict[str, object]:
    """Run every scenario × variant, write each scenario's files and the suite's, return the
    suite summary (:func:`suite_summary`).

    Writes ``<out>/<scenario>/``: ``metrics.json`` (the scenario, every variant's metrics, the
    goals), ``runs.png`` (tracking error, arm–box clearance and |q2| over time, every variant) and
    each variant's own run files in ``<variant>/`` (and ``<variant>.mp4`` with ``video``); and
    ``<out>/suite.json`` (the summary) and ``<out>/suite.png`` (every scenario × variant).
    A scenario is written as soon as it has run.

    Args:
        scenarios: the scenarios (:func:`~ivr_pin.runs.scenario_suite.suite_scenarios`).
        out: the output folder (created).
        variants: names from :data:`VARIANTS`, each at most once.
        gains: the PID's gains (default :meth:`PIDGains.default`).
        duration: s for every scenario; ``None``: each scenario's own ``duration_s``.
        video: also write each run's two views.
        progress: called after every frame (:data:`SuiteProgress`); with ``workers`` > 1, once
            as each run ends.
        workers: runs side by side, each in a process of its own (1: here, one after the
            other; :mod:`ivr_pin.runs.suite_runs`). The logs are the same either way; the step
            and vision timings then measure a shared machine.
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`), every run's.

    Raises:
        InputError: no scenario, two with the same name, a bad variant, a duration ≤ 0,
            ``workers`` not an integer ≥ 1 or an unknown robot (before anything runs).
        TrajectoryError: a scenario file that is not a valid scenario (before anything runs).
    """
    names = [s.name for s in scenarios]
    if not scenarios or len(set(names)) != len(names):
        raise InputError(f"the suite needs scenarios with distinct names; got {names!r}")
    if duration is not None and not (math.isfinite(duration) and duration > 0.0):
        raise InputError(f"duration must be a finite number of seconds > 0; got {duration!r}")
    _check_variants(variants, torque=True)
    check_workers(workers)
    robot_urdf_path(robot)  # an unknown robot fails here, not in a worker
    for entry in scenarios:  # every file read before any run
        load_scenario(entry.path)
    out.mkdir(parents=True, exist_ok=True)
    runs = [
        SuiteRun(
            entry.name,
            str(Path(entry.path).absolute()),
            variant,
            entry.duration_s if duration is None else duration,
            gains,
            entry.start_q,
            str(out / entry.name / variant) if video else None,
            robot=robot,
        )
        for entry in scenarios
        for variant in variants
    ]
    finished: dict[str, dict[str, TrackingLog]] = {entry.name: {} for entry in scenarios}
    by_name = {entry.name: entry for entry in scenarios}
    results_by_name: dict[str, dict[str, object]] = {}

    def write_when_complete(run: SuiteRun, log: TrackingLog) -> None:
        logs = finished[run.scenario]
        logs[run.variant] = log
        if len(logs) == len(variants):  # a scenario is written as soon as it has run
            in_order = {variant: logs[variant] for variant in variants}
            results_by_name[run.scenario] = write_scenario_outputs(
                by_name[run.scenario], in_order, out / run.scenario
            )
            finished[run.scenario] = {}  # its logs are no longer needed

    def run_progress(run: SuiteRun, done: int, total: int) -> None:
        if progress is not None:
            progress(run.scenario, run.variant, done, total)

    run_suite_runs(runs, workers, run_progress, write_when_complete)
    results = [results_by_name[entry.name] for entry in scenarios]
    summary = suite_summary(results, duration)
    (out / "suite.json").write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n")
    plot_suite(
        out / "suite.png",
        [str(r["name"]) for r in results],
        list(variants),
        {str(r["name"]): _variants_of(r) for r in results},
        "The suite: every scenario × variant",
    )
    return summary


def write_scenario_outputs(
    entry: SuiteScenario, logs: dict[str, TrackingLog], out: Path
) -> dict[str, object]:
    """Write one suite scenario's files (see :func:`run_suite`) and return its result
    (:func:`scenario_result`)."""
    out.mkdir(parents=True, exist_ok=True)
    per_variant = {name: write_tracking_outputs(log, out / name) for name, log in logs.items()}
    result = scenario_result(entry, per_variant)
    (out / "metrics.json").write_text(json.dumps(result, indent=2, allow_nan=True) + "\n")
    first = next(iter(logs.values()))
    plot_scenario_runs(
        out / "runs.png",
        first.t,
        {
            name: np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
            for name, log in logs.items()
        },
        {name: log.arm_box_clearance for name, log in logs.items()},
        {name: log.q_true[:, GIMBAL_LOCK_JOINT] for name, log in logs.items()},
        first.reach_gap,
        SETTLE_S,
        GIMBAL_LOCK_MARGIN_RAD,
        f"{entry.name}: {entry.purpose}",
    )
    return result


def scenario_result(
    entry: SuiteScenario, per_variant: dict[str, dict[str, object]]
) -> dict[str, object]:
    """One scenario's metrics, what it was judged to be, and its goals (:func:`suite_goals`).

    ``within_reach`` and ``box_near`` are the scenario's own (:class:`SuiteScenario`) where it
    says, else measured: the sphere within reach on :data:`REACHABLE_FRACTION` of the scored
    frames (the true sphere: the same for every variant), the box near when ``none``'s arm–box
    minimum is under :data:`BOX_NEAR_M` (every variant's if ``none`` did not run). ``notes``
    says where a measurement contradicts what the scenario says.

    Args:
        entry: the scenario.
        per_variant: variant → :func:`~ivr_pin.runs.tracking_metrics.tracking_metrics`, with
            at least ``tracking_rms_m``, ``reachable_fraction``, ``arm_box_min_m`` and
            ``arm_box_penetration_frames``.
    """
    if not per_variant:
        raise InputError(f"scenario {entry.name!r}: no variant's metrics to judge")
    reach_measured = all(
        _number(m, "reachable_fraction") >= REACHABLE_FRACTION for m in per_variant.values()
    )
    baseline = [per_variant["none"]] if "none" in per_variant else list(per_variant.values())
    near_measured = min(_number(m, "arm_box_min_m") for m in baseline) < BOX_NEAR_M
    within_reach = reach_measured if entry.within_reach is None else entry.within_reach
    box_near = near_measured if entry.box_near is None else entry.box_near
    notes = []
    if entry.within_reach is not None and entry.within_reach != reach_measured:
        notes.append(
            f"said {'within' if entry.within_reach else 'out of'} reach, but the run had the "
            f"sphere {'within' if reach_measured else 'out of'} reach"
        )
    return {
        "name": entry.name,
        "scenario": entry.as_json(),
        "within_reach": within_reach,
        "within_reach_measured": reach_measured,
        "box_near": box_near,
        "box_near_measured": near_measured,
        "notes": notes,
        "variants": {
            name: {**metrics, "over_none_m": _over_none(metrics, per_variant)}
            for name, metrics in per_variant.items()
        },
        "goals": suite_goals(per_variant, within_reach, box_near),
    }


def _over_none(metrics: dict[str, object], per_variant: dict[str, dict[str, object]]) -> float:
    if "none" not in per_variant:
        return math.nan
    return _number(metrics, "tracking_rms_m") - _number(per_variant["none"], "tracking_rms_m")


def suite_goals(
    per_variant: dict[str, dict[str, object]], within_reach: bool, box_near: bool
) -> dict[str, dict[str, dict[str, object]]]:
    """The goals of one suite scenario (issue 14, point 6), judged.

    Only where the sphere stays within reach (``within_reach``; else no goal: ``{}``):

    - ``tracking_rms_at_most_2cm``, every variant: ``tracking_rms_m`` ≤ :data:`TRACKING_GOAL_M`;
    - ``no_penetration``, the QP variants (``qp-…``, ``torque/torque-qp-…``):
      ``arm_box_penetration_frames`` = 0;
    - ``arm_box_min_above_none``, every null-space variant, where the box comes near
      (``box_near``) and ``none`` ran: ``arm_box_min_m`` > ``none``'s.

    Returns:
        variant → goal → ``{"met": bool, "value": the figure, "target": the bound, "text": the
        goal in words}``; a variant with no goal that applies is left out.
    """
    if not within_reach:
        return {}
    none_min = (
        _number(per_variant["none"], "arm_box_min_m")
        if box_near and "none" in per_variant
        else None
    )
    goals: dict[str, dict[str, dict[str, object]]] = {}
    for name, metrics in per_variant.items():
        rms = _number(metrics, "tracking_rms_m")
        goal: dict[str, dict[str, object]] = {
            "tracking_rms_at_most_2cm": _goal(
                rms <= TRACKING_GOAL_M, rms, TRACKING_GOAL_M, "tracking RMS ≤ 0.02 m"
            )
        }
        if name.startswith(("qp", f"{TORQUE_PREFIX}torque-qp")):  # the hard damper's
            frames = _number(metrics, "arm_box_penetration_frames")
            goal["no_penetration"] = _goal(frames == 0, frames, 0, "no penetration frames")
        if name != "none" and none_min is not None:
            closest = _number(metrics, "arm_box_min_m")
            goal["arm_box_min_above_none"] = _goal(
                closest > none_min, closest, none_min, "arm-box min above none's"
            )
        goals[name] = goal
    return goals


def _goal(met: bool, value: float, target: float, text: str) -> dict[str, object]:
    return {"met": bool(met), "value": value, "target": target, "text": text}


def suite_summary(
    results: Sequence[dict[str, object]], duration: float | None = None
) -> dict[str, object]:
    """The suite's summary: every scenario's result (:func:`scenario_result`) and the goals
    counted (``goals_met`` of ``goals_judged``; ``goals_missed`` lists each miss as
    ``scenario/variant/goal``)."""
    missed: list[str] = []
    judged = 0
    for result in results:
        goals = result["goals"]
        assert isinstance(goals, dict)
        for variant, goal in goals.items():
            for key, verdict in goal.items():
                judged += 1
                if not verdict["met"]:
                    missed.append(f"{result['name']}/{variant}/{key}")
    return {
        "scenarios": list(results),
        "duration_override_s": duration,
        "goals_judged": judged,
        "goals_met": judged - len(missed),
        "goals_missed": missed,
    }


def suite_table(summary: dict[str, object]) -> str:
    """The suite as one text table (a row per scenario × variant, :data:`SUITE_COLUMNS`, the
    goals' verdict last), then each scenario's goals met or missed and the count."""
    results = summary["scenarios"]
    assert isinstance(results, list)
    levels = max((len(_levels(m)) for r in results for m in _variants_of(r).values()), default=0)
    torque = any(m.get("drive") == "torque" for r in results for m in _variants_of(r).values())
    extra = TORQUE_COLUMNS if torque else ()
    headings = [h for _, h, _ in SUITE_COLUMNS] + [f"L{k + 1} disturb. max" for k in range(levels)]
    headings += [h for _, h, _ in extra]
    formats = [f for _, _, f in SUITE_COLUMNS] + [".3g"] * levels + [f for _, _, f in extra]
    scenario_width = max(len("scenario"), *(len(str(r["name"])) for r in results))
    variant_width = max(len("variant"), *(len(v) for r in results for v in _variants_of(r)))
    header = [f"{'scenario':<{scenario_width}}  {'variant':<{variant_width}}"]
    header += [f"  {h}" for h in headings] + ["  goals"]
    lines = ["".join(header)]
    for result in results:
        goals = result["goals"]
        assert isinstance(goals, dict)
        for name, metrics in _variants_of(result).items():
            cells = [f"{result['name']!s:<{scenario_width}}  {name:<{variant_width}}"]
            values = [
                math.nan if (key, name) == ("over_none_m", "none") else metrics.get(key, math.nan)
                for key, _, _ in SUITE_COLUMNS
            ]
            found = _levels(metrics)
            values += [found[k] if k < len(found) else math.nan for k in range(levels)]
            values += [metrics.get(key, math.nan) for key, _, _ in extra]
            for value, heading, fmt in zip(values, headings, formats, strict=True):
                cells.append(f"  {_cell(value, fmt):>{len(heading)}}")
            cells.append(f"  {_verdict(goals.get(name))}")
            lines.append("".join(cells))
    lines.append("")
    for result in results:
        lines.extend(_goal_lines(result))
    met, judged, missed = summary["goals_met"], summary["goals_judged"], summary["goals_missed"]
    assert isinstance(missed, list)
    lines.append(
        f"goals: {met} of {judged} met" + (f"; {len(missed)} MISSED (above)" if missed else "")
    )
    return "\n".join(lines)


def _variants_of(result: dict[str, object]) -> dict[str, dict[str, object]]:
    variants = result["variants"]
    assert isinstance(variants, dict)
    return variants


def _levels(metrics: dict[str, object]) -> list[float]:
    value = metrics.get("level_disturbance_max")
    return [float(v) for v in value] if isinstance(value, list) else []


def _cell(value: object, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    assert isinstance(value, int | float), f"not a number: {value!r}"
    return f"{int(value):{fmt}}" if fmt.endswith("d") else f"{float(value):{fmt}}"


def _verdict(goals: object) -> str:
    if not isinstance(goals, dict) or not goals:
        return "–"
    missed = sum(not verdict["met"] for verdict in goals.values())
    return "met" if not missed else f"MISSED {missed} of {len(goals)}"


def _goal_lines(result: dict[str, object]) -> list[str]:
    """The goals of one scenario in words, a line per variant."""
    name = result["name"]
    given = result.get("notes", [])
    notes = [f"{name}: note: {note}" for note in (given if isinstance(given, list) else [])]
    if not result["within_reach"]:
        return [f"{name}: no goals (the sphere leaves the reach)", *notes]
    goals = result["goals"]
    assert isinstance(goals, dict)
    lines = []
    for variant, goal in goals.items():
        missed = [
            f"{v['text']} ({_figure(v['value'])} against {_figure(v['target'])})"
            for v in goal.values()
            if not v["met"]
        ]
        met = [v["text"] for v in goal.values() if v["met"]]
        text = "MISSES " + "; ".join(missed) if missed else "every goal met"
        if missed and met:
            text += f" (meets {'; '.join(met)})"
        lines.append(f"{name} / {variant}: {text}")
    return [*lines, *notes]


def _figure(value: object) -> str:
    if isinstance(value, float) and not value.is_integer():
        return f"{value:.4f}"
    return f"{value:g}" if isinstance(value, float) else str(value)
