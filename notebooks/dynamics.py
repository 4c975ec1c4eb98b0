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
# # Dynamics: the arm's inertia, and why torque control needs the dynamically consistent null space
#
# At velocity level the arm's spare degree of freedom is spent through the kinematic projector
# $I - J^+J$ (the redundancy notebook): any $\dot q$ it passes leaves $J\dot q$ alone. At torque
# level what reaches the end effector is not $J\tau$ but $J M^{-1}\tau$, through the inertia
# matrix, and a projector that ignores $M$ lets a secondary torque push the end effector. This
# notebook maps $M(q)$ across the workspace (how far from a multiple of the identity it is),
# measures the kinematic projector's leak against the dynamically consistent one's over random
# configurations, and puts the two side by side in the torque-driven closed loop and in a
# controlled experiment where a lower level pushes hard.
#
# Notation: the equations of motion $M(q)\ddot q + h(q, \dot q) = \tau$ (`ArmModel.mass_matrix`,
# `nonlinear_effects`; $h(q, 0) = g(q)$, `gravity_torque`); $J$ the $3\times4$ Jacobian of the
# end effector, whose acceleration is $\ddot x = J\ddot q + \dot J\dot q$
# (`ArmModel.frame_acceleration`); $\Lambda = (JM^{-1}J^\top)^{-1}$ the end effector's
# operational-space inertia; $\bar J = M^{-1}J^\top\Lambda$ the dynamically consistent
# generalised inverse; $N = I - \bar JJ$.

# %%
import os
import sys
import time

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # run as a plain script without a display
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from ivr_pin import ArmModel
from ivr_pin.control import BoxClearanceTask, JointLimits, JointMarginTask
from ivr_pin.control.operational_space import OperationalSpaceController
from ivr_pin.control.task_level import TaskLevel
from ivr_pin.resources import data_dir
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_metrics import tracking_metrics
from ivr_pin.scenario import load_scenario

arm = ArmModel()
rng = np.random.default_rng(5)
FRAME = "end_effector"  # the frame the operational-space controller drives
EFFORT = arm.effort_limit  # N m, the URDF's, 1000 for every joint
controllers = {
    projector: OperationalSpaceController(arm, FRAME, projector=projector)
    for projector in ("dynamic", "kinematic")
}
colours = {"dynamic": "tab:blue", "kinematic": "tab:red"}
print(arm)
print("effort limits (N m):", EFFORT, " gravity (m/s²):", arm.model.gravity.linear)

# %% [markdown]
# ## 1. $M(q)$ across the workspace
#
# First, what it does *not* depend on. Turning the whole arm about joint 1's axis changes
# neither its kinetic energy $\tfrac12\dot q^\top M\dot q$ (true of the first joint of any
# serial chain) nor, because that axis is vertical, its potential energy. So $M$ and $g$ are
# functions of $(q_2, q_3, q_4)$ alone, and $g_1 \equiv 0$. More generally $M_{jj}$ is the
# inertia about axis $j$ of everything beyond joint $j$, which moves rigidly with that axis
# unless a *later* joint turns: $M_{11}$ depends on $(q_2, q_3, q_4)$, $M_{22}$ on $(q_3, q_4)$,
# $M_{33}$ on $q_4$, and $M_{44}$ is a constant. The cell checks each of these by redrawing
# one joint of 500 random configurations.

# %%
qs = rng.uniform(arm.lower, arm.upper, size=(500, arm.nq))
Ms = np.array([arm.mass_matrix(q) for q in qs])
gs = np.array([arm.gravity_torque(q) for q in qs])
diagonal_change = {}
for j in range(arm.nq):
    redrawn = qs.copy()
    redrawn[:, j] = rng.uniform(arm.lower[j], arm.upper[j], size=len(qs))
    Ms_j = np.array([arm.mass_matrix(q) for q in redrawn])
    diagonal_change[j] = np.abs(Ms_j - Ms)[:, range(4), range(4)].max(axis=0)
    if j == 0:
        q1_mass_change = float(np.abs(Ms_j - Ms).max())
        q1_gravity_change = float(
            np.abs(np.array([arm.gravity_torque(q) for q in redrawn]) - gs).max()
        )
