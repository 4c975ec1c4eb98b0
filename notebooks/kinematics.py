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
# # Kinematics of the 4-DOF arm
#
# One URDF (`urdf/ivr_arm.urdf`) is the robot. This notebook reads it, sets it beside the 2020
# report's hand-derived Denavit–Hartenberg (DH) table and its $K(q)$ and $J(q)$
# (`ivr_pin.analytic`), checks Pinocchio (`ivr_pin.ArmModel`) against them over random
# configurations, checks the Jacobian against finite differences, and maps where the end
# effector can reach: a spherical shell about the shoulder, which the original world's orange
# sphere leaves for part of its orbit.
#
# Conventions: metres, radians; positions in the *base* frame (at joint 1, 0.5 m above the
# floor); $q = (q_1, q_2, q_3, q_4)$ in the order joint1..joint4.

# %%
import os
import sys
import xml.etree.ElementTree as ET

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # run as a plain script without a display
import matplotlib.pyplot as plt
import numpy as np

from ivr_pin import ArmModel, analytic
from ivr_pin.trajectories import original_sphere
from ivr_pin.workspace import reach_gap

arm = ArmModel()
rng = np.random.default_rng(7)
print(arm)

# %% [markdown]
# ## The URDF
#
# Four revolute joints about z, x, y, x. Joint 2 sits 2.5 m above joint 1, joint 3 at the same
# point (the blue sphere: a two-axis "shoulder"), joint 4 3.5 m further along the link (green),
# and the end effector 3 m beyond it (red). Every joint origin has zero roll-pitch-yaw, so the
# whole chain is
#
# $$ p(q) = R_z(q_1)\begin{bmatrix}0\\0\\2.5\end{bmatrix}
#   + R_z(q_1)R_x(q_2)R_y(q_3)\begin{bmatrix}0\\0\\3.5\end{bmatrix}
#   + R_z(q_1)R_x(q_2)R_y(q_3)R_x(q_4)\begin{bmatrix}0\\0\\3\end{bmatrix}. $$
#
# The table below is read from the file itself; the limits are then compared with what
# Pinocchio made of it (`ArmModel.lower`, `upper`, `velocity_limit`, `effort_limit`).

# %%
root = ET.parse(arm.urdf_path).getroot()
rows = []
for joint in root.findall("joint"):
    origin = joint.find("origin")
    axis, limit = joint.find("axis"), joint.find("limit")
    rows.append(
        {
            "name": joint.get("name"),
            "type": joint.get("type"),
            "parent": joint.find("parent").get("link"),
            "child": joint.find("child").get("link"),
            "xyz": origin.get("xyz") if origin is not None else "0 0 0",
            "axis": axis.get("xyz") if axis is not None else "",
            "lower": float(limit.get("lower")) if limit is not None else np.nan,
            "upper": float(limit.get("upper")) if limit is not None else np.nan,
            "velocity": float(limit.get("velocity")) if limit is not None else np.nan,
            "effort": float(limit.get("effort")) if limit is not None else np.nan,
        }
    )
header = f"{'joint':<19}{'type':<10}{'parent -> child':<26}{'xyz':<10}{'axis':<8}"
print(header + f"{'lower':>8}{'upper':>8}{'vel':>6}{'effort':>8}")
for row in rows:
    link = f"{row['parent']} -> {row['child']}"
    line = f"{row['name']:<19}{row['type']:<10}{link:<26}{row['xyz']:<10}{row['axis']:<8}"
    if row["type"] == "revolute":
        line += f"{row['lower']:>8.4f}{row['upper']:>8.4f}"
        line += f"{row['velocity']:>6.1f}{row['effort']:>8.0f}"
    print(line)

revolute = [row for row in rows if row["type"] == "revolute"]
urdf_lower = np.array([row["lower"] for row in revolute])
urdf_upper = np.array([row["upper"] for row in revolute])
print("\nPinocchio's joints:", arm.joint_names)
print("  joint models:", [arm.model.joints[i].shortname() for i in range(1, arm.model.njoints)])
print("  placements:", [arm.model.jointPlacements[i].translation.tolist() for i in range(1, 5)])
print("  lower", arm.lower, "\n  upper", arm.upper)
print("  velocity", arm.velocity_limit, " effort", arm.effort_limit)

