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
# # Redundancy: the arm's spare degree of freedom
#
# Holding the end effector at a point fixes 3 numbers; the arm has 4 joints. So for almost every
# reachable point there is a one-parameter family of configurations, the *self-motion
# manifold*, along which the joints move and the end effector stays put. This notebook walks
# along it, looks at its direction (the null space of $J$) across configurations, maps the
# manipulability $\sqrt{\det JJ^\top}$, and finds where the two-task hierarchy used by the
# controllers (the end-effector point first, the green joint's clearance from the box second)
# becomes *algorithmically* singular.
#
# Notation: $J(q) = \partial p/\partial q$, the $3\times4$ Jacobian of the end effector (red
# sphere) in the base frame; $J^+$ its pseudo-inverse; $N = I - J^+J$ the projector onto its
# null space.

# %%
import os
import sys

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # run as a plain script without a display
import matplotlib.pyplot as plt
import numpy as np

from ivr_pin import ArmModel, analytic
from ivr_pin.control import Clearance, nullspace_projector
from ivr_pin.trajectories import original_box, original_sphere

arm = ArmModel()
rng = np.random.default_rng(11)
shoulder = np.array([0.0, 0.0, 2.5])

# %% [markdown]
# ## The null vector as a generalised cross product
#
# For a $3\times4$ matrix $J$ of rank 3 the null space is one line. A vector spanning it, with a
# sign that varies smoothly with $q$ (an SVD's last singular vector may flip sign from one $q$
# to the next), is the generalised cross product of the rows of $J$:
#
# $$ n_i = (-1)^{i}\det J_{\setminus i}, \qquad i = 0..3, $$
#
# where $J_{\setminus i}$ is $J$ without column $i$. $J n = 0$, because row $k$ of $Jn$ is the
# Laplace expansion of a $4\times4$ determinant with row $k$ of $J$ repeated. By the
# Cauchy–Binet formula, $\|n\|^2 = \sum_i \det(J_{\setminus i})^2 = \det(JJ^\top)$: the length of
# the null vector *is* the manipulability $w = \sqrt{\det JJ^\top}$, and the projector is
# $N = \hat n\hat n^\top$ with $\hat n = n/\|n\|$ wherever $w > 0$.


# %%
def null_vector(J):
    """The generalised cross product of J's rows (3, 4) -> (4,): J n = 0, |n| = sqrt(det J Jᵀ)."""
    return np.array([(-1) ** i * np.linalg.det(np.delete(J, i, axis=1)) for i in range(4)])


qs = rng.uniform(arm.lower, arm.upper, size=(2000, arm.nq))
Js = analytic.jacobian(qs)
ns = np.array([null_vector(J) for J in Js])
manipulability = np.sqrt(np.linalg.det(Js @ Js.transpose(0, 2, 1)))
null_residual = float(
    np.abs(np.einsum("nij,nj->ni", Js, ns / np.linalg.norm(ns, axis=1)[:, None])).max()
)
cauchy_binet = float(np.abs(np.linalg.norm(ns, axis=1) - manipulability).max())
projector_difference = max(
    float(np.abs(nullspace_projector(J) - np.outer(n, n) / (n @ n)).max())
    for J, n in zip(Js[:200], ns[:200], strict=True)
)
print(f"max |J n̂| over {len(qs)} random q: {null_residual:.1e} m/rad")
print(f"max | |n| - sqrt(det J Jᵀ) |: {cauchy_binet:.1e}")
print(f"max |N (ivr_pin) - n̂ n̂ᵀ|: {projector_difference:.1e}")
print(
    f"largest |n̂_4| where q4 is not ~0: {np.abs(ns[:, 3] / np.linalg.norm(ns, axis=1)).max():.1e}"
)

