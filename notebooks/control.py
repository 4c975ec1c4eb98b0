# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Control: the task stack by three formulations, on the scenario suite
#
# Each control step (`ivr_pin.control.TargetTracker`, 30 Hz) builds a stack of three levels
# (`ivr_pin.control.tracker.STACK_LEVELS`), highest first:
#
# 1. **the end effector** at the task-space PID's velocity $v$: $J\dot q = v$;
# 2. **the whole arm's clearance from the box** (`BoxClearanceTask`): a row per collision
#    geometry within the activation distance $d_a$, asking it to move away at a rate growing
#    with how far inside $d_a$ it is; and, for the QPs only, a hard **velocity damper**
#    $\dot d_i \ge -(d_i - d_s)/\tau$ for every geometry within the influence distance;
# 3. **the joints' margins** from their end stops (`JointMarginTask`; joint 2's is the widest,
#    since at $|q_2| = \pi/2$ joints 1 and 3 line up: the gimbal lock).
#
# and spends the arm's one spare degree of freedom on it in one of four ways
# (`ivr_pin.control.variants.null_space_controller`):
#
# * **none**: damped least squares on level 1 alone (`ResolvedRate`), no stack;
# * **projector** (`StackProjector`): each level's damped step in the null space of the levels
#   above, a lower level scaled down as a whole to keep within the bounds; the clearance only
#   as a task (a projector has no hard inequality);
# * **qp-weighted** (`WeightedStackQP`): one QP, $\sum_k w_k\lVert A_k\dot q - b_k\rVert^2$ with
#   $w_1 \gg w_2 \gg w_3$, the damper and the bounds hard;
# * **qp-strict** (`StrictStackQP`): one QP per level in the null space of the levels above
#   (each level kept exactly), the damper and the bounds hard, joint by joint.
#
# The projector's and the strict QP's lower levels also keep to the joints' *margin band*
# (`JointMarginTask.band()`), so that the clearance cannot swing joint 2 into the gimbal lock;
# the weighted QP's one solve cannot tell its levels apart and has the band only as level 3.
#
# The notebook runs every scenario of the suite (`ivr_pin.runs.scenario_suite`, the scenarios
# of `ivr-pin compare --suite`, with their durations and start poses) in a fast **kinematic
# loop** for every variant, then puts the projector and the strict QP side by side on the same
# inputs tick by tick, then closes the **real loop** (MuJoCo, two cameras, vision) for a few
# seconds of `box-sweep`. Every figure in the text below is printed by the cells; none is
# typed in.

# %%
import math
import os
import sys
import time

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # run as a plain script without a display
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import linprog

from ivr_pin import ArmModel
from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.control import (
    BoxClearanceParameters,
    BoxClearanceTask,
    JointLimits,
    JointMarginTask,
    StackProjector,
    StrictStackQP,
    TargetTracker,
    TaskLevel,
    step_bounds,
)
from ivr_pin.control.tracker import STACK_LEVELS
from ivr_pin.control.variants import VARIANTS, null_space_controller
from ivr_pin.runs.compare import BOX_NEAR_M, TRACKING_GOAL_M, run_comparison
from ivr_pin.runs.scenario_suite import suite_scenarios
from ivr_pin.runs.tracking_metrics import (
    GIMBAL_LOCK_JOINT,
    GIMBAL_LOCK_MARGIN_RAD,
    SETTLE_S,
    gimbal_lock_frames,
    tracking_metrics,
)
from ivr_pin.scenario import load_scenario
from ivr_pin.workspace import reach_gap

arm = ArmModel()
limits = JointLimits.from_arm(arm)
band = JointMarginTask(limits).band()
box_parameters = BoxClearanceParameters()
measure = ArmBoxClearance(arm)  # the whole arm against the box: what the suite scores
RATE = 30.0
dt = 1.0 / RATE
colours = {
    "none": "grey",
    "projector": "tab:blue",
    "qp-weighted": "tab:orange",
    "qp-strict": "tab:green",
}
LOCK = math.pi / 2 - GIMBAL_LOCK_MARGIN_RAD  # |q2| from here on counts as near the gimbal lock

suite = suite_scenarios()
scenarios = {entry.name: load_scenario(entry.path) for entry in suite}
print(f"{'scenario':<19}{'s':>5}  {'within reach':<13}{'box near':<9}start pose (rad)  purpose")
for entry in suite:
    start = "upright" if entry.start_q is None else str(entry.start_q)
    print(
        f"{entry.name:<19}{entry.duration_s:>5g}  {entry.within_reach!s:<13}{entry.box_near!s:<9}"
        f"{start:<17} {entry.purpose}"
    )
print(f"joint 2's band for the lower levels: ±{band.upper[GIMBAL_LOCK_JOINT]:.4f} rad")


def velocity(trajectory, t, h=1e-4):
    """A trajectory's velocity by central differences, m/s."""
    return (trajectory(t + h) - trajectory(t - h)) / (2 * h)


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