print(f"redrawing q1: M changes by {q1_mass_change:.1e} kg m², g by {q1_gravity_change:.1e} N m")
print(f"|g1| over the samples: {np.abs(gs[:, 0]).max():.1e} N m")
for j, change in diagonal_change.items():
    print(f"redrawing q{j + 1} changes diag(M) by up to {np.round(change, 3)} kg m²")

# %% [markdown]
# So a map over $(q_2, q_3)$ at a fixed $q_4$ shows everything but the $q_4$ dependence, and
# that is one curve. Below, on a $61\times61$ grid of $(q_2, q_3)$ at $q_4 = 0.9$: $M_{11}$,
# $M_{22}$ and the condition number $\kappa(M) = \lambda_{max}/\lambda_{min}$; then $M_{33}$ and
# $M_{44}$ against $q_4$, and $\kappa(M)$ over 5000 random configurations. $\kappa$ says how
# anisotropic the arm is: the same torque norm gives accelerations $\kappa$ times larger in one
# joint-space direction than in another. The kinematic projector would be dynamically
# consistent only for $M \propto I$, $\kappa = 1$.

# %%
grid = np.linspace(-np.pi / 2, np.pi / 2, 61)
G2, G3 = np.meshgrid(grid, grid, indexing="ij")
Q4_MAP = 0.9
grid_q = np.stack([np.zeros_like(G2), G2, G3, np.full_like(G2, Q4_MAP)], axis=-1).reshape(-1, 4)
grid_mass = np.array([arm.mass_matrix(q) for q in grid_q])
grid_kappa = np.linalg.cond(grid_mass).reshape(G2.shape)

q4_line = np.linspace(arm.lower[3], arm.upper[3], 121)
line_mass = np.array([arm.mass_matrix([0.0, 0.3, -0.2, q4]) for q4 in q4_line])

samples = rng.uniform(arm.lower, arm.upper, size=(5000, arm.nq))
sample_mass = np.array([arm.mass_matrix(q) for q in samples])
eigen = np.linalg.eigvalsh(sample_mass)  # ascending, (5000, 4)
kappa = eigen[:, -1] / eigen[:, 0]
symmetric = float(np.abs(sample_mass - sample_mass.transpose(0, 2, 1)).max())
print(f"M symmetric to {symmetric:.1e}; smallest eigenvalue over the samples {eigen.min():.2f}")
print(
    f"eigenvalues of M: {eigen[:, 0].min():.2f} .. {eigen[:, -1].max():.1f} kg m²; "
    f"κ(M) {kappa.min():.1f} .. {kappa.max():.0f}, median {np.median(kappa):.0f}"
)
for j in range(4):
    entry = sample_mass[:, j, j]
    print(f"M{j + 1}{j + 1}: {entry.min():7.2f} .. {entry.max():7.2f} kg m²")

fig, axes = plt.subplots(2, 3, figsize=(15, 8))
for ax, values, title in (
    (axes[0, 0], grid_mass[:, 0, 0].reshape(G2.shape), "$M_{11}$ (kg m²)"),
    (axes[0, 1], grid_mass[:, 1, 1].reshape(G2.shape), "$M_{22}$ (kg m²): no $q_2$ in it"),
    (axes[0, 2], grid_kappa, r"$\kappa(M) = \lambda_{max}/\lambda_{min}$"),
):
    image = ax.pcolormesh(G3, G2, values, cmap="viridis")
    fig.colorbar(image, ax=ax)
    ax.set_xlabel("$q_3$ (rad)")
    ax.set_ylabel("$q_2$ (rad)")
    ax.set_title(f"{title}, $q_4 = {Q4_MAP}$")
ax = axes[1, 0]
ax.plot(q4_line, line_mass[:, 2, 2], label="$M_{33}(q_4)$")
ax.plot(q4_line, line_mass[:, 3, 3], label="$M_{44}$ (constant)")
ax.set_xlabel("$q_4$ (rad)")
ax.set_ylabel("kg m²")
ax.legend()
ax.set_title("the last two diagonal entries")
ax = axes[1, 1]
ax.hist(kappa, bins=60, color="0.4")
ax.axvline(1.0, color="tab:red", ls="--", label="κ = 1: M ∝ I")
ax.set_xlabel("κ(M)")
ax.set_ylabel("configurations")
ax.legend()
ax.set_title(f"anisotropy over {len(samples)} random q")
gravity = np.abs(np.array([arm.gravity_torque(q) for q in samples]))
ax = axes[1, 2]
for j in range(1, 4):
    ax.hist(gravity[:, j], bins=60, alpha=0.6, label=f"$|g_{j + 1}|$")
