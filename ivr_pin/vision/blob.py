"""One coloured blob of a camera image, and the sub-pixel points of its outline's edge.

Pixels are in the OpenCV convention: pixel centres at integer coordinates, ``u`` to the right
(column), ``v`` down (row); every coordinate here is a full-image coordinate.
"""

from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.circle_fit import fit_circle

IntArray = npt.NDArray[np.int32]


@dataclass(frozen=True, eq=False)
class Blob:
    """One connected region of one colour in an image. Coordinates are full-image pixels.

    Attributes:
        colour: one of :data:`~ivr_pin.vision.segmentation.BLOB_COLOURS`.
        centroid: (2,) ``(u, v)``, px: the mean of the region's pixel centres (image moments
            ``m10/m00``, ``m01/m00``).
        area: the number of pixels, px².
        bbox: ``(x, y, w, h)`` of the region, px (``x``, ``y`` its top-left pixel).
        circle_fill: ``area / (π r²)`` with ``r`` the radius of the minimum enclosing circle of
            the outline's edge points (:func:`edge_points`): near 1 for a whole digital disc
            (a little less the smaller it is), lower for a rectangle or a square at any
            orientation, and for anything cut or ragged.
        radius: px, of the least-squares circle through all the outline's edge points
            (Kåsa's algebraic fit, :func:`~ivr_pin.vision.circle_fit.fit_circle`): unbiased
            for a whole disc (the edge points lie on the pixel cracks, half a pixel outside the
            outline's pixel centres). For a cut blob it is pulled inwards; the circle of a cut
            sphere is :func:`~ivr_pin.vision.sphere_observation.fit_sphere_circle`'s.
        contour: (N, 2) ``(u, v)`` the outline's pixels, in order (OpenCV's external contour,
            every pixel: ``CHAIN_APPROX_NONE``).
        edges: the contour's :func:`edge_points` (read-only), kept from segmentation so that
            every later circle fit reuses them; ``None`` when built without them (see
            :func:`blob_edges`).

    ``circle_fill`` and ``radius`` are computed when first read (most blobs, the joint
    spheres', never need them: their centres come from
    :func:`~ivr_pin.vision.sphere_observation.fit_sphere_circle`).
    """

    colour: str
    centroid: FloatArray
    area: float
    bbox: tuple[int, int, int, int]
    contour: IntArray
    edges: FloatArray | None = field(default=None, repr=False)

    @cached_property
    def circle_fill(self) -> float:
        """``area / (π r²)``, r the minimum enclosing circle's radius of the edge points."""
        (_, _), enclosing = cv2.minEnclosingCircle(blob_edges(self).astype(np.float32))
        return float(self.area / (np.pi * max(enclosing, 0.5) ** 2))

    @cached_property
    def radius(self) -> float:
        """Of Kåsa's circle through all the edge points, px
        (:func:`~ivr_pin.vision.circle_fit.fit_circle`)."""
        return fit_circle(blob_edges(self))[1]


def read_only_blob(
    colour: str,
    centroid: FloatArray,
    area: float,
    bbox: tuple[int, int, int, int],
    contour: IntArray,
    edges: FloatArray | None = None,
) -> Blob:
    """A read-only :class:`Blob`; ``edges`` (the contour's :func:`edge_points`) made if not
    given."""
    if edges is None:
        edges = edge_points(contour)
    contour.flags.writeable = False
    edges.flags.writeable = False
    centre = np.asarray(centroid, dtype=np.float64)
    centre.flags.writeable = False
    return Blob(
        colour=colour, centroid=centre, area=float(area), bbox=bbox, contour=contour, edges=edges
    )


def blob_edges(blob: Blob) -> FloatArray:
    """The :func:`edge_points` of a blob's outline (M, 2), px: its kept ones when it has them."""
    return blob.edges if blob.edges is not None else edge_points(blob.contour)


def edge_points(contour: IntArray) -> FloatArray:
    """Sub-pixel points of a blob's silhouette edge, px: the midpoints of its pixel cracks.

    A rendered (or any thresholded) silhouette takes a pixel when its centre is inside, so the
    true edge runs somewhere between an outline pixel and its outside 4-neighbour; their midpoint,
    half a pixel out from the outline pixel, is an unbiased estimate of where (within ±0.5 px).
    One point per outline pixel and outside 4-neighbour. Holes are not part of the outline.

    Args:
        contour: (N, 2) ``(u, v)`` the outline's pixels (a :attr:`Blob.contour`).

    Returns:
        (M, 2) points ``(u, v)``; M ≥ N for a contour of distinct pixels, 4 for a single pixel.
    """
    points = np.asarray(contour, dtype=np.int32).reshape(-1, 1, 2)
    x, y, w, h = cv2.boundingRect(points)
    inside = np.zeros((h + 2, w + 2), dtype=np.uint8)
    cv2.drawContours(inside, [points], 0, 1, thickness=cv2.FILLED, offset=(1 - x, 1 - y))
    return mask_edge_points(inside, x, y)


def mask_edge_points(inside: npt.NDArray[np.uint8], x: int, y: int) -> FloatArray:
    """:func:`edge_points` of a filled region: ``inside`` holds the region's pixels (non-zero)
    and zeros elsewhere, with a border of zeros all round; its pixel (1, 1) is at (x, y) px."""
    # a crack lies between horizontal (vertical) neighbours of which one is inside: at u + ½
    # (v + ½) of the left (upper) one; the filled outline has no holes, so these are its edge.
    # findNonZero lists the (u, v) of the cracks row by row, like np.nonzero, in one call.
    across = _nonzero_points((inside[:, :-1] != inside[:, 1:]).view(np.uint8))
    along = _nonzero_points((inside[:-1, :] != inside[1:, :]).view(np.uint8))
    offsets = np.repeat(
        np.array([[x - 0.5, y - 1.0], [x - 1.0, y - 0.5]]), [len(across), len(along)], axis=0
    )
    edges: FloatArray = np.concatenate((across, along)).reshape(-1, 2) + offsets
    return edges


def _nonzero_points(mask: npt.NDArray[np.uint8]) -> IntArray:
    """(N, 1, 2) ``(u, v)`` of a mask's non-zero pixels, row by row (OpenCV's findNonZero)."""
    points = cv2.findNonZero(mask)
    return np.empty((0, 1, 2), np.int32) if points is None else np.asarray(points, np.int32)


def blob_pixels(blob: Blob) -> tuple[FloatArray, FloatArray]:
    """Coordinates (u, v) of every pixel inside the blob's outline, px: (N,) each."""
    x, y, w, h = cv2.boundingRect(blob.contour.reshape(-1, 1, 2))
    inside = np.zeros((h, w), dtype=np.uint8)
    cv2.drawContours(inside, [blob.contour.reshape(-1, 1, 2)], 0, 1, cv2.FILLED, offset=(-x, -y))
    v, u = np.nonzero(inside)
    return (u + x).astype(np.float64), (v + y).astype(np.float64)