# %% [markdown]
# ## A kinematic loop over every scenario
#
# At each tick $t_k = k\,\Delta t$ the tracker gets the true joints, the sphere's position and
# velocity and the box's position and velocity (as `obstacle` and `obstacle_velocity`, what
# the box's filter gives in the closed loop), and its command becomes the joints at $t_{k+1}$:
# perfect servos, perfect state, no rendering. Each tick logs the whole arm's signed distance
# from the box (`ArmBoxClearance`, every collision geometry: negative inside), $|q_2|$, each
# level's disturbance (`JointCommand.level_disturbance`: how much the levels below changed
# that level's task velocity) and the step's time.
#
# Scored as the suite scores the closed loop (`ivr_pin.runs.compare`): tracking after the
# first `SETTLE_S` seconds, against the reach floor (the sphere's distance from the reachable
# set, `ivr_pin.workspace.reach_gap`); penetration and gimbal-lock frames over every frame. The
# cameras play no part here, so the occlusion scenarios only test their trajectories.


# %%
class Recording:
    """A stack controller that keeps what the tracker gave each step and what came back."""

    def __init__(self, inner):
        self.inner = inner
        self.calls = []  # (levels, q, damper, dq) per step

    def step(self, levels, q, dt, inequalities=None):
        result = self.inner.step(levels, q, dt, inequalities)
        self.calls.append((levels, np.array(q), inequalities, result))
        return result

    def __getattr__(self, name):  # solver_failures and the rest, from the controller
        return getattr(self.inner, name)


def damper_use(calls):
    """Per step: the damper has a row; the answer sits on it; the answer breaks it."""
    rows, on, broken = [], [], []
    for _, _, damper, result in calls:
        dq = result.dq
        finite = np.isfinite(damper.bound) if damper is not None else np.zeros(0, dtype=bool)
        slack = damper.bound[finite] - damper.matrix[finite] @ dq if finite.any() else np.ones(1)
        rows.append(bool(finite.any()))
        on.append(bool((np.abs(slack) <= 1e-9).any()))
        broken.append(bool((slack < -1e-9).any()))
    return np.array(rows), np.array(on), np.array(broken)


def kinematic_run(entry, scenario, variant):
    """One variant on one scenario, in the kinematic loop; per-tick arrays."""
    controller = null_space_controller(variant, limits)
    recording = None if controller is None else Recording(controller)
    tracker = TargetTracker(arm, null_space=recording)
    q = np.zeros(arm.nq) if entry.start_q is None else np.array(entry.start_q, dtype=float)
    tracker.reset(q)
    sphere, box = scenario.sphere, scenario.box
    log = {key: [] for key in ("t", "q_in", "v", "q", "error", "clearance", "dist", "us")}
    for k in range(round(entry.duration_s * RATE)):
        t = k * dt
        target, target_speed = sphere(t), velocity(sphere, t)
        obstacle, obstacle_speed = box(t), velocity(box, t)
        began = time.perf_counter_ns()
        command = tracker.step(
            q, target, target_speed, dt, obstacle=obstacle, obstacle_velocity=obstacle_speed
        )
        log["us"].append((time.perf_counter_ns() - began) / 1e3)
        log["q_in"].append(q)
        log["v"].append(np.array(command.task_velocity))
        disturbance = command.level_disturbance
        log["dist"].append(
            np.full(len(STACK_LEVELS), np.nan) if disturbance is None else disturbance
        )
        q = np.array(command.q)
        after = t + dt
        log["t"].append(after)
        log["q"].append(q)
        log["error"].append(np.linalg.norm(arm.frame_position(q, "red") - sphere(after)))
        log["clearance"].append(measure.evaluate(q, box(after)).distance)
    log = {key: np.array(value) for key, value in log.items()}
    log["solver_failures"] = tracker.solver_failures
    log["violations"] = int(((log["q"] < arm.lower - 1e-9) | (log["q"] > arm.upper + 1e-9)).sum())
    log["calls"] = [] if recording is None else recording.calls
    size = len(log["t"])
    log["damper_rows"], log["on_damper"], log["breaks_damper"] = (
        damper_use(log["calls"]) if recording is not None else (np.zeros(size, dtype=bool),) * 3
    )
    return log


began = time.perf_counter()
kinematic, floors = {}, {}
for entry in suite:
    scenario = scenarios[entry.name]
    kinematic[entry.name] = {v: kinematic_run(entry, scenario, v) for v in VARIANTS}
    floors[entry.name] = reach_gap(arm, scenario.sphere.sample(kinematic[entry.name]["none"]["t"]))
kinematic_s = time.perf_counter() - began
print(f"{len(suite)} scenarios × {len(VARIANTS)} variants in {kinematic_s:.1f} s")


def score(log, floor):
    settled = log["t"] >= SETTLE_S
    finite = log["dist"][settled]
    dist_max = [
        float(np.nanmax(column)) if np.isfinite(column).any() else math.nan for column in finite.T
    ]
    return {
        "rms": rms(log["error"][settled]),
        "excess": rms(np.maximum(log["error"] - floor, 0.0)[settled]),
        "reach_floor": rms(floor[settled]),
        "clear_min": float(log["clearance"].min()),
        "penetration": int(np.count_nonzero(log["clearance"] < 0.0)),
        "damper_rows": int(log["damper_rows"].sum()),
        "on_damper": int(log["on_damper"].sum()),
        "breaks_damper": int(log["breaks_damper"].sum()),
        "q2_max": float(np.abs(log["q"][:, GIMBAL_LOCK_JOINT]).max()),
        "gimbal": gimbal_lock_frames(log["q"]),
        "dist_max": dist_max,
        "step_median": float(np.median(log["us"])),
        "step_p99": float(np.percentile(log["us"], 99)),
        "failures": log["solver_failures"],
        "violations": log["violations"],
    }


