"""The two orange targets overlapping in one blob: the sphere's arc in the outline, the box
outside it.

Pixels are in the OpenCV convention (``u`` to the right, ``v`` down, pixel centres at integer
coordinates). Unlike the trimmed circle fit, which lets an outline leave its circle only
inwards, :func:`find_arc` lets it leave on *both* sides (the box's edges where the two targets
overlap), so it finds the sphere's arc in a merged outline; :func:`split_merged` takes the box
as what lies outside that circle.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.blob import Blob, blob_edges, blob_pixels
from ivr_pin.vision.circle_fit import ARC_BINS, Circle, fit_arc, fit_circle, longest_runs

ARC_BAND_PX = 0.75
"""Half-width of the band around a candidate circle in which edge points count as on it, px."""


def find_arc(
    blob: Blob, radius_range: tuple[float, float] | None = None
) -> tuple[Circle, npt.NDArray[np.bool_]] | None:
    """The circle that the longest unbroken stretch of ``blob``'s outline follows.

    Unlike the trimmed fit, this lets the outline leave the circle on *both* sides (the box's
    edges where the two targets overlap), so it finds the sphere's arc in a merged outline.
    Candidates are the circles through triples of outline pixels a sixth, a fifth and a quarter
    of the outline apart, from 24 starting points (so the search is deterministic); each is
    scored by the longest unbroken angle over which edge points lie within
    :data:`ARC_BAND_PX` of it (ties: most points on it), and the best is refined by least
    squares on its points.

    Args:
        blob: any blob.
        radius_range: ``(low, high)`` radii allowed, px; default from 3 px to half the blob's
            larger side.

    Returns:
        The circle (its ``cut_fraction`` is the share of edge points off it) and a boolean mask
        of the edge points on it; ``None`` when no candidate qualifies.
    """
    contour = blob.contour.astype(np.float64)
    m = len(contour)
    if m < 12:
        return None
    edges = blob_edges(blob)
    low, high = radius_range if radius_range is not None else (3.0, max(blob.bbox[2:]) / 2 + 1)
    starts = np.linspace(0, m, 24, endpoint=False).astype(int)
    triples = np.concatenate(
        [
            np.stack([starts, starts + k, starts + 2 * k], axis=1) % m
            for k in (m // 6, m // 5, m // 4)
        ]
    )
    centres, radii = _circumcircles(
        contour[triples[:, 0]], contour[triples[:, 1]], contour[triples[:, 2]]
    )
    radii += 0.5  # outline pixel centres lie half a pixel inside the edge
    good = np.isfinite(radii) & (radii >= low) & (radii <= high)
    if not good.any():
        return None
    centres, radii = centres[good], radii[good]
    on, runs = _arc_support(edges, centres, radii)
    best = int(np.lexsort((on.sum(axis=1), runs))[-1])
    centre, radius = fit_circle(edges[on[best]])
    if not (np.all(np.isfinite(centre)) and 0.8 * low <= radius <= 1.2 * high):
        centre, radius = centres[best], float(radii[best])
    on_best, run_best = _arc_support(edges, centre[None, :], np.array([radius]))
    mask = on_best[0]
    offset = edges[mask] - centre
    residual = np.sqrt(np.einsum("ij,ij->i", offset, offset)) - radius
    angles = np.arctan2(offset[:, 1], offset[:, 0])
    covered = np.zeros(ARC_BINS, dtype=bool)
    covered[((angles + np.pi) * (ARC_BINS / (2 * np.pi))).astype(int) % ARC_BINS] = True
    centre.flags.writeable = False
    circle = Circle(
        centre=centre,
        radius=float(radius),
        cut_fraction=1.0 - float(np.count_nonzero(mask)) / len(mask),
        rms=float(np.sqrt(np.mean(residual * residual))) if residual.size else math.nan,
        arc=float(np.count_nonzero(covered)) / ARC_BINS,
        longest_arc=float(run_best[0]) / ARC_BINS,
    )
    return circle, mask


def _arc_support(
    edges: FloatArray, centres: FloatArray, radii: FloatArray
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.int_]]:
    """For each circle: which edge points lie on it (C, M), and its longest covered run (C,)."""
    offset = edges[None, :, :] - centres[:, None, :]
    distance = np.sqrt(np.einsum("cmk,cmk->cm", offset, offset))
    on = np.abs(distance - radii[:, None]) <= ARC_BAND_PX
    angles = np.arctan2(offset[..., 1], offset[..., 0])
    bins = ((angles + np.pi) * (ARC_BINS / (2 * np.pi))).astype(int) % ARC_BINS
    covered = np.zeros((len(radii), ARC_BINS), dtype=bool)
    rows = np.broadcast_to(np.arange(len(radii))[:, None], bins.shape)
    covered[rows[on], bins[on]] = True
    return on, longest_runs(covered)


def _circumcircles(a: FloatArray, b: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Centres (N, 2) and radii (N,) of the circles through a[i], b[i], c[i] (NaN: collinear)."""
    ab, ac = b - a, c - a
    d = 2.0 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    ab2, ac2 = (ab * ab).sum(axis=1), (ac * ac).sum(axis=1)
    safe = np.where(np.abs(d) < 1e-9, np.nan, d)
    ux = (ac[:, 1] * ab2 - ab[:, 1] * ac2) / safe
    uy = (ab[:, 0] * ac2 - ac[:, 0] * ab2) / safe
    return a + np.column_stack([ux, uy]), np.sqrt(ux * ux + uy * uy)


