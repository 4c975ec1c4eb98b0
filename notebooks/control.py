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
# # Control: the null-space projector against the QPs
#
# The standard scenario: the arm starts upright ($q = 0$, a singular pose), the orange sphere and
# the box orbit as in the original world, the end effector tracks the sphere (primary task), and
# the spare degree of freedom keeps the green joint away from the box (secondary task). Each
# control step (`ivr_pin.control.TargetTracker`, 30 Hz) takes the task velocity $v_1$ from a
# task-space PID with feed-forward, and the clearance task's joint velocity
#
# $$ \dot q_0 = k\,w(d/d_a)\,\nabla d, \qquad \nabla d = J_g^\top\frac{p_g - p_o}{d},
#    \qquad w(s) = 1 - 3s^2 + 2s^3 \ (s < 1),\ 0 \text{ beyond}, $$
#
# ($d$ the green joint's distance from the box centre $p_o$, $k = 3$, $d_a = 6$ m), and spends
# them in one of four ways (`ivr_pin.control.variants`):
#
# * **none**: damped least squares $\dot q = J^\top(JJ^\top + \lambda^2I)^{-1}v_1$ within the
#   joint limits, no secondary;
# * **projector**: $\dot q = J^\#_\lambda v_1 + \alpha(I - J^+J)\dot q_0$, the secondary scaled
#   by the largest $\alpha \in [0, 1]$ that keeps every joint within its step bounds;
# * **qp-weighted**: one QP, $\min w_1(\|J\dot q - v_1\|^2 + \lambda^2\|\dot q\|^2)
#   + w_2\|\dot q - \dot q_0\|^2$ within the bounds, $w_1 \gg w_2$;
# * **qp-strict**: two QPs in turn: the primary's optimum $\dot q_1^*$ within the bounds, then
#   $\min\|\dot q - \dot q_0\|^2$ within the bounds subject to $J\dot q = J\dot q_1^*$.
#
# With no bound active and $\lambda = 0$ the strict QP *is* the projector's step. This notebook
# runs all four in a fast kinematic loop over a whole 30 s orbit (the command becomes the next
# joint state: perfect servos, perfect state), checks the projector against the strict QP step
# by step, then closes the real loop (MuJoCo, two cameras, vision) for 10 s with the projector
# and the strict QP.

# %%
import os
import sys
import time

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # run as a plain script without a display
import matplotlib.pyplot as plt
import numpy as np

from ivr_pin import ArmModel
from ivr_pin.control import (
    Clearance,
    JointLimits,
    NullSpaceProjector,
    StrictQP,
    TargetTracker,
)
from ivr_pin.control.variants import VARIANTS, null_space_controller
from ivr_pin.runs.track import run_tracking, tracking_metrics
from ivr_pin.trajectories import original_box, original_sphere
from ivr_pin.workspace import reach_gap

arm = ArmModel()
limits = JointLimits.from_arm(arm)
sphere, box = original_sphere(), original_box()
RATE, DURATION, SETTLE = 30.0, 30.0, 5.0
dt = 1.0 / RATE
colours = {
    "none": "grey",
    "projector": "tab:blue",
    "qp-weighted": "tab:orange",
    "qp-strict": "tab:green",
}


def velocity(trajectory, t, h=1e-4):
    return (trajectory(t + h) - trajectory(t - h)) / (2 * h)


# %% [markdown]
# ## A kinematic loop over one orbit
#
# At each tick $t_k = k\,\Delta t$ the tracker gets the true joints, the sphere's position and
# velocity and the box's position, and its command becomes the joints at $t_{k+1}$. Scored after
# the first 5 s (the approach from the upright start). The sphere's orbit leaves the arm's
# reach for 13 s of the 30 (see the kinematics notebook): no controller can track it there, so
# the error is shown against that floor, the distance from the sphere to the reachable set.