summary = {
    name: {v: score(log, floors[name]) for v, log in runs.items()}
    for name, runs in kinematic.items()
}
columns = (
    ("rms", "RMS m", ".4f"),
    ("excess", "above reach", ".4f"),
    ("clear_min", "arm-box min", ".3f"),
    ("penetration", "penetr.", "d"),
    ("damper_rows", "damper rows", "d"),
    ("on_damper", "on damper", "d"),
    ("breaks_damper", "breaks it", "d"),
    ("q2_max", "|q2| max", ".3f"),
    ("gimbal", "gimbal", "d"),
    ("step_median", "step med µs", ".0f"),
    ("step_p99", "p99 µs", ".0f"),
    ("failures", "fail.", "d"),
    ("violations", "lim. viol.", "d"),
)
levels = [f"L{k + 1} disturb." for k in range(len(STACK_LEVELS))]
widths = [max(len(h), 7) + 2 for _, h, _ in columns] + [len(h) + 2 for h in levels]
headings = [h for _, h, _ in columns] + levels
print(
    f"{'scenario':<19}{'variant':<12}"
    + "".join(f"{h:>{w}}" for h, w in zip(headings, widths, strict=True))
)
for name, per_variant in summary.items():
    for variant, row in per_variant.items():
        cells = [format(row[key], fmt) for key, _, fmt in columns]
        cells += ["–" if math.isnan(x) else format(x, ".1e") for x in row["dist_max"]]
        print(
            f"{name:<19}{variant:<12}"
            + "".join(f"{c:>{w}}" for c, w in zip(cells, widths, strict=True))
        )
print(
    f"(damper rows: steps with a geometry within the damper's "
    f"{box_parameters.influence_distance:g} m, where the QPs' hard damper has a row; on damper: "
    "the answer on one of its rows; breaks it: the answer approaches the box faster than a row "
    f"allows; gimbal: frames with |q2| ≥ π/2 − {GIMBAL_LOCK_MARGIN_RAD:g}; L1..L3: "
    f"{', '.join(STACK_LEVELS)}, each one's largest disturbance after the approach, m/s for L1)"
)

# %% [markdown]
# One figure per scenario: the tracking error against the reach floor, the whole arm's
# clearance from the box (the damper's safety and influence distances, and the task's
# activation distance, dotted), $|q_2|$ against the gimbal lock (the band the lower levels keep
# to dashed), the end effector's and the clearance's disturbance (zero is drawn at
# $10^{-18}$), and the step times.

# %%
FLOOR = 1e-18
for entry in suite:
    runs, floor = kinematic[entry.name], floors[entry.name]
    fig, axes = plt.subplots(1, 5, figsize=(22, 3.6))
    for variant, log in runs.items():
        colour, t = colours[variant], log["t"]
        axes[0].semilogy(t, np.maximum(log["error"], 1e-6), color=colour, label=variant)
        axes[1].plot(t, log["clearance"], color=colour, label=variant)
        axes[2].plot(t, np.abs(log["q"][:, GIMBAL_LOCK_JOINT]), color=colour, label=variant)
        if variant != "none":
            for level, style in ((0, "-"), (1, "--")):
                axes[3].semilogy(
                    log["t"] - dt,
                    np.maximum(np.nan_to_num(log["dist"][:, level], nan=FLOOR), FLOOR),
                    style,
                    color=colour,
                    lw=1,
                    label=f"{variant}: {STACK_LEVELS[level]}",
                )
        steps = np.sort(log["us"])
        axes[4].semilogx(steps, np.linspace(0, 1, len(steps)), color=colour, label=variant)
    if floor.max() > 1e-3:
        axes[0].semilogy(
            runs["none"]["t"], np.maximum(floor, 1e-6), "k--", lw=1, label="reach floor"
        )
    axes[0].axhline(TRACKING_GOAL_M, color="red", lw=0.8, ls=":", label="2 cm")
    for distance in (
        0.0,
        box_parameters.safety_distance,
        box_parameters.influence_distance,
        box_parameters.activation_distance,
    ):
        axes[1].axhline(distance, color="k", lw=0.6, ls=":" if distance else "-")
    low = min(log["clearance"].min() for log in runs.values())
    if low < 2.0:  # else the box is far: the panel shows how far
        axes[1].set_ylim(min(-0.1, low - 0.1), box_parameters.activation_distance + 1.0)
    axes[2].axhline(math.pi / 2, color="red", lw=0.8)
    axes[2].axhspan(LOCK, math.pi / 2, color="red", alpha=0.1)
    axes[2].axhline(band.upper[GIMBAL_LOCK_JOINT], color="k", lw=0.8, ls="--")
    for ax in axes[:4]:
        ax.axvspan(0, SETTLE_S, color="0.93")
        ax.set_xlabel("t (s)")
    axes[0].set_ylabel("end effector to sphere (m)")
    axes[1].set_ylabel("arm to box, signed (m)")
    axes[2].set_ylabel("|q2| (rad)")
    axes[3].set_ylabel("disturbance (m/s; clearance's units)")
    axes[4].set_xlabel("controller step (µs)")
    axes[4].set_ylabel("fraction of steps")
    axes[0].legend(fontsize=7)
    axes[3].legend(fontsize=6)
    axes[4].legend(fontsize=7)
    axes[0].set_title("tracking")
    axes[1].set_title("whole-arm clearance")
    axes[2].set_title("joint 2 and the gimbal lock")
    axes[3].set_title("each level's disturbance")
    axes[4].set_title("step time (this machine)")
    fig.suptitle(f"{entry.name}: {entry.purpose} (kinematic loop)")
    fig.tight_layout()
    plt.show()

