r"""Coloured blobs in camera images: the HSV colour classes and the search for their regions.

Pixels are in the OpenCV convention: pixel centres at integer coordinates, ``u`` to the right
(column), ``v`` down (row); every coordinate that leaves this module is a full-image coordinate.

Segmentation is in OpenCV's HSV (hue ``H`` in 0..179, i.e. degrees ÷ 2; saturation ``S`` and
value ``V`` in 0..255). The world's objects are pure, fully saturated colours lit by white
light, so their hue stays put whatever the light and only ``V`` follows the ambient sweep, while
the floor, backdrops, base and links are grey. So a pixel is *coloured* when

.. math::  S \ge 150 \quad\text{and}\quad V \ge 20,

and takes the colour whose hue is nearest, if within that colour's half-width (red and orange
±8, yellow ±10, green and blue ±20; red and orange split at 7.5, orange and yellow at 22.5). The
``V`` floor keeps noisy black link pixels out (their hue and saturation are random).

A whole image is first searched on every third row only (HSV conversion, one ``inRange`` and an
external-contour trace; any blob that survives the morphology spans three rows); then each
rectangle around what was found is converted and thresholded in full (copied out of the frame
first, and at least 64 px wide: see :func:`_hsv`), its hue classes looked up once, and
morphology and contours run in the small bounding box of each coloured region.
``find_blobs(..., regions=...)`` searches only the rectangles given, and with a
:class:`~ivr_pin.vision.blob_memory.BlobMemory` a region that repeats the last frame's keeps its
blobs. Each blob keeps its outline's edge points (:attr:`~ivr_pin.vision.blob.Blob.edges`, read
off its mask), which every later circle fit reuses.
"""

import colorsys
import math
from collections.abc import Iterable, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.blob import Blob, IntArray, mask_edge_points, read_only_blob
from ivr_pin.vision.blob_memory import BlobMemory

BLOB_COLOURS = ("yellow", "blue", "green", "red", "orange")

HUES = {"yellow": 30, "blue": 120, "green": 60, "red": 0, "orange": 15}
"""Hue of each colour, OpenCV units (degrees ÷ 2)."""
HUE_HALF_WIDTHS = {"yellow": 10, "blue": 20, "green": 20, "red": 8, "orange": 8}
"""How far from its hue a pixel may be and still take a colour, OpenCV hue units."""
MIN_SATURATION = 150
MIN_VALUE = 20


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


def find_blobs(
    image: npt.NDArray[np.uint8],
    colours: Iterable[str] = BLOB_COLOURS,
    *,
    regions: Sequence[tuple[int, int, int, int]] | None = None,
    min_area: float = 4.0,
    memory: BlobMemory | None = None,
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
            segmenting it again (see :class:`~ivr_pin.vision.blob_memory.BlobMemory`).

    Returns:
        For every requested colour (even with none found) its blobs, largest area first.

    Raises:
        InputError: ``image`` is not an (H, W, 3) uint8 array with H, W ≥ 1; an unknown colour;
            a malformed region; ``min_area`` not a finite number ≥ 0.
    """
    rgb = checked_image(image)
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
    recalling = memory is not None and memory.start_call((tuple(classes), least))
    for rectangle in rectangles:
        hues, outlines, (x0, y0) = _coloured_regions(rgb, rectangle, grow)
        for outline in outlines:
            x, y, w, h = cv2.boundingRect(outline)
            if w * h < least:
                continue
            if memory is None or not recalling:
                _region_blobs(hues, outline, (x, y, w, h), (x0, y0), classes, least, found)
                continue
            key = _region_key(hues, outline, (x, y, w, h), (x0, y0))
            made = memory.recall(key)
            if made is None:
                made = _region_blobs(hues, outline, (x, y, w, h), (x0, y0), classes, least, found)
            else:
                for blob in made:
                    found.setdefault(_blob_key(blob), blob)
            memory.keep(key, made)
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
    the sampled rows is caught by :func:`_coloured_regions`, which grows its rectangle.)
    """
    height, width = rgb.shape[:2]
    # copied first, as in _hsv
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

    The values are those of converting the view as it is (every pixel converts alone), but:

    * rows narrower than :data:`_FAST_WIDTH` px would take OpenCV's scalar conversion rather
      than its vector one, so a narrow rectangle is converted over a wider one and cut out of
      it;
    * the rectangle is copied out of the frame first (numpy's copy fetches a frame that is not
      in the cache all at once; the conversion would read it a row at a time), and the
      conversion reads the copy.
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
    # pixels of each class (the labels are 0..5): a histogram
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
    pixel's (u, v): its edge points are then read off it (:func:`mask_edge_points`) instead of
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
            edges = mask_edge_points(pixels, mx + 1, my + 1)  # a border of zeros already
        else:
            inside = np.zeros((h + 2, w + 2), dtype=np.uint8)
            inside[1:-1, 1:-1] = pixels[y - my : y - my + h, x - mx : x - mx + w]
            edges = mask_edge_points(inside, x, y)
    blob = read_only_blob(
        colour, centroid, area, bbox, outline.reshape(-1, 2).astype(np.int32), edges
    )
    found[key] = blob
    return blob


def checked_image(image: object) -> npt.NDArray[np.uint8]:
    """``image`` as an (H, W, 3) uint8 RGB array OpenCV can read (made contiguous if need be).

    Raises:
        InputError: anything else (the message says what it got).
    """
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