ax.axvline(EFFORT[1], color="k", ls="--", label="effort limit")
ax.set_xlabel("N m")
ax.set_ylabel("configurations")
ax.legend()
ax.set_title("gravity torques against the 1000 N m limit")
fig.tight_layout()
plt.show()

# %% [markdown]
# The gravity torque is largest with the whole arm stretched horizontally, $q_2 = \pi/2$,
# $q_4 = 0$: every link's weight on the longest lever about joint 2. That worst case is checked
# below against the samples' maximum and the effort limit: gravity takes under a third
# of the 1000 N m, so the torque controller keeps most of the range for acceleration, and
# $g_1 = 0$ everywhere because joint 1's axis is vertical.

# %%
worst_pose = np.array([0.0, np.pi / 2, 0.0, 0.0])
worst_gravity = float(np.abs(arm.gravity_torque(worst_pose)).max())
gravity_share = worst_gravity / float(EFFORT.min())
print(
    f"largest |g| over the samples {gravity.max():.1f} N m; at the stretched horizontal arm "
    f"{worst_gravity:.1f} N m: {100 * gravity_share:.1f} % of the effort limit"
)

# %%
assert q1_mass_change == 0.0 and q1_gravity_change < 1e-9 and np.abs(gs[:, 0]).max() < 1e-9
assert diagonal_change[1][1:].max() < 1e-9  # q2 enters M11 only
assert diagonal_change[2][2:].max() < 1e-9  # q3 enters M11 and M22 only
assert diagonal_change[3][3] < 1e-9 and diagonal_change[3][:3].min() > 1.0  # M44 constant
assert symmetric == 0.0 and eigen.min() > 1.0  # symmetric positive definite, kg m²
assert kappa.min() > 5.0 and np.median(kappa) > 20.0  # far from M ∝ I everywhere
assert gravity.max() <= worst_gravity + 1e-9 and gravity_share < 0.3

# %% [markdown]
# ## 2. Why $I - J^+J$ leaks at torque level
#
# A secondary torque $P\tau_0$ added to the task's torque accelerates the end effector by
# $\Delta\ddot x = JM^{-1}P\tau_0$. With the dynamically consistent $P = N^\top =
# I - J^\top\bar J^\top$,
#
# $$ JM^{-1}N^\top = JM^{-1} - JM^{-1}J^\top\,\Lambda\,JM^{-1} = JM^{-1} - JM^{-1} = 0, $$
#
# since $JM^{-1}J^\top\Lambda = I$; with $P = I - J^+J$ it is $JM^{-1}(I - J^+J)$, which
# vanishes only if $M^{-1}$ maps $J$'s null space into itself (for $M \propto I$, where
# $\bar J = J^+$ and the two projectors are one). The cell below takes each controller's
# `null_space_projector(q)` at 3000 random configurations, checks the dynamic one against
# the formula (and that with $M$ replaced by $I$ the formula gives $I - J^+J$), and applies both
# to a random secondary torque of 1 N m. The controller damps $\Lambda$ near singularities
# ($\lambda > 0$ when the smallest singular value of $JL^{-\top}$, $M = LL^\top$, falls below
# the `inertia_damping` threshold); there the dynamic projector leaks by $\lambda^2\Lambda$ by
# design, so those configurations are counted apart.