# %% [markdown]
# ## Where the formulations differ, and why
#
# * **The clearance.** With the box near (`box-sweep`) the arm tracking the sphere alone passes
#   through the box, and every null-space variant keeps it out by the clearance *task* at
#   level 2. The projector has no hard damper: the clearance is only a task for it, and "breaks
#   it" counts the steps where its answer approached the box faster than the QPs' damper would
#   have let it. The QPs hold the damper at every level, the end effector's included ("on
#   damper": the steps where it bound). Where it never binds, the strict QP's step is the
#   projector's, and the two run the same trajectory; the damper binding, or the projector
#   breaking it, is where they part (step by step below).
# * **The first level at a bound.** From the upright start the PID asks for far more than the
#   joints' speed, and the first level alone leaves its bounds: the projector then falls back to
#   `ResolvedRate`'s step (the velocity scaled, no lower level), the strict QP bounds the first
#   level joint by joint and spends what is left on the lower levels. Their arms are then at
#   different points of the self-motion and stay apart for the rest of the run: the first tick
#   at which they parted is printed below, with whether the projector fell back there.
# * **The hierarchy.** The strict QP and the projector keep each level exactly: the end
#   effector's disturbance is rounding. The weighted QP trades the levels by their weights: the
#   clearance bends the end effector's velocity by about the weight ratio (its disturbance of
#   level 1 is not zero), and the margins bend the clearance. Its one cost damps each lower
#   level, with its own weight, by at least μ₀ = 0.5 (`WeightedStackQP`'s docstring; the strict
#   QP damps them by their own μ = 0.05): a gentler clearance, and its arm takes another path
#   round the box (its least clearance below).
# * **The gimbal lock.** The projector's and the strict QP's lower levels keep to the margin
#   band: on `gimbal-lock`, where the sphere can be reached with joint 2 off the lock, they keep
#   it off, while `none` (the least motion) and the weighted QP (the band only as its weighted
#   level 3) go there. Where the *end effector* needs the lock (`joint-limits`: the arm leans
#   over to follow the sphere past joint 1's stop) no variant avoids it: the band binds the
#   lower levels only. Keeping joint 2 off costs some tracking on `gimbal-lock`, around the
#   sphere's lowest point (where, says the scenario's file, every configuration that reaches it
#   has $|q_2|$ within 0.3 rad of $\pi/2$), within the goal.
# * **Out of reach** no variant can track: the error is close to the reach floor, and the same
#   to a centimetre for every variant.
#
# The cell below prints the figures these statements rest on.

# %%
box_sweep = summary["box-sweep"]
print(
    f"box-sweep: none passes through the box on {box_sweep['none']['penetration']} frames, "
    f"{-box_sweep['none']['clear_min']:.3f} m deep at worst; the null-space variants' least "
    "clearance: " + ", ".join(f"{v} {box_sweep[v]['clear_min']:.3f} m" for v in VARIANTS[1:])
)
parted = {}
for name, runs in kinematic.items():
    gap = np.abs(runs["projector"]["q"] - runs["qp-strict"]["q"]).max(axis=1)
    apart = np.flatnonzero(gap > 1e-6)
    line = f"{name:<19} |q_projector - q_strict| at most {gap.max():.1e} rad over the run"
    if apart.size:
        first = int(apart[0])
        fell_back = bool(runs["projector"]["calls"][first][3].fallback)
        parted[name] = (first, fell_back)
        line += (
            f"; apart (> 1e-6 rad) from t = {runs['projector']['t'][first] - dt:.3f} s, where the "
            f"projector {'fell back' if fell_back else 'did not fall back'}"
        )
    print(line)
for variant in VARIANTS[1:]:
    worst = [max(summary[n][variant]["dist_max"][k] for n in summary) for k in range(2)]
    print(
        f"{variant:<12} largest disturbance of the end effector {worst[0]:.1e} m/s, of the "
        f"clearance {worst[1]:.1e}"
    )
