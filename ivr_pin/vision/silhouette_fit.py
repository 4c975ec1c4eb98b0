r"""The arm's model against its dark outline in every view: residuals, Jacobians, a cold search.

Each outline point x (px) of camera c back-projects to a ray from the camera centre O along the
unit direction d. The ray grazes a sphere (centre C, radius r) where its distance to C is r, and
a capsule (axis A→B, radius ρ) where its distance to the segment is ρ, so a point's residual is
its ray's signed distance to the nearest moving part, turned into pixels at the part's depth,

.. math::  \phi(x; q) = \min_k \frac{f}{t_k}\,\bigl(\lVert P_k - (O + t_k d) \rVert - \rho_k\bigr),

with :math:`P_k = A_k + s_k (B_k - A_k)` and :math:`O + t_k d` the closest points of segment and
ray (:math:`s_k \in [0, 1]`; a sphere is a segment of zero length), f the focal length, px. Its
zero set is the exact perspective outline of the union of the parts (the ellipse of a sphere
off the optical axis as well), so no part needs drawing. With :math:`\hat n` the unit vector
from the ray's closest point to the part's, the Jacobian is

.. math::  \frac{\partial \phi}{\partial q} = \frac{1}{t}\,\bigl(f \hat n - \phi\, d\bigr)^T
    \bigl((1 - s)\,J_A + s\,J_B\bigr)

(the envelope theorem: s and t are optimal for the distance, so their own changes do not count
to first order; the second term is the scale's change, which matters for points away from the
outline).

The parts no joint moves (the base's link and the yellow and blue spheres,
:attr:`~ivr_pin.vision.arm_shape.ArmShape.moving`) tell nothing of q: outline points they
explain (within :data:`STATIC_MARGIN_PX` of their outline or inside it) are left out.

:func:`cold_search` finds the pose with no idea of it: link by link over directions, then the
best few polished by the fit (see there).
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.arm_shape import ArmShape, PlacedShape
from ivr_pin.vision.link_angles import pose_from_links
from ivr_pin.vision.silhouette_kernels import outline_residuals

STATIC_MARGIN_PX = 1.5
"""px: outline points this close to the still parts' outline (or inside it) are theirs."""
OUTLINE_INSET_PX = 0.15
"""px: how far inside the model's outline the rendered arm's outline lies, measured: over 20
random poses of the black arm, the outline points' residuals at the true pose had a median of
−0.13 to −0.16 px on every moving part alike (links of 2.6 and 5.3 px radius, spheres of
8 px), a spread of 0.35–0.48 px. The residuals add it back, so that the fit is not pulled by
it where the pose is weakly seen."""
AXIS_SAMPLES = 8
"""Points per moving capsule's axis (and one per sphere's centre) that seed the arm's dark
regions and score the cold search."""


@dataclass(frozen=True, eq=False)
class ViewData:
    """One camera's outline points, ready for the fit.

    Attributes:
        camera: the camera's name.
        origin: (3,) its centre, m, base frame.
        rays: (N, 3) unit directions of the points' rays, base frame.
        points: (N, 2) the outline points, px.
        focal: the camera's focal length, px.
    """

    camera: str
    origin: FloatArray
    rays: FloatArray
    points: FloatArray
    focal: float


