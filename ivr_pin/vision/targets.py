r"""The two orange targets in one image: which orange blob is the sphere and which the box.

Both targets have the same colour, so shape tells them apart, using features that hold at any
orientation of the box and when the arm hides part of either (:class:`TargetShape`). Measured
on synthetic discs and rectangles at every angle, cut by links or not, and on 1200 rendered
views of the original world:

* ``longest_arc``, the longest unbroken stretch of the trimmed circle fit
  (:func:`~ivr_pin.vision.blobs.fit_sphere_circle`) that the outline follows, as a share of the
  circle: 1 for a whole sphere, 0.3–0.7 for a sphere cut by a link (what is left of its
  outline is still one circle), but ≤ 0.25 for a whole box and ≤ 0.4 for a box cut by a link:
  a circle meets straight edges only near the corners. Polygon vertex counts would depend on
  the box's orientation and on a tolerance; this does not;
* ``circle_fill`` (area ÷ minimum enclosing circle): 0.87–0.95 for a whole sphere, ≤ 0.64 for a
  box whatever its orientation (≤ 0.8 for a square);
* ``rectangle_fit``, the share of the outline within 1 px of the sides of its minimum-area
  rectangle: 0.84–1 (nearly always 1) for a box at any orientation, 0.5–0.85 for a disc;
* ``concavity``, the deepest dent of the outline below its convex hull: under 1 px for either
  target seen whole at any orientation (their staircase edges), 1.5–12 px where the two overlap
  into one blob (a disc and a rectangle make a non-convex outline). ``solidity`` (area ÷ convex
  hull area) says much the same but is spoilt by the staircase of a small turned box (0.89);
* ``aspect`` of the ellipse with the blob's second moments, for reference (1 for a disc, ≈ 2
  for the box from the side, but 1 for a box seen end-on, so it decides nothing alone).

:func:`classify_targets` scores every way of explaining the orange blobs (a sphere and a box,
one of them alone, the two merged into one blob, pieces cut off by a link) and keeps the best.
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.blobs import (
    ARC_BINS,
    MIN_ARC,
    Blob,
    Circle,
    IntArray,
    blob_edges,
    expected_radius_of,
    fit_arc,
    fit_circle,
    longest_runs,
)

ARC_BAND_PX = 0.75
"""Half-width of the band around a candidate circle in which edge points count as on it, px."""
MAX_CANDIDATES = 4
"""Only the largest orange blobs are considered (anything smaller is noise or a sliver)."""
MISSING = -3.0
"""Log-score of a target not seen at all (hidden behind the arm or out of view)."""
EXPECTED_CAP = 4.0
"""Largest (d/σ)² an expected position costs: 2σ; further off, the prediction is ignored."""
_EPS = 0.02


@dataclass(frozen=True)
class TargetShape:
    """Shape features of one orange blob (see the module docstring).

    Attributes:
        circle_fill: the blob's :attr:`~ivr_pin.vision.blobs.Blob.circle_fill`.
        concavity: the deepest dent of the outline below its convex hull, px (OpenCV's
            convexity defects): below 1 px for any whole box or disc (their staircase edges),
            several px where a disc and a box overlap or a link notches a blob.
        rectangle_fit: share of the edge points within 1 px of the sides of the blob's
            minimum-area rectangle.
        longest_arc: the trimmed circle fit's :attr:`~ivr_pin.vision.blobs.Circle.longest_arc`
            (0 when no circle fits).
        spill: share of the edge points more than 1 px outside that circle: 0 for a sphere
            whatever cuts it, more when the fit's radius is held at an expected radius and the
            blob is not a sphere alone (1 when no circle fits).
        circle: that fit, or ``None``.
        blob: the blob described.

    ``solidity`` and ``aspect``, which :func:`classify_targets` does not score, are computed
    when first read.
    """

    circle_fill: float
    concavity: float
    rectangle_fit: float
    longest_arc: float
    spill: float
    circle: Circle | None
    blob: Blob = field(repr=False)

    @cached_property
    def _hull(self) -> npt.NDArray[np.float32]:
        edges = blob_edges(self.blob).astype(np.float32)
        return np.asarray(cv2.convexHull(edges), dtype=np.float32)

    @cached_property
    def solidity(self) -> float:
        """Area ÷ area of the convex hull of the edge points (0.9–1 for a whole box or disc:
        a small turned box's staircase edges cost it up to 0.09)."""
        hull_area = float(cv2.contourArea(self._hull))
        return min(self.blob.area / hull_area, 1.0) if hull_area > 0 else 1.0

    @cached_property
    def aspect(self) -> float:
        """≥ 1, the axis ratio of the ellipse with the blob's second moments (of its hull)."""
        return _moment_aspect(self._hull)


@dataclass(frozen=True)
class TargetObservation:
    """What one image shows of the two orange targets.

    Attributes:
        sphere: the blob of the orange sphere (its largest piece if a link cuts it), or ``None``.
        box: the blob of the box, or ``None``. When :attr:`merged`, the same blob as
            :attr:`sphere`.
        merged: the two overlap into one blob in this view.
        sphere_centre: (2,) ``(u, v)`` px, the estimate of the image of the sphere's centre:
            the trimmed circle fit of its outline (and of any pieces cut off it), or for a merged
            blob the circle found in the outline (see :func:`split_merged`); ``None`` if unseen.
        box_centre: (2,) ``(u, v)`` px, the box's: its blob's centroid (with any pieces a link
            cut off it), or, for a merged blob or a box blob that also holds part of the sphere,
            the centroid of the pixels outside the sphere's circle; ``None`` if unseen.
        sphere_radius: of the sphere's circle, px (NaN if unseen).
    """

    sphere: Blob | None
    box: Blob | None
    merged: bool
    sphere_centre: FloatArray | None
    box_centre: FloatArray | None
    sphere_radius: float = math.nan


# -- shape ---------------------------------------------------------------------------------


def target_shape(blob: Blob, expected_radius: float | None = None) -> TargetShape:
    """The :class:`TargetShape` of ``blob``; ``expected_radius`` (px) steadies the circle fit."""
    edges = blob_edges(blob)
    circle = fit_arc(edges, expected_radius)
    spill = 1.0
    if circle is not None:
        distance = np.hypot(*(edges - circle.centre).T)
        spill = float(np.count_nonzero(distance > circle.radius + 1.0)) / len(edges)
    return TargetShape(
        circle_fill=blob.circle_fill,
        concavity=_deepest_dent(blob.contour),
        rectangle_fit=_rectangle_fit(edges),
        longest_arc=circle.longest_arc if circle is not None else 0.0,
        spill=spill,
        circle=circle,
        blob=blob,
    )


def _moment_aspect(polygon: npt.NDArray[np.float32]) -> float:
    r"""Axis ratio ≥ 1 of the ellipse with a polygon's second moments.

    With the central moments :math:`\mu_{20}, \mu_{02}, \mu_{11}` the ellipse's squared axes are
    proportional to the eigenvalues :math:`\lambda_\pm = \tfrac12 (\mu_{20} + \mu_{02}) \pm
    \sqrt{\tfrac14 (\mu_{20} - \mu_{02})^2 + \mu_{11}^2}`; the aspect is
    :math:`\sqrt{\lambda_+ / \lambda_-}`.
    """
    moments = cv2.moments(polygon)
    mean = 0.5 * (moments["mu20"] + moments["mu02"])
    spread = math.hypot(0.5 * (moments["mu20"] - moments["mu02"]), moments["mu11"])
    low, high = mean - spread, mean + spread
    return math.sqrt(high / low) if low > 1e-12 * max(high, 1e-300) else math.inf


def _deepest_dent(contour: IntArray) -> float:
    """Depth of the deepest convexity defect of an outline, px (0 for a convex one)."""
    points = contour.reshape(-1, 1, 2)
    if len(points) < 4:
        return 0.0
    hull = cv2.convexHull(points, clockwise=False, returnPoints=False)
    try:
        defects = cv2.convexityDefects(points, hull)
    except cv2.error:  # a self-touching outline (a 1-px neck): no defects to measure
        return 0.0
    if defects is None or defects.size == 0:
        return 0.0
    return float(np.asarray(defects).reshape(-1, 4)[:, 3].max()) / 256  # 8.8 fixed point


def _rectangle_fit(edges: FloatArray) -> float:
    """Share of the edge points within 1 px of the sides of their minimum-area rectangle."""
    (cx, cy), (width, height), angle = cv2.minAreaRect(edges.astype(np.float32))
    cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    x, y = (edges - (cx, cy)).T
    along = np.abs(x * cos + y * sin)
    across = np.abs(y * cos - x * sin)
    distance = np.minimum(np.abs(width / 2 - along), np.abs(height / 2 - across))
    return float(np.count_nonzero(distance <= 1.0)) / len(edges)


# -- a circle inside an outline ------------------------------------------------------------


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
    sphere by up to half the hidden part (measured over the standard run: sphere centre within
    0.2 px, box centre within 2 px in 90 % of merged views).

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
    u, v = _pixels(blob)
    outside = np.hypot(u - circle.centre[0], v - circle.centre[1]) > circle.radius + 1.0
    count = int(np.count_nonzero(outside))
    box_centre = None
    if count >= max(4, 0.05 * len(u)):
        box_centre = np.array([u[outside].mean(), v[outside].mean()])
        box_centre.flags.writeable = False
    return MergedSplit(circle, box_centre, count / len(u))


def _pixels(blob: Blob) -> tuple[FloatArray, FloatArray]:
    """Coordinates (u, v) of every pixel inside the blob's outline."""
    x, y, w, h = cv2.boundingRect(blob.contour.reshape(-1, 1, 2))
    inside = np.zeros((h, w), dtype=np.uint8)
    cv2.drawContours(inside, [blob.contour.reshape(-1, 1, 2)], 0, 1, cv2.FILLED, offset=(-x, -y))
    v, u = np.nonzero(inside)
    return (u + x).astype(np.float64), (v + y).astype(np.float64)


# -- classification ------------------------------------------------------------------------


def _ramp(x: float, low: float, high: float) -> float:
    """0 below ``low``, 1 above ``high``, linear between; kept within [ε, 1 − ε]."""
    value = min(max((x - low) / (high - low), 0.0), 1.0)
    return _EPS + (1 - 2 * _EPS) * value


@dataclass(frozen=True)
class _Candidate:
    blob: Blob
    shape: TargetShape
    sphere: float  # log-likelihood that this blob is the sphere (or a piece of it)
    box: float  # ... the box (or a piece of it)
    merged: float  # ... both, overlapping
    split: MergedSplit | None


def _candidate(blob: Blob, expected_radius: float | None) -> _Candidate:
    """Score one blob as the sphere, the box, or both (see :func:`classify_targets`)."""
    shape = target_shape(blob, expected_radius)
    roundness = max(_ramp(shape.longest_arc, 0.3, 0.5), _ramp(shape.circle_fill, 0.8, 0.87))
    roundness = max(roundness * (1 - _ramp(shape.spill, 0.02, 0.1)), _EPS)
    boxiness = 0.5 * (1 - roundness) + 0.5 * _ramp(shape.rectangle_fit, 0.8, 0.95)
    concave = _ramp(shape.concavity, 1.0, 1.5)
    split = split_merged(blob, expected_radius) if concave > 0.1 else None
    merged = _EPS**2
    if split is not None:
        merged = (
            concave * _ramp(split.circle.longest_arc, 0.4, 0.6) * _ramp(split.outside, 0.05, 0.15)
        )
    return _Candidate(blob, shape, math.log(roundness), math.log(boxiness), math.log(merged), split)


def classify_targets(
    orange: Sequence[Blob],
    expected: Mapping[str, FloatArray] | None = None,
    expected_radius_px: Mapping[str, float] | None = None,
) -> TargetObservation:
    r"""Which orange blob is the sphere and which the box (or both, overlapping).

    Every explanation of the (up to :data:`MAX_CANDIDATES` largest) orange blobs is scored and
    the best kept: blob *i* the sphere and *j* the box; either alone (the other hidden, log-score
    :data:`MISSING`); or one blob holding both. Each blob's log-scores come from its
    :class:`TargetShape`, with :math:`\text{ramp}(x; a, b)` rising linearly from 0.02 at ``a``
    to 0.98 at ``b``:

    * as the sphere: :math:`\max(\text{ramp}(L; 0.3, 0.5), \text{ramp}(\text{fill}; 0.8,
      0.87)) \cdot (1 - \text{ramp}(\text{spill}; 0.02, 0.1))`, L the longest arc: a long
      circular arc (boxes stay under 0.4, spheres cut by a link over 0.3) or a whole disc, and
      nothing outside its circle;
    * as the box: the mean of "not the sphere" and :math:`\text{ramp}(\text{rectangle fit};
      0.8, 0.95)`;
    * as both: :math:`\text{ramp}(\text{concavity}; 1, 1.5) \cdot \text{ramp}(L_{arc}; 0.4,
      0.6) \cdot \text{ramp}(\text{outside}; 0.05, 0.15)`: a dent deeper than any staircase
      edge, a long arc inside the outline (:func:`split_merged`) and a good part of the blob
      outside that circle.

    Blobs left over cost :math:`1 + 4 a/A` (a: their area, A: all the orange area) unless they
    lie within the chosen sphere's circle or next to the chosen box (pieces of either cut off by
    a link): those cost 0.5, pieces of the sphere join its circle fit and pieces of the box its
    centroid. With ``expected`` positions (e.g. a tracker's prediction) each explanation also
    pays :math:`\tfrac12 \min((d/σ)^2, 4)` for each target, d its distance from the expected
    position and σ the expected sphere radius (8 px without one): at most 2 per target, enough
    to break ties between shapes but not to overrule a clear one (a whole disc and a whole box
    swapped lose 7.8).

    Measured over the standard run (30 s of the original motion, both targets moving, light
    sweeping, both cameras at 30 Hz: 1802 views, 106 of them merged): correct (each centre
    nearer its own target's projection than the other's) in all 1802 by shape alone, and in
    1801 with a tracker-like prediction (true positions plus 2 px noise): the miss is a sphere
    mostly hidden behind the box and a link. With joint 1 moving too: all 1802 both ways.
    Centres there: a separate whole sphere within 0.22 px (median 0.06), a whole box within
    0.65 px (median 0.27) but for that same view, a merged sphere within 0.5 px (median 0.08)
    and its box within 0.7 px median, a few px where the sphere hides much of it.

    When the predictions leave no doubt (two well-separated blobs, each near its own target's
    prediction and of its shape), :func:`_unambiguous` assigns them without the scoring, with
    the same result and about a sixth of the cost.

    Args:
        orange: the orange blobs of one image (:func:`~ivr_pin.vision.blobs.find_blobs`).
        expected: optional predicted pixel positions (2,) of ``"sphere"`` and/or ``"box"``.
        expected_radius_px: optional predicted radius of ``"sphere"`` in the image, px (NaN:
            unknown; other keys are ignored).

    Raises:
        InputError: an expected position that is not a finite (2,) array (NaN ones count as
            unknown), or an expected radius that is not a number > 0.
    """
    positions = _checked_expected(expected)
    radius = expected_radius_of(expected_radius_px, "sphere")
    blobs = sorted(orange, key=lambda b: -b.area)[:MAX_CANDIDATES]
    if not blobs:
        return TargetObservation(None, None, False, None, None)
    quick = _unambiguous(orange, positions, radius)
    if quick is not None:
        return quick
    candidates = [_candidate(blob, radius) for blob in blobs]
    total_area = sum(blob.area for blob in blobs)
    sigma = radius if radius is not None else 8.0

    def position_cost(name: str, point: FloatArray | None) -> float:
        if name not in positions or point is None:
            return 0.0
        d = math.dist(point.tolist(), positions[name].tolist())
        return 0.5 * min((d / sigma) ** 2, EXPECTED_CAP)

    best: tuple[float, TargetObservation] | None = None
    n = len(candidates)
    for i in [*range(n), None]:
        for j in [*range(n), None]:
            if i is not None and i == j:
                continue
            explained = _explanation(
                candidates, i, j, radius, total_area, best[0] if best is not None else None
            )
            if explained is None:
                continue  # it cannot beat the best one
            observation, score = explained
            score -= position_cost("sphere", observation.sphere_centre)
            score -= position_cost("box", observation.box_centre)
            if best is None or score > best[0]:
                best = (score, observation)
    for i, candidate in enumerate(candidates):
        if candidate.split is None:
            continue
        observation, score = _merged_explanation(candidates, i, radius, total_area)
        score -= position_cost("sphere", observation.sphere_centre)
        score -= position_cost("box", observation.box_centre)
        if best is None or score > best[0]:
            best = (score, observation)
    assert best is not None
    return best[1]


SEPARATION = 3.0
"""Least distance between the two targets' predictions, in expected sphere radii, for the quick
assignment of :func:`_unambiguous`: the box's enclosing circle is 1.22 of them, so at 3 the two
blobs cannot touch."""
NEAR_PREDICTION = 0.5
"""Farthest a blob's centroid may be from its target's prediction for the quick assignment, in
expected sphere radii (a whole target's centroid is within a few px of it)."""


def _unambiguous(
    orange: Sequence[Blob], positions: Mapping[str, FloatArray], radius: float | None
) -> TargetObservation | None:
    r"""The targets by their predictions alone, when nothing could be read otherwise.

    When there are exactly two orange blobs, the predictions lie at least :data:`SEPARATION`
    expected radii r apart, each blob's centroid lies within :data:`NEAR_PREDICTION` · r of its
    own target's prediction, the sphere's blob is round (the trimmed fit at r follows an arc of
    at least half the circle, with at most 2 % of the edge points more than 1 px outside it) and
    the box's is not a disc (circle fill < 0.8), every other explanation that
    :func:`classify_targets` weighs loses to this one by the position costs alone
    (:math:`	frac12 \min((d/r)^2, 4)` ≥ 1.1 per target displaced by the swap, the sphere's
    roundness near 1): the result is the one the full scoring gives, at the cost of one circle
    fit instead of every blob's shape features, arc search and split. Otherwise ``None``: the
    full scoring decides. Checked against the full scoring over the standard run (30 s, 1800
    views): 1503 views took this path, every one with the same blobs and centres.
    """
    if len(orange) != 2 or radius is None or "sphere" not in positions or "box" not in positions:
        return None
    at_sphere, at_box = positions["sphere"], positions["box"]
    if math.dist(at_sphere, at_box) < SEPARATION * radius:
        return None
    first, second = orange
    near = NEAR_PREDICTION * radius
    if math.dist(first.centroid, at_sphere) <= near and math.dist(second.centroid, at_box) <= near:
        sphere, box = first, second
    elif (
        math.dist(second.centroid, at_sphere) <= near and math.dist(first.centroid, at_box) <= near
    ):
        sphere, box = second, first
    else:
        return None
    if box.circle_fill >= 0.8:
        return None
    edges = blob_edges(sphere)
    circle = fit_arc(edges, radius)
    if circle is None or circle.longest_arc < 0.5 or circle.arc < MIN_ARC:
        return None
    offset = edges - circle.centre
    outside = np.einsum("ij,ij->i", offset, offset) > (circle.radius + 1.0) ** 2
    if np.count_nonzero(outside) > 0.02 * len(edges):
        return None
    return TargetObservation(
        sphere=sphere,
        box=box,
        merged=False,
        sphere_centre=circle.centre,
        box_centre=_outside_circle(box, circle, box.centroid),
        sphere_radius=circle.radius,
    )


def _explanation(
    candidates: list[_Candidate],
    i: int | None,
    j: int | None,
    radius: float | None,
    total_area: float,
    bound: float | None = None,
) -> tuple[TargetObservation, float] | None:
    """Blob i is the sphere and blob j the box (``None``: not seen); the rest are left over.

    ``None`` without building the observation (its centres: a circle fit to the pieces, the
    box's pixels outside the circle) when the score before the position costs, which only
    lower it, is already no better than ``bound`` (the best so far): it cannot win.
    """
    score = 0.0
    sphere = box = None
    sphere_centre = box_centre = None
    sphere_radius = math.nan
    circle: Circle | None = None
    if i is None:
        score += MISSING
    else:
        sphere = candidates[i]
        score += sphere.sphere
        circle = sphere.shape.circle
    if j is None:
        score += MISSING
    else:
        box = candidates[j]
        score += box.box
        box_centre = box.blob.centroid
    pieces, box_pieces = [], []
    for k, other in enumerate(candidates):
        if k in (i, j):
            continue
        if circle is not None and _within(other.blob, circle.centre, 1.1 * circle.radius):
            pieces.append(other.blob)
            score -= 0.5
        elif box is not None and _within(other.blob, box.blob.centroid, _size(box.blob)):
            box_pieces.append(other.blob)
            score -= 0.5
        else:
            score -= 1.0 + 4.0 * other.blob.area / total_area
    if bound is not None and score <= bound:
        return None
    if box is not None and box_pieces:
        # a link across the box: the pieces' pixels together
        parts = [box.blob, *box_pieces]
        weights = np.array([b.area for b in parts])
        box_centre = weights @ np.array([b.centroid for b in parts]) / weights.sum()
    if sphere is not None:
        sphere_circle = circle
        if pieces:
            edges = np.concatenate([blob_edges(b) for b in [sphere.blob, *pieces]])
            sphere_circle = fit_arc(edges, radius) or circle
        if sphere_circle is not None and sphere_circle.arc >= MIN_ARC:
            sphere_centre, sphere_radius = sphere_circle.centre, sphere_circle.radius
            if box is not None and not box_pieces:
                box_centre = _outside_circle(box.blob, sphere_circle, box.blob.centroid)
        else:
            sphere_centre = sphere.blob.centroid
    observation = TargetObservation(
        sphere=sphere.blob if sphere is not None else None,
        box=box.blob if box is not None else None,
        merged=False,
        sphere_centre=sphere_centre,
        box_centre=box_centre,
        sphere_radius=sphere_radius,
    )
    return observation, score


def _merged_explanation(
    candidates: list[_Candidate], i: int, radius: float | None, total_area: float
) -> tuple[TargetObservation, float]:
    """Blob i holds both targets; the rest are left over."""
    merged = candidates[i]
    assert merged.split is not None
    score = merged.merged
    for k, other in enumerate(candidates):
        if k != i:
            score -= 1.0 + 4.0 * other.blob.area / total_area
    observation = TargetObservation(
        sphere=merged.blob,
        box=merged.blob,
        merged=True,
        sphere_centre=merged.split.circle.centre,
        box_centre=merged.split.box_centre,
        sphere_radius=merged.split.circle.radius,
    )
    return observation, score


def _outside_circle(blob: Blob, circle: Circle, centroid: FloatArray) -> FloatArray:
    """The centroid of the box's blob, or of its pixels outside the sphere's circle when the
    blob also holds a good part of the sphere (the sphere mostly behind the box and a link,
    only a piece of it showing apart): what is left of the sphere would pull the box's centre.
    """
    cu, cv = circle.centre.tolist()
    x, y, w, h = blob.bbox
    gap_u, gap_v = max(x - cu, 0.0, cu - (x + w - 1)), max(y - cv, 0.0, cv - (y + h - 1))
    if math.hypot(gap_u, gap_v) >= circle.radius - 1.0:
        return centroid  # no pixel of the blob's box is inside the circle: none of the blob's
    u, v = _pixels(blob)
    distance = np.hypot(u - cu, v - cv)
    if np.count_nonzero(distance < circle.radius - 1.0) < 0.05 * len(u):
        return centroid
    outside = distance > circle.radius + 1.0
    if np.count_nonzero(outside) < 0.5 * len(u):
        return centroid  # most of it inside: the circle is not to be trusted here
    centre = np.array([u[outside].mean(), v[outside].mean()])
    centre.flags.writeable = False
    return centre


def _within(blob: Blob, centre: FloatArray, distance: float) -> bool:
    return math.dist(blob.centroid.tolist(), centre.tolist()) <= distance


def _size(blob: Blob) -> float:
    return float(max(blob.bbox[2], blob.bbox[3]))


def _checked_expected(expected: Mapping[str, FloatArray] | None) -> dict[str, FloatArray]:
    positions: dict[str, FloatArray] = {}
    if expected is None:
        return positions
    for name in ("sphere", "box"):
        if name not in expected or expected[name] is None:
            continue
        given = expected[name]
        if isinstance(given, np.ndarray) and given.shape == (2,) and given.dtype == np.float64:
            u, v = given.tolist()  # the usual case, checked in floats: cheaper than numpy's
            if math.isnan(u) or math.isnan(v):
                continue  # a prediction behind the camera: unknown
            if math.isfinite(u) and math.isfinite(v):
                positions[name] = given
                continue
        try:
            point = np.asarray(given, dtype=np.float64)
        except (TypeError, ValueError):
            point = np.zeros(0)
        if point.shape == (2,) and np.isnan(point).any():
            continue  # a prediction behind the camera: unknown
        if point.shape != (2,) or not np.all(np.isfinite(point)):
            raise InputError(
                f"expected[{name!r}] must be a finite pixel position (u, v); got {expected[name]!r}"
            )
        positions[name] = point
    return positions