print(
    f"gimbal-lock frames (|q2| ≥ {LOCK:.4f} rad): "
    + "; ".join(
        f"{name}: " + ", ".join(f"{v} {summary[name][v]['gimbal']}" for v in VARIANTS)
        for name in ("gimbal-lock", "joint-limits")
    )
)
print(
    "|q2| max on gimbal-lock: "
    + ", ".join(f"{v} {summary['gimbal-lock'][v]['q2_max']:.3f}" for v in VARIANTS)
    + f" rad (the band: {band.upper[GIMBAL_LOCK_JOINT]:.3f}); tracking RMS there: "
    + ", ".join(f"{v} {summary['gimbal-lock'][v]['rms'] * 1e3:.1f}" for v in VARIANTS)
    + " mm"
)
within = [entry.name for entry in suite if entry.within_reach]
worst_rms = max(summary[n][v]["rms"] for n in within for v in VARIANTS)
print(
    f"tracking within reach: the worst RMS over {len(within)} scenarios × {len(VARIANTS)} "
    f"variants is {worst_rms * 1e3:.1f} mm (the goal: {TRACKING_GOAL_M * 1e3:.0f} mm)"
)
out = summary["out-of-reach"]
print(
    "out-of-reach: RMS "
    + ", ".join(f"{v} {out[v]['rms']:.4f}" for v in VARIANTS)
    + f" m against a reach floor of {out['none']['reach_floor']:.4f} m RMS (above it: "
    + ", ".join(f"{v} {out[v]['excess']:.4f}" for v in VARIANTS)
    + " m)"
)

# %% [markdown]
# ## The projector and the strict QP, step by step
#
# Both are handed the same inputs at every tick of a run: the end effector's level at the
# logged state and PID velocity, the clearance rows and the damper at that state and the box's
# position and velocity, and the margins (the stack the tracker builds; checked against what
# the tracker gave the projector on its own run). Where nothing is active, the strict QP's every
# stage is the projector's damped step, up to its regularisation and the solver's tolerance: a
# few parts in a million of the step, printed below. Where something is active they part:
#
# * **the damper** binds at some stage (a stage of the projector's answer would approach the
#   box faster than the damper allows): the strict QP holds it, the projector does not know it.
#   It can bind at the first stage and come undone at a later one: the strict QP then starts
#   the clearance step from a different point, and its damped step lands elsewhere;
# * **the first level alone breaks a bound**: the projector falls back to `ResolvedRate`'s step
#   (the joints at a limit held, the velocity scaled, no lower level), while the strict QP
#   finds the first level's optimum within the bounds, joint by joint, and spends what is left
#   on the lower levels;
# * **a lower level is bounded** (a joint's step interval, or the band): the projector scales
#   the level's step down as a whole, the strict QP bounds it joint by joint. With one spare
#   degree of freedom the null space is a line, and clamping a step along a line *is* scaling
#   it, so the two agree, but for one case: a joint with no room left on one side (outside its
#   band, held from going further) while the self-motion has a rounding-sized component on it.
#   Joint 4 is such a joint: the self-motion never moves it (the distance from the shoulder to
#   the end effector depends on $q_4$ alone; see the redundancy notebook), so its component is
#   rounding, of either sign. The projector's scale, room over step, is then zero for that
#   joint, and the whole level is dropped; the strict QP's bound on that joint is a row of
#   rounding, and the level is kept. The cell prints how often, and the scale and the component
#   that explain it.
#
# Two runs: `box-sweep` along the states of `none`, which passes through the box (the QPs' own
# runs never bring a geometry within the damper's reach, above); and `joint-limits` along the
# strict QP's own run (joint 4 folded against its limit, joint 1 driven to $+\pi$).


# %%
clearance_task, margin_task = BoxClearanceTask(arm), JointMarginTask(limits)


def stack_at(scenario, t, q, v):
    """The stack and damper the tracker builds at ``q`` for the PID's ``v`` (for a run without
    one, ``none``'s)."""
    rows = clearance_task.rows(q, scenario.box(t), velocity(scenario.box, t))
    first = TaskLevel(arm.frame_jacobian(q, "red"), v, name="end effector")
    return [first, rows.level, margin_task.level(q)], rows.damper, rows.distance


# the stack built here is the tracker's: on the projector's box-sweep run, tick by tick
built_gap = 0.0
for k, (levels, q, damper, _) in enumerate(kinematic["box-sweep"]["projector"]["calls"]):
    mine, my_damper, _ = stack_at(scenarios["box-sweep"], k * dt, q, levels[0].target)
    for a, b in zip(levels, mine, strict=True):
        built_gap = max(
            built_gap, np.abs(a.matrix - b.matrix).max(), np.abs(a.target - b.target).max()
        )
    finite = np.isfinite(damper.bound)
    assert (finite == np.isfinite(my_damper.bound)).all()
    if finite.any():
        built_gap = max(built_gap, np.abs(damper.bound[finite] - my_damper.bound[finite]).max())
print(f"the stack built here against the tracker's: {built_gap:.1e} at most")


