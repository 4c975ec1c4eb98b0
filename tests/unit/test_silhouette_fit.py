"""The silhouette fit's maths: exact outline distances, their Jacobians, the cold search.

No rendering here: outlines are built from the model's geometry (the tangent cone of a sphere)
or drawn with OpenCV; the rendered arm is tests/integration/test_silhouette_black.py's.
"""

import math

import cv2
import numpy as np
import pytest
from test_joint_state import world_cameras

from ivr_pin.camera import CameraModel
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel
from ivr_pin.resources import robot_urdf_path
from ivr_pin.vision.arm_shape import ArmShape
from ivr_pin.vision.silhouette_fit import (
    OUTLINE_INSET_PX,
    SilhouetteModel,
    cold_candidates,
)
from ivr_pin.vision.silhouette_kernels import _outline_residuals_py, outline_residuals

BLACK = ArmModel(robot_urdf_path("black"))
CAMERAS = world_cameras()
MODEL = SilhouetteModel(ArmShape(BLACK), CAMERAS)
NAMES = [part.name.rsplit("_", 1)[0] for part in MODEL.shape.parts]


def _cone_pixels(camera: CameraModel, centre: FloatArray, radius: float, count: int) -> FloatArray:
    """Pixels of rays tangent to a sphere: its exact perspective outline (an ellipse)."""
    towards = centre - camera.position
    distance = float(np.linalg.norm(towards))
    axis = towards / distance
    half_angle = math.asin(radius / distance)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    up = np.cross(axis, side)
    angles = np.linspace(0, 2 * math.pi, count, endpoint=False)
    rays = math.cos(half_angle) * axis + math.sin(half_angle) * (
        np.cos(angles)[:, None] * side + np.sin(angles)[:, None] * up
    )
    return camera.project(camera.position + rays)


def test_points_on_a_spheres_tangent_cone_have_zero_residual() -> None:
    rng = np.random.default_rng(16)
    checked = 0
    for _ in range(30):
        q = rng.uniform(BLACK.lower, BLACK.upper)
        placed = MODEL.shape.place(q)
        red = NAMES.index("red")
        for name, camera in CAMERAS.items():
            pixels = _cone_pixels(camera, placed.starts[red], placed.radii[red], 64)
            view = MODEL.view_data(name, pixels)
            phi, _ = MODEL.residuals(q, [view])
            phi -= OUTLINE_INSET_PX
            # where nothing else covers that part of red's outline, it is the outline
            uncovered = phi > -1e-6
            assert uncovered.sum() >= 16
            assert np.abs(phi[uncovered]).max() < 1e-6
            checked += int(uncovered.sum())
    assert checked > 1000


def test_the_residual_is_negative_inside_the_arm_and_grows_outside() -> None:
    q = np.array([0.4, 0.6, -0.3, 0.9])
    placed = MODEL.shape.place(q)
    green = NAMES.index("green")
    for name, camera in CAMERAS.items():
        centre = camera.project(placed.starts[green][None])[0]
        radius_px = (
            camera.K[1, 1] * 0.3 / float(np.linalg.norm(placed.starts[green] - camera.position))
        )
        phi, _ = MODEL.residuals(
            q, [MODEL.view_data(name, np.array([centre, [centre[0], centre[1] + 300.0]]))]
        )
        assert phi[0] == pytest.approx(-radius_px + OUTLINE_INSET_PX, abs=0.2)
        assert phi[1] > 150


def test_jacobians_match_central_differences_near_the_outline() -> None:
    """Exact on the outline (φ = 0); off it, the change of a capsule's closest point along its
    axis moves the pixel scale f/t, which the Jacobian leaves out (the fit's residuals end near
    zero, where that term vanishes): within 1 px of the outline it stays below 1 %."""
    rng = np.random.default_rng(4)
    step = 1e-7
    agreeing = total = 0
    for _ in range(40):
        q = rng.uniform(BLACK.lower, BLACK.upper)
        views = []
        for name, camera in CAMERAS.items():
            axis = camera.project(MODEL.axis_points(q))
            near = axis[rng.integers(len(axis), size=400)] + rng.normal(0, 8, size=(400, 2))
            moving = MODEL.view_data(name, near)  # the points a moving part explains
            phi, _ = MODEL.residuals(q, [moving])
            views.append(MODEL.view_data(name, moving.points[np.abs(phi - OUTLINE_INSET_PX) < 1]))
        _, jacobian = MODEL.residuals(q, views)
        numeric = np.empty_like(jacobian)
        for joint in range(BLACK.nq):
            dq = np.zeros(BLACK.nq)
            dq[joint] = step
            ahead, _ = MODEL.residuals(q + dq, views)
            behind, _ = MODEL.residuals(q - dq, views)
            numeric[:, joint] = (ahead - behind) / (2 * step)
        scale = 1 + np.abs(numeric).max(axis=1)
        close = np.abs(numeric - jacobian).max(axis=1) <= 1e-2 * scale
        agreeing += int(close.sum())
        total += len(close)
    # the few others sit where the nearest part switches between the two differences
    assert total > 2000
    assert agreeing >= 0.98 * total


