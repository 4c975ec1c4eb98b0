r"""The two orange targets in one image: which orange blob is the sphere and which the box.

Both targets have the same colour, so shape tells them apart (:mod:`~ivr_pin.vision.target_shape`);
where the two overlap into one blob, :mod:`~ivr_pin.vision.merged_targets` splits it.
:func:`classify_targets` scores every way of explaining the orange blobs (a sphere and a box,
one of them alone, the two merged into one blob, pieces cut off by a link) and keeps the best.
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.blob import Blob, blob_edges, blob_pixels
from ivr_pin.vision.circle_fit import Circle, fit_arc
from ivr_pin.vision.merged_targets import MergedSplit, split_merged
from ivr_pin.vision.sphere_observation import MIN_ARC, expected_radius_of
from ivr_pin.vision.target_shape import TargetShape, target_shape

MAX_CANDIDATES = 4
"""Only the largest orange blobs are considered (anything smaller is noise or a sliver)."""
MISSING = -3.0
"""Log-score of a target not seen at all (hidden behind the arm or out of view)."""
EXPECTED_CAP = 4.0
"""Largest (d/σ)² an expected position costs: 2σ; further off, the prediction is ignored."""
_EPS = 0.02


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
    to break ties between shapes but not to overrule a clear one.

    When the predictions leave no doubt (two well-separated blobs, each near its own target's
    prediction and of its shape), :func:`_unambiguous` assigns them without the scoring, with
    the same result.

    Args:
        orange: the orange blobs of one image (:func:`~ivr_pin.vision.segmentation.find_blobs`).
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
    (:math:`\tfrac12 \min((d/r)^2, 4)` ≥ 1.1 per target displaced by the swap, the sphere's
    roundness near 1): the result is the one the full scoring gives, from one circle fit
    instead of every blob's shape features, arc search and split. Otherwise ``None``: the full
    scoring decides.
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
    u, v = blob_pixels(blob)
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
            u, v = given.tolist()  # the usual case, checked in floats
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