def compare_along(name, log):
    """The projector and the strict QP on the inputs of each tick of ``log``."""
    scenario = scenarios[name]
    projector = StackProjector(limits, lower_level_limits=band)
    strict = StrictStackQP(limits, lower_level_limits=band)
    rows_out = []
    for k, (q, v) in enumerate(zip(log["q_in"], log["v"], strict=True)):
        t = k * dt
        levels, damper, distance = stack_at(scenario, t, q, v)
        a = projector.step(levels, q, dt)
        b = strict.step(levels, q, dt, damper)
        # a stage of the projector's answer that the damper would not allow (the strict QP's
        # stage is then held back by it)
        stages = np.cumsum(a.steps, axis=0)
        on_damper = bool(((stages @ damper.matrix.T) > damper.bound - 1e-9).any())
        bounds = step_bounds(limits, q, dt)
        at_bound = bool(
            ((b.dq <= bounds.lower + 1e-9) | (b.dq >= bounds.upper - 1e-9)).any()
            or (a.scales < 1.0 - 1e-12).any()
        )
        jacobian = levels[0].matrix
        null = np.linalg.svd(jacobian)[2][-1]  # the self-motion's direction, unit
        rows_out.append(
            (
                t,
                np.linalg.norm(a.dq - b.dq),
                np.linalg.norm(jacobian @ (a.dq - b.dq)),
                a.fallback,
                on_damper,
                at_bound,
                b.solved,
                b.relaxed,
                distance,
                np.linalg.norm(a.dq),
                a.scales[1:].min(),
                np.abs(null).min(),
            )
        )
        if not b.solved:
            statuses.add(b.status)
            failures.append((k, feasible(damper, bounds)))
    table = np.array(rows_out, dtype=float)
    out = {
        "t": table[:, 0],
        "dq": table[:, 1],
        "primary": table[:, 2],
        "fallback": table[:, 3] == 1,
        "damper": (table[:, 4] == 1) & (table[:, 3] == 0),
        "solved": table[:, 6] == 1,
        "relaxed": table[:, 7],
        "distance": table[:, 8],
        "size": table[:, 9],
        "lower_scale": table[:, 10],
        "null_min": table[:, 11],
    }
    out["bounded"] = (table[:, 5] == 1) & ~out["fallback"] & ~out["damper"]
    out["free"] = ~(out["fallback"] | out["damper"] | out["bounded"])
    return out


statuses, failures = set(), []


def feasible(damper, bounds):
    """Whether some q̇ within the step bounds meets every damper row, each relaxed as the QPs
    relax it (to the least value the bounds allow, where none meets it): an LP."""
    finite = np.isfinite(damper.bound)
    c, d = damper.matrix[finite], damper.bound[finite]
    d = np.maximum(d, np.minimum(c * bounds.lower, c * bounds.upper).sum(axis=1))
    answer = linprog(
        np.zeros(arm.nq), A_ub=c, b_ub=d, bounds=list(zip(bounds.lower, bounds.upper, strict=True))
    )
    return answer.status == 0


along = {
    "box-sweep": compare_along("box-sweep", kinematic["box-sweep"]["none"]),
    "joint-limits": compare_along("joint-limits", kinematic["joint-limits"]["qp-strict"]),
}
kinds = (
    ("free", "nothing active", None),
    ("bounded", "a lower level bounded", "tab:purple"),
    ("damper", "the damper binds", "orange"),
    ("fallback", "the first level breaks a bound", "red"),
)
PARTED = 1e-5  # rad/s: the two apart by more than this
for name, c in along.items():
    solved = c["solved"]
    print(f"{name}: {len(c['t'])} ticks")
    for key, label, _ in kinds:
        mask = c[key] & solved
        if mask.any():
            print(
                f"  {label:<32} {mask.sum():>4} ticks: |Δq̇| median {np.median(c['dq'][mask]):.1e}, "
                f"99th percentile {np.percentile(c['dq'][mask], 99):.1e}, max "
                f"{c['dq'][mask].max():.1e} rad/s ({(c['dq'] / c['size'])[mask].max():.1e} of "
                f"|q̇|); |J Δq̇| max {c['primary'][mask].max():.1e} m/s"
            )
    parted_bounded = c["bounded"] & solved & (c["dq"] > PARTED)
    if parted_bounded.any():
        print(
            f"    of the bounded ticks {parted_bounded.sum()} part by more than {PARTED:g} rad/s: "
            "there the projector scaled a lower level by "
            f"{c['lower_scale'][parted_bounded].max() + 0.0:g} "
            "at most, and the self-motion's smallest joint component was "
            f"{c['null_min'][parted_bounded].max():.0e} at most"
        )
    if not solved.all():
        failed = ~solved
        print(
            f"  the strict QP FAILED on {failed.sum()} ticks (t = {c['t'][failed].min():.2f}–"
            f"{c['t'][failed].max():.2f} s; the arm {-c['distance'][failed].max():.2f} m or more "
            f"inside the box, {int(c['relaxed'][failed].min())}–{int(c['relaxed'][failed].max())}"
            f" damper rows relaxed; {', '.join(sorted(statuses))}): it sent the safe command"
        )
if failures:
    empty = sum(not ok for _, ok in failures)
    print(
        f"  at {empty} of those {len(failures)} ticks no q̇ within the step bounds meets the "
        "damper's rows together, each relaxed alone (an LP): relaxed row by row, the set is empty"
    )