# %% [markdown]
# ## The report's DH table
#
# The report uses standard DH parameters, one homogeneous transform per joint,
#
# $$ T_i = R_z(q_i + \theta_i^{\text{offset}})\,T_z(d_i)\,T_x(r_i)\,R_x(\alpha_i), $$
#
# and $K(q)$ is the origin of $T_1T_2T_3T_4$. Its frame origins 1..4 are the blue, blue, green
# and red sphere centres. `analytic.dh_forward` chains the table generically;
# `analytic.fk` is the report's $K(q)$ written out term by term. Both are checked against the
# URDF's marker frames through Pinocchio.

# %%
print(f"{'i':>2}{'theta offset':>14}{'alpha':>10}{'r':>6}{'d':>6}")
for i, dh in enumerate(analytic.REPORT_DH_TABLE, start=1):
    print(f"{i:>2}{dh.theta_offset:>14.4f}{dh.alpha:>10.4f}{dh.r:>6.1f}{dh.d:>6.1f}")

N = 5000
qs = rng.uniform(arm.lower, arm.upper, size=(N, arm.nq))
dh_frames = analytic.dh_forward(qs)  # (N, 5, 4, 4)
markers = np.array([[arm.frame_positions(q)[m] for m in ("blue", "green", "red")] for q in qs])
dh_origins = dh_frames[:, 2:5, :3, 3]  # frames 2, 3, 4: blue, green, red
dh_vs_urdf = float(np.abs(dh_origins - markers).max())
blue_at_frame1 = float(np.abs(dh_frames[:, 1, :3, 3] - markers[:, 0]).max())
print(f"max |DH frame origin - URDF marker| over {N} random q: {dh_vs_urdf:.2e} m")
print(f"frame 1's origin is the blue sphere too: {blue_at_frame1:.2e} m")

# %% [markdown]
# ## $K(q)$ against Pinocchio
#
# Over random configurations uniform within the joint limits, the report's closed form and
# Pinocchio's forward kinematics on the URDF agree to rounding: the largest difference is a few
# $10^{-15}$ m, for positions of several metres.

# %%
K = analytic.fk(qs)  # (N, 3), vectorised
P = markers[:, 2]  # Pinocchio's red frame (the end effector)
fk_difference = np.linalg.norm(K - P, axis=1)
print(f"max |K(q) - Pinocchio| over {N} random q: {fk_difference.max():.2e} m")
print("K(0) =", analytic.fk(np.zeros(4)), "(the arm upright)")

fig, ax = plt.subplots(figsize=(6, 3))
ax.hist(np.log10(np.maximum(fk_difference, 1e-17)), bins=40)
ax.set_xlabel(r"$\log_{10}\,\|K(q) - p_{\mathrm{Pinocchio}}(q)\|$ (m)")
ax.set_ylabel("configurations")
ax.set_title("K(q) against Pinocchio: rounding only")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The Jacobian against finite differences
#
# The report's $J = \partial K/\partial q = [A\;B\;C\;D]$ (`analytic.jacobian`) and Pinocchio's
# frame Jacobian in `LOCAL_WORLD_ALIGNED` (its linear part is $\partial p/\partial q$ of the
# frame origin) are compared with each other and with central differences
#
# $$ \frac{\partial K}{\partial q_j} \approx \frac{K(q + h e_j) - K(q - h e_j)}{2h},
#    \qquad \text{error} \approx \frac{h^2}{6}\,\|K'''\| + \frac{\varepsilon\,\|K\|}{h}, $$
#
# truncation falling as $h^2$ and rounding ($\varepsilon \approx 2.2\times10^{-16}$) growing as
# $1/h$: the error is least near $h \approx \varepsilon^{1/3} \approx 6\times10^{-6}$, about
# $10^{-10}$ m/rad here.

# %%
J_report = analytic.jacobian(qs)  # (N, 3, 4)
J_pin = np.array([arm.frame_jacobian(q, "red") for q in qs])
jacobian_difference = float(np.abs(J_report - J_pin).max())
print(f"max |J_report - J_Pinocchio| over {N} random q: {jacobian_difference:.2e} m/rad")


def central_difference(q_batch, h):
    """(N, 3, 4) central differences of K at each row of q_batch."""
    columns = []
    for j in range(4):
        step = np.zeros(4)
        step[j] = h
        columns.append((analytic.fk(q_batch + step) - analytic.fk(q_batch - step)) / (2 * h))
    return np.stack(columns, axis=-1)


