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
# # Vision, stage by stage
#
# The controller sees the world only through two cameras: camera1 on the +x axis looking along
# −x (it sees the y–z plane), camera2 on the −y axis looking along +y (the x–z plane), both
# 800 × 800 px with an 80° field of view, 18 m from the base axis. This notebook renders one
# frame pair with `ivr_pin.sim.World` and follows it through each stage of `ivr_pin.vision`:
# colour masks, blobs and their outlines, sub-pixel sphere centres, which orange blob is the
# target sphere and which the box, triangulation to 3-D, and the model-based joint fit. Then it
# measures, over the whole workspace, how far the 2020 report's orthographic fusion of the two
# views is from calibrated triangulation.

# %%
import os
import sys

import matplotlib

if "ipykernel" not in sys.modules and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")  # run as a plain script without a display
import cv2
import matplotlib.pyplot as plt
import numpy as np

from ivr_pin import analytic
from ivr_pin.sim import World
from ivr_pin.vision.perception import Perception
from ivr_pin.vision.segmentation import (
    BLOB_COLOURS,
    HUE_HALF_WIDTHS,
    HUES,
    MIN_SATURATION,
    MIN_VALUE,
    find_blobs,
)
from ivr_pin.vision.sphere_observation import observe_spheres
from ivr_pin.vision.targets import classify_targets
from ivr_pin.vision.triangulation import (
    REPORT_METRES_PER_PIXEL,
    orthographic_fusion,
    triangulate,
)

q_true = np.array([0.3, 0.5, -0.4, 0.8])
with World() as world:
    world.reset(q_true, t=4.0)
    images = world.render()
    cameras = world.camera_models()
    truth = world.truth()
    arm = world.arm
names = list(cameras)
print("cameras:", names)
for name, camera in cameras.items():
    print(
        f"  {name}: centre {camera.position.round(2)} m (base frame), f = {camera.K[0, 0]:.1f} px"
    )
print("true q:", truth.q, " sphere:", truth.sphere.round(3), " box:", truth.box.round(3))

fig, axes = plt.subplots(1, 2, figsize=(12, 6))
for ax, name in zip(axes, names, strict=True):
    ax.imshow(images[name])
    ax.set_title(f"{name} (rendered by MuJoCo)")
    ax.axis("off")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 1. Colour masks
#
# In OpenCV's HSV (hue $H \in [0, 180)$, i.e. degrees ÷ 2; saturation and value in 0..255) the
# objects are pure colours lit by white light, so their hue stays put however the ambient
# light sweeps and only $V$ follows it. A pixel is *coloured* when $S \ge 150$ and $V \ge 20$, and
# takes the colour whose hue is nearest,
#
# $$ c(H) = \arg\min_c \bigl|\,((H - H_c + 90) \bmod 180) - 90\,\bigr|, $$
#
# if within that colour's half-width (red and orange ±8, yellow ±10, green and blue ±20). The
# constants are `ivr_pin.vision.segmentation`'s; the few lines below redo the classification so the
# mask can be shown (the module does the same on small regions, and cleans each mask with an
# opening by reconstruction and a closing before tracing outlines).

# %%
palette = {
    "yellow": (1, 1, 0),
    "blue": (0, 0, 1),
    "green": (0, 0.7, 0),
    "red": (1, 0, 0),
    "orange": (1, 0.55, 0),
}