LOW = 1e-13  # differences below are drawn here
source = {"box-sweep": "none's states", "joint-limits": "the strict QP's own states"}
fig, axes = plt.subplots(2, 1, figsize=(12, 7))
for ax, (name, c) in zip(axes, along.items(), strict=True):
    ax.set_title(
        f"{name}, along {source[name]}: the projector against the strict QP on the same inputs"
    )
    ax.semilogy(
        c["t"],
        np.maximum(c["dq"], LOW),
        lw=1,
        label=r"$\|\dot q_{proj} - \dot q_{strict}\|$ (rad/s)",
    )
    ax.semilogy(
        c["t"],
        np.maximum(c["primary"], LOW),
        lw=1,
        label=r"$\|J(\dot q_{proj} - \dot q_{strict})\|$ (m/s)",
    )
    for key, label, colour in kinds[1:]:
        ax.fill_between(
            c["t"], LOW, 1e2, where=c[key], color=colour, alpha=0.2, step="mid", label=label
        )
    if not c["solved"].all():
        ax.fill_between(
            c["t"],
            LOW,
            1e2,
            where=~c["solved"],
            color="k",
            alpha=0.3,
            step="mid",
            label="strict QP failed",
        )
    ax.axhline(1e-6, color="k", lw=0.6, ls=":")
    ax.set_ylim(LOW, 1e2)
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7, ncol=3, loc="lower right")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The closed loop: cameras, vision, MuJoCo
#
# `ivr_pin.runs.compare.run_comparison` runs each variant through `run_tracking` on the same
# scenario from the same start: the world renders both cameras at 30 Hz, `Perception`
# estimates the joints, the sphere and the box from the images alone (the box's velocity from
# its filter), the tracker steps on those estimates, and MuJoCo's servos follow at 500 Hz. A few
# seconds of `box-sweep` from the suite's start pose, the box's first pass through the elbow's
# space, scored after a shorter approach than the suite's (the arm starts next to the sphere);
# the kinematic loop's first seconds dashed.

# %%
CLOSED_S, CLOSED_SETTLE_S = 6.0, 2.0
entry = next(e for e in suite if e.name == "box-sweep")
began = time.perf_counter()
closed = run_comparison(CLOSED_S, VARIANTS, scenario=scenarios["box-sweep"], q0=entry.start_q)
closed_s = time.perf_counter() - began
print(f"{len(closed)} × {CLOSED_S:g} s of closed loop in {closed_s:.1f} s")
closed_metrics = {v: tracking_metrics(log, settle_s=CLOSED_SETTLE_S) for v, log in closed.items()}
keys = (
    ("tracking_rms_m", ".4f"),
    ("tracking_max_m", ".4f"),
    ("arm_box_min_m", ".3f"),
    ("arm_box_penetration_frames", "d"),
    ("gimbal_lock_frames", "d"),
    ("joint_limit_violations", "d"),
    ("solver_failures", "d"),
    ("step_median_us", ".0f"),
    ("step_p99_us", ".0f"),
    ("vision_ms_median", ".1f"),
)
print(
    f"{'(after ' + format(CLOSED_SETTLE_S, 'g') + ' s)':<28}" + "".join(f"{v:>13}" for v in closed)
)
for key, fmt in keys:
    print(f"{key:<28}" + "".join(f"{closed_metrics[v][key]:>13{fmt}}" for v in closed))
for level in range(len(STACK_LEVELS)):
    values = [
        closed_metrics[v]["level_disturbance_max"][level]
        if closed_metrics[v]["level_disturbance_max"] is not None
        else math.nan
        for v in closed
    ]
    label = f"L{level + 1} disturbance max"
    print(
        f"{label:<28}"
        + "".join(f"{'–' if math.isnan(x) else format(x, '.1e'):>13}" for x in values)
    )
near = {
    v: int(np.count_nonzero(log.arm_box_clearance < box_parameters.influence_distance))
    for v, log in closed.items()
}
print(
    "frames with the true arm within the damper's reach: "
    + ", ".join(f"{v} {n}" for v, n in near.items())
)

fig, axes = plt.subplots(1, 3, figsize=(17, 4))
early = kinematic["box-sweep"]["none"]["t"] <= CLOSED_S
for variant, log in closed.items():
    colour, k = colours[variant], kinematic["box-sweep"][variant]
    axes[0].semilogy(
        log.t,
        np.linalg.norm(log.end_effector - log.sphere_true, axis=1),
        color=colour,
        label=variant,
    )
    axes[0].semilogy(k["t"][early], np.maximum(k["error"][early], 1e-6), "--", color=colour, lw=0.8)
    axes[1].plot(log.t, log.arm_box_clearance, color=colour, label=variant)
    axes[1].plot(k["t"][early], k["clearance"][early], "--", color=colour, lw=0.8)
    axes[2].plot(log.t, np.abs(log.q_true[:, GIMBAL_LOCK_JOINT]), color=colour, label=variant)