steps = np.logspace(-9, -1, 33)
fd_errors = np.array([np.abs(central_difference(qs[:500], h) - J_pin[:500]).max() for h in steps])
fd_error_at_best = float(fd_errors.min())
print(
    f"least central-difference error {fd_error_at_best:.1e} m/rad at h = "
    f"{steps[fd_errors.argmin()]:.1e} rad"
)

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.loglog(steps, fd_errors, "o-", ms=3, label="max |central difference - J| (500 q)")
ax.loglog(steps, 3 * steps**2, "--", label=r"$\propto h^2$ (truncation)")
ax.loglog(steps, 3e-15 / steps, ":", label=r"$\propto \varepsilon/h$ (rounding)")
ax.set_xlabel("h (rad)")
ax.set_ylabel("error (m/rad)")
ax.legend(fontsize=8)
ax.set_title("Pinocchio's Jacobian against central differences of K(q)")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The reachable workspace
#
# Joints 2 and 3 point the first 3.5 m link anywhere in the upper hemisphere about the shoulder
# $s = (0, 0, 2.5)$ (its direction is $R_x(q_2)R_y(q_3)e_z$, whose z component
# $\cos q_2\cos q_3 \ge 0$), joint 1 turns it all about z, and joint 4 bends the elbow. The
# distance from the shoulder depends on $q_4$ alone:
#
# $$ \|p - s\| = \left\| \begin{bmatrix}0\\0\\3.5\end{bmatrix}
#    + R_x(q_4)\begin{bmatrix}0\\0\\3\end{bmatrix} \right\|
#    = \sqrt{3.5^2 + 3^2 + 2\cdot 3.5\cdot 3\cos q_4}, $$
#
# so with $|q_4| \le \pi/2$ ($\cos q_4 \in [0, 1]$) the end effector stays between
# $\sqrt{3.5^2 + 3^2} = 4.61$ m and $3.5 + 3 = 6.5$ m from the shoulder: the workspace is a
# thick spherical shell with a hole of radius 4.61 m. (The elbow cannot fold past a right angle.)

# %%
M = 40000
q_work = rng.uniform(arm.lower, arm.upper, size=(M, arm.nq))
p_work = analytic.fk(q_work)
shoulder = np.array([0.0, 0.0, 2.5])
r_work = np.linalg.norm(p_work - shoulder, axis=1)
r_inner, r_outer = float(np.hypot(3.5, 3.0)), 6.5
r_formula = np.sqrt(3.5**2 + 3**2 + 21 * np.cos(q_work[:, 3]))
print(
    f"shoulder distance over {M} samples: {r_work.min():.4f} .. {r_work.max():.4f} m "
    f"(bounds {r_inner:.4f} .. {r_outer})"
)
print(f"max |distance - formula(q4)|: {np.abs(r_work - r_formula).max():.1e} m")
print(f"end-effector height: {p_work[:, 2].min():.2f} .. {p_work[:, 2].max():.2f} m")

fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
ax = axes[0]
ax.scatter(p_work[:, 0], p_work[:, 2], s=0.3, alpha=0.15)
ax.set_title("all samples, projected on x–z")
ax = axes[1]
section = np.abs(p_work[:, 1]) < 0.15
ax.scatter(p_work[section, 0], p_work[section, 2], s=1, alpha=0.4, label="|y| < 0.15 m")
angles = np.linspace(0, 2 * np.pi, 361)
for radius, style in ((r_inner, "r--"), (r_outer, "k--")):
    ax.plot(
        radius * np.cos(angles),
        2.5 + radius * np.sin(angles),
        style,
        lw=1,
        label=f"{radius:.2f} m from the shoulder",
    )
ax.set_title("a section: the slab |y| < 0.15 m")
ax.legend(fontsize=7, loc="lower left")
for ax in axes[:2]:
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
ax = axes[2]
q4_line = np.linspace(-np.pi / 2, np.pi / 2, 200)
ax.plot(q_work[::20, 3], r_work[::20], ".", ms=1, alpha=0.5, label="samples")
ax.plot(q4_line, np.sqrt(21.25 + 21 * np.cos(q4_line)), "r", label="formula")
ax.set_xlabel("$q_4$ (rad)")
ax.set_ylabel("distance from the shoulder (m)")
ax.legend(fontsize=8)
ax.set_title("the shell's thickness comes from $q_4$")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The original sphere leaves the reach
#
# The original world's orange sphere orbits at
# $p(t) = (0.5 + 2.5\cos\omega t,\; 2.5\sin\omega t,\; 6.5 + \sin\omega t)$ in the base frame,
# $\omega = \pi/15$ (a 30 s period). Its distance from the shoulder dips to 3.87 m, inside the
# 4.61 m hole. There no controller can touch it; `ivr_pin.workspace.reach_gap` (a search over
# all joint configurations within the limits) gives the least distance the end effector can
# have from it, which here is exactly $4.61 - \|p - s\|$: only the inner wall of the shell
# binds.
#
# The workspace is a solid of revolution about z (joint 1 turns everything), so the half-plane
# of $\rho = \sqrt{x^2 + y^2}$ and $z$ shows it exactly, orbit included. It also shows that the
# shell is not full below the shoulder: the first link cannot point below the horizontal, so
# only the elbow's bend brings the hand down there, and never lower than $2.5 - 3 = -0.5$ m,
# the floor.

