"""The joint spheres in one image: the centre of each sphere's image from its blob's outline.

Pixels are in the OpenCV convention (``u`` to the right, ``v`` down, pixel centres at integer
coordinates). A sphere's centre comes from a circle fitted to the outline of its blob
(:func:`sphere_centre`), which is better than the centroid even for a whole sphere and the only
usable centre for a cut one.
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.vision.blob import Blob, blob_edges
from ivr_pin.vision.circle_fit import Circle, fit_arc
from ivr_pin.vision.silhouette import SphereSilhouette, sphere_image_centre

MIN_ARC = 0.25
"""Least share of its circle a sphere's outline must cover for :func:`sphere_centre` to use it."""
SILHOUETTE_REACH = 0.5
"""Farthest a blob's centroid may be from its predicted silhouette's centre, in radii, for the
silhouette's shape to be used (:func:`sphere_centre`)."""
MIN_QUALITY = 0.15
"""A joint sphere counts as visible when at least this share of its expected area shows."""


@dataclass(frozen=True)
class SphereObservation:
    """What one image shows of one joint sphere.

    Attributes:
        name: yellow, blue, green or red.
        centroid: (2,) ``(u, v)`` estimate of the sphere's centre, px (see :func:`sphere_centre`),
            or ``None`` when it is not visible.
        visible: whether a usable blob was found (see :func:`observe_spheres`).
        quality: visible area ÷ expected area ``π r²`` (can exceed 1 a little); NaN when no
            expected radius was given, 0 when the sphere was expected but not found.
        blob: the blob the centre comes from (kept even when too small to count as visible).
    """

    name: str
    centroid: FloatArray | None
    visible: bool
    quality: float
    blob: Blob | None


def fit_sphere_circle(blob: Blob, expected_radius: float | None = None) -> Circle | None:
    r"""The circle of a sphere's silhouette from the parts of the blob's outline that are its own.

    :func:`~ivr_pin.vision.circle_fit.fit_arc`, the trimmed circle fit, on the blob's edge
    points (:func:`~ivr_pin.vision.blob.blob_edges`); ``expected_radius`` (px), when known,
    holds the fit's radius there.

    Returns:
        The circle, or ``None`` when the outline is too short to fit (fewer than
        :data:`~ivr_pin.vision.circle_fit.MIN_ARC_POINTS` edge points).
    """
    return fit_arc(blob_edges(blob), expected_radius)


def sphere_centre(
    blob: Blob, expected_radius: float | SphereSilhouette | None = None
) -> FloatArray:
    """The best estimate of the image of a sphere's centre from its blob, (2,) ``(u, v)`` px.

    The centre of :func:`fit_sphere_circle`'s circle when that fit is sound (at least
    :data:`~ivr_pin.vision.circle_fit.MIN_ARC_POINTS` edge points kept, covering at least
    :data:`MIN_ARC` of the circle), otherwise the blob's centroid. The fit is used whether or
    not the blob is visibly cut, because it is the better centre even for a whole sphere: image
    moments weigh every pixel, so the thin cuts of the links leaving a sphere (which the
    segmentation counts as the sphere's own) and any limb pixels lost in the dark pull them off
    centre, while the trimmed circle ignores both. For a cut sphere (a link across it, another
    sphere in front, the base under the yellow one) only the fit is usable.

    Given the sphere's predicted :class:`~ivr_pin.vision.silhouette.SphereSilhouette`, the same
    trimmed fit runs on the outline stretched into a circle and lands on the image of the
    sphere's 3-D centre (:func:`~ivr_pin.vision.silhouette.sphere_image_centre`): under
    perspective a sphere's image is an ellipse wider radially than ``f R / z`` and centred
    outwards of that point, so a circle of radius ``f R / z`` fitted to a cut outline (a sphere
    sunk in the floor) would miss the centre's image.

    Args:
        blob: a blob of the sphere's colour.
        expected_radius: the sphere's radius in the image, px, or its predicted silhouette,
            when known (e.g. from a tracker): steadies the fit of short arcs (see
            :func:`fit_sphere_circle`).
    """
    if isinstance(expected_radius, SphereSilhouette):
        silhouette = expected_radius
        expected_radius = silhouette.tangential_semi_axis
        # its shape holds only where it was predicted: a blob far from there (a cold start,
        # a lost track) gets the plain circle fit
        offset = math.dist(blob.centroid.tolist(), silhouette.centre.tolist())
        if offset <= SILHOUETTE_REACH * expected_radius:
            centre = sphere_image_centre(blob_edges(blob), silhouette, _sound_arc_centre)
            return blob.centroid if centre is None else centre
    circle = fit_sphere_circle(blob, expected_radius)
    if circle is None or circle.arc < MIN_ARC:
        return blob.centroid
    return circle.centre


