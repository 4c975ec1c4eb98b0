"""Shape features of an orange blob that tell the target sphere from the box.

Both targets have the same colour, so shape tells them apart, using features that hold at any
orientation of the box and when the arm hides part of either (:class:`TargetShape`):

* ``longest_arc``, the longest unbroken stretch of the trimmed circle fit
  (:func:`~ivr_pin.vision.circle_fit.fit_arc`) that the outline follows, as a share of the
  circle: 1 for a whole sphere and still long for a sphere cut by a link (what is left of its
  outline is still one circle), short for a box whole or cut: a circle meets straight edges
  only near the corners. Polygon vertex counts would depend on the box's orientation and on a
  tolerance; this does not;
* ``circle_fill`` (area ÷ minimum enclosing circle): near 1 for a whole sphere, well below for
  a box whatever its orientation;
* ``rectangle_fit``, the share of the outline within 1 px of the sides of its minimum-area
  rectangle: near 1 for a box at any orientation, lower for a disc;
* ``concavity``, the deepest dent of the outline below its convex hull: under 1 px for either
  target seen whole at any orientation (their staircase edges), more where the two overlap
  into one blob (a disc and a rectangle make a non-convex outline). ``solidity`` (area ÷ convex
  hull area) says much the same but is spoilt by the staircase of a small turned box;
* ``aspect`` of the ellipse with the blob's second moments, for reference (1 for a disc, ≈ 2
  for the box from the side, but 1 for a box seen end-on, so it decides nothing alone).
"""

import math
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.blob import Blob, IntArray, blob_edges
from ivr_pin.vision.circle_fit import Circle, fit_arc


@dataclass(frozen=True)
class TargetShape:
    """Shape features of one orange blob (see the module docstring).

    Attributes:
        circle_fill: the blob's :attr:`~ivr_pin.vision.blob.Blob.circle_fill`.
        concavity: the deepest dent of the outline below its convex hull, px (OpenCV's
            convexity defects): below 1 px for any whole box or disc (their staircase edges),
            several px where a disc and a box overlap or a link notches a blob.
        rectangle_fit: share of the edge points within 1 px of the sides of the blob's
            minimum-area rectangle.
        longest_arc: the trimmed circle fit's
            :attr:`~ivr_pin.vision.circle_fit.Circle.longest_arc` (0 when no circle fits).
        spill: share of the edge points more than 1 px outside that circle: 0 for a sphere
            whatever cuts it, more when the fit's radius is held at an expected radius and the
            blob is not a sphere alone (1 when no circle fits).
        circle: that fit, or ``None``.
        blob: the blob described.

    ``solidity`` and ``aspect``, which :func:`~ivr_pin.vision.targets.classify_targets` does
    not score, are computed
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
        """Area ÷ area of the convex hull of the edge points (near 1 for a whole box or disc,
        less for a small turned box's staircase edges)."""
        hull_area = float(cv2.contourArea(self._hull))
        return min(self.blob.area / hull_area, 1.0) if hull_area > 0 else 1.0

    @cached_property
    def aspect(self) -> float:
        """≥ 1, the axis ratio of the ellipse with the blob's second moments (of its hull)."""
        return _moment_aspect(self._hull)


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