# %%
damping_law = controllers["dynamic"].gains.inertia_damping
leak = {"dynamic": [], "kinematic": []}
sigma_min, damped, formula_error, identity_error = [], [], [], []
for q in rng.uniform(arm.lower, arm.upper, size=(3000, arm.nq)):
    M, J = arm.mass_matrix(q), arm.frame_jacobian(q, FRAME)
    L = np.linalg.cholesky(M)
    sigma = float(np.linalg.svd(np.linalg.solve(L, J.T).T, compute_uv=False)[-1])
    sigma_min.append(sigma)
    damped.append(damping_law.squared(sigma) > 0.0)
    tau0 = rng.normal(size=arm.nq)
    tau0 /= np.linalg.norm(tau0)  # 1 N m
    for projector, controller in controllers.items():
        P = controller.null_space_projector(q)
        leak[projector].append(float(np.linalg.norm(J @ np.linalg.solve(M, P @ tau0))))
    if not damped[-1]:
        M_inv = np.linalg.inv(M)
        Lambda = np.linalg.inv(J @ M_inv @ J.T)
        N_T = np.eye(arm.nq) - J.T @ Lambda @ J @ M_inv
        formula_error.append(
            float(np.abs(N_T - controllers["dynamic"].null_space_projector(q)).max())
        )
        kinematic_formula = np.eye(arm.nq) - J.T @ np.linalg.inv(J @ J.T) @ J
        identity_error.append(
            float(
                np.abs(kinematic_formula - controllers["kinematic"].null_space_projector(q)).max()
            )
        )
leak = {projector: np.array(values) for projector, values in leak.items()}
sigma_min, damped = np.array(sigma_min), np.array(damped)
exact = ~damped
print(
    f"{exact.sum()} configurations undamped, {damped.sum()} damped "
    f"(σ_min(J L^-T) < {damping_law.threshold})"
)
print(
    f"max |N^T - P_dynamic| {max(formula_error):.1e}; "
    f"max |(I - J^T (J J^T)^-1 J) - P_kinematic| {max(identity_error):.1e}"
)
for projector, values in leak.items():
    print(
        f"{projector:>9}: |J M^-1 P τ0| per N m, undamped q: median "
        f"{np.median(values[exact]):.1e}, max {values[exact].max():.1e}; "
        f"damped q: median {np.median(values[damped]):.1e} m/s²"
    )
leak_ratio = float(np.median(leak["kinematic"][exact]) / np.median(leak["dynamic"][exact]))
print(f"median ratio kinematic / dynamic: {leak_ratio:.1e}")

fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
bins = np.logspace(-18, 1, 77)
floor = 1e-18  # an exact zero, drawn in the first bin
ax = axes[0]
ax.hist(
    np.maximum(leak["dynamic"][exact], floor),
    bins=bins,
    color=colours["dynamic"],
    alpha=0.7,
    label="$N^\\top$ (dynamic), undamped",
)
ax.hist(
    leak["kinematic"],
    bins=bins,
    color=colours["kinematic"],
    alpha=0.7,
    label="$I - J^+J$ (kinematic)",
)
ax.hist(
    np.maximum(leak["dynamic"][damped], floor),
    bins=bins,
    histtype="step",
    lw=1.5,
    color="navy",
    label="$N^\\top$, $\\Lambda$ damped near a singularity",
)
ax.set_xscale("log")
ax.set_xlabel(r"$\|JM^{-1}P\tau_0\|$ for $\|\tau_0\| = 1$ N m (m/s²)")
ax.set_ylabel("configurations")
ax.legend(fontsize=8)
ax.set_title("the end-effector acceleration a secondary torque causes")
ax = axes[1]
for projector in leak:
    ax.loglog(
        sigma_min,
        np.maximum(leak[projector], floor),
        ".",
        ms=2,
        color=colours[projector],
        label=projector,
    )
ax.axvline(damping_law.threshold, color="k", ls="--", lw=0.8, label="damping threshold")
ax.set_xlabel(r"$\sigma_{min}(JL^{-\top})$ (1/√kg)")
ax.set_ylabel("m/s² per N m")
ax.legend(fontsize=8)
ax.set_title("the leak against the distance from a singularity")
fig.tight_layout()
plt.show()

# %% [markdown]
# Away from singularities the dynamically consistent projector's leak is rounding, $10^{-16}$
# m/s² per N m; the kinematic one's is a few hundredths of a m/s² per N m, some fourteen orders
# of magnitude more, and it is no smaller far from singularities (right). Only where
# $\Lambda$ is damped does the dynamic projector leak, and there by the damping's
# $\lambda^2\Lambda$, which is what bounds the torques at the singularity.