def _sound_arc_centre(points: FloatArray, radius: float) -> FloatArray | None:
    """The trimmed fixed-radius fit's centre, or None unless it is sound (see
    :func:`sphere_centre`)."""
    circle = fit_arc(points, radius)
    return None if circle is None or circle.arc < MIN_ARC else circle.centre


def observe_spheres(
    blobs: Mapping[str, Sequence[Blob]],
    expected_radius_px: Mapping[str, float | SphereSilhouette] | None = None,
    previous: Mapping[str, SphereObservation] | None = None,
) -> dict[str, SphereObservation]:
    """What one image shows of the four joint spheres, from
    :func:`~ivr_pin.vision.segmentation.find_blobs`'s blobs.

    Each sphere is the largest blob of its colour (there is one sphere of each joint colour;
    smaller blobs are pieces of it cut off by a link, or noise). Its centre is
    :func:`sphere_centre`'s. With ``expected_radius_px`` (a sphere's predicted radius in px, or
    its predicted silhouette, an ellipse of semi-axes a, b) a sphere is visible only when its
    blob shows at least :data:`MIN_QUALITY` (15 %) of the expected area ``π r²`` (``π a b``): a
    smaller sliver has too short an outline to place the centre within a fraction of the
    radius. Without it every blob of at least ``min_area`` counts.

    ``previous``: the same camera's observations of the last frame. A sphere whose blob has the
    same edge points and centroid as then, and the same expected radius, gets the same centre
    without fitting it again: the centre depends on nothing else. (The yellow sphere on the
    base never moves and the blue one turns in place: their blobs repeat in most frames.)

    Raises:
        InputError: an expected radius that is not a number > 0 (NaN means unknown, as does a
            missing one).
    """
    observations = {}
    for name in JOINT_SPHERES:
        given = None if expected_radius_px is None else expected_radius_px.get(name)
        expected: float | SphereSilhouette | None
        if isinstance(given, SphereSilhouette):
            expected, area = given, math.pi * given.radial_semi_axis * given.tangential_semi_axis
        else:
            expected = radius = expected_radius_of(expected_radius_px, name)
            area = math.nan if radius is None else math.pi * radius**2
        candidates = blobs.get(name, ())
        if not candidates:
            quality = 0.0 if expected is not None else float("nan")
            observations[name] = SphereObservation(name, None, False, quality, None)
            continue
        blob = max(candidates, key=lambda b: b.area)
        quality = float("nan") if expected is None else blob.area / area
        before = previous.get(name) if previous is not None else None
        if before is not None and _same_sphere_blob(before, blob, quality):
            observations[name] = SphereObservation(
                name, before.centroid, before.visible, quality, blob
            )
            continue
        visible = expected is None or quality >= MIN_QUALITY
        centre = sphere_centre(blob, expected) if visible else None
        observations[name] = SphereObservation(name, centre, visible, quality, blob)
    return observations


def _same_sphere_blob(before: SphereObservation, blob: Blob, quality: float) -> bool:
    """Whether ``blob`` (with ``quality``) would give ``before``'s centre: the same edge points,
    centroid and area, and the same quality (so the same expected radius, or none)."""
    old = before.blob
    if not (before.quality == quality or (math.isnan(before.quality) and math.isnan(quality))):
        return False
    if old is blob:
        return True  # the blob itself kept (see ivr_pin.vision.blob_memory)
    if old is None or old.area != blob.area or old.centroid.tolist() != blob.centroid.tolist():
        return False
    old_edges, edges = blob_edges(old), blob_edges(blob)
    return old_edges.shape == edges.shape and old_edges.tobytes() == edges.tobytes()


def expected_radius_of(
    radii: Mapping[str, float | SphereSilhouette] | None, name: str
) -> float | None:
    """``radii[name]`` as a radius in px, or ``None`` when not given or NaN (unknown); for a
    silhouette its tangential semi-axis (what ``f R / z`` approximates).

    Raises:
        InputError: a radius that is not a number, or ≤ 0, or infinite.
    """
    if radii is None or radii.get(name) is None:
        return None
    given = radii[name]
    if isinstance(given, SphereSilhouette):
        return float(given.tangential_semi_axis)
    try:
        radius = float(given)
    except (TypeError, ValueError):
        radius = -1.0
    if math.isnan(radius):
        return None
    if not (math.isfinite(radius) and radius > 0):
        raise InputError(
            f"expected radius of {name!r} must be a number of px > 0 (NaN: unknown); "
            f"got {radii[name]!r}"
        )
    return radius