# %%
t = np.linspace(0.0, 30.0, 121)
orbit = original_sphere().sample(t)
orbit_r = np.linalg.norm(orbit - shoulder, axis=1)
gap = reach_gap(arm, orbit)
outside = gap > 1e-3
print(f"sphere's shoulder distance: {orbit_r.min():.3f} .. {orbit_r.max():.3f} m")
print(
    f"out of reach for {outside.mean():.0%} of the orbit ({30 * outside.mean():.1f} s of 30), "
    f"by up to {gap.max():.3f} m"
)
shell_deficit = np.maximum(r_inner - orbit_r, 0.0)
print(f"max |reach_gap - (4.61 - distance)+|: {np.abs(gap - shell_deficit).max():.1e} m")

fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
# joint 1 turns everything about z, so the workspace is a solid of revolution: in the
# half-plane (ρ = distance from the z axis, z) every point, of the workspace or of the orbit,
# is drawn where it really is relative to the shell
ax = axes[0]
rho_work, rho_orbit = np.hypot(p_work[:, 0], p_work[:, 1]), np.hypot(orbit[:, 0], orbit[:, 1])
ax.scatter(rho_work[::4], p_work[::4, 2], s=0.3, alpha=0.2, color="grey", label="workspace")
ax.plot(rho_orbit, orbit[:, 2], "-", color="orange", lw=2, label="sphere orbit")
ax.plot(rho_orbit[outside], orbit[outside, 2], ".", color="red", ms=4, label="out of reach")
half = np.linspace(-np.pi / 2, np.pi / 2, 181)
for radius in (r_inner, r_outer):
    ax.plot(radius * np.cos(half), 2.5 + radius * np.sin(half), "k--", lw=0.8)
ax.set_aspect("equal")
ax.set_xlabel("ρ = distance from the z axis (m)")
ax.set_ylabel("z (m)")
ax.legend(fontsize=7, loc="lower left", markerscale=4)
ax.set_title("orbit against the workspace, in the (ρ, z) half-plane")
ax = axes[1]
ax.plot(orbit[:, 0], orbit[:, 1], color="orange", lw=2)
ax.plot(orbit[outside, 0], orbit[outside, 1], ".", color="red", ms=4)
ax.plot(0, 0, "k+")
ax.set_aspect("equal")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_title("orbit seen from above")
ax = axes[2]
ax.fill_between(t, r_inner, r_outer, color="tab:blue", alpha=0.15, label="reachable distances")
ax.plot(t, orbit_r, color="orange", label="sphere's distance from the shoulder")
ax.plot(t, gap, color="red", label="reach gap (m)")
ax.set_xlabel("t (s)")
ax.set_ylabel("m")
ax.legend(fontsize=7)
ax.set_title("distance from the shoulder over one orbit")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Checks
#
# The numbers above, asserted, so that the test that runs this notebook fails on a wrong one.

# %%
assert urdf_lower.tolist() == arm.lower.tolist() and urdf_upper.tolist() == arm.upper.tolist()
assert dh_vs_urdf < 1e-9 and blue_at_frame1 < 1e-9
assert fk_difference.max() < 1e-9
assert np.allclose(analytic.fk(np.zeros(4)), [0.0, 0.0, 9.0])
assert jacobian_difference < 1e-9
assert fd_error_at_best < 1e-8
assert r_work.min() >= r_inner - 1e-9 and r_work.max() <= r_outer + 1e-9
assert abs(orbit_r.min() - 3.87) < 0.01 and abs(gap.max() - 0.74) < 0.01
assert 0.40 < outside.mean() < 0.47  # about 13 s of every 30
assert np.abs(gap - shell_deficit).max() < 2e-3
print("all checks passed")