# %% [markdown]
# The last line says more than it seems: **joint 4 never takes part in the self-motion.** The
# distance from the shoulder $s = (0, 0, 2.5)$ to the end effector is
# $\sqrt{3.5^2 + 3^2 + 21\cos q_4}$ (see the kinematics notebook), a function of $q_4$ alone,
# so holding the end effector holds $q_4$. The self-motion is the arm turning rigidly about the
# line from the shoulder to the end effector: joints 1–3 together swing the green joint (the
# elbow) around a circle. That circle is where the sphere of radius 3.5 about the shoulder
# meets the sphere of radius 3 about the end effector $p^*$: with $D = \|p^* - s\|$ and
# $\hat u = (p^* - s)/D$ its centre is $c = s + a\hat u$ and its radius
# $\rho = \sqrt{3.5^2 - a^2}$, where $a = (D^2 + 3.5^2 - 3^2)/(2D)$.
#
# ## Walking the self-motion manifold
#
# From a configuration $q_0$ with $p^* = p(q_0)$, integrate
#
# $$ \frac{dq}{ds} = \hat n(q) + J^+(q)\,k\,\bigl(p^* - p(q)\bigr) $$
#
# by RK4 in the arc length $s$ (rad), and after each step pull $q$ back onto the point by two
# Gauss–Newton steps $q \leftarrow q + J^+(p^* - p(q))$, until a joint reaches a limit. The
# first example is the standard scenario's first instant: the orange sphere at
# $p^* = (3, 0, 6.5)$, the box at $(4, 2.5, 7)$.


# %%
def unit_null(q):
    n = null_vector(arm.frame_jacobian(q, "red"))
    return n / np.linalg.norm(n)


def onto(q, target, iterations=2):
    for _ in range(iterations):
        J = arm.frame_jacobian(q, "red")
        q = q + np.linalg.pinv(J) @ (target - arm.frame_position(q, "red"))
    return q


def walk(q, target, direction, ds=0.01, max_steps=1500):
    """Configurations along the self-motion from q, one way, until a joint limit."""
    path = [q]
    for _ in range(max_steps):
        k1 = unit_null(q)
        k2 = unit_null(q + 0.5 * ds * direction * k1)
        k3 = unit_null(q + 0.5 * ds * direction * k2)
        k4 = unit_null(q + ds * direction * k3)
        step = q + direction * ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = onto(step, target)
        if np.any(step < arm.lower) or np.any(step > arm.upper):
            break
        q = step
        path.append(q)
    return np.array(path)


def self_motion(q0):
    target = arm.frame_position(q0, "red")
    forward, backward = walk(q0, target, +1), walk(q0, target, -1)
    path = np.vstack([backward[::-1], forward[1:]])
    s = 0.01 * (np.arange(len(path)) - (len(backward) - 1))
    return target, path, s


def elbow_circle(target):
    D = np.linalg.norm(target - shoulder)
    u = (target - shoulder) / D
    a = (D**2 + 3.5**2 - 3.0**2) / (2 * D)
    return shoulder + a * u, u, np.sqrt(3.5**2 - a**2)


