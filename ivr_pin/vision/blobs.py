r"""Coloured blobs in camera images: segmentation, outlines, and sub-pixel centres of spheres.

Pixels are in the OpenCV convention: pixel centres at integer coordinates, ``u`` to the right
(column), ``v`` down (row); every coordinate that leaves this module is a full-image coordinate.

Segmentation is in OpenCV's HSV (hue ``H`` in 0..179, i.e. degrees ÷ 2; saturation ``S`` and
value ``V`` in 0..255). The world's objects are pure, fully saturated colours lit by white
light, so their hue stays put whatever the light and only ``V`` follows the ambient sweep. Measured
over the whole 0.1–0.7 sweep (noise-free renders): object pixels have ``S`` ≥ 230 and ``V`` ≥ 25,
while the floor, backdrops, base and links have ``S`` ≤ 18; the hues are red 0, orange 14–21 (the
specular highlight pushes it towards yellow), yellow 30, green 60, blue 120. So a pixel is
*coloured* when

.. math::  S \ge 150 \quad\text{and}\quad V \ge 20,

and takes the colour whose hue is nearest, if within that colour's half-width (red and orange
±8, yellow ±10, green and blue ±20; red and orange split at 7.5, orange and yellow at 22.5). The
margins are for image noise: with Gaussian noise of σ = 3 levels a dark grey pixel (V ≈ 30) reaches
``S`` = 150 only on a 6σ excursion, and the darkest object pixels (V ≈ 25) keep ``S`` ≈ 200. The
``V`` floor keeps noisy black link pixels out (their hue and saturation are random).

Speed: a whole image is first searched on every third row only (HSV conversion, one ``inRange``
and an external-contour trace: a third of the full cost, and any blob that survives the
morphology spans three rows); then each rectangle around what was found is converted and
thresholded in full (copied out of the frame first, and at least 64 px wide: see :func:`_hsv`),
its hue classes looked up once, and morphology and contours run in the small bounding box of
each coloured region. ``find_blobs(..., regions=...)`` searches only the rectangles given, and
with a :class:`BlobMemory` a region that repeats the last frame's keeps its blobs. Most of the
cost is per region, a few dozen OpenCV and numpy calls on small arrays (about 50–70 µs a blob
on this two-core machine when it is quiet), not per pixel.

Each blob keeps its outline's edge points (:attr:`Blob.edges`, read off its mask), which every
later circle fit reuses; the trimmed circle fit (:func:`fit_arc`) works on them as complex
numbers, refits each round from the sums of one small table product, and skips the rounds of
an uncut outline altogether.

Centres of spheres come from a circle fitted to the outline (:func:`sphere_centre`), which is
better than the centroid even for a whole sphere and the only usable centre for a cut one.
"""

import colorsys
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.silhouette import SphereSilhouette, sphere_image_centre

IntArray = npt.NDArray[np.int32]
BoolArray = npt.NDArray[np.bool_]
ComplexArray = npt.NDArray[np.complex128]

BLOB_COLOURS = ("yellow", "blue", "green", "red", "orange")
JOINT_SPHERE_COLOURS = ("yellow", "blue", "green", "red")

HUES = {"yellow": 30, "blue": 120, "green": 60, "red": 0, "orange": 15}
"""Hue of each colour, OpenCV units (degrees ÷ 2)."""
HUE_HALF_WIDTHS = {"yellow": 10, "blue": 20, "green": 20, "red": 8, "orange": 8}
"""How far from its hue a pixel may be and still take a colour, OpenCV hue units."""
MIN_SATURATION = 150
MIN_VALUE = 20

TRIM_PX = 0.6
"""Edge points more than this far inside the fitted circle are taken as cut, px: an uncut
digital edge scatters within ±0.5 px of the true circle, and a link's cut is at least 1 px deep."""
FINAL_ROUNDS = 6
"""Most rounds of :func:`fit_arc` at :data:`TRIM_PX` (it stops once the kept set is stable)."""
ARC_BINS = 36
"""Bins (of 10°) in which :class:`Circle` measures the angle an outline covers."""
MIN_ARC_POINTS = 8
"""Fewest edge points a circle is fitted to."""
MIN_ARC = 0.25
"""Least share of its circle a sphere's outline must cover for :func:`sphere_centre` to use it."""
SILHOUETTE_REACH = 0.5
"""Farthest a blob's centroid may be from its predicted silhouette's centre, in radii, for the
silhouette's shape to be used (:func:`sphere_centre`)."""
MIN_QUALITY = 0.15
"""A joint sphere counts as visible when at least this share of its expected area shows."""

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
_SQUARE = np.ones((3, 3), dtype=np.uint8)
# the opening's dilation by the cross and the reconstruction's by the square, as one dilation by
# their Minkowski sum (5 × 5 without its corners): dilations compose, also at the border
_RECONSTRUCT = cv2.dilate(np.pad(_CROSS, 1), _SQUARE)
_PAD = 2  # px around a region: room for the 3 × 3 morphology
_MARGIN = 4  # px every region keeps from the edge of a searched rectangle (> _PAD)
_ROW_STEP = 3  # the coarse search looks at every third row
_MANY_RECTANGLES = 64  # more than this many are merged by drawing them
_FAST_WIDTH = 64  # px: OpenCV converts rows at least this wide to HSV with vector code
_LOWER = np.array([0, MIN_SATURATION, MIN_VALUE], dtype=np.uint8)
_UPPER = np.array([255, 255, 255], dtype=np.uint8)


def _hue_classes() -> npt.NDArray[np.uint8]:
    """Look-up table: OpenCV hue (0..255; 180.. never occur) -> 1 + index in BLOB_COLOURS, or 0."""
    table = np.zeros(256, dtype=np.uint8)
    hue = np.arange(180)
    distances = np.stack(
        [np.abs((hue - HUES[c] + 90) % 180 - 90) for c in BLOB_COLOURS]
    )  # (colours, 180)
    nearest = distances.argmin(axis=0)
    within = (
        distances[nearest, hue] <= np.array([HUE_HALF_WIDTHS[c] for c in BLOB_COLOURS])[nearest]
    )
    table[:180] = np.where(within, nearest + 1, 0)
    return table


