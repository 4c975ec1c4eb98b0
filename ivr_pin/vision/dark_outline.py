r"""The outline of the dark arm in one camera image, to sub-pixel precision.

The black-joint robot has no colour to find its joints by: what the cameras show of it is one
dark silhouette (spheres and links alike) in front of a lighter world. This module finds that
silhouette's outline; :mod:`~ivr_pin.vision.silhouette_fit` fits the arm's model to it.

**Dark.** A pixel is dark where its grey level (OpenCV's RGB to grey), smoothed over 3 × 3, is
below a threshold set from the frame itself: half the level of the frame's darkest common
background (its 5th percentile over a sparse sample), within [:data:`MIN_THRESHOLD`,
:data:`MAX_THRESHOLD`]. The arm's black material renders near 0 under every light, the
darkest background of the original world (its dark wall) at 30 or more, so the threshold
follows the light sweep and the light faults.

**Edge points.** Between a dark pixel and a light 4-neighbour the edge is read from the grey
levels across it: with the arm at 0 and the light side's level b (the brighter of the next two
pixels outwards), each of the two pixels astride the crack covers a share
:math:`1 - v/b` of itself with arm, and the edge lies that far out from the dark pixel's inner
side (:func:`_subpixel_offsets`): unbiased for an antialiased straight edge, where the crack
midpoint (:func:`~ivr_pin.vision.blob.mask_edge_points`) is within ±0.5 px.

**What is kept.** The dark regions the caller names by a few of their pixels (the arm
predicted where it should be: any region none of them falls in is something else), and of
their edge points those beside a coloured pixel (an orange target in front of the arm or behind
it, whose outline is not the arm's) or on the image's border (the arm leaving the view) are
dropped.

Pixels are in OpenCV's convention (centres at integer ``(u, v)``).
"""

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.segmentation import checked_image

Image = npt.NDArray[np.uint8]

MIN_THRESHOLD = 4.0
"""The lowest darkness threshold, grey levels: the arm's own antialiasing and noise floor."""
MAX_THRESHOLD = 60.0
"""The highest darkness threshold, grey levels: beyond it, grey shadows would count as arm."""
COLOURED_CHROMA = 40
"""A pixel whose channels spread over more than this (max − min, grey levels) is coloured: an
edge point beside one is not the arm's outline against the background."""
BLANK_SHARE = 0.5
"""A frame more than this share dark (a capped lens, a dead sensor) shows no silhouette."""


@dataclass(frozen=True, eq=False)
class DarkOutline:
    """The kept outline of the dark arm in one image.

    Attributes:
        points: (N, 2) sub-pixel edge points ``(u, v)``, px, full-image coordinates.
        normals: (N, 2) each point's outward direction (a unit axis: the crack's), px.
        threshold: the darkness threshold used, grey levels.
        dark_pixels: how many dark pixels the kept regions hold.
        blank: the frame was mostly dark (:data:`BLANK_SHARE`): no outline was looked for.
    """

    points: FloatArray
    normals: FloatArray
    threshold: float
    dark_pixels: int
    blank: bool = False


def grey_levels(image: Image) -> Image:
    """Each pixel's grey level, 0–255 (OpenCV's RGB to grey)."""
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.uint8)


def dark_threshold(image: Image) -> float:
    """The darkness threshold for one frame, grey levels (see the module)."""
    sample = grey_levels(np.ascontiguousarray(image[::16, ::16]))
    background = float(np.percentile(sample, 5))
    return float(np.clip(0.5 * background, MIN_THRESHOLD, MAX_THRESHOLD))


def dark_mask(grey: Image, threshold: float) -> npt.NDArray[np.uint8]:
    """1 where a pixel is dark, 0 elsewhere: ``grey`` (grey levels) smoothed over 3 × 3 and
    below ``threshold``."""
    smoothed = cv2.GaussianBlur(grey, (3, 3), 0)
    mask: npt.NDArray[np.uint8] = (smoothed < threshold).view(np.uint8)
    return mask


