r"""What each camera can show of each sphere: predicted occlusion by the scene's other bodies.

Given where the bodies are believed to be (the arm's joint spheres and links at the predicted
joint angles, the orange sphere and box at their filters' predictions), a camera's view of a
sphere is worked out by casting rays: from the camera centre :math:`o` through sample pixels
spread over the sphere's image (its disc of radius :math:`f\rho/z` about the image of its
centre, grown by a margin), each ray :math:`o + s\,d` (:math:`\lVert d \rVert = 1`, s in m
along it) is intersected with every body, and the sample belongs to whatever the ray meets first.

* A sphere (centre C, radius ρ): :math:`b = d\cdot(C - o)`,
  :math:`\Delta = b^2 - (\lVert C - o \rVert^2 - \rho^2)`; met at
  :math:`s = b - \sqrt{\Delta}` where :math:`\Delta \ge 0`.
* An axis-aligned box (centre B, half sizes h): the slab test,
  :math:`s_{in} = \max_k \min(s^-_k, s^+_k)`, :math:`s_{out} = \min_k \max(s^-_k, s^+_k)` with
  :math:`s^\pm_k = (B_k \pm h_k - o_k)/d_k`; met at :math:`s_{in}` where
  :math:`s_{in} \le s_{out}` and :math:`s_{out} > 0`.
* A link, a cylinder of radius ρ about the segment AB: met where the ray passes within ρ of
  the segment, at the ray's point nearest the segment (the closest points of two lines, the
  segment's parameter clipped to [0, 1]): a cylinder as thin as these links (0.1–0.35 m, seen
  from 18 m) differs from that depth by less than its radius.

A sample inside the sphere's own disc whose ray meets another body first (nearer along the
ray) is *hidden*; the share of the disc's samples that are not is the sphere's
``visible_fraction``. A sample anywhere in the grown disc whose ray meets another body's image
nearer than the sphere (the sphere behind it) means the two images touch: that body is listed
in ``touched_by``. Everything nearer than the sphere along some ray counts, so a joint sphere
behind the box, the orange sphere, another joint sphere or a link is caught, and one in front
of them is not (its blob is whole: its outline runs against another colour).

Units: positions m in the base frame, pixels px in OpenCV's convention (see
:mod:`ivr_pin.camera`). Nothing here reads images: it is a prediction, made before the blobs
are looked at.
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

MARGIN_PX = 1.5
"""How far beyond a sphere's image (px) another body's image still counts as touching it: a
frame's motion and the prediction's error, and the pixel the segmentation's edge may take."""


def _unit_disc(rings: int) -> FloatArray:
    """Sample points spread evenly over the unit disc: its centre and ``rings`` rings, the
    ring of radius k/rings holding 6k points (so each covers about the same area)."""
    points = [np.zeros((1, 2))]
    for ring in range(1, rings + 1):
        angles = 2 * math.pi * (np.arange(6 * ring) + 0.5 * (ring % 2)) / (6 * ring)
        points.append(ring / rings * np.column_stack([np.cos(angles), np.sin(angles)]))
    return np.vstack(points)


_DISC = _unit_disc(4)
"""61 samples over the unit disc (radius ≤ 1)."""
_RING = np.column_stack(
    [np.cos(2 * math.pi * np.arange(24) / 24), np.sin(2 * math.pi * np.arange(24) / 24)]
)
"""24 samples on the unit circle, scaled to the grown disc's edge."""


@dataclass(frozen=True, eq=False)
class SphereBody:
    """A sphere in the scene: a joint sphere or the orange target.

    Attributes:
        name: what it is called in the answers (``green``, ``sphere``, ...).
        centre: (3,) m, base frame.
        radius: m, > 0.
    """

    name: str
    centre: FloatArray
    radius: float


@dataclass(frozen=True, eq=False)
class BoxBody:
    """An axis-aligned box in the scene (the orange box only translates).

    Attributes:
        name: what it is called in the answers (``box``).
        centre: (3,) m, base frame.
        half_sizes: (3,) m along x, y, z, each > 0.
    """

    name: str
    centre: FloatArray
    half_sizes: FloatArray