_HUE_CLASS = _hue_classes()
_COLOUR_CLASS = {colour: index + 1 for index, colour in enumerate(BLOB_COLOURS)}


def shows_colour(image: npt.NDArray[np.uint8], pixel: FloatArray, colour: str) -> bool:
    """Whether the pixel nearest ``pixel`` (u, v) of the RGB ``image`` is of ``colour`` (the
    segmentation's hue, saturation and value thresholds, as OpenCV's HSV computes them): a
    quick check that a blob seen there before is still there. False off the image."""
    u, v = round(float(pixel[0])), round(float(pixel[1]))
    height, width = image.shape[:2]
    if not (0 <= u < width and 0 <= v < height):
        return False
    red, green, blue = (int(x) for x in image[v, u])
    hue, saturation, value = colorsys.rgb_to_hsv(red / 255, green / 255, blue / 255)
    return bool(
        _HUE_CLASS[min(round(hue * 180), 179)] == _COLOUR_CLASS[colour]
        and round(saturation * 255) >= MIN_SATURATION
        and round(value * 255) >= MIN_VALUE
    )


@dataclass(frozen=True, eq=False)
class Blob:
    """One connected region of one colour in an image. Coordinates are full-image pixels.

    Attributes:
        colour: one of :data:`BLOB_COLOURS`.
        centroid: (2,) ``(u, v)``, px: the mean of the region's pixel centres (image moments
            ``m10/m00``, ``m01/m00``).
        area: the number of pixels, px².
        bbox: ``(x, y, w, h)`` of the region, px (``x``, ``y`` its top-left pixel).
        circle_fill: ``area / (π r²)`` with ``r`` the radius of the minimum enclosing circle of
            the outline's edge points (:func:`edge_points`): 0.88–0.96 for a digital disc of
            radius 6–20 px (0.85 at 4 px), 0.47–0.64 for a 2:1 rectangle and 0.6–0.8 for a
            square at any orientation, lower for anything cut or ragged.
        radius: px, of the least-squares circle through all the outline's edge points
            (Kåsa's algebraic fit, :func:`fit_circle`): unbiased for a whole disc, within
            0.05 px on average (the edge points lie on the pixel cracks, half a pixel outside
            the outline's pixel centres). For a cut blob it is pulled inwards; the circle of a
            cut sphere is :func:`fit_sphere_circle`'s.
        contour: (N, 2) ``(u, v)`` the outline's pixels, in order (OpenCV's external contour,
            every pixel: ``CHAIN_APPROX_NONE``).
        edges: the contour's :func:`edge_points` (read-only), kept from segmentation so that
            every later circle fit reuses them; ``None`` when built without them (see
            :func:`blob_edges`).

    ``circle_fill`` and ``radius`` are computed when first read (most blobs, the joint
    spheres', never need them: their centres come from :func:`fit_sphere_circle`).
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
        """Of Kåsa's circle through all the edge points, px (:func:`fit_circle`)."""
        return fit_circle(blob_edges(self))[1]


@dataclass(frozen=True)
class Circle:
    """A circle fitted to a blob's outline, px.

    Attributes:
        centre: (2,) ``(u, v)``.
        radius: px.
        cut_fraction: share of the edge points that lie more than :data:`TRIM_PX` inside the
            circle: the outline there is an occluder's (or the image border's), not the sphere's.
        rms: root-mean-square distance of the kept edge points from the circle, px.
        arc: angle covered by the kept edge points, as a fraction of the whole circle (0..1),
            in bins of 10°.
        longest_arc: the longest unbroken stretch of that angle, as a fraction of the circle:
            what tells an arc (a sphere, even cut) from a polygon's corners, which a circle
            meets only briefly.
    """

    centre: FloatArray
    radius: float
    cut_fraction: float
    rms: float
    arc: float
    longest_arc: float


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


# -- segmentation -------------------------------------------------------------------------


def find_blobs(
    image: npt.NDArray[np.uint8],
    colours: Iterable[str] = BLOB_COLOURS,
    *,
    regions: Sequence[tuple[int, int, int, int]] | None = None,
    min_area: float = 4.0,
    memory: "BlobMemory | None" = None,
) -> dict[str, list[Blob]]:
    """The blobs of each colour in an RGB image, largest first.

    Each colour's mask (see the module's thresholds) is cleaned by morphology with a 3 × 3
    cross: an opening removes noise specks and slivers one or two pixels thin, the pixels it
    took from the edge of what it kept (a box's corners) are given back (one step of opening by
    reconstruction), and a closing fills pinholes of pixels whose hue noise moved them to a
    neighbouring colour. A whole shape comes out pixel for pixel as it went in. The mask is
    then split into 8-connected regions; regions smaller than ``min_area`` pixels are dropped.

    Args:
        image: (H, W, 3) uint8 RGB image.
        colours: which of :data:`BLOB_COLOURS` to look for (the others still claim their hues).
        regions: rectangles ``(x, y, w, h)`` in px to search instead of the whole image; they
            are clipped to the image, and overlapping or touching ones are merged, so no blob
            comes out twice. A blob cut by a rectangle's edge comes out cut: give a margin.
        min_area: smallest blob kept, pixels.
        memory: the blobs of the last call given the same memory (a camera's last frame); a
            coloured region whose pixels are the same as then gets the same blobs without
            segmenting it again (see :class:`BlobMemory`).

    Returns:
        For every requested colour (even with none found) its blobs, largest area first.

    Raises:
        InputError: ``image`` is not an (H, W, 3) uint8 array with H, W ≥ 1; an unknown colour;
            a malformed region; ``min_area`` not a finite number ≥ 0.
    """
    rgb = _checked_image(image)
    wanted = _checked_colours(colours)
    try:
        least = float(min_area)
    except (TypeError, ValueError):
        least = math.nan
    if not (math.isfinite(least) and least >= 0):
        raise InputError(f"min_area must be a finite number of pixels ≥ 0; got {min_area!r}")
    height, width = rgb.shape[:2]
    if regions is None:
        rectangles, grow = _coarse_rectangles(rgb), True
    else:
        checked = _checked_regions(regions, width, height)
        rectangles, grow = _merged_rectangles(checked, width, height), False
    classes = [_COLOUR_CLASS[c] for c in wanted]
    found: dict[tuple[str, tuple[int, int, int, int], float], Blob] = {}
    last = memory._start((tuple(classes), least)) if memory is not None else None
    for rectangle in rectangles:
        hues, outlines, (x0, y0) = _coloured_regions(rgb, rectangle, grow)
        for outline in outlines:
            x, y, w, h = cv2.boundingRect(outline)
            if w * h < least:
                continue
            if memory is None or last is None:
                _region_blobs(hues, outline, (x, y, w, h), (x0, y0), classes, least, found)
                continue
            key = _region_key(hues, outline, (x, y, w, h), (x0, y0))
            made = last.get(key)
            if made is None:
                made = _region_blobs(hues, outline, (x, y, w, h), (x0, y0), classes, least, found)
            else:
                for blob in made:
                    found.setdefault(_blob_key(blob), blob)
            memory._keep(key, made)
    blobs: dict[str, list[Blob]] = {colour: [] for colour in wanted}
    for blob in found.values():
        blobs[blob.colour].append(blob)
    for same in blobs.values():
        same.sort(key=lambda blob: -blob.area)
    return blobs