class SilhouetteModel:
    """The arm's shape seen by calibrated cameras (see the module).

    Args:
        shape: the arm's dark parts.
        cameras: the calibrated cameras, by name.
    """

    def __init__(self, shape: ArmShape, cameras: Mapping[str, CameraModel]) -> None:
        self.shape = shape
        self.cameras = dict(cameras)
        self.nq = shape.arm.nq
        moving = np.array(shape.moving)
        self.moving_parts: npt.NDArray[np.intp] = np.flatnonzero(moving)
        """The indices of the parts a joint moves, in the shape's order."""
        self._static = np.flatnonzero(~moving)
        self._still = shape.place(np.zeros(self.nq))  # the still parts are where they always are
        self._origins = {name: camera.position for name, camera in self.cameras.items()}
        self._inverse = {
            name: camera.R.T @ np.linalg.inv(camera.K) for name, camera in self.cameras.items()
        }

    def view_data(self, camera: str, points: npt.ArrayLike) -> ViewData:
        """The outline points of ``camera`` that a moving part can explain (see the module)."""
        pixels = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        rays = self._rays(camera, pixels)
        origin = self._origins[camera]
        focal = float(self.cameras[camera].K[1, 1])
        if self._static.size and len(pixels):
            still = _distances(self._still, self._static, origin, rays, focal)[0].min(axis=1)
            keep = still > STATIC_MARGIN_PX
            pixels, rays = pixels[keep], rays[keep]
        return ViewData(camera, origin, rays, pixels, focal)

    def residuals(
        self, q: FloatArray, views: list[ViewData], placed: PlacedShape | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """φ (N,) px for every view's points in order, and ∂φ/∂q (N, nq) px/rad."""
        placed = self.shape.place(q) if placed is None else placed
        residuals, jacobians = [], []
        parts = self.moving_parts
        starts, ends, radii = placed.starts[parts], placed.ends[parts], placed.radii[parts]
        start_jacobians = placed.start_jacobians[parts]
        end_jacobians = placed.end_jacobians[parts]
        for view in views:
            if not len(view.points):
                continue
            phi, jacobian = outline_residuals(
                starts, ends, radii, start_jacobians, end_jacobians, view.origin, view.rays,
                view.focal, OUTLINE_INSET_PX,
            )  # fmt: skip
            residuals.append(phi)
            jacobians.append(jacobian)
        if not residuals:
            return np.empty(0), np.empty((0, self.nq))
        return np.concatenate(residuals), np.vstack(jacobians)

    def axis_points(self, q: FloatArray, moving_only: bool = True) -> FloatArray:
        """(M, 3) points on the parts' axes (and their centres), m: where the arm is dark."""
        placed = self.shape.place(q)
        parts = self.moving_parts if moving_only else np.arange(len(self.shape.parts))
        fractions = np.linspace(0.0, 1.0, AXIS_SAMPLES)
        samples = []
        for k in parts:
            start, end = placed.starts[k], placed.ends[k]
            if np.array_equal(start, end):
                samples.append(start[None])
            else:
                samples.append(start + fractions[:, None] * (end - start))
        return np.vstack(samples)

    def _rays(self, camera: str, pixels: FloatArray) -> FloatArray:
        homogeneous = np.column_stack([pixels, np.ones(len(pixels))])
        rays = homogeneous @ self._inverse[camera].T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        return rays


def _distances(
    placed: PlacedShape,
    parts: npt.NDArray[np.intp],
    origin: FloatArray,
    rays: FloatArray,
    focal: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""For every ray (N) and part (K): the signed pixel distance φ, the segment parameter s and
    the ray parameter t (see the module).

    With :math:`w = A - O`, :math:`e = B - A` and :math:`|d| = 1`, the squared distance between
    :math:`A + s e` and :math:`O + t d` at the best t is
    :math:`|w|^2 + 2 s\,e \cdot w + s^2 |e|^2 - t^2`: scalars only, for every pair at once.
    """
    a = placed.starts[parts]  # (K, 3)
    e = placed.ends[parts] - a
    radius = placed.radii[parts]
    w0 = a - origin
    b = rays @ e.T  # (N, K)
    dd = rays @ w0.T
    ee = np.einsum("ij,ij->i", e, w0)
    c = np.einsum("ij,ij->i", e, e)
    ww = np.einsum("ij,ij->i", w0, w0)
    denominator = c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denominator > 1e-12 * np.maximum(c, 1e-12), (b * dd - ee) / denominator, 0.0)
    s = np.clip(s, 0.0, 1.0)
    t = dd + s * b
    squared = ww + 2 * s * ee + s * s * c - t * t
    distance = np.sqrt(np.maximum(squared, 0.0))
    phi = (distance - radius) * (focal / np.maximum(t, 1e-6))
    return phi, s, t


COLD_DIRECTIONS = 1200
"""Directions per link that the cold search tries (a Fibonacci sphere: about 6° apart)."""
COLD_LINKS_KEPT = 12
"""Directions of the first moving link that the cold search keeps, at least
:data:`COLD_SEPARATION` apart."""
COLD_PER_LINK = 3
"""Directions of the second link kept for each of the first's."""
COLD_SEPARATION = math.radians(12.0)
"""rad: the least angle between two kept directions of one link."""
COLD_CAP_PX = 15.0
"""px: a sample point this far or farther from every dark pixel scores this (one stray part of
the model costs no more than a whole link's miss)."""


def cold_candidates(
    model: SilhouetteModel, masks: Mapping[str, npt.NDArray[np.uint8]], q1_hint: float = 0.0
) -> list[FloatArray]:
    r"""Poses of the arm that put its moving links over the dark pixels of every view, best
    first: the starts of a fit with no idea of the pose.

    The two moving links (blue→green, then green→red: the shape's first two moving capsules)
    are searched one after the other over :data:`COLD_DIRECTIONS` directions each (the first
    pointing up, :math:`\cos q_2 \cos q_3 \ge 0`; the second within 90° of the first, as
    joint 4's limits allow), scoring each by how far its axis's points fall from the dark
    pixels of every view (:data:`COLD_CAP_PX` at most per point; the distance transform of each
    mask). The kept pairs become poses by
    :func:`~ivr_pin.vision.link_angles.pose_from_links` (the mirror twin with joint 1 nearer
    ``q1_hint``), clipped into the limits.

    Args:
        model: the arm's shape and the cameras.
        masks: each camera's dark mask over the whole image (1 dark), by camera; cameras may be
            left out.
        q1_hint: rad, which of each pose's mirror twins to give.
    """
    capsules = [k for k in model.moving_parts if not model.shape.parts[k].is_sphere][:2]
    if len(capsules) < 2 or not masks:
        return []
    rest = model.shape.place(np.zeros(model.nq))
    base = rest.starts[capsules[0]]
    lengths = [float(np.linalg.norm(rest.ends[k] - rest.starts[k])) for k in capsules]
    fields = {}
    for name, mask in masks.items():
        camera = model.cameras[name]
        fields[name] = (camera, cv2.distanceTransform(1 - mask, cv2.DIST_L2, 3))
    directions = _fibonacci_sphere(COLD_DIRECTIONS)
    fractions = np.linspace(0.25, 1.0, AXIS_SAMPLES)

    def score(starts: FloatArray, ends: FloatArray) -> FloatArray:
        # (D, 3) segments → (D,) summed capped distance of their axis points in every view
        points = starts[:, None] + fractions[None, :, None] * (ends - starts)[:, None]
        total = np.zeros(len(starts))
        for camera, field in fields.values():
            pixels = camera.project(points.reshape(-1, 3)).reshape(len(starts), -1, 2)
            u = np.round(pixels[..., 0])
            v = np.round(pixels[..., 1])
            seen = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
            value = np.full(u.shape, COLD_CAP_PX / 2)
            value[seen] = np.minimum(field[v[seen].astype(int), u[seen].astype(int)], COLD_CAP_PX)
            total += value.sum(axis=1)
        return total

    up = directions[directions[:, 2] >= 0]
    greens = base + lengths[0] * up
    first = score(np.broadcast_to(base, greens.shape), greens)
    candidates: list[tuple[float, FloatArray]] = []
    for i in _spread(up, first, COLD_LINKS_KEPT):
        v = up[i]
        ahead = directions[directions @ v >= 0]
        green = base + lengths[0] * v
        second = score(np.broadcast_to(green, ahead.shape), green + lengths[1] * ahead)
        for j in _spread(ahead, second, COLD_PER_LINK):
            q = pose_from_links(lengths[0] * v, lengths[1] * ahead[j], q1_hint)
            if q is not None:
                q = np.clip(q, model.shape.arm.lower, model.shape.arm.upper)
                candidates.append((float(first[i] + second[j]), q))
    candidates.sort(key=lambda item: item[0])
    return [q for _, q in candidates]


def _spread(directions: FloatArray, scores: FloatArray, count: int) -> list[int]:
    """The indices of the ``count`` best-scoring directions at least :data:`COLD_SEPARATION`
    apart (greedy, best first)."""
    kept: list[int] = []
    limit = math.cos(COLD_SEPARATION)
    for index in np.argsort(scores, kind="stable").tolist():
        if all(float(directions[index] @ directions[k]) < limit for k in kept):
            kept.append(index)
            if len(kept) == count:
                break
    return kept


def _fibonacci_sphere(count: int) -> FloatArray:
    """(count, 3) unit vectors spread evenly over the sphere."""
    index = np.arange(count) + 0.5
    z = 1 - 2 * index / count
    angle = math.pi * (3 - math.sqrt(5)) * index
    ring = np.sqrt(1 - z * z)
    return np.column_stack([ring * np.cos(angle), ring * np.sin(angle), z])