def test_outline_points_the_still_parts_explain_are_left_out() -> None:
    q = np.array([0.2, 0.9, 0.3, 0.7])
    placed = MODEL.shape.place(q)
    for name, camera in CAMERAS.items():
        blue, green = camera.project(placed.starts[[NAMES.index("blue"), NAMES.index("green")]])
        view = MODEL.view_data(name, [blue, green])
        assert len(view.points) == 1
        assert np.allclose(view.points[0], green)


def _drawn_masks(q: FloatArray) -> dict[str, np.ndarray]:
    """The arm's silhouette in each camera drawn by OpenCV (discs and thick lines)."""
    placed = MODEL.shape.place(q)
    masks = {}
    for name, camera in CAMERAS.items():
        mask = np.zeros((camera.height, camera.width), np.uint8)
        for start, end, radius in zip(placed.starts, placed.ends, placed.radii, strict=True):
            a, b = camera.project(np.array([start, end]))
            depth = float(np.linalg.norm((start + end) / 2 - camera.position))
            width = camera.K[1, 1] * radius / depth
            pa, pb = tuple(int(v) for v in np.round(a)), tuple(int(v) for v in np.round(b))
            if np.array_equal(start, end):
                cv2.circle(mask, pa, round(width), 1, -1)
            else:
                cv2.line(mask, pa, pb, 1, max(1, round(2 * width)))
        masks[name] = mask
    return masks


def test_the_cold_search_finds_the_pose_from_drawn_silhouettes() -> None:
    rng = np.random.default_rng(8)
    moving = MODEL.moving_parts
    for _ in range(6):
        q = rng.uniform(BLACK.lower, BLACK.upper) * 0.9
        candidates = cold_candidates(MODEL, _drawn_masks(q), q1_hint=float(q[0]))
        assert candidates
        truth = MODEL.shape.place(q).ends[moving]
        errors = [np.abs(MODEL.shape.place(c).ends[moving] - truth).max() for c in candidates[:3]]
        # within the grid's spacing: the fit takes it from there
        assert min(errors) < 0.5
        for candidate in candidates:
            assert np.all(candidate >= BLACK.lower) and np.all(candidate <= BLACK.upper)


def test_the_cold_search_without_masks_has_nothing_to_offer() -> None:
    assert cold_candidates(MODEL, {}) == []


def test_the_compiled_kernel_matches_a_brute_force_search_along_each_part() -> None:
    """φ of random rays against random capsules and spheres: the kernel's closed form against
    the nearest of 20 001 points along each axis, and against its own uncompiled source."""
    rng = np.random.default_rng(11)
    origin = np.array([18.0, 0.0, 5.5])
    parts = 5
    starts = rng.uniform(-4, 4, size=(parts, 3))
    ends = starts + rng.uniform(-3, 3, size=(parts, 3))
    ends[0] = starts[0]  # a sphere
    radii = rng.uniform(0.1, 0.5, size=parts)
    start_jacobians = rng.normal(size=(parts, 3, 4))
    end_jacobians = rng.normal(size=(parts, 3, 4))
    targets = rng.uniform(-5, 5, size=(200, 3))
    rays = targets - origin
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    focal = 476.7
    phi, jacobian = outline_residuals(
        starts, ends, radii, start_jacobians, end_jacobians, origin, rays, focal, 0.0
    )
    fractions = np.linspace(0, 1, 20001)
    for i, ray in enumerate(rays):
        best = np.inf
        for k in range(parts):
            points = starts[k] + fractions[:, None] * (ends[k] - starts[k]) - origin
            along = points @ ray
            distance = np.linalg.norm(points - along[:, None] * ray, axis=1)
            j = int(np.argmin(distance))
            best = min(best, (distance[j] - radii[k]) * focal / along[j])
        assert phi[i] == pytest.approx(best, abs=1e-4 * (1 + abs(best)))
    again_phi = np.empty(len(rays))
    again_jacobian = np.empty((len(rays), 4))
    _outline_residuals_py(
        starts, ends, radii, start_jacobians, end_jacobians, origin, rays, focal, 0.0,
        again_phi, again_jacobian,
    )  # fmt: skip
    assert np.allclose(again_phi, phi, rtol=0, atol=1e-12)
    assert np.allclose(again_jacobian, jacobian, rtol=0, atol=1e-9)