# %%
assert max(formula_error) < 1e-9 and max(identity_error) < 1e-9
assert np.median(leak["dynamic"][exact]) < 1e-14 and leak["dynamic"][exact].max() < 1e-11
assert np.median(leak["kinematic"][exact]) > 1e-3 and leak_ratio > 1e10

# %% [markdown]
# ## 3. The operational-space controller against the kinematic one, in the closed loop
#
# Two torque-driven runs of the within-reach orbit (`ivr_pin.runs.track.run_tracking` with
# `drive="torque"`): MuJoCo integrates the arm at 2 ms under the torques of a
# `TorqueTracker`, whose joint state comes from the encoders at every step and whose targets
# come from the cameras at 30 Hz. `variant="qp-strict"` keeps the stack below the end effector
# (any variant but `none` does, at torque level): the clearance from the box, the joints'
# margins, and a last level damping the self-motion. `torque_controller` picks the projector:
# `osc` the dynamically consistent one, `osc-kinematic` $I - J^+J$. Both start upright
# ($q = 0$, singular) and reach the sphere within about a second, so the runs are scored after
# 2 s rather than the suite's 5 s. The log's `secondary_acceleration` is, per camera frame, the
# largest $\|JM^{-1}P\tau_0\|$ over the frame's physics steps.

# %%
RUN_S = 7.0
SCORED_AFTER_S = 2.0
scenario = load_scenario(data_dir("sim") / "scenarios" / "within-reach.toml")
runs, metrics, run_seconds = {}, {}, {}
for projector, name in (("dynamic", "osc"), ("kinematic", "osc-kinematic")):
    began = time.perf_counter()
    runs[projector] = run_tracking(
        duration=RUN_S,
        scenario=scenario,
        drive="torque",
        torque_controller=name,
        variant="qp-strict",
    )
    run_seconds[projector] = time.perf_counter() - began
    metrics[projector] = tracking_metrics(runs[projector], settle_s=SCORED_AFTER_S)

scored = runs["dynamic"].t >= runs["dynamic"].t[0] + SCORED_AFTER_S
# which lower levels had anything to do: the clearance acts within its activation distance,
# the margins where a joint is within its margin of a stop (TorqueTracker's defaults)
activation_m = BoxClearanceTask(arm).parameters.activation_distance
margin_task = JointMarginTask(JointLimits.from_arm(arm))
margin_frames = {
    p: int(sum(np.any(margin_task.level(q).matrix) for q in log.q_true[scored]))
    for p, log in runs.items()
}
saturated_scored = {p: int(log.torque_saturated[scored].sum()) for p, log in runs.items()}
leak_median = {p: float(np.median(log.secondary_acceleration[scored])) for p, log in runs.items()}
estimate_rms = {
    p: float(
        np.sqrt(np.mean(np.sum((log.sphere_estimated - log.sphere_true)[scored] ** 2, axis=1)))
    )
    for p, log in runs.items()
}
for projector, m in metrics.items():
    print(
        f"{projector:>9}: {run_seconds[projector]:.1f} s of wall; tracking RMS "
        f"{1e3 * m['tracking_rms_m']:.2f} mm (max {1e3 * m['tracking_max_m']:.2f} mm); sphere "
        f"estimate RMS {1e3 * estimate_rms[projector]:.2f} mm; leak median "
        f"{leak_median[projector]:.1e}, max {m['secondary_acceleration_max']:.1e} m/s²"
    )
    print(
        f"{'':>11}torque RMS {np.round(m['torque_rms_nm'], 1)} N m, peak "
        f"{np.round(m['torque_peak_nm'], 0)} N m; {m['torque_saturated_steps']} saturated steps, "
        f"{saturated_scored[projector]} of them after {SCORED_AFTER_S:g} s"
    )
    print(
        f"{'':>11}arm to box ≥ {m['arm_box_min_m']:.2f} m (the clearance acts within "
        f"{activation_m:g} m); frames with a joint within its margin after "
        f"{SCORED_AFTER_S:g} s: {margin_frames[projector]}"
    )