def _coarse_rectangles(rgb: npt.NDArray[np.uint8]) -> list[tuple[int, int, int, int]]:
    """Rectangles (x, y, w, h) around every coloured region, found on every third row.

    A blob that survives :func:`find_blobs`' opening holds a 3 × 3 cross, so it spans three
    rows and one of them is sampled; the rectangles get two rows more each way for the rows
    between samples and :data:`_MARGIN` for the morphology. (A blob reaching further between
    the sampled rows is caught by :func:`_coloured_regions`, which grows its rectangle.) This
    costs a third of converting and thresholding the whole image.
    """
    height, width = rgb.shape[:2]
    # copied first: numpy fetches a frame that is not in the cache faster than the conversion
    # does (see _hsv)
    rows = np.ascontiguousarray(rgb[::_ROW_STEP])
    sampled = cv2.inRange(cv2.cvtColor(rows, cv2.COLOR_RGB2HSV), _LOWER, _UPPER)
    outlines, _ = cv2.findContours(sampled, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    rectangles = []
    reach = _ROW_STEP - 1 + _MARGIN
    for outline in outlines:
        x, y, w, h = cv2.boundingRect(outline)
        top, bottom = _ROW_STEP * y - reach, _ROW_STEP * (y + h - 1) + reach + 1
        # a blob's rows between the samples may reach a little wider than the sampled ones
        left, right = x - _MARGIN - 2, x + w + _MARGIN + 2
        rectangles.append(_clipped(left, top, right, bottom, width, height))
    return _merged_rectangles(rectangles, width, height)


def _coloured_regions(
    rgb: npt.NDArray[np.uint8], rectangle: tuple[int, int, int, int], grow: bool
) -> tuple[npt.NDArray[np.uint8], Sequence[IntArray], tuple[int, int]]:
    """The hue classes of a rectangle (1 + index in :data:`BLOB_COLOURS` of the colour each
    pixel's hue is nearest, 0 for none, whether or not the pixel is coloured), the outlines of
    its coloured regions, and the rectangle's origin.

    With ``grow``, the rectangle widens until every region lies at least :data:`_MARGIN` px
    inside it (or reaches the image border), so no region is cut and the morphology around it
    sees what it would see in the whole image.
    """
    height, width = rgb.shape[:2]
    x0, y0, w0, h0 = rectangle
    while True:
        hsv = _hsv(rgb, (x0, y0, w0, h0))
        coloured = cv2.inRange(hsv, _LOWER, _UPPER)
        found, _ = cv2.findContours(coloured, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        outlines: list[IntArray] = [np.asarray(outline, dtype=np.int32) for outline in found]
        if not grow:
            break
        left, top, right, bottom = x0, y0, x0 + w0, y0 + h0
        for outline in outlines:
            x, y, w, h = cv2.boundingRect(outline)
            left = min(left, x0 + x - _MARGIN)
            top = min(top, y0 + y - _MARGIN)
            right = max(right, x0 + x + w + _MARGIN)
            bottom = max(bottom, y0 + y + h + _MARGIN)
        wider = _clipped(left, top, right, bottom, width, height)
        if wider == (x0, y0, w0, h0):
            break
        x0, y0, w0, h0 = wider
    # once for the rectangle rather than once for each of its regions
    hues = np.asarray(cv2.LUT(cv2.extractChannel(hsv, 0), _HUE_CLASS), np.uint8)
    return hues, outlines, (x0, y0)


def _hsv(rgb: npt.NDArray[np.uint8], rectangle: tuple[int, int, int, int]) -> npt.NDArray[np.uint8]:
    """OpenCV's HSV of the rectangle (x, y, w, h) of an RGB image (a view of a wider result).

    Two things make this cheaper than converting the view as it is, with the same values
    (every pixel converts alone):

    * rows narrower than :data:`_FAST_WIDTH` px take OpenCV's scalar conversion, 3–5 times
      slower per call than its vector one (measured: 12–17 µs for 30–62 px wide rectangles of
      40 rows, 2.6–5 µs at 64 px or more), so a narrow rectangle is converted over a wider one
      and cut out of it;
    * a frame fresh from the camera is not in the cache, and the conversion reads it a row at a
      time, waiting on every row's memory; numpy's copy of the rectangle fetches it in about a
      third of that time, and the conversion then reads the copy from the cache (an 80 × 80 px
      rectangle of a frame not in the cache: 36–40 µs converted as it is, 16–20 µs copied
      first; 140 × 140: 96–101 µs and 37–47 µs).
    """
    x, y, w, h = rectangle
    width = rgb.shape[1]
    if w < _FAST_WIDTH and w < width:
        wide = min(_FAST_WIDTH, width)
        left = min(max(x - (wide - w) // 2, 0), width - wide)
        copy = np.ascontiguousarray(rgb[y : y + h, left : left + wide])
        hsv = np.asarray(cv2.cvtColor(copy, cv2.COLOR_RGB2HSV), np.uint8)
        return hsv[:, x - left : x - left + w]
    copy = np.ascontiguousarray(rgb[y : y + h, x : x + w])
    return np.asarray(cv2.cvtColor(copy, cv2.COLOR_RGB2HSV), np.uint8)


def _clipped(
    left: int, top: int, right: int, bottom: int, width: int, height: int
) -> tuple[int, int, int, int]:
    """(x, y, w, h) of the rectangle [left, right) × [top, bottom) clipped to the image."""
    x1, y1 = max(left, 0), max(top, 0)
    return x1, y1, max(min(right, width) - x1, 0), max(min(bottom, height) - y1, 0)


def _region_window(
    hues: npt.NDArray[np.uint8], box: tuple[int, int, int, int]
) -> tuple[int, int, int, int]:
    """The window (x1, y1, x2, y2) of a rectangle's arrays in which one region is segmented:
    its bounding box ``box`` with :data:`_PAD` px round it for the morphology."""
    x, y, w, h = box
    x1, y1 = max(x - _PAD, 0), max(y - _PAD, 0)
    return x1, y1, min(x + w + _PAD, hues.shape[1]), min(y + h + _PAD, hues.shape[0])


def _region_key(
    hues: npt.NDArray[np.uint8],
    outline: IntArray,
    box: tuple[int, int, int, int],
    origin: tuple[int, int],
) -> tuple[int, int, bytes, bytes, tuple[int, ...]]:
    """Everything :func:`_region_blobs` makes a region's blobs from, in full-image terms: its
    window's top-left pixel, the hue classes in the window, and the outline in the window."""
    x1, y1, x2, y2 = _region_window(hues, box)
    window = hues[y1:y2, x1:x2]
    local = outline - np.array([x1, y1], dtype=np.int32)
    return x1 + origin[0], y1 + origin[1], window.tobytes(), local.tobytes(), window.shape


def _blob_key(blob: Blob) -> tuple[str, tuple[int, int, int, int], float]:
    """What tells blobs apart in :func:`find_blobs` (one reached from two rectangles)."""
    return blob.colour, blob.bbox, blob.area


class BlobMemory:
    """One camera's coloured regions of the last :func:`find_blobs` call, and their blobs.

    A region's blobs are a function of its window's pixels alone (the hue classes there, the
    region's outline, the window's place in the image, the colours and least area asked for):
    where all of these are the same as in the last call, :func:`find_blobs` takes the blobs
    made then (the same objects) instead of segmenting the region again. That is most frames
    for what does not move: the yellow sphere on the base (four frames in five of the standard
    run), the blue one turning in place, a target standing still; over the standard run a
    quarter of all regions. Only the last call's regions are kept.
    """

    def __init__(self) -> None:
        self._settings: tuple[tuple[int, ...], float] | None = None
        self._now: dict[object, tuple[Blob, ...]] = {}

    def _start(
        self, settings: tuple[tuple[int, ...], float]
    ) -> dict[object, tuple[Blob, ...]] | None:
        """Begin a call with these (classes, least area): the last call's regions, if made
        with the same settings."""
        last = self._now if self._settings == settings else None
        self._settings, self._now = settings, {}
        return last

    def _keep(self, key: object, blobs: tuple[Blob, ...]) -> None:
        self._now[key] = blobs


def _region_blobs(
    hues: npt.NDArray[np.uint8],
    outline: IntArray,
    box: tuple[int, int, int, int],
    origin: tuple[int, int],
    classes: list[int],
    min_area: float,
    found: dict[tuple[str, tuple[int, int, int, int], float], Blob],
) -> tuple[Blob, ...]:
    """Blobs of the wanted colours in one connected region of coloured pixels (``outline``),
    from the hue classes ``hues`` of its rectangle (see :func:`_coloured_regions`): added to
    ``found`` and returned (those already in ``found`` as found there)."""
    made: list[Blob] = []
    x1, y1, x2, y2 = _region_window(hues, box)
    region: npt.NDArray[np.uint8] = np.zeros((y2 - y1, x2 - x1), dtype=np.uint8)
    # only this region's pixels: a neighbour's bounding box may overlap this one
    cv2.drawContours(region, [outline], 0, 255, thickness=cv2.FILLED, offset=(-x1, -y1))
    labels = cv2.bitwise_and(hues[y1:y2, x1:x2], region)
    # pixels of each class (the labels are 0..5): a histogram, cheaper than np.bincount
    counts = cv2.calcHist([labels], [0], None, [8], [0, 8]).ravel()
    ox, oy = origin[0] + x1, origin[1] + y1
    for k in classes:
        if counts[k] < min_area:
            continue
        mask = (labels == k).view(np.uint8)
        # opening by one step of reconstruction: what the opening removed next to what it kept
        # (a box's corners) comes back, isolated specks and thin slivers do not
        kept = cv2.dilate(cv2.erode(mask, _CROSS), _RECONSTRUCT) & mask
        mask = np.asarray(cv2.morphologyEx(kept, cv2.MORPH_CLOSE, _CROSS), np.uint8) & region
        colour = BLOB_COLOURS[k - 1]
        # the usual case, one component without holes: its only contour and its moments give
        # what the connected-components pass would (same pixels, so the same sums), for less
        outlines, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE, offset=(ox, oy))
        if len(outlines) == 1:
            moments = cv2.moments(mask, binaryImage=True)
            area = int(moments["m00"])
            if area >= min_area:
                contour = np.asarray(outlines[0], np.int32)
                x, y, w, h = cv2.boundingRect(contour)
                centroid = np.array([moments["m10"], moments["m01"]]) / area + (ox, oy)
                made.append(
                    _add_blob(found, colour, centroid, area, (x, y, w, h), contour, (mask, ox, oy))
                )
            continue
        n, components, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        for i in range(1, n):
            area = int(stats[i, cv2.CC_STAT_AREA])
            if area < min_area:
                continue
            component = mask if n == 2 else (components == i).view(np.uint8)
            contours, _ = cv2.findContours(
                component, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=(ox, oy)
            )
            bbox = (
                int(stats[i, cv2.CC_STAT_LEFT]) + ox,
                int(stats[i, cv2.CC_STAT_TOP]) + oy,
                int(stats[i, cv2.CC_STAT_WIDTH]),
                int(stats[i, cv2.CC_STAT_HEIGHT]),
            )
            contour = np.asarray(max(contours, key=len), np.int32)
            made.append(_add_blob(found, colour, centroids[i] + (ox, oy), area, bbox, contour))
    return tuple(made)


def _add_blob(
    found: dict[tuple[str, tuple[int, int, int, int], float], Blob],
    colour: str,
    centroid: FloatArray,
    area: int,
    bbox: tuple[int, int, int, int],
    outline: IntArray,
    mask: tuple[npt.NDArray[np.uint8], int, int] | None = None,
) -> Blob:
    """Add the blob to ``found`` unless it is there already (reached from a second rectangle);
    return the one in ``found``.

    ``mask``: the blob's pixels (non-zero) and nothing else, as an array with its top-left
    pixel's (u, v): its edge points are then read off it (:func:`_crack_midpoints`) instead of
    drawing the outline again, the same points in the same order (for a region without holes,
    filling its outline gives back its pixels).
    """
    key = (colour, bbox, float(area))
    if key in found:
        return found[key]
    edges = None
    if mask is not None:
        pixels, mx, my = mask
        x, y, w, h = bbox
        if x > mx and y > my and x + w < mx + pixels.shape[1] and y + h < my + pixels.shape[0]:
            edges = _crack_midpoints(pixels, mx + 1, my + 1)  # a border of zeros already
        else:
            inside = np.zeros((h + 2, w + 2), dtype=np.uint8)
            inside[1:-1, 1:-1] = pixels[y - my : y - my + h, x - mx : x - mx + w]
            edges = _crack_midpoints(inside, x, y)
    blob = _blob(colour, centroid, area, bbox, outline.reshape(-1, 2).astype(np.int32), edges)
    found[key] = blob
    return blob


def _blob(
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


# -- outlines and circles -----------------------------------------------------------------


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
    return _crack_midpoints(inside, x, y)


def _crack_midpoints(inside: npt.NDArray[np.uint8], x: int, y: int) -> FloatArray:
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


def fit_circle(points: FloatArray) -> tuple[FloatArray, float]:
    r"""Kåsa's algebraic least-squares circle through ``points`` (M, 2): centre (2,), radius.

    With coordinates :math:`(u_i, v_i)` relative to the points' mean, minimise
    :math:`\sum (u_i^2 + v_i^2 - 2 a u_i - 2 b v_i - c)^2`, linear in a, b, c: the normal
    equations reduce to

    .. math::  \begin{pmatrix} S_{uu} & S_{uv} \\ S_{uv} & S_{vv} \end{pmatrix}
               \begin{pmatrix} a \\ b \end{pmatrix} = \tfrac12
               \begin{pmatrix} S_{uuu} + S_{uvv} \\ S_{vvv} + S_{uuv} \end{pmatrix},
               \qquad r^2 = a^2 + b^2 + (S_{uu} + S_{vv}) / M

    (:math:`S` the sums of the products named). The centre is the mean plus (a, b). On a whole
    circle it equals the geometric fit; on short arcs it is pulled towards smaller circles,
    which the refinement in :func:`fit_arc` removes.
    """
    n = len(points)
    if n < 3:
        return points.sum(axis=0) / max(n, 1), 0.0
    mean = points.sum(axis=0) / n
    local = points - mean
    squares = np.einsum("ij,ij->i", local, local)
    # the small solve in Python floats: numpy scalars cost more than the arithmetic
    (suu, suv), (_, svv) = (local.T @ local).tolist()
    rhs_u, rhs_v = (0.5 * (squares @ local)).tolist()
    determinant = suu * svv - suv * suv
    if not determinant > 1e-12 * suu * svv:
        return mean, 0.0  # collinear points: no circle
    a = (rhs_u * svv - rhs_v * suv) / determinant
    b = (rhs_v * suu - rhs_u * suv) / determinant
    radius = math.sqrt(a * a + b * b + (suu + svv) / n)
    return mean + np.array([a, b]), radius


def _geometric_refinement(
    points: ComplexArray,
    centre: complex,
    radius: float,
    steps: int,
    fixed_radius: bool = False,
    buffer: FloatArray | None = None,
) -> tuple[complex, float, bool]:
    r"""Gauss–Newton on :math:`\sum_i (\lvert p_i - c \rvert - r)^2` (over c alone if fixed).

    Points and centre are complex, :math:`u + i v` px: the offsets, their lengths and their
    directions are then one numpy call each on a 1-D array, which for the hundred-odd edge
    points of a blob costs less than the (M, 2) arithmetic (the calls, not the flops, dominate).

    With :math:`u_i` the unit vector from c to :math:`p_i` and :math:`e_i` the residual, the
    step :math:`(\delta c, \delta r)` solves
    :math:`\begin{pmatrix} \sum u_i u_i^T & \sum u_i \\ \sum u_i^T & M \end{pmatrix}
    \begin{pmatrix} \delta c \\ \delta r \end{pmatrix} =
    \begin{pmatrix} \sum u_i e_i \\ \sum e_i \end{pmatrix}` (the upper-left block alone
    when the radius is fixed). The 3 × 3 (2 × 2) system is solved by Cramer's rule in scalars:
    a LAPACK call costs more than the arithmetic here.

    Returns:
        The centre, the radius, and whether the last step was shorter than 1e-3 px (so that
        another round would move the circle by far less than that: it has converged).
    """
    cu, cv = centre.real, centre.imag
    # columns: the unit vectors, 1, and the residuals; one product gives both the normal
    # matrix (the first three columns) and the right-hand side (the fourth). ``buffer``: room
    # for them, (at least len(points), 4) with the third column 1, reused between calls
    if buffer is None:
        buffer = np.empty((len(points), 4))
        buffer[:, 2] = 1.0
    design = buffer[: len(points)]
    unit = design[:, :2].view(np.complex128)[:, 0]  # the first two columns as u + i v
    for _ in range(steps):
        offset = points - complex(cu, cv)
        distance = np.abs(offset)
        np.maximum(distance, 1e-9, out=distance)
        np.divide(offset, distance, out=unit)
        np.subtract(distance, radius, out=design[:, 3])
        normal = (design.T @ design).tolist()
        right = normal[3]
        step: tuple[float, ...] | None = (
            _solve2(normal, right) if fixed_radius else _solve3(normal, right)
        )
        if step is None:
            break  # all points in one spot: nothing to refine
        cu, cv = cu + step[0], cv + step[1]
        if not fixed_radius:
            radius = float(radius + step[2])
        if sum(s * s for s in step) < 1e-6:
            return complex(cu, cv), radius, True
    return complex(cu, cv), radius, False


def _solve2(matrix: list[list[float]], right: list[float]) -> tuple[float, float] | None:
    """The solution of the upper-left 2 × 2 block of ``matrix`` against ``right[:2]``."""
    (a, b), (c, d) = matrix[0][:2], matrix[1][:2]
    determinant = a * d - b * c
    if determinant == 0 or not math.isfinite(determinant):
        return None
    return (right[0] * d - b * right[1]) / determinant, (a * right[1] - c * right[0]) / determinant


def _solve3(matrix: list[list[float]], right: list[float]) -> tuple[float, float, float] | None:
    """The solution of the upper-left 3 × 3 block of ``matrix`` against ``right[:3]`` by
    Cramer's rule (``None`` when singular)."""
    (a, b, c), (d, e, f), (g, h, i) = matrix[0][:3], matrix[1][:3], matrix[2][:3]
    x, y, z = right[:3]
    minor_a, minor_b, minor_c = e * i - f * h, d * i - f * g, d * h - e * g
    determinant = a * minor_a - b * minor_b + c * minor_c
    if determinant == 0 or not math.isfinite(determinant):
        return None
    return (
        (x * minor_a - b * (y * i - f * z) + c * (y * h - e * z)) / determinant,
        (a * (y * i - f * z) - x * minor_b + c * (d * z - y * g)) / determinant,
        (a * (e * z - y * h) - b * (d * z - y * g) + x * minor_c) / determinant,
    )


def fit_sphere_circle(blob: Blob, expected_radius: float | None = None) -> Circle | None:
    r"""The circle of a sphere's silhouette from the parts of the blob's outline that are its own.

    An occluder in front of a sphere (a link, another sphere, the arm's base) or the image border
    only ever removes pixels, so the outline it leaves lies *inside* the sphere's circle, while
    the uncut outline lies on it. Starting from the least-squares circle through every edge point
    (:func:`edge_points`), each round drops the points more than a trimming distance inside the
    current circle and refits to the rest (:func:`fit_circle`); the trimming distance halves from
    half the radius down to :data:`TRIM_PX` and stays there until the kept points no longer
    change, so the fit moves out onto the uncut arc and stays there. Points outside the circle
    are never dropped: nothing in front of a sphere can add to it. Two Gauss–Newton steps on
    the geometric distances of the kept points finish it (Kåsa's fit is biased on short arcs).
    With ``expected_radius`` those last rounds fit the centre alone at that radius, which holds
    the fit on arcs much shorter than a semicircle: on synthetic discs with a chord, a link or
    another disc cut away (up to 60 %), the free fit's centre is within 0.1–0.35 px (median;
    larger for smaller discs), the fixed-radius fit's within 0.07–0.12 px.

    This works from the geometry alone, not from what colour borders the blob, because one
    occluder, the grey base under the yellow sphere, looks just like the background.

    Returns:
        The circle, or ``None`` when the outline is too short to fit (fewer than
        :data:`MIN_ARC_POINTS` edge points).
    """
    return fit_arc(blob_edges(blob), expected_radius)


def fit_arc(points: FloatArray, expected_radius: float | None = None) -> Circle | None:
    r""":func:`fit_sphere_circle` on given edge points (M, 2), px: the trimmed circle fit.

    Speed: the points are taken as complex numbers :math:`u + i v` (a view, no copy), so that
    distances and directions are one numpy call each on a 1-D array; every round's Kåsa fit
    comes from the sums of one product of a table of monomials (1, u, v, z = u² + v²) with
    itself over the kept points (:func:`_kasa`); the kept set is compared as bytes. A round
    whose fixed-radius refinement has converged is not refined again after the last round
    (that would move the centre by less than 1e-6 px). About 0.6 of the former cost on the
    world's blobs, the same circles within 1e-4 px.
    """
    m = len(points)
    if m < MIN_ARC_POINTS:
        return None
    fixed = expected_radius is not None and math.isfinite(expected_radius) and expected_radius > 0
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(m, 2)
    origin = complex(xy.view(np.complex128).sum() / m)
    local: ComplexArray = xy.view(np.complex128)[:, 0] - origin  # relative to the mean
    # monomials 1, u, v, z (z = u² + v²): their products' sums give Kåsa's fit
    table = np.empty((m, 4))
    table[:, 0] = 1.0
    table[:, 1:3] = local.view(np.float64).reshape(m, 2)
    table[:, 3] = (local * local.conjugate()).real
    fitted = _kasa((table.T @ table).tolist())
    if fitted is None:
        return None
    a, b, radius = fitted
    centre = complex(a, b)
    design = np.empty((m, 4))  # room for every refinement's columns (_geometric_refinement)
    design[:, 2] = 1.0
    keep: BoolArray | None = None  # None: every point
    kept, kept_bytes = m, b""
    settled = False  # whether the last fit was a converged fixed-radius refinement of `keep`
    coarse = []
    trim = radius / 2
    while trim > TRIM_PX:
        coarse.append(trim)
        trim /= 2
    rounds = [*coarse, *[TRIM_PX] * FINAL_ROUNDS]
    distance = np.abs(local - centre)
    if float(distance.min()) >= max(radius - TRIM_PX, 0.0):
        # no point is cut at the finest trim, so none is at any coarser one either: an uncut
        # outline, whose every round would keep every point (the usual case)
        rounds = []
    moved = False  # whether the circle changed since distance was computed
    for round_, trim in enumerate(rounds):
        final = round_ >= len(coarse)
        if moved:
            distance = np.abs(local - centre)
            moved = False
        candidate = distance >= max(radius - trim, 0.0)
        count = int(np.count_nonzero(candidate))
        if count < MIN_ARC_POINTS:
            break
        candidate_bytes = candidate.tobytes()
        if count == kept and (keep is None or candidate_bytes == kept_bytes):
            if final:
                break  # converged: the same points give the same circle
            continue
        keep, kept, kept_bytes = candidate, count, candidate_bytes
        moved = True
        if final and fixed:
            assert expected_radius is not None
            centre, radius, settled = _geometric_refinement(
                local[keep], centre, float(expected_radius), 2, True, design
            )
        else:
            settled = False
            kept_table = table[keep]
            fitted = _kasa((kept_table.T @ kept_table).tolist())
            if fitted is None:
                return None
            a, b, radius = fitted
            centre = complex(a, b)
    if fixed:
        assert expected_radius is not None
        radius = float(expected_radius)
    if not settled:
        centre, radius, _ = _geometric_refinement(
            local if keep is None else local[keep], centre, radius, 2, fixed, design
        )
    if not (math.isfinite(centre.real) and math.isfinite(centre.imag) and math.isfinite(radius)):
        return None
    if not radius > 0:
        return None
    offset = local - centre
    distance = np.abs(offset)
    keep = distance - radius >= -TRIM_PX
    kept = int(np.count_nonzero(keep))
    residual = distance[keep] - radius
    on_circle = offset[keep]
    angles = np.arctan2(on_circle.imag, on_circle.real)
    covered = np.zeros(ARC_BINS, dtype=bool)
    covered[((angles + np.pi) * (ARC_BINS / (2 * np.pi))).astype(int) % ARC_BINS] = True
    centre += origin
    image_centre = np.array([centre.real, centre.imag])
    image_centre.flags.writeable = False
    return Circle(
        centre=image_centre,
        radius=float(radius),
        cut_fraction=float(1.0 - kept / m),
        rms=math.sqrt(float(residual @ residual) / kept) if kept else math.nan,
        arc=float(np.count_nonzero(covered)) / ARC_BINS,
        longest_arc=float(_longest_run(covered.tobytes())) / ARC_BINS,
    )


def _kasa(sums: list[list[float]]) -> tuple[float, float, float] | None:
    r"""Kåsa's circle from the sums of products of the monomials (1, u, v, z) over some points
    (the 4 × 4 ``tableᵀ table`` of :func:`fit_arc`): (a, b, r) px.

    The least-squares fit of :math:`z = A u + B v + C` (:math:`z = u^2 + v^2`, so
    :math:`(a, b) = (A, B)/2`, :math:`r^2 = C + a^2 + b^2`) has the normal equations
    :math:`\begin{pmatrix} c_{uu} & c_{uv} \\ c_{uv} & c_{vv} \end{pmatrix}
    \begin{pmatrix} A \\ B \end{pmatrix} = \begin{pmatrix} c_{zu} \\ c_{zv} \end{pmatrix}` in
    the central sums :math:`c_{xy} = S_{xy} - S_x S_y / n` and :math:`C = (S_z - A S_u - B S_v)/n`:
    :func:`fit_circle`'s fit, from sums that one product gives for any subset of the points.
    ``None`` for fewer than three or collinear points.
    """
    n, su, sv, sz = sums[0]
    _, suu, suv, szu = sums[1]
    svv, szv = sums[2][2], sums[2][3]
    if n < 3:
        return None
    mu, mv = su / n, sv / n
    cuu, cuv, cvv = suu - su * mu, suv - su * mv, svv - sv * mv
    czu, czv = szu - sz * mu, szv - sz * mv
    determinant = cuu * cvv - cuv * cuv
    if not determinant > 1e-12 * cuu * cvv:
        return None
    big_a = (czu * cvv - czv * cuv) / determinant
    big_b = (czv * cuu - czu * cuv) / determinant
    a, b = 0.5 * big_a, 0.5 * big_b
    squared = (sz - big_a * su - big_b * sv) / n + a * a + b * b
    return (a, b, math.sqrt(squared)) if squared > 0 else None


def _longest_run(covered: bytes) -> int:
    """:func:`longest_runs` of one row given as bytes 0/1 (``ndarray.tobytes`` of a boolean
    row): the longest piece between zeros, twice round, by ``bytes.split`` (a single C call,
    cheaper than a Python loop or numpy for 36 bins)."""
    return min(max(map(len, (covered + covered).split(b"\x00"))), len(covered))


def longest_runs(covered: BoolArray) -> npt.NDArray[np.int_]:
    """The longest circular run of True in each row of a (C, B) boolean array, (C,).

    Twice round each row (so a run across the end counts whole), the run ending at column j is
    j minus the index of the last False at or before j.
    """
    length = covered.shape[1]
    doubled = np.concatenate([covered, covered], axis=1)
    index = np.arange(2 * length)
    last_gap = np.maximum.accumulate(np.where(doubled, -1, index), axis=1)
    longest: npt.NDArray[np.int_] = np.minimum((index - last_gap).max(axis=1), length)
    return longest


def sphere_centre(
    blob: Blob, expected_radius: float | SphereSilhouette | None = None
) -> FloatArray:
    """The best estimate of the image of a sphere's centre from its blob, (2,) ``(u, v)`` px.

    The centre of :func:`fit_sphere_circle`'s circle when that fit is sound (at least
    :data:`MIN_ARC_POINTS` edge points kept, covering at least :data:`MIN_ARC` of the circle),
    otherwise the blob's centroid. The fit is used whether or not the blob is visibly cut,
    because it is the better centre even for a whole sphere: image moments weigh every pixel,
    so the thin cuts of the links leaving a sphere (which the segmentation counts as the
    sphere's own) and any limb pixels lost in the dark pull them off centre, while the trimmed
    circle ignores both. Against the cameras' projections of the true centres, over random
    poses and the whole light sweep, 800 × 800: median 0.06 px, worst 0.21 px for unoccluded
    spheres (the centroid: 0.09 and 0.33 px); 0.07 and 0.3 px for spheres with up to half
    hidden (the centroid: 0.8 and 6 px). For a cut sphere (a link across it, another sphere in
    front, the base under the yellow one) only the fit is usable.

    Given the sphere's predicted :class:`~ivr_pin.vision.silhouette.SphereSilhouette`, the same
    trimmed fit runs on the outline stretched into a circle and lands on the image of the
    sphere's 3-D centre (:func:`~ivr_pin.vision.silhouette.sphere_image_centre`): under
    perspective a sphere's image is an ellipse up to 8 % wider radially than ``f R / z`` here,
    centred outwards of that point, so a circle of radius ``f R / z`` fitted to a cut outline
    (a sphere sunk in the floor) misses by up to 0.9 px; the stretched fit, by about 0.1 px.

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
    """What one image shows of the four joint spheres, from :func:`find_blobs`'s blobs.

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
    for name in JOINT_SPHERE_COLOURS:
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
        return True  # the blob itself kept (see BlobMemory)
    if old is None or old.area != blob.area or old.centroid.tolist() != blob.centroid.tolist():
        return False
    old_edges, edges = blob_edges(old), blob_edges(blob)
    return old_edges.shape == edges.shape and old_edges.tobytes() == edges.tobytes()


# -- input checks -------------------------------------------------------------------------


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


def _checked_image(image: object) -> npt.NDArray[np.uint8]:
    if not isinstance(image, np.ndarray):
        raise InputError(
            f"image must be an (H, W, 3) uint8 RGB numpy array; got {type(image).__name__}"
        )
    if image.dtype != np.uint8:
        raise InputError(f"image must be an (H, W, 3) uint8 RGB array; got dtype {image.dtype}")
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise InputError(f"image must be an (H, W, 3) uint8 RGB array; got shape {image.shape}")
    if image.strides[2] != 1 or image.strides[1] != 3 or image.strides[0] < 0:
        image = np.ascontiguousarray(image)  # OpenCV takes row strides only, not flipped views
    rgb: npt.NDArray[np.uint8] = image
    return rgb


def _checked_colours(colours: Iterable[str]) -> list[str]:
    if isinstance(colours, str):
        colours = (colours,)
    wanted = list(dict.fromkeys(colours))
    unknown = [c for c in wanted if c not in BLOB_COLOURS]
    if unknown:
        raise InputError(f"unknown colour(s) {unknown}; the colours are {list(BLOB_COLOURS)}")
    return wanted


def _checked_regions(
    regions: Sequence[tuple[int, int, int, int]], width: int, height: int
) -> list[tuple[int, int, int, int]]:
    """The regions clipped to the image as (x, y, w, h), empty ones dropped."""
    clipped = []
    for region in regions:
        try:
            x, y, w, h = (int(v) for v in region)
        except (TypeError, ValueError):
            raise InputError(f"each region must be (x, y, w, h) in px; got {region!r}") from None
        if w < 0 or h < 0:
            raise InputError(f"a region's width and height must be ≥ 0; got {region!r}")
        x1, y1 = max(x, 0), max(y, 0)
        x2, y2 = min(x + w, width), min(y + h, height)
        if x2 > x1 and y2 > y1:
            clipped.append((x1, y1, x2 - x1, y2 - y1))
    return clipped


def _merged_rectangles(
    rectangles: list[tuple[int, int, int, int]], width: int, height: int
) -> list[tuple[int, int, int, int]]:
    """Rectangles (inside a width × height image) with overlapping or touching ones replaced by
    their bounding box, until none overlap or touch."""
    if len(rectangles) > _MANY_RECTANGLES:
        return _merged_by_drawing(rectangles, width, height)
    boxes = [(x, y, x + w, y + h) for x, y, w, h in rectangles if w > 0 and h > 0]
    changed = True
    while changed:
        changed = False
        merged: list[tuple[int, int, int, int]] = []
        for box in boxes:
            i = 0
            while i < len(merged):
                other = merged[i]
                if (
                    box[0] <= other[2]
                    and other[0] <= box[2]
                    and box[1] <= other[3]
                    and other[1] <= box[3]
                ):
                    merged.pop(i)
                    box = (
                        min(box[0], other[0]),
                        min(box[1], other[1]),
                        max(box[2], other[2]),
                        max(box[3], other[3]),
                    )
                    changed, i = True, 0  # the grown box may now meet one already passed
                else:
                    i += 1
            merged.append(box)
        boxes = merged
    return [(x1, y1, x2 - x1, y2 - y1) for x1, y1, x2, y2 in boxes]


def _merged_by_drawing(
    rectangles: list[tuple[int, int, int, int]], width: int, height: int
) -> list[tuple[int, int, int, int]]:
    """:func:`_merged_rectangles` for many rectangles: fill them in, take the bounding boxes of
    the connected unions, and again until that changes nothing (O(image) a round, not O(n²))."""
    current = sorted(set(rectangles))
    while True:
        canvas = np.zeros((height + 1, width + 1), dtype=np.uint8)  # + 1: touching at the edge
        for x, y, w, h in current:
            if w > 0 and h > 0:
                canvas[y : y + h + 1, x : x + w + 1] = 1  # one more px: touching ones connect
        outlines, _ = cv2.findContours(canvas, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        unions = []
        for outline in outlines:
            x, y, w, h = cv2.boundingRect(outline)
            unions.append((x, y, min(w - 1, width - x), min(h - 1, height - y)))
        unions.sort()
        if unions == current:
            return unions
        current = unions