# %%
def kinematic_run(variant):
    tracker = TargetTracker(arm, null_space=null_space_controller(variant, limits))
    q = np.zeros(arm.nq)
    tracker.reset(q)
    log = {"t": [], "q": [], "error": [], "green_box": [], "step_us": [], "v": []}
    for k in range(round(DURATION * RATE)):
        t = k * dt
        began = time.perf_counter_ns()
        command = tracker.step(q, sphere(t), velocity(sphere, t), dt, obstacle=box(t))
        log["step_us"].append((time.perf_counter_ns() - began) / 1e3)
        log["q"].append(q)
        log["v"].append(np.array(command.task_velocity))
        q = np.array(command.q)
        after = t + dt
        log["t"].append(after)
        log["error"].append(np.linalg.norm(arm.frame_position(q, "red") - sphere(after)))
        log["green_box"].append(np.linalg.norm(arm.frame_position(q, "green") - box(after)))
    log = {key: np.array(value) for key, value in log.items()}
    log["solver_failures"] = tracker.solver_failures
    log["violations"] = int(((log["q"] < arm.lower - 1e-9) | (log["q"] > arm.upper + 1e-9)).sum())
    return log


kinematic = {variant: kinematic_run(variant) for variant in VARIANTS}
t_k = kinematic["none"]["t"]
settled = t_k >= SETTLE
floor = reach_gap(arm, sphere.sample(t_k))


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


summary = {}
print(
    f"{'variant':<12}{'tracking RMS m':>15}{'green-box min m':>16}{'mean m':>8}"
    f"{'step median µs':>16}{'p99 µs':>8}{'failures':>9}{'limit viol.':>12}"
)
for variant, log in kinematic.items():
    summary[variant] = {
        "rms": rms(log["error"][settled]),
        "min": float(log["green_box"][settled].min()),
        "mean": float(log["green_box"][settled].mean()),
    }
    print(
        f"{variant:<12}{summary[variant]['rms']:>15.4f}{summary[variant]['min']:>16.3f}"
        f"{summary[variant]['mean']:>8.3f}{np.median(log['step_us']):>16.1f}"
        f"{np.percentile(log['step_us'], 99):>8.1f}{log['solver_failures']:>9}"
        f"{log['violations']:>12}"
    )
print(f"the reach floor alone: {rms(floor[settled]):.4f} m RMS")

fig, axes = plt.subplots(1, 3, figsize=(16, 4.2))
for variant, log in kinematic.items():
    axes[0].plot(t_k, log["green_box"], color=colours[variant], label=variant)
    axes[1].plot(t_k, log["error"], color=colours[variant], label=variant)
    steps = np.sort(log["step_us"])
    axes[2].semilogx(steps, np.linspace(0, 1, len(steps)), color=colours[variant], label=variant)
axes[1].plot(t_k, floor, "k--", lw=1, label="reach floor")
for ax in axes[:2]:
    ax.axvspan(0, SETTLE, color="0.9")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=8)
axes[0].set_ylabel("green joint to box (m)")
axes[0].set_title("clearance: every null-space variant raises it")
axes[1].set_ylabel("end effector to sphere (m)")
axes[1].set_title("tracking: the same for all, on the reach floor")
axes[2].set_xlabel("controller step (µs)")
axes[2].set_ylabel("fraction of steps")
axes[2].set_title("step time, kinematic loop (this machine)")
axes[2].legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The projector and the strict QP, step by step
#
# Along the projector's run, both controllers are handed the same inputs at every tick: the
# Jacobian $J(q)$, the PID's $v_1$ and the clearance's $\dot q_0$ at that $q$. Where no bound
# holds the secondary back ($\alpha = 1$), the strict QP's answer is the projector's to the
# solver's precision; where one does (a joint's velocity limit, or its position limit over the
# step: near the box $k\nabla d$ asks for more than the 5 rad/s the joints have), they part:
# the projector scales the whole null-space term down ($\alpha < 1$), while the strict QP
# keeps as much of $\dot q_0$ as the bounds allow, joint by joint, with the primary unchanged.
#
# Twice in the orbit the primary *alone* breaks a bound, and the projector falls back to
# `ResolvedRate`'s step (joints at a limit held, the rest re-solved, the velocity scaled, no
# secondary), while the strict QP's first stage finds the primary's optimum within the bounds
# and its second stage still spends what freedom is left on the clearance. The two then differ
# in the primary too. In the first ticks from the upright start (t ≈ 0.1–0.3 s) the PID asks for
# far more than the joints' 5 rad/s, and the two ways of fitting that into the bounds differ by
# metres per second; while the sphere is out of reach (14–28 s) the arm is folded as far as
# joint 4 goes, reaching for a point it cannot touch, and they differ by millimetres per second.