# %%
fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
for projector, log in runs.items():
    t = log.t - log.t[0]
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    axes[0].semilogy(t, error, color=colours[projector], label=projector)
    axes[1].semilogy(
        t,
        np.maximum(log.secondary_acceleration, 1e-18),
        color=colours[projector],
        label=projector,
    )
    style = "-" if projector == "dynamic" else "--"
    for j in range(arm.nq):
        axes[2].plot(
            t,
            log.torque_rms[:, j],
            style,
            color=f"C{j}",
            lw=1,
            label=f"joint {j + 1}" if projector == "dynamic" else None,
        )
for ax in axes:
    ax.axvspan(0, SCORED_AFTER_S, color="0.92", zorder=0)
    ax.set_xlabel("t (s)")
axes[0].set_ylabel("end effector to sphere, true (m)")
axes[0].set_title("tracking (grey: the approach, not scored)")
axes[1].set_ylabel(r"$\max\,\|JM^{-1}P\tau_0\|$ per frame (m/s²)")
axes[1].set_title("the end-effector acceleration the lower levels cause")
axes[2].set_ylabel("torque RMS per frame (N m)")
axes[2].set_title("torques: dynamic (solid), kinematic (dashed)")
axes[0].legend()
axes[1].legend()
axes[2].legend(fontsize=8)
fig.suptitle("within-reach, torque drive, the stack below the end effector active")
fig.tight_layout()
plt.show()

# %% [markdown]
# The leak differs by the factor section 2 predicts, yet the tracking does not. On this orbit
# the box stays farther from the arm than the clearance's activation distance and no joint
# comes within its margin (the counts above), so the only lower level with anything to do is
# the last one, damping the self-motion; at the kinematic projector's $\sim 5\cdot10^{-2}$
# m/s² per N m, a leak of a few mm/s² means a secondary torque of a few hundredths of a N m.
# The task-space PD turns a slow disturbance $\Delta\ddot x$ into an error of about
# $\Delta\ddot x/K_p$ ($K_p = 400$ s⁻²): micrometres, far under the error of the sphere's
# estimate from the cameras, which is most of the tracking error (the two RMS figures above
# are within a fraction of a millimetre of each other). The torques are the same too: joints 2
# and 3 carry the arm's weight, joint 1 hardly anything; they saturate only in the first
# moments of the approach from the upright pose. The projector matters when a lower level
# pushes hard, which the next section arranges.

# %%
for projector, log in runs.items():
    m = metrics[projector]
    assert m["joint_limit_violations"] == 0 and m["tracking_rms_m"] < 0.01, projector
    assert np.isfinite(log.torque_rms).all() and log.torque_peak.max() <= EFFORT.max() + 1e-9
assert leak_median["dynamic"] < 1e-12 and leak_median["kinematic"] > 1e-5
assert leak_median["kinematic"] / leak_median["dynamic"] > 1e6
assert abs(metrics["kinematic"]["tracking_rms_m"] - metrics["dynamic"]["tracking_rms_m"]) < 5e-4
for projector, m in metrics.items():
    assert m["arm_box_min_m"] > activation_m and margin_frames[projector] == 0  # levels idle
    assert saturated_scored[projector] == 0  # saturation only in the approach
    assert estimate_rms[projector] > 0.5 * m["tracking_rms_m"]  # the estimate: most of the error

# %% [markdown]
# ## 4. When a lower level pushes hard
#
# To see what the leak costs, hold the end effector at a fixed point (that of
# $q_0 = (0.3, 0.6, 0.6, 0.9)$) with the operational-space controller, and give it one lower
# level that does push: a posture task asking all four joints to follow
# $q_{ref}(t) = q_0 + (\sin\pi t, 0, 0, 0)$ rad, at the velocity $2\,(q_{ref} - q)$, which the
# end effector's level cannot allow except along the self-motion. Pinocchio's forward dynamics
# (`pinocchio.aba`) stand in for MuJoCo, by semi-implicit Euler at the same 2 ms, for 4 s.
# The controller asks for $\ddot x_d = -K_pe - K_d\dot e$ ($e$ the end effector's error); the
# secondary torque adds its $\Delta\ddot x$, so the error is the task PD's response to it,
#
# $$ \ddot e + K_d\dot e + K_pe = \Delta\ddot x, $$
#
# and where $\Delta\ddot x$ varies slowly against the task's natural frequency
# ($\sqrt{K_p} = 20$ rad/s against $\pi$ rad/s here), $e \approx \Delta\ddot x/K_p$. The cell
# feeds the logged $\Delta\ddot x$ through that equation and compares.