@dataclass(frozen=True, eq=False)
class LinkBody:
    """A link: a cylinder of ``radius`` (m) about the segment ``start``–``end`` ((3,) m each).

    ``attached``: the spheres at its ends, which it does not occlude: a link leaves each of them
    from its centre, and their blobs' cuts by their own links are the trimmed circle fit's job
    (:mod:`~ivr_pin.vision.sphere_observation`).
    """

    name: str
    start: FloatArray
    end: FloatArray
    radius: float
    attached: tuple[str, ...] = ()


Body = SphereBody | BoxBody | LinkBody
"""Anything that can stand between a camera and a sphere."""


@dataclass(frozen=True)
class SphereVisibility:
    """What one camera is predicted to show of one sphere.

    Attributes:
        camera: the camera's name.
        sphere: the sphere's name.
        visible_fraction: the share of the sphere's image that nothing nearer covers, 0–1 (0
            also when the sphere is behind the camera or the camera inside it).
        touched_by: the bodies nearer than the sphere whose images overlap its image grown by
            the margin, in the order the scene lists them.
        depth: the distance along the camera's axis to the sphere's centre, m.
    """

    camera: str
    sphere: str
    visible_fraction: float
    touched_by: tuple[str, ...]
    depth: float

    @property
    def whole(self) -> bool:
        """Nothing nearer touches the sphere's image: its blob is all its own."""
        return not self.touched_by


def predict_visibility(
    camera: CameraModel,
    spheres: Sequence[SphereBody],
    scene: Sequence[Body] = (),
    *,
    margin_px: float = MARGIN_PX,
) -> dict[str, SphereVisibility]:
    """How much of each of ``spheres`` the ``camera`` shows, and what nearer body touches it.

    Every sphere of ``spheres`` is tested against every *other* body of ``spheres`` and
    ``scene`` but the links attached to it (see the module for the ray casting). Rays are cast
    only against the bodies whose bounding spheres' images come within the margin of the
    sphere's image and are not wholly behind it: in most frames none, and the answer is the
    whole sphere without a ray cast.

    Args:
        camera: the camera.
        spheres: the spheres to predict for (they also occlude one another).
        scene: the other bodies that may stand in front (the targets, the links).
        margin_px: how far beyond a sphere's image another body's image counts as touching it.

    Returns:
        The prediction for each sphere, by name.

    Raises:
        InputError: a name repeated, a centre or end that is not a finite (3,) array, a radius
            or half size that is not finite and > 0, or a margin that is not finite and ≥ 0.
    """
    bodies = _checked(spheres, scene, margin_px)
    return _predict(camera, spheres, bodies, margin_px)


def predict_views(
    cameras: Mapping[str, CameraModel],
    spheres: Sequence[SphereBody],
    scene: Sequence[Body] = (),
    *,
    margin_px: float = MARGIN_PX,
) -> dict[str, dict[str, SphereVisibility]]:
    """:func:`predict_visibility` for every camera, by camera name (the bodies checked once).

    Raises:
        InputError: as :func:`predict_visibility`.
    """
    bodies = _checked(spheres, scene, margin_px)
    return {name: _predict(camera, spheres, bodies, margin_px) for name, camera in cameras.items()}


def _checked(spheres: Sequence[SphereBody], scene: Sequence[Body], margin_px: float) -> list[Body]:
    """Every body, checked (see :func:`predict_visibility` for what is refused)."""
    if not (isinstance(margin_px, int | float) and math.isfinite(margin_px) and margin_px >= 0):
        raise InputError(f"margin_px must be a finite number ≥ 0; got {margin_px!r}")
    bodies: list[Body] = [*spheres, *scene]
    for body in bodies:
        _check_body(body)
    names = [body.name for body in bodies]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise InputError(f"body names must be unique; repeated: {repeated}")
    return bodies