def find_dark_outline(
    image: Image,
    seeds: npt.ArrayLike,
    region: tuple[int, int, int, int] | None = None,
    threshold: float | None = None,
) -> DarkOutline:
    """The outline of the dark regions that hold any of the ``seeds``, in one RGB image.

    Args:
        image: H × W × 3 uint8, RGB.
        seeds: (S, 2) pixels ``(u, v)`` the arm should cover (its predicted axis); a region
            holding none of them is not the arm. Seeds outside the image or the region are
            ignored.
        region: ``(x, y, w, h)`` the part of the image to look in; None for all of it.
        threshold: the darkness threshold, grey levels; None sets it from the image
            (:func:`dark_threshold`).

    Returns:
        The outline; empty (no points) where no seed falls in a dark region.

    Raises:
        InputError: an image that is not H × W × 3 uint8, or seeds that are not (S, 2).
    """
    image = checked_image(image)
    seeds = np.asarray(seeds, dtype=np.float64).reshape(-1, 2)
    height, width = image.shape[:2]
    level = dark_threshold(image) if threshold is None else float(threshold)
    x, y, w, h = (0, 0, width, height) if region is None else _clipped(region, width, height)
    empty = DarkOutline(np.empty((0, 2)), np.empty((0, 2)), level, 0)
    if w < 4 or h < 4:
        return empty
    crop = image[y : y + h, x : x + w]
    grey = grey_levels(crop)
    dark = dark_mask(grey, level)
    if region is None and float(dark.mean()) > BLANK_SHARE:
        return DarkOutline(empty.points, empty.normals, level, 0, blank=True)
    _, labels = cv2.connectedComponents(dark, connectivity=8)
    inside = np.isfinite(seeds).all(axis=1)
    u = np.round(seeds[inside, 0]).astype(int) - x
    v = np.round(seeds[inside, 1]).astype(int) - y
    within = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    kept = np.unique(labels[v[within], u[within]])
    kept = kept[kept > 0]
    if kept.size == 0:
        return empty
    arm = (labels == kept[0]) if kept.size == 1 else np.isin(labels, kept)
    dark_pixels = cv2.countNonZero(arm.view(np.uint8))
    if dark_pixels > BLANK_SHARE * arm.size:
        return DarkOutline(empty.points, empty.normals, level, 0, blank=True)
    # the edge's position from the unsmoothed levels: smoothing moves light into the dark side
    points, normals = _edge_points(arm, grey, crop)
    points += (x, y)
    # the image's own border is no edge of the arm
    keep = (
        (points[:, 0] > 0.5) & (points[:, 0] < width - 1.5)
        & (points[:, 1] > 0.5) & (points[:, 1] < height - 1.5)
    )  # fmt: skip
    return DarkOutline(points[keep], normals[keep], level, int(dark_pixels))


def _edge_points(
    arm: npt.NDArray[np.bool_], grey: Image, rgb: Image
) -> tuple[FloatArray, FloatArray]:
    """Sub-pixel edge points and outward normals of the ``arm`` mask, crop coordinates: one
    per crack between an arm pixel and a 4-neighbour outside it, unless a pixel along the
    crack's normal (the arm's, the neighbour or the next one out) is coloured."""
    dark = arm.view(np.uint8)
    light = 1 - dark
    found = []
    steps = ((0, 1), (0, -1), (1, 0), (-1, 0))  # (row, col) outwards
    for row_step, col_step in steps:
        edge = np.zeros_like(dark)
        rows_to, rows_from = _overlap(row_step)
        cols_to, cols_from = _overlap(col_step)
        cv2.bitwise_and(
            dark[rows_to, cols_to], light[rows_from, cols_from], dst=edge[rows_to, cols_to]
        )
        cracks = cv2.findNonZero(edge)
        found.append(np.empty((0, 2), np.int32) if cracks is None else cracks.reshape(-1, 2))
    counts = [len(f) for f in found]
    if not sum(counts):
        return np.empty((0, 2)), np.empty((0, 2))
    cols, rows = np.concatenate(found).T
    step = np.repeat(np.array(steps), counts, axis=0)
    dr, dc = step[:, 0], step[:, 1]
    rows_max, cols_max = grey.shape[0] - 1, grey.shape[1] - 1
    # the next three pixels outwards, clipped to the crop (the arm's own edge pixels first)
    ring = [
        (np.clip(rows + k * dr, 0, rows_max), np.clip(cols + k * dc, 0, cols_max)) for k in range(4)
    ]
    near = np.stack([rgb[r, c] for r, c in ring[:3]]).astype(np.int16)  # (3, N, 3)
    red, green, blue = near[..., 0], near[..., 1], near[..., 2]
    chroma = np.maximum(np.maximum(red, green), blue) - np.minimum(np.minimum(red, green), blue)
    ok = ~(chroma > COLOURED_CHROMA).any(axis=0)
    levels = np.stack([grey[r, c] for r, c in ring]).astype(np.float64)[:, ok]  # (4, M)
    offset = _subpixel_offsets(levels)
    normal = step[ok][:, ::-1].astype(np.float64)  # (u, v)
    edges = np.column_stack([cols[ok], rows[ok]]).astype(np.float64) + offset[:, None] * normal
    return edges, normal


def _overlap(step: int) -> tuple[slice, slice]:
    """The slices of a pixel and of its neighbour ``step`` (−1, 0, 1) along one axis."""
    if step > 0:
        return slice(None, -1), slice(1, None)
    if step < 0:
        return slice(1, None), slice(None, -1)
    return slice(None), slice(None)


def _subpixel_offsets(levels: FloatArray) -> FloatArray:
    """How far out from the dark pixel's centre the edge lies, px, from the coverage of the
    two pixels astride the crack (see the module): 0.5 (the crack) where it cannot be read.

    ``levels`` (4, N): the grey levels of the dark pixel and of the next three outwards."""
    light = np.maximum(levels[2], levels[3])
    scale = 1.0 / np.maximum(light, 1.0)
    inner = np.minimum(np.maximum(1.0 - levels[0] * scale, 0.0), 1.0)
    outer = np.minimum(np.maximum(1.0 - levels[1] * scale, 0.0), 1.0)
    offset = inner + outer - 0.5
    # no light side to read against (another dark part two pixels out): the crack
    readable = light > 2.0 * levels[0] + 8.0
    return np.where(readable, offset, 0.5)


def _clipped(region: tuple[int, int, int, int], width: int, height: int) -> tuple[int, ...]:
    x, y, w, h = (int(c) for c in region)
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, width), min(y + h, height)
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)