def colour_labels(image):
    """Per pixel: the index in BLOB_COLOURS of its colour, or -1 (not coloured)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV).astype(int)
    hue, saturation, value = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    distances = np.stack([np.abs((hue - HUES[c] + 90) % 180 - 90) for c in BLOB_COLOURS])
    nearest = distances.argmin(axis=0)
    within = (
        np.take_along_axis(distances, nearest[None], axis=0)[0]
        <= np.array([HUE_HALF_WIDTHS[c] for c in BLOB_COLOURS])[nearest]
    )
    coloured = (saturation >= MIN_SATURATION) & (value >= MIN_VALUE) & within
    return np.where(coloured, nearest, -1)


crop = (slice(300, 600), slice(220, 580))  # rows, columns around the arm and the targets
fig, axes = plt.subplots(1, 2, figsize=(12, 5))
labels = {}
for ax, name in zip(axes, names, strict=True):
    labels[name] = colour_labels(images[name])
    shown = np.ones((*labels[name].shape, 3))
    for index, colour in enumerate(BLOB_COLOURS):
        shown[labels[name] == index] = palette[colour]
    ax.imshow(shown[crop], extent=(220 - 0.5, 580 - 0.5, 600 - 0.5, 300 - 0.5))
    counts = {c: int((labels[name] == i).sum()) for i, c in enumerate(BLOB_COLOURS)}
    ax.set_title(f"{name}: colour classes (crop)\n{counts}", fontsize=8)
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 2. Blobs, outlines and sphere centres
#
# `find_blobs` splits each colour's cleaned mask into connected regions and keeps each region's
# outline (its pixels in order, and the "crack" points on the pixel boundaries). A joint
# sphere's centre is not the blob's centroid: a link crossing the sphere, another sphere in
# front or the base under the yellow one cuts the outline, and image moments weigh every pixel.
# `observe_spheres` fits a circle to the outline by trimmed least squares (points more than
# 0.6 px inside the circle are taken as cut and dropped, round after round), and takes its
# centre. For the orange pair, `classify_targets` scores every explanation of the orange blobs
# (sphere and box, either alone, both merged into one blob) by shape: arc length of the circle
# fit, fill of the enclosing circle, rectangle fit, concavity. Below: outlines, centroids (×),
# circle centres (+) and the true centres projected by the calibrated camera models (○).

# %%
observations, target_views, blob_sets = {}, {}, {}
rows = []
for name in names:
    camera = cameras[name]
    blob_sets[name] = find_blobs(images[name])
    observations[name] = observe_spheres(blob_sets[name])
    target_views[name] = classify_targets(blob_sets[name]["orange"])
    for sphere, seen in observations[name].items():
        projected = camera.project(truth.joint_spheres[sphere])
        rows.append(
            (
                name,
                sphere,
                float(np.linalg.norm(seen.blob.centroid - projected)),
                float(np.linalg.norm(seen.centroid - projected)),
            )
        )
    view = target_views[name]
    for target, centre, true_point in (
        ("sphere", view.sphere_centre, truth.sphere),
        ("box", view.box_centre, truth.box),
    ):
        projected = camera.project(true_point)
        rows.append((name, f"orange {target}", np.nan, float(np.linalg.norm(centre - projected))))
print(f"{'camera':<9}{'object':<15}{'centroid err px':>17}{'fitted centre err px':>22}")
for name, obj, centroid_error, fit_error in rows:
    print(f"{name:<9}{obj:<15}{centroid_error:>17.3f}{fit_error:>22.3f}")
centre_errors = np.array([row[3] for row in rows])

fig, axes = plt.subplots(1, 2, figsize=(13, 6))
for ax, name in zip(axes, names, strict=True):
    camera = cameras[name]
    ax.imshow(images[name][crop], extent=(220 - 0.5, 580 - 0.5, 600 - 0.5, 300 - 0.5))
    for blobs in blob_sets[name].values():
        for blob in blobs:
            contour = np.vstack([blob.contour, blob.contour[:1]])
            ax.plot(contour[:, 0], contour[:, 1], color="white", lw=0.8)
            ax.plot(*blob.centroid, "x", color="black", ms=6)
    for sphere, seen in observations[name].items():
        ax.plot(*seen.centroid, "+", color="magenta", ms=12, mew=1.5)
        ax.plot(*camera.project(truth.joint_spheres[sphere]), "o", mfc="none", mec="cyan", ms=9)
    view = target_views[name]
    ax.plot(*view.sphere_centre, "+", color="magenta", ms=12, mew=1.5)
    ax.annotate(
        "sphere", view.sphere_centre, color="white", xytext=(8, -8), textcoords="offset points"
    )
    ax.annotate("box", view.box_centre, color="white", xytext=(8, -8), textcoords="offset points")
    for point in (truth.sphere, truth.box):
        ax.plot(*camera.project(point), "o", mfc="none", mec="cyan", ms=9)
    ax.set_title(f"{name}: outlines, centroids ×, fitted centres +, truth ○")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 3. Triangulation
#
# A point $X$ (base frame) is seen at $\pi(X) = (h_1, h_2)/h_3$ with $h = P[X; 1]$,
# $P = K[R\mid t]$. Each view gives two linear equations, $(u\,P_3 - P_1)\tilde X = 0$ and
# $(v\,P_3 - P_2)\tilde X = 0$; the stacked system's least singular vector is the DLT point,
# which Gauss–Newton on the reprojection error $\sum_i\|\pi_i(X) - x_i\|^2$ refines to the
# maximum-likelihood point for Gaussian pixel noise (`triangulate`).
#
# The report instead fused the views as if the cameras were orthographic, one scale
# $s = 0.0368$ m/px for every point, the yellow blob as origin:
#
# $$ x = s(u_2 - u_2^{y}),\quad y = s(u_1 - u_1^{y}),\quad
#    z = -\tfrac{s}{2}\bigl[(v_1 - v_1^{y}) + (v_2 - v_2^{y})\bigr]. $$
#
# Both are run on the detected centres of this frame pair.

# %%
first, second = names[:2]
points = {
    sphere: (
        observations[first][sphere].centroid,
        observations[second][sphere].centroid,
        truth.joint_spheres[sphere],
    )
    for sphere in ("blue", "green", "red")
}
points["orange sphere"] = (
    target_views[first].sphere_centre,
    target_views[second].sphere_centre,
    truth.sphere,
)
points["box"] = (target_views[first].box_centre, target_views[second].box_centre, truth.box)
origin1, origin2 = observations[first]["yellow"].centroid, observations[second]["yellow"].centroid
triangulation_errors, fusion_errors = {}, {}
print(f"{'object':<15}{'triangulated (m)':>28}{'error m':>9}{'rms px':>8}{'fusion error m':>16}")
for obj, (pixel1, pixel2, true_point) in points.items():
    result = triangulate([cameras[first], cameras[second]], [pixel1, pixel2])
    fused = orthographic_fusion(pixel1, pixel2, origin1, origin2)
    triangulation_errors[obj] = float(np.linalg.norm(result.point - true_point))
    fusion_errors[obj] = float(np.linalg.norm(fused - true_point))
    print(
        f"{obj:<15}{np.array2string(result.point, precision=3):>28}"
        f"{triangulation_errors[obj]:>9.4f}{result.reprojection_rms_px:>8.3f}"
        f"{fusion_errors[obj]:>16.3f}"
    )

fig, ax = plt.subplots(figsize=(7, 3.5))
x = np.arange(len(points))
ax.bar(x - 0.2, list(triangulation_errors.values()), 0.4, label="calibrated triangulation")
ax.bar(x + 0.2, list(fusion_errors.values()), 0.4, label="orthographic fusion (report)")
ax.set_xticks(x, list(points))
ax.set_yscale("log")
ax.set_ylabel("error against the truth (m)")
ax.legend(fontsize=8)
ax.set_title("3-D points from this frame pair's detected centres")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 4. The joint angles: the model-based fit
#
# `Perception` fits all four joint angles at once: Levenberg–Marquardt on the reprojection error
# of every visible joint sphere, through the camera models and Pinocchio's Jacobians, with
# per-joint Kalman filters as the prior in a closed loop. `perceive_still` forgets all history
# and looks twice (the second pass fits each outline to its sphere's predicted perspective
# silhouette). The report's arctan2 of the fused link vectors (joint 1 assumed 0) runs beside it.

# %%
perception = Perception(cameras, arm)
estimate = perception.perceive_still(images, truth.t)
q_error = np.abs(estimate.q - truth.q)
print("fitted q:  ", estimate.q.round(4), " error", q_error.round(4), "rad")
print(
    "report's q:",
    estimate.q_baseline.round(4),
    " error",
    np.abs(estimate.q_baseline - truth.q).round(3),
    "rad",
)
print(f"reprojection RMS of the fit: {estimate.reprojection_rms_px:.3f} px")
sphere_error = float(np.linalg.norm(estimate.sphere.position - truth.sphere))
print(
    f"target sphere: {estimate.sphere.position.round(3)} (error {sphere_error * 1e3:.1f} mm); "
    f"report's fusion {estimate.sphere_baseline.round(3)}"
)

# %% [markdown]
# ## 5. Orthographic fusion against triangulation, over the workspace
#
# Now with exact pixels: points are projected by the camera models and recovered both ways,
# so every error left is the method's own. Orthographic fusion is exact only on the base axis
# with the right scale, which is the camera distance over the focal length:
# $18/476.7 = 0.0378$ m/px, not the report's 0.0368, so the scale alone makes positions 2.5 %
# short. Off the axis a point is nearer one camera, which magnifies it by $18/(18 - x)$ in
# camera1 (or $18/(18 + y)$ in camera2): tens of centimetres at the arm's reach. Calibrated
# triangulation of exact pixels is exact to rounding; with 0.1 px of Gaussian noise on each
# pixel (about what the sub-pixel centre fits achieve) it is within millimetres.
#
# Over reachable points the fusion is off by about 0.7 m (median) and up to 2.3 m, in line
# with the report's own 1.03 m mean error of the end effector. The scale is a small part of it:
# with the right axis scale the median is no better, because the report's short scale happens
# to offset part of the magnification of points nearer a camera. Perspective is the error.

# %%
rng = np.random.default_rng(3)
camera1, camera2 = cameras[first], cameras[second]
origin_1, origin_2 = camera1.project(np.zeros(3)), camera2.project(np.zeros(3))
right_scale = float(camera1.to_camera(np.zeros(3))[2] / camera1.K[0, 0])


def fusion_error(points_3d, scale):
    fused = orthographic_fusion(
        camera1.project(points_3d), camera2.project(points_3d), origin_1, origin_2, scale
    )
    return np.linalg.norm(fused - points_3d, axis=-1)


def triangulation_error(points_3d, noise_px):
    errors = np.empty(len(points_3d))
    pixels1, pixels2 = camera1.project(points_3d), camera2.project(points_3d)
    for i, point in enumerate(points_3d):
        noisy = [pixels1[i] + rng.normal(0, noise_px, 2), pixels2[i] + rng.normal(0, noise_px, 2)]
        errors[i] = np.linalg.norm(triangulate([camera1, camera2], noisy).point - point)
    return errors


q_samples = rng.uniform(arm.lower, arm.upper, size=(3000, arm.nq))
workspace = analytic.fk(q_samples)  # reachable end-effector positions
errors = {
    "fusion, report's scale 0.0368": fusion_error(workspace, REPORT_METRES_PER_PIXEL),
    f"fusion, axis scale {right_scale:.4f}": fusion_error(workspace, right_scale),
    "triangulation, exact pixels": triangulation_error(workspace, 0.0),
    "triangulation, 0.1 px noise": triangulation_error(workspace, 0.1),
}
print(f"right scale on the base axis: {right_scale:.5f} m/px")
print(f"{'over 3000 reachable points':<34}{'median m':>10}{'p95 m':>10}{'max m':>10}")
for label, values in errors.items():
    print(
        f"{label:<34}{np.median(values):>10.2e}{np.percentile(values, 95):>10.2e}"
        f"{values.max():>10.2e}"
    )

# two sections through the workspace: the x–z plane (y = 0) and the x–y plane at z = 6.5
g = np.linspace(-6.5, 6.5, 131)
gz = np.linspace(-0.5, 9.0, 96)
X, Z = np.meshgrid(g, gz)
xz = np.stack([X, np.zeros_like(X), Z], axis=-1).reshape(-1, 3)
Xh, Yh = np.meshgrid(g, g)
xy = np.stack([Xh, Yh, np.full_like(Xh, 6.5)], axis=-1).reshape(-1, 3)
shoulder = np.array([0.0, 0.0, 2.5])
fig, axes = plt.subplots(1, 3, figsize=(17, 4.8))
for ax, grid, shape, (i, j), title in (
    (axes[0], xz, X.shape, (0, 2), "y = 0"),
    (axes[1], xy, Xh.shape, (0, 1), "z = 6.5 m"),
):
    error_map = fusion_error(grid, REPORT_METRES_PER_PIXEL).reshape(shape)
    distance = np.linalg.norm(grid - shoulder, axis=1).reshape(shape)
    image = ax.pcolormesh(
        grid[:, i].reshape(shape), grid[:, j].reshape(shape), error_map, cmap="inferno"
    )
    ax.contour(
        grid[:, i].reshape(shape),
        grid[:, j].reshape(shape),
        distance,
        levels=[np.hypot(3.5, 3.0), 6.5],
        colors="cyan",
        linewidths=0.8,
    )
    fig.colorbar(image, ax=ax, label="fusion error (m)")
    ax.set_aspect("equal")
    ax.set_xlabel("xyz"[i] + " (m)")
    ax.set_ylabel("xyz"[j] + " (m)")
    ax.set_title(f"orthographic fusion's error, {title}\n(cyan: the reach shell)")
ax = axes[2]
radial = np.hypot(workspace[:, 0], workspace[:, 1])
for label, values in errors.items():
    ax.semilogy(radial, np.maximum(values, 1e-16), ".", ms=2, label=label)
ax.set_xlabel("distance from the base axis (m)")
ax.set_ylabel("error (m)")
ax.legend(fontsize=7, markerscale=4)
ax.set_title("over 3000 reachable points")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## Checks

# %%
assert all(o.visible for view in observations.values() for o in view.values())
assert centre_errors.max() < 1.0  # every fitted centre within a pixel of the truth
assert max(triangulation_errors.values()) < 0.05
assert triangulation_errors["orange sphere"] < fusion_errors["orange sphere"]
assert q_error.max() < 0.02 and sphere_error < 0.02
assert errors["triangulation, exact pixels"].max() < 1e-6
assert np.median(errors["triangulation, 0.1 px noise"]) < 0.01
assert np.median(errors["fusion, report's scale 0.0368"]) > 0.1
assert np.median(errors[f"fusion, axis scale {right_scale:.4f}"]) > 0.3  # perspective, not scale
assert np.median(errors["triangulation, 0.1 px noise"]) < 0.02 * np.median(
    errors["fusion, report's scale 0.0368"]
)
print("all checks passed")