sphere0, box0 = original_sphere()(0.0), original_box()(0.0)
q_start = onto(np.array([0.3, 0.6, 0.6, 0.9]), sphere0, iterations=20)
print("q0 =", q_start.round(4), " p(q0) =", arm.frame_position(q_start, "red").round(6))
examples = {
    "standard scenario, t = 0": q_start,
    "a low point: q0 = (0.5, 1.2, 0.3, 1.2)": np.array([0.5, 1.2, 0.3, 1.2]),
}
walks = {}
for label, q0 in examples.items():
    target, path, s = self_motion(q0)
    green = np.array([arm.frame_position(q, "green") for q in path])
    centre, u, rho = elbow_circle(target)
    walks[label] = {"target": target, "path": path, "s": s, "green": green}
    ee_error = np.linalg.norm(analytic.fk(path) - target, axis=1).max()
    off_circle = max(
        np.abs(np.linalg.norm(green - shoulder, axis=1) - 3.5).max(),
        np.abs((green - centre) @ u).max(),
    )
    e1 = np.cross(u, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    angle = np.unwrap(np.arctan2((green - centre) @ e2, (green - centre) @ e1))
    walks[label].update(
        ee_error=ee_error,
        off_circle=off_circle,
        q4_spread=np.ptp(path[:, 3]),
        turned=float(np.ptp(angle)),
    )
    stops = [
        f"joint {j + 1} at {'upper' if q[j] > 0 else 'lower'} limit"
        for q in (path[0], path[-1])
        for j in np.flatnonzero(np.minimum(np.abs(q - arm.lower), np.abs(q - arm.upper)) < 0.05)
    ]
    print(
        f"{label}: {len(path)} steps, s in [{s[0]:.2f}, {s[-1]:.2f}] rad; "
        f"end effector held to {ee_error:.1e} m; elbow off its circle {off_circle:.1e} m; "
        f"q4 spread {np.ptp(path[:, 3]):.1e} rad; the elbow turns "
        f"{np.degrees(walks[label]['turned']):.0f}° about the shoulder–hand line; "
        f"ends near: {stops}"
    )

# %% [markdown]
# In the first example the elbow goes all the way around its circle: the walk stops only where
# joint 1 reaches $\pm\pi$, the same physical pose from either side. In the second the end
# effector is low, part of the circle lies below the shoulder, and the first link cannot point
# below the horizontal ($|q_2|, |q_3| \le \pi/2$ keep $\cos q_2\cos q_3 \ge 0$): the manifold is
# an arc, ended by joint 2 or 3 at a limit.

# %%
fig = plt.figure(figsize=(14, 5))
ax3 = fig.add_subplot(1, 3, 1, projection="3d")
colours = {
    "standard scenario, t = 0": "tab:green",
    "a low point: q0 = (0.5, 1.2, 0.3, 1.2)": "olive",
}
for label, w in walks.items():
    centre, u, rho = elbow_circle(w["target"])
    e1 = np.cross(u, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    phi = np.linspace(0, 2 * np.pi, 200)
    circle = centre + rho * (np.outer(np.cos(phi), e1) + np.outer(np.sin(phi), e2))
    ax3.plot(*circle.T, "k:", lw=0.8)
    ax3.plot(*w["green"].T, color=colours[label], lw=2.5, label=f"green joint: {label}")
    ax3.scatter(*w["target"], color="red", s=30)
    for q in w["path"][:: max(1, len(w["path"]) // 6)]:
        chain = np.array(
            [[0, 0, 0], shoulder, *(arm.frame_position(q, f) for f in ("green", "red"))]
        )
        ax3.plot(*chain.T, color="0.4", lw=0.7)
ax3.scatter(*box0, color="orange", s=60, marker="s", label="box at t = 0")
ax3.set_xlabel("x (m)")
ax3.set_ylabel("y (m)")
ax3.set_zlabel("z (m)")
ax3.legend(fontsize=6, loc="upper left")
ax3.set_title("the elbow's circle (dotted) and the walks")

first = walks["standard scenario, t = 0"]
ax = fig.add_subplot(1, 3, 2)
ax.plot(first["green"][:, 0], first["green"][:, 1], color="tab:green", label="x–y")
ax.plot(first["green"][:, 0], first["green"][:, 2], color="tab:blue", label="x–z")
ax.plot(first["green"][:, 1], first["green"][:, 2], color="tab:purple", label="y–z")
ax.set_aspect("equal")
ax.set_xlabel("m")
ax.set_ylabel("m")
ax.legend(fontsize=8)
ax.set_title("projections of the green joint's path (first example)")

ax = fig.add_subplot(1, 3, 3)
for j in range(4):
    ax.plot(first["s"], first["path"][:, j], label=f"$q_{j + 1}$")
for limit in (-np.pi / 2, np.pi / 2):
    ax.axhline(limit, color="grey", lw=0.5, ls="--")
ax.set_xlabel("arc length s along the self-motion (rad)")
ax.set_ylabel("joint angle (rad)")
ax.legend(fontsize=8)
ax.set_title("joint angles along the walk: $q_4$ constant")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## The null-space direction across configurations
#
# Since $\hat n_4 = 0$, the direction lives in the $(q_1, q_2, q_3)$ space. It does not depend on
# $q_1$ (turning the arm about z changes nothing in its own frame). Below: the three components of
# $\hat n$ over a grid of $(q_2, q_3)$ with $q_4 = 0.9$, and the manipulability $w = \|n\|$.
# Near $q_2 = \pm\pi/2$ joint 3's axis lines up with joint 1's (both vertical, through the
# shoulder) and the null vector becomes $\approx (1, 0, -1, 0)/\sqrt2$: joints 1 and 3 turning
# against each other, which moves nothing at all.

# %%
grid = np.linspace(-np.pi / 2, np.pi / 2, 61)
G2, G3 = np.meshgrid(grid, grid, indexing="ij")
q_grid = np.stack([np.zeros_like(G2), G2, G3, np.full_like(G2, 0.9)], axis=-1).reshape(-1, 4)
n_grid = np.array([null_vector(J) for J in analytic.jacobian(q_grid)])
w_grid = np.linalg.norm(n_grid, axis=1)
n_hat_grid = (n_grid / w_grid[:, None]).reshape(61, 61, 4)

fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
for j, ax in enumerate(axes[:3]):
    image = ax.pcolormesh(G3, G2, n_hat_grid[..., j], cmap="RdBu", vmin=-1, vmax=1)
    ax.set_title(rf"$\hat n_{j + 1}$ ($q_1 = 0$, $q_4 = 0.9$)")
fig.colorbar(image, ax=axes[:3].tolist(), shrink=0.8)
image = axes[3].pcolormesh(G3, G2, w_grid.reshape(61, 61), cmap="viridis")
axes[3].set_title(r"$w = \sqrt{\det JJ^\top}$ (m³)")
fig.colorbar(image, ax=axes[3])
for ax in axes:
    ax.set_xlabel("$q_3$ (rad)")
    ax.set_ylabel("$q_2$ (rad)")
plt.show()

# %% [markdown]
# ## Manipulability over the workspace
#
# $w = \sqrt{\det JJ^\top} = \sigma_1\sigma_2\sigma_3$ is the volume of the ellipsoid of
# end-effector velocities for unit joint speed. It is zero at the outer wall of the shell,
# $q_4 = 0$ (the arm stretched: no radial velocity), and so at $q = 0$, the arm upright, where
# every controller here must stay finite. It does *not* vanish at the inner wall
# $|q_4| = \pi/2$: that wall is a joint limit, not a singularity. It vanishes once more, at the
# corners of the joint box $|q_2| = |q_3| = \pi/2$ (the dark corners of the map above): the
# first link is then horizontal *along joint 2's own axis*, so joint 2 only spins it about
# itself, and joint 3's axis lies on joint 1's, so joints 1 and 3 do the same thing; the rank
# drops to 2 whatever $q_4$. Plotted against the end-effector position on the x–z section
# $|y| < 0.2$ m, and against $q_4$ for all samples (the few low points away from $q_4 = 0$ are
# near those corners).

# %%
q_many = rng.uniform(arm.lower, arm.upper, size=(30000, arm.nq))
J_many = analytic.jacobian(q_many)
w_many = np.sqrt(np.maximum(np.linalg.det(J_many @ J_many.transpose(0, 2, 1)), 0.0))  # m³
p_many = analytic.fk(q_many)
slab = np.abs(p_many[:, 1]) < 0.2
# w as |n| (Cauchy–Binet): the 3 × 3 minors keep it exact to rounding where w is tiny, while
# sqrt(det J Jᵀ) turns a rounding error of 1e-12 in the determinant into 1e-6
w_upright = float(np.linalg.norm(null_vector(analytic.jacobian(np.zeros(4)))))
w_stretched = max(
    float(np.linalg.norm(null_vector(J)))
    for J in analytic.jacobian(np.column_stack([q_many[:50, :3], np.zeros(50)]))
)
w_corners = max(
    float(np.linalg.norm(null_vector(analytic.jacobian(np.array([q1, a, b, q4])))))
    for q1, q4 in ((0.0, 0.9), (0.3, -0.7), (-2.0, 1.5))
    for a in (-np.pi / 2, np.pi / 2)
    for b in (-np.pi / 2, np.pi / 2)
)
print(f"w at q = 0: {w_upright:.1e}; largest w at q4 = 0 over 50 poses: {w_stretched:.1e}")
print(f"largest w at the corners |q2| = |q3| = π/2 (12 poses): {w_corners:.1e}")
print(f"w over the samples: median {np.median(w_many):.1f}, max {w_many.max():.1f} m³")

fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
image = axes[0].scatter(p_many[slab, 0], p_many[slab, 2], c=w_many[slab], s=3, cmap="viridis")
axes[0].set_aspect("equal")
axes[0].set_xlabel("x (m)")
axes[0].set_ylabel("z (m)")
axes[0].set_title("manipulability on the section |y| < 0.2 m")
fig.colorbar(image, ax=axes[0], label="w (m³)")
axes[1].plot(q_many[::5, 3], w_many[::5], ".", ms=1, alpha=0.4)
axes[1].set_xlabel("$q_4$ (rad)")
axes[1].set_ylabel("w (m³)")
axes[1].set_title("zero at $q_4 = 0$ (and at the corners $|q_2| = |q_3| = \\pi/2$)")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Where the two-task hierarchy becomes algorithmically singular
#
# The controllers put the end-effector point first (task 1, $J_1 = J$) and the green joint's
# clearance from the box second: $d(q) = \|p_g(q) - p_o\|$, with gradient
# $\nabla d = J_g^\top (p_g - p_o)/d$ (`ivr_pin.control.Clearance`), so the secondary's Jacobian is
# the row $J_2 = \nabla d^\top$. What the secondary can still do, once task 1 is held, is
# $J_2N_1$; here $N_1 = \hat n\hat n^\top$, so
#
# $$ J_2 N_1 = (\nabla d\cdot\hat n)\,\hat n^\top, \qquad
#    \sigma(J_2N_1) = |\nabla d\cdot\hat n| = \left|\frac{dd}{ds}\right|, $$
#
# the rate at which the clearance changes along the self-motion. It vanishes at every
# stationary point of $d$ on the elbow's circle: at the farthest point (the secondary's optimum)
# and at the nearest (an unstable equilibrium, where the secondary cannot tell which way to
# go). There the hierarchy is *algorithmically* singular although $J_1$ has full rank. The
# task-priority law $\dot q = J_1^+v_1 + (J_2N_1)^+(v_2 - J_2J_1^+v_1)$ divides by $\sigma$
# and its gain $1/\sigma$ blows up there. The gradient projection
# $\dot q = J_1^+v_1 + N_1 k\nabla d$ never inverts $J_2N_1$: its secondary motion
# $k(\nabla d\cdot\hat n)\hat n$ just goes smoothly to zero, so it settles at the optimum. The
# task stack (`StackProjector`, and the strict QP alike) uses the task-priority law with a
# *damped* inverse of $J_2N_1$, $\sigma/(\sigma^2 + \mu^2)$ in place of $1/\sigma$: bounded by
# $1/(2\mu)$, and going to zero with $\sigma$ as the gradient projection's does.
#
# Taking the green joint's whole position as the secondary instead ($J_2 = J_g$, $3\times4$),
# $\sigma(J_gN_1) = \|J_g\hat n\|$ is the elbow's speed along its circle per radian of
# self-motion: it vanishes only where the circle shrinks to a point, at $q_4 = 0$, where $J_1$
# is singular too.

# %%
clearance = Clearance(arm)
first = walks["standard scenario, t = 0"]
path, s = first["path"], first["s"]
terms = [clearance.evaluate(q, box0) for q in path]
distance = np.array([term.distance for term in terms])
gradients = np.array([term.gradient for term in terms])
tangents = np.array([unit_null(q) for q in path])
sigma_clearance = np.abs(np.einsum("ij,ij->i", gradients, tangents))
sigma_green = np.array(
    [
        np.linalg.norm(arm.frame_jacobian(q, "green") @ n)
        for q, n in zip(path, tangents, strict=True)
    ]
)
dd_ds = np.gradient(distance, s)
derivative_check = float(np.abs(np.abs(dd_ds[1:-1]) - sigma_clearance[1:-1]).max())
# the singular value from an SVD of J2 N1 itself, at a few points
svd_check = max(
    abs(
        np.linalg.svd(
            g[None, :] @ nullspace_projector(arm.frame_jacobian(q, "red")), compute_uv=False
        )[0]
        - sig
    )
    for q, g, sig in zip(path[::50], gradients[::50], sigma_clearance[::50], strict=True)
)
crossings = np.flatnonzero(np.diff(np.sign(dd_ds)) != 0)
at_start = distance[np.argmin(np.abs(s))]
print(
    f"clearance along the walk: {distance.min():.3f} .. {distance.max():.3f} m "
    f"({at_start:.3f} m at q0)"
)
print(
    f"σ(J2 N1) = |∇d·n̂| against |dd/ds| by differences: {derivative_check:.1e}; "
    f"against an SVD: {svd_check:.1e}"
)
print(
    f"σ(J2 N1) vanishes at s = {np.round(s[crossings], 2)} rad "
    f"(d = {np.round(distance[crossings], 3)} m)"
)
print(
    f"σ(J_g N1) (elbow speed) along the walk: {sigma_green.min():.3f} .. "
    f"{sigma_green.max():.3f} m/rad"
)

# the gradient projection's secondary alone, as a flow along s: ds/dt = k (∇d · n̂)
k = clearance.parameters.gain
s_flow, s_now = [], 0.0
for _ in range(300):
    s_flow.append(s_now)
    s_now += 0.05 * k * np.interp(s_now, s, np.einsum("ij,ij->i", gradients, tangents))
best = s[np.argmax(distance)]
print(
    f"gradient projection from s = 0 settles at s = {s_flow[-1]:.3f}; "
    f"the farthest point is s = {best:.3f}"
)

fig, axes = plt.subplots(1, 3, figsize=(15, 4))
ax = axes[0]
ax.plot(s, distance, color="tab:green")
ax.set_xlabel("s (rad)")
ax.set_ylabel("green joint to box, d (m)")
ax.set_title("clearance along the self-motion")
for c in crossings:
    ax.axvline(s[c], color="red", lw=0.8, ls="--")
ax = axes[1]
ax.semilogy(s, sigma_clearance, label=r"$\sigma(J_2N_1) = |\nabla d\cdot\hat n|$ (m/rad)")
ax.semilogy(s, 1 / np.maximum(sigma_clearance, 1e-6), label=r"task-priority gain $1/\sigma$")
ax.semilogy(s, sigma_green, label=r"$\sigma(J_gN_1) = \|J_g\hat n\|$ (m/rad)")
for c in crossings:
    ax.axvline(s[c], color="red", lw=0.8, ls="--")
ax.set_xlabel("s (rad)")
ax.legend(fontsize=7)
ax.set_title("algorithmic singularities (red): σ → 0")
ax = axes[2]
ax.plot(np.arange(len(s_flow)) * 0.05, s_flow)
ax.axhline(best, color="red", ls="--", lw=0.8, label="farthest point of the circle")
ax.set_xlabel("t (s)")
ax.set_ylabel("s (rad)")
ax.legend(fontsize=8)
ax.set_title("gradient projection: no 1/σ, settles at the optimum")
fig.tight_layout()
plt.show()

# %% [markdown]
# Over configurations: the same $\sigma(J_2N_1)$, normalised by $\|\nabla d\|$ (so it is the
# cosine between the clearance gradient and the null direction), on a grid of $(q_1, q_3)$ with
# $q_2 = 0.6$, $q_4 = 0.9$, for the box at its $t = 0$ place. The dark lines are where it is
# zero: each configuration on them is a stationary point of the clearance along its own
# self-motion manifold.

# %%
g1 = np.linspace(-np.pi, np.pi, 91)
g3 = np.linspace(-np.pi / 2, np.pi / 2, 61)
Q1, Q3 = np.meshgrid(g1, g3, indexing="ij")
cosine = np.empty(Q1.shape)
for index in np.ndindex(Q1.shape):
    q = np.array([Q1[index], 0.6, Q3[index], 0.9])
    term = clearance.evaluate(q, box0)
    cosine[index] = abs(term.gradient @ unit_null(q)) / np.linalg.norm(term.gradient)
fig, ax = plt.subplots(figsize=(7, 4.5))
image = ax.pcolormesh(Q1, Q3, cosine, cmap="magma", vmin=0, vmax=1)
ax.contour(Q1, Q3, cosine, levels=[0.02], colors="cyan", linewidths=0.8)
fig.colorbar(image, ax=ax, label=r"$|\nabla d\cdot\hat n| / \|\nabla d\|$")
ax.set_xlabel("$q_1$ (rad)")
ax.set_ylabel("$q_3$ (rad)")
ax.set_title("where the clearance task loses its null-space direction ($q_2 = 0.6$, $q_4 = 0.9$)")
plt.show()

# %% [markdown]
# ## Checks

# %%
assert null_residual < 1e-12
assert cauchy_binet < 1e-9 and projector_difference < 1e-9
for w in walks.values():
    assert w["ee_error"] < 1e-9 and w["off_circle"] < 1e-9 and w["q4_spread"] < 1e-9
assert walks["standard scenario, t = 0"]["turned"] > 2 * np.pi - 0.05  # the whole circle
assert walks["a low point: q0 = (0.5, 1.2, 0.3, 1.2)"]["turned"] < 2 * np.pi - 0.5  # an arc
assert w_upright < 1e-9 and w_stretched < 1e-9 and w_corners < 1e-9
assert derivative_check < 1e-3 and svd_check < 1e-9
assert len(crossings) >= 2  # at least the nearest and the farthest point
assert abs(s_flow[-1] - best) < 0.02
print("all checks passed")