@dataclass(frozen=True)
class MergedSplit:
    """The two targets' estimates from one blob that holds both (px).

    Attributes:
        circle: the sphere's circle (:func:`find_arc`, refitted at the expected radius if any).
        box_centre: (2,) centroid of the blob's pixels more than 1 px outside that circle, or
            ``None`` if there are almost none (fewer than 5 % of the blob).
        outside: the share of the blob's pixels outside the circle.
    """

    circle: Circle
    box_centre: FloatArray | None
    outside: float


def split_merged(blob: Blob, expected_radius: float | None = None) -> MergedSplit | None:
    """The sphere's circle and the box's centre in a blob where the two targets overlap.

    The sphere is the circle that the longest stretch of the outline follows
    (:func:`find_arc`, radii within 0.75–1.33 × ``expected_radius`` when given); with
    ``expected_radius`` its centre is refitted at that radius to the points on it. The box is
    what lies outside that circle: the centroid of the blob's pixels more than 1 px beyond it.
    When the box stands in front of part of the sphere, the arc is shorter but still the
    sphere's; where the sphere hides part of the box, the box centre is pulled away from the
    sphere by up to half the hidden part.

    Returns:
        The split, or ``None`` when no circle is found.
    """
    if expected_radius is not None and expected_radius > 0:
        found = find_arc(blob, (0.75 * expected_radius, 1.33 * expected_radius))
    else:
        found = find_arc(blob)
    if found is None:
        return None
    circle, on = found
    if expected_radius is not None and expected_radius > 0:
        refit = fit_arc(blob_edges(blob)[on], expected_radius)
        if refit is not None:
            circle = Circle(
                refit.centre,
                refit.radius,
                circle.cut_fraction,
                circle.rms,
                circle.arc,
                circle.longest_arc,
            )
    u, v = blob_pixels(blob)
    outside = np.hypot(u - circle.centre[0], v - circle.centre[1]) > circle.radius + 1.0
    count = int(np.count_nonzero(outside))
    box_centre = None
    if count >= max(4, 0.05 * len(u)):
        box_centre = np.array([u[outside].mean(), v[outside].mean()])
        box_centre.flags.writeable = False
    return MergedSplit(circle, box_centre, count / len(u))