# %%
projector, strict = NullSpaceProjector(limits), StrictQP(limits)
clearance = Clearance(arm)
log = kinematic["projector"]
difference, primary_gap, scale, fallback = [], [], [], []
for k, (q, v) in enumerate(zip(log["q"], log["v"], strict=True)):
    t = k * dt
    J = arm.frame_jacobian(q, "red")
    secondary = clearance.evaluate(q, box(t)).velocity
    a = projector.step(J, v, secondary, q, dt)
    b = strict.step(J, v, secondary, q, dt)
    difference.append(np.linalg.norm(a.dq - b.dq))
    primary_gap.append(np.linalg.norm(J @ (a.dq - b.dq)))
    scale.append(a.secondary_scale)
    fallback.append(a.fallback)
difference, primary_gap, scale, fallback = map(np.array, (difference, primary_gap, scale, fallback))
free = (scale >= 1.0 - 1e-12) & ~fallback
scaled = ~free & ~fallback
print(
    f"of {len(free)} ticks: secondary free {free.sum()}, scaled down {scaled.sum()}, "
    f"projector fallback {fallback.sum()}"
)
print(
    f"|dq_projector - dq_strict| where free: max {difference[free].max():.1e} rad/s, "
    f"|J (dq_projector - dq_strict)| {primary_gap[free].max():.1e} m/s"
)
if scaled.any():
    print(
        f"  where scaled: up to {difference[scaled].max():.2e} rad/s, "
        f"primary {primary_gap[scaled].max():.1e} m/s"
    )
if fallback.any():
    print(
        f"  on a fallback: up to {difference[fallback].max():.2e} rad/s, "
        f"primary {primary_gap[fallback].max():.1e} m/s"
    )
reaching = fallback & (t_k > SETTLE)
if reaching.any():
    print(
        f"  of which out of reach ({t_k[reaching].min():.1f}-{t_k[reaching].max():.1f} s): "
        f"primary up to {primary_gap[reaching].max():.1e} m/s"
    )
print(f"strict QP failures: {strict.solver_failures}")

fig, ax = plt.subplots(figsize=(9, 3.5))
ax.semilogy(
    t_k, np.maximum(difference, 1e-16), label=r"$\|\dot q_{proj} - \dot q_{strict}\|$ (rad/s)"
)
ax.semilogy(
    t_k, np.maximum(primary_gap, 1e-16), label=r"$\|J(\dot q_{proj} - \dot q_{strict})\|$ (m/s)"
)
ax.fill_between(
    t_k, 1e-16, 10, where=scaled, color="orange", alpha=0.25, label="secondary scaled down"
)
ax.fill_between(
    t_k, 1e-16, 10, where=fallback, color="red", alpha=0.15, label="projector fell back"
)
ax.set_xlabel("t (s)")
ax.legend(fontsize=8)
ax.set_title("the projector against the strict QP on the same inputs")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The closed loop: cameras, vision, MuJoCo
#
# `ivr_pin.runs.track.run_tracking` closes the real loop: the world renders both cameras at
# 30 Hz, `Perception` estimates the joints, the sphere and the box from the images alone, the
# tracker steps on those estimates, and MuJoCo's servos follow the command at 500 Hz. The
# controller never reads the simulator's truth; the log does, for scoring. 10 s each for the
# projector and the strict QP (about 10–15 s of computing each here), against the kinematic
# loop's first 10 s (dashed).