# %%
q_hold = np.array([0.3, 0.6, 0.6, 0.9])
hold = arm.frame_position(q_hold, FRAME)
STEP_S, HOLD_S, SWING_RAD, POSTURE_GAIN = 0.002, 4.0, 1.0, 2.0
stiffness = controllers["dynamic"].gains.stiffness


def hold_against_posture(controller, step_s=STEP_S):
    """Hold the end effector at `hold` while a posture level swings joint 1: the log."""
    data = arm.model.createData()
    q, v = q_hold.copy(), np.zeros(arm.nq)
    log = {"t": [], "error": [], "leak": [], "secondary": [], "q1": []}
    for k in range(round(HOLD_S / step_s)):
        t = k * step_s
        q_ref = q_hold + SWING_RAD * np.sin(np.pi * t) * np.eye(arm.nq)[0]
        posture = TaskLevel(np.eye(arm.nq), POSTURE_GAIN * (q_ref - q), 0.05, "posture")
        command = controller.step(q, v, hold, lower_levels=[posture])
        log["t"].append(t)
        log["error"].append(arm.frame_position(q, FRAME) - hold)
        log["leak"].append(command.secondary_acceleration.copy())
        log["secondary"].append(float(np.linalg.norm(command.secondary)))
        log["q1"].append(q[0])
        v = v + step_s * pin.aba(arm.model, data, q, v, command.tau)
        q = q + step_s * v
    return {name: np.array(values) for name, values in log.items()}


began = time.perf_counter()
holds = {projector: hold_against_posture(c) for projector, c in controllers.items()}
# the dynamic projector's residue at half the step: the integration's, if it halves too
finer = hold_against_posture(controllers["dynamic"], STEP_S / 2)
hold_seconds = time.perf_counter() - began
for projector, log in holds.items():
    error = np.linalg.norm(log["error"], axis=1)
    print(
        f"{projector:>9}: end-effector error RMS {1e3 * np.sqrt(np.mean(error**2)):.3f} mm, "
        f"max {1e3 * error.max():.3f} mm; leak median "
        f"{np.median(np.linalg.norm(log['leak'], axis=1)):.1e} m/s²; secondary torque up to "
        f"{log['secondary'].max():.0f} N m; q1 swings {np.ptp(log['q1']):.2f} rad"
    )
kinematic = holds["kinematic"]
derivative_gain = controllers["kinematic"].gains.derivative
predicted = np.zeros_like(kinematic["leak"])  # the PD's response to the leak
e, e_dot = np.zeros(3), np.zeros(3)
for k, disturbance in enumerate(kinematic["leak"]):
    predicted[k] = e
    e_dot = e_dot + STEP_S * (disturbance - derivative_gain * e_dot - stiffness * e)
    e = e + STEP_S * e_dot


def relative_rms(estimate, actual):
    return float(
        np.sqrt(np.mean(np.sum((actual - estimate) ** 2, axis=1)))
        / np.sqrt(np.mean(np.sum(actual**2, axis=1)))
    )


prediction_error = relative_rms(predicted, kinematic["error"])
static_error = relative_rms(kinematic["leak"] / stiffness, kinematic["error"])
hold_rms = {
    p: float(np.sqrt(np.mean(np.sum(log["error"] ** 2, axis=1)))) for p, log in holds.items()
}
print(
    f"kinematic: the PD's response to Δẍ misses e by {100 * prediction_error:.0f} % (RMS), "
    f"the static Δẍ/K_p by {100 * static_error:.0f} % (its phase lags)"
)
finer_rms = float(np.sqrt(np.mean(np.sum(finer["error"] ** 2, axis=1))))
print(
    f"dynamic at {1e3 * STEP_S / 2:g} ms steps: {1e3 * finer_rms:.3f} mm RMS, "
    f"{hold_rms['dynamic'] / finer_rms:.2f} times less than at {1e3 * STEP_S:g} ms"
)
print(f"the three runs: {hold_seconds:.1f} s of wall")