def _predict(
    camera: CameraModel, spheres: Sequence[SphereBody], bodies: list[Body], margin_px: float
) -> dict[str, SphereVisibility]:
    """:func:`predict_visibility` on checked bodies (``spheres`` first)."""
    origin = camera.position
    focal = float(camera.K[1, 1])
    # every body's bounding sphere, projected at once: image centre, image radius (a bound),
    # nearest and farthest depth
    bounds = np.array([_bounding_sphere(body) for body in bodies])
    centres, radii = bounds[:, :3], bounds[:, 3]
    camera_frame = centres @ camera.R.T + camera.t
    depth = camera_frame[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        pixels = (camera_frame @ camera.K.T)[:, :2] / depth[:, None]
        image_radii = np.where(depth > radii, focal * radii / (depth - radii), np.inf)
    gaps = np.linalg.norm(pixels[:, None, :] - pixels[None, :, :], axis=2)
    near = depth - radii
    answers = {}
    inverse_k = np.empty(0)
    for index, sphere in enumerate(spheres):
        centre = np.asarray(sphere.centre, dtype=np.float64)
        sphere_depth = float(depth[index])
        distance = float(np.linalg.norm(centre - origin))
        if sphere_depth <= sphere.radius:
            # behind the camera, or the camera inside it or too near: no usable image
            answers[sphere.name] = SphereVisibility(camera.name, sphere.name, 0.0, (), sphere_depth)
            continue
        reach = image_radii[index] + margin_px
        candidates = [
            other
            for other, body in enumerate(bodies)
            if other != index
            and not (isinstance(body, LinkBody) and sphere.name in body.attached)
            and near[other] < sphere_depth
            and (
                not math.isfinite(image_radii[other])
                or gaps[index, other] < reach + image_radii[other]
            )
        ]
        if not candidates:
            answers[sphere.name] = SphereVisibility(camera.name, sphere.name, 1.0, (), sphere_depth)
            continue
        if not inverse_k.size:
            inverse_k = np.asarray(np.linalg.inv(camera.K), dtype=np.float64)
        radius_px = focal * sphere.radius / sphere_depth
        samples = np.vstack(
            [pixels[index] + radius_px * _DISC, pixels[index] + (radius_px + margin_px) * _RING]
        )
        inside = np.zeros(len(samples), dtype=bool)
        inside[: len(_DISC)] = True
        homogeneous = np.column_stack([samples, np.ones(len(samples))])
        directions = (homogeneous @ inverse_k.T) @ camera.R  # Rᵀ K⁻¹ [u, v, 1], row by row
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        own = _sphere_hits(origin, directions, centre, sphere.radius)
        # where the ray misses the sphere (its grown edge), anything in front of its centre
        reference = np.where(np.isfinite(own), own, distance)
        covered = np.zeros(len(samples), dtype=bool)
        touched = []
        for other in candidates:
            nearer = _hits(origin, directions, bodies[other]) < reference
            if nearer.any():
                touched.append(bodies[other].name)
                covered |= nearer
        seen = inside & np.isfinite(own) & ~covered
        fraction = float(seen.sum()) / len(_DISC)
        answers[sphere.name] = SphereVisibility(
            camera.name, sphere.name, fraction, tuple(touched), sphere_depth
        )
    return answers


def _bounding_sphere(body: Body) -> tuple[float, float, float, float]:
    """A sphere that holds ``body``: centre (m) and radius (m)."""
    if isinstance(body, SphereBody):
        x, y, z = np.asarray(body.centre, dtype=np.float64).tolist()
        return x, y, z, float(body.radius)
    if isinstance(body, BoxBody):
        x, y, z = np.asarray(body.centre, dtype=np.float64).tolist()
        return x, y, z, float(np.linalg.norm(body.half_sizes))
    start = np.asarray(body.start, dtype=np.float64)
    end = np.asarray(body.end, dtype=np.float64)
    x, y, z = ((start + end) / 2).tolist()
    return x, y, z, float(np.linalg.norm(end - start)) / 2 + body.radius


def _check_body(body: object) -> None:
    if isinstance(body, SphereBody):
        _check_point(body.centre, f"{body.name}.centre")
        _check_positive(body.radius, f"{body.name}.radius")
    elif isinstance(body, BoxBody):
        _check_point(body.centre, f"{body.name}.centre")
        sizes = np.asarray(body.half_sizes, dtype=np.float64)
        if sizes.shape != (3,) or not (np.isfinite(sizes).all() and (sizes > 0).all()):
            raise InputError(
                f"{body.name}.half_sizes must be three finite numbers > 0, m; "
                f"got {body.half_sizes!r}"
            )
    elif isinstance(body, LinkBody):
        _check_point(body.start, f"{body.name}.start")
        _check_point(body.end, f"{body.name}.end")
        _check_positive(body.radius, f"{body.name}.radius")
    else:
        raise InputError(f"a body must be a SphereBody, BoxBody or LinkBody; got {body!r}")


def _check_point(point: npt.ArrayLike, label: str) -> None:
    array = np.asarray(point, dtype=np.float64)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise InputError(f"{label} must be a finite (3,) position, m; got {point!r}")


def _check_positive(value: object, label: str) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise InputError(f"{label} must be a finite number > 0, m; got {value!r}")


def _hits(origin: FloatArray, directions: FloatArray, body: Body) -> FloatArray:
    """Where each ray first meets ``body``, m along it (inf where it misses)."""
    if isinstance(body, SphereBody):
        return _sphere_hits(origin, directions, np.asarray(body.centre, np.float64), body.radius)
    if isinstance(body, BoxBody):
        return _box_hits(origin, directions, body)
    return _link_hits(origin, directions, body)


def _sphere_hits(
    origin: FloatArray, directions: FloatArray, centre: FloatArray, radius: float
) -> FloatArray:
    offset = centre - origin
    along = directions @ offset
    discriminant = along**2 - (float(offset @ offset) - radius**2)
    with np.errstate(invalid="ignore"):
        entry = along - np.sqrt(discriminant)
    hits: FloatArray = np.where((discriminant >= 0) & (along > 0), np.maximum(entry, 0.0), np.inf)
    return hits


def _box_hits(origin: FloatArray, directions: FloatArray, box: BoxBody) -> FloatArray:
    centre = np.asarray(box.centre, dtype=np.float64)
    half = np.asarray(box.half_sizes, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / directions
        low = (centre - half - origin) * inverse
        high = (centre + half - origin) * inverse
    # a ray parallel to a pair of faces: inside the slab (−inf, inf) or outside it (nan → miss)
    outside = (directions == 0) & ((origin < centre - half) | (origin > centre + half))
    near = np.where(outside, np.inf, np.nan_to_num(np.minimum(low, high), nan=-np.inf))
    far = np.where(outside, -np.inf, np.nan_to_num(np.maximum(low, high), nan=np.inf))
    entry, exit_ = near.max(axis=1), far.min(axis=1)
    hits: FloatArray = np.where((entry <= exit_) & (exit_ > 0), np.maximum(entry, 0.0), np.inf)
    return hits


def _link_hits(origin: FloatArray, directions: FloatArray, link: LinkBody) -> FloatArray:
    start = np.asarray(link.start, dtype=np.float64)
    axis = np.asarray(link.end, dtype=np.float64) - start
    length2 = float(axis @ axis)
    offset = start - origin
    if length2 == 0.0:
        return _sphere_hits(origin, directions, start, link.radius)
    # closest points of the ray o + s d and the segment A + u (B − A), u clipped to [0, 1]
    d_axis = directions @ axis
    d_offset = directions @ offset
    axis_offset = float(axis @ offset)
    denominator = length2 - d_axis**2
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (d_axis * d_offset - axis_offset) / denominator
    u = np.where(denominator > 1e-12 * length2, u, 0.0)
    u = np.clip(u, 0.0, 1.0)
    points = start + u[:, None] * axis  # the segment's point nearest each ray
    along = np.einsum("ij,ij->i", points - origin, directions)
    miss = points - origin - along[:, None] * directions
    close = np.einsum("ij,ij->i", miss, miss) <= link.radius**2
    hits: FloatArray = np.where(close & (along > 0), along, np.inf)
    return hits


def hidden_pairs(
    visibility: Mapping[str, Mapping[str, SphereVisibility]],
) -> tuple[tuple[str, str], ...]:
    """The (camera, sphere) pairs of a prediction by camera and sphere that nothing shows at
    all (``visible_fraction`` 0)."""
    return tuple(
        (camera, sphere)
        for camera, seen in visibility.items()
        for sphere, view in seen.items()
        if view.visible_fraction == 0.0
    )