# %%
CLOSED = 10.0
closed = {}
for variant in ("projector", "qp-strict"):
    began = time.perf_counter()
    closed[variant] = run_tracking(CLOSED, variant=variant)
    print(f"{variant}: {time.perf_counter() - began:.1f} s for {CLOSED:g} s of closed loop")
closed_metrics = {v: tracking_metrics(log, settle_s=SETTLE) for v, log in closed.items()}
keys = (
    "tracking_rms_m",
    "tracking_excess_rms_m",
    "green_box_min_m",
    "green_box_mean_m",
    "joint_limit_violations",
    "solver_failures",
    "step_median_us",
    "step_p99_us",
    "vision_ms_median",
)
print(f"{'(after 5 s)':<24}" + "".join(f"{v:>12}" for v in closed))
for key in keys:
    print(f"{key:<24}" + "".join(f"{closed_metrics[v][key]:>12.4g}" for v in closed))

fig, axes = plt.subplots(1, 3, figsize=(16, 4.2))
early = t_k <= CLOSED
for variant, log in closed.items():
    colour = colours[variant]
    axes[0].plot(
        log.t,
        np.linalg.norm(log.green - log.box_true, axis=1),
        color=colour,
        label=f"{variant}, closed loop",
    )
    axes[0].plot(
        t_k[early],
        kinematic[variant]["green_box"][early],
        "--",
        color=colour,
        label=f"{variant}, kinematic",
    )
    axes[1].plot(
        log.t,
        np.linalg.norm(log.end_effector - log.sphere_true, axis=1),
        color=colour,
        label=f"{variant}, closed loop",
    )
    axes[2].semilogy(log.t, log.step_us, ".", ms=3, color=colour, label=f"{variant} step")
axes[0].plot(
    t_k[early], kinematic["none"]["green_box"][early], "--", color="grey", label="none, kinematic"
)
axes[1].plot(closed["projector"].t, closed["projector"].reach_gap, "k--", lw=1, label="reach floor")
axes[2].semilogy(
    closed["projector"].t,
    closed["projector"].vision_ms * 1e3,
    ".",
    ms=2,
    color="0.6",
    label="perception (projector run)",
)
for ax in axes[:2]:
    ax.axvspan(0, SETTLE, color="0.9")
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=7)
axes[0].set_ylabel("green joint to box, true (m)")
axes[0].set_title("clearance in the closed loop")
axes[1].set_ylabel("end effector to sphere, true (m)")
axes[1].set_title("tracking in the closed loop")
axes[2].set_xlabel("t (s)")
axes[2].set_ylabel("µs")
axes[2].set_title("controller step and perception per frame")
axes[2].legend(fontsize=7, markerscale=3)
fig.tight_layout()
plt.show()

# %% [markdown]
# In the closed loop each controller step costs more than in the kinematic loop: every step
# starts with cold caches after rendering and vision (the benchmarks measure the step alone).
# Perception, tens of milliseconds per frame pair, is what limits the loop's speed.
#
# ## Checks

# %%
for variant in ("projector", "qp-weighted", "qp-strict"):
    assert summary[variant]["rms"] <= 1.10 * summary["none"]["rms"]  # tracking within 10 %
    assert summary[variant]["min"] > summary["none"]["min"] + 0.3  # clearance raised
    assert kinematic[variant]["solver_failures"] == 0
    assert kinematic[variant]["violations"] == 0
assert summary["none"]["rms"] - rms(floor[settled]) < 0.01  # on the reach floor
assert free.sum() > 0 and difference[free].max() < 1e-6 and primary_gap[free].max() < 1e-6
assert primary_gap[reaching].max() < 0.05
for variant, metrics in closed_metrics.items():
    assert np.isfinite(closed[variant].q_command).all()
    assert metrics["joint_limit_violations"] == 0 and metrics["solver_failures"] == 0
    assert metrics["tracking_excess_rms_m"] < 0.05
print("all checks passed")