axes[0].axhline(TRACKING_GOAL_M, color="red", lw=0.8, ls=":")
axes[1].axhline(0.0, color="k", lw=0.6)
axes[1].axhline(box_parameters.influence_distance, color="k", lw=0.6, ls=":")
axes[2].axhspan(LOCK, math.pi / 2, color="red", alpha=0.1)
axes[2].axhline(band.upper[GIMBAL_LOCK_JOINT], color="k", lw=0.8, ls="--")
for ax in axes:
    ax.axvspan(0, CLOSED_SETTLE_S, color="0.93")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7)
axes[0].set_ylabel("end effector to sphere, true (m)")
axes[1].set_ylabel("arm to box, true, signed (m)")
axes[2].set_ylabel("|q2|, true (rad)")
axes[0].set_title("tracking: closed loop (solid), kinematic (dashed)")
axes[1].set_title("whole-arm clearance")
axes[2].set_title("joint 2")
fig.suptitle("box-sweep in the closed loop")
fig.tight_layout()
plt.show()

# %% [markdown]
# In the closed loop the controller steps on estimates from the images and the servos lag the
# command. Swinging the elbow out of the box's way is fast self-motion, and in this run the
# null-space variants' tracking error peaks while it lasts (as $|q_2|$ rises, right). The goal
# of 2 cm RMS is the suite's (`ivr-pin compare --suite`), judged over its full runs; over these
# few seconds it is printed, and a miss is listed at the end of the checks.
#
# ## Checks
#
# The statements above, asserted where they hold with margin; what the goals want and
# does not hold is printed, not asserted weaker.

# %%
box_scenarios = [
    e.name for e in suite if e.box_near or summary[e.name]["none"]["clear_min"] < BOX_NEAR_M
]
assert box_scenarios, "no scenario of the suite brings the box near the arm"
for name in box_scenarios:
    assert summary[name]["none"]["penetration"] > 0  # the arm alone passes through the box
    for variant in ("qp-weighted", "qp-strict"):
        assert summary[name][variant]["penetration"] == 0, (name, variant)
    for variant in VARIANTS[1:]:
        assert summary[name][variant]["clear_min"] > summary[name]["none"]["clear_min"]
for name in summary:
    for variant in VARIANTS:
        row = summary[name][variant]
        assert row["failures"] == 0 and row["violations"] == 0, (name, variant)
        if variant in ("projector", "qp-strict"):
            assert row["dist_max"][0] <= 1e-6, (name, variant, row["dist_max"])  # level 1 kept
    if next(e for e in suite if e.name == name).within_reach:
        for variant in VARIANTS:
            assert summary[name][variant]["rms"] <= TRACKING_GOAL_M, (name, variant)
assert max(summary[n]["qp-weighted"]["dist_max"][0] for n in box_scenarios) > 0.0  # it trades
assert summary["gimbal-lock"]["none"]["gimbal"] > 0
assert summary["gimbal-lock"]["projector"]["gimbal"] == 0
assert summary["gimbal-lock"]["qp-strict"]["gimbal"] == 0
out = summary["out-of-reach"]
assert all(abs(out[v]["rms"] - out["none"]["rms"]) < 0.01 for v in VARIANTS)  # none does better
for c in along.values():
    free = c["free"] & c["solved"]
    # nothing active: the strict QP is the projector, to a few parts in a million of the step
    assert free.sum() > 0 and np.median(c["dq"][free]) < 1e-6
    assert (c["dq"] / c["size"])[free].max() < 5e-5 and c["primary"][free].max() < 1e-7
    # a lower level bounded: equal, but where the projector dropped the level for a joint with
    # no room and a rounding-sized share of the self-motion
    bounded = c["bounded"] & c["solved"]
    parted_bounded = bounded & (c["dq"] > PARTED)
    assert (c["lower_scale"][parted_bounded] == 0.0).all()
    assert (c["null_min"][parted_bounded] < 1e-12).all()
    assert (c["primary"][bounded] < 1e-7).all()
assert along["box-sweep"]["damper"].any()
assert np.median(along["box-sweep"]["dq"][along["box-sweep"]["damper"]]) > 1e-3  # they part
assert along["joint-limits"]["fallback"].any()
assert all(fell_back for _, fell_back in parted.values())  # runs part where the projector fell back
for variant, metrics in closed_metrics.items():
    assert np.isfinite(closed[variant].q_command).all()
    assert metrics["joint_limit_violations"] == 0 and metrics["solver_failures"] == 0
    if variant.startswith("qp"):
        assert metrics["arm_box_penetration_frames"] == 0, variant
assert closed_metrics["none"]["arm_box_penetration_frames"] > 0

not_held = []
if failures:
    not_held.append(
        f"the strict QP failed on {len(failures)} ticks of the step-by-step comparison (the arm "
        f"inside the box); on {sum(not ok for _, ok in failures)} of them the damper's rows, each "
        "relaxed alone, are infeasible together"
    )
for variant, metrics in closed_metrics.items():
    if metrics["tracking_rms_m"] > TRACKING_GOAL_M:
        not_held.append(
            f"closed loop, {variant}: tracking {metrics['tracking_rms_m']:.4f} m RMS over "
            f"{CLOSED_S - CLOSED_SETTLE_S:g} s, above the suite's {TRACKING_GOAL_M} m goal"
        )
for line in not_held:
    print("NOT HELD:", line)
print("all checks passed")