fig, axes = plt.subplots(1, 3, figsize=(16, 4.5))
for projector, log in holds.items():
    axes[0].semilogy(
        log["t"],
        np.linalg.norm(log["error"], axis=1),
        color=colours[projector],
        label=projector,
    )
    axes[1].semilogy(
        log["t"],
        np.maximum(np.linalg.norm(log["leak"], axis=1), 1e-18),
        color=colours[projector],
        label=projector,
    )
    axes[2].plot(log["t"], log["q1"], color=colours[projector], label=f"$q_1$, {projector}")
axes[0].semilogy(
    kinematic["t"],
    np.linalg.norm(predicted, axis=1),
    "k:",
    lw=1,
    label=r"the PD's response to $\Delta\ddot x$ (kinematic)",
)
axes[2].plot(
    kinematic["t"],
    q_hold[0] + SWING_RAD * np.sin(np.pi * kinematic["t"]),
    "0.6",
    lw=0.8,
    label="$q_{1,ref}$",
)
axes[0].set_ylim(bottom=1e-7)
axes[0].set_ylabel("end effector from its point (m)")
axes[0].set_title("holding a point while a lower level pushes")
axes[1].set_ylabel(r"$\|JM^{-1}P\tau_0\|$ (m/s²)")
axes[1].set_title("the secondary torque's end-effector acceleration")
axes[2].set_ylabel("rad")
axes[2].set_title("joint 1: what the self-motion allows of the posture")
for ax in axes:
    ax.set_xlabel("t (s)")
    ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# With $N^\top$ the posture level gets what the self-motion allows (joint 1 swings by about
# 0.4 rad of the 2 rad asked) and the end effector stays within a fraction of a millimetre of
# its point: that residue is the integration's (a torque held for a 2 ms step), not the
# projector's, since it halves with the step. With $I - J^+J$ the same level pushes the end
# effector by metres per second squared, and the error is the PD's response to that push, as
# predicted (the dotted line): millimetres, more than an order of magnitude worse, and in
# proportion to the secondary torque. Stiffer task gains would shrink it, at the price of
# torque; the dynamically consistent projector removes it at the source.

# %%
assert np.median(np.linalg.norm(holds["dynamic"]["leak"], axis=1)) < 1e-12
assert np.median(np.linalg.norm(kinematic["leak"], axis=1)) > 0.5  # m/s²
assert hold_rms["kinematic"] > 10 * hold_rms["dynamic"] and hold_rms["dynamic"] < 5e-4
assert prediction_error < 0.1 and static_error < 0.5
assert 1.8 < hold_rms["dynamic"] / finer_rms < 2.2  # first order in the step: the integration
assert np.ptp(holds["dynamic"]["q1"]) > 0.2  # the posture level does act

# %% [markdown]
# ## Checks
#
# Each section above ends in its own assertions; here the notebook's headline figures once
# more, together.

# %%
print(
    f"M: κ {kappa.min():.1f} .. {kappa.max():.0f} (median {np.median(kappa):.0f}); gravity at "
    f"most {worst_gravity:.0f} N m of {EFFORT.min():.0f}"
)
print(
    f"leak per N m at random q: dynamic {np.median(leak['dynamic'][exact]):.0e}, kinematic "
    f"{np.median(leak['kinematic'][exact]):.0e} m/s² (medians)"
)
print(
    f"closed loop: tracking {1e3 * metrics['dynamic']['tracking_rms_m']:.2f} / "
    f"{1e3 * metrics['kinematic']['tracking_rms_m']:.2f} mm RMS, leak "
    f"{leak_median['dynamic']:.0e} / {leak_median['kinematic']:.0e} m/s² (dynamic / kinematic)"
)
print(
    f"pushing lower level: hold error {1e3 * hold_rms['dynamic']:.3f} / "
    f"{1e3 * hold_rms['kinematic']:.2f} mm RMS (dynamic / kinematic)"
)
assert gravity_share < 0.3 and np.median(kappa) > 20.0
assert leak_ratio > 1e10 and leak_median["kinematic"] / leak_median["dynamic"] > 1e6
assert hold_rms["kinematic"] > 10 * hold_rms["dynamic"]
print("all checks passed")
