"""Colour blobs: synthetic images with known answers, bad input, and rendered views of the world.

Synthetic shapes are rasterised as the renderer does (a pixel is in when its centre is), shaded
and noised, so the answers are exact; the rendered views are checked against the cameras'
projections of the true centres, with occlusion decided from a segmentation render.
"""

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from blob_checks import same_blob
from ivr_pin.errors import InputError
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.vision.blob import Blob, blob_edges, edge_points
from ivr_pin.vision.blob_memory import BlobMemory
from ivr_pin.vision.circle_fit import (
    ARC_BINS,
    FINAL_ROUNDS,
    MIN_ARC_POINTS,
    TRIM_PX,
    Circle,
    fit_arc,
)
from ivr_pin.vision.segmentation import (
    _COLOUR_CLASS,
    _HUE_CLASS,
    _RECONSTRUCT,
    BLOB_COLOURS,
    MIN_SATURATION,
    MIN_VALUE,
    _hsv,
    find_blobs,
    shows_colour,
)
from ivr_pin.vision.sphere_observation import fit_sphere_circle, observe_spheres, sphere_centre
from shapes import box_mask, disc_mask

Image = npt.NDArray[np.uint8]
RGB = {
    "yellow": (1.0, 1.0, 0.0),
    "blue": (0.0, 0.0, 1.0),
    "green": (0.0, 1.0, 0.0),
    "red": (1.0, 0.0, 0.0),
    "orange": (1.0, 0.5, 0.0),
}
FLOOR_GREYS = (0.85, 0.75)  # the checker's two greys


# -- synthetic images ----------------------------------------------------------------------


def background(height: int, width: int, level: float = 0.5) -> npt.NDArray[np.float64]:
    """A grey checker floor (the world's two greys) dimmed by ``level``, as floats 0..255."""
    yy, xx = np.mgrid[:height, :width]
    checker = np.where((xx // 40 + yy // 40) % 2 == 0, *FLOOR_GREYS)
    return np.repeat((255 * level * checker)[..., None], 3, axis=2)


def paint(
    canvas: npt.NDArray[np.float64],
    mask: npt.NDArray[np.bool_],
    colour: str,
    low: float = 0.35,
    high: float = 1.0,
    angle: float = 0.6,
) -> None:
    """Fill ``mask`` with ``colour`` shaded linearly from ``low`` to ``high`` across it."""
    v, u = np.nonzero(mask)
    along = u * np.cos(angle) + v * np.sin(angle)
    span = max(float(np.ptp(along)), 1.0)
    shade = low + (high - low) * (along - along.min()) / span
    canvas[v, u] = 255 * shade[:, None] * np.array(RGB[colour])


def finish(canvas: npt.NDArray[np.float64], rng: np.random.Generator, noise: float = 3.0) -> Image:
    noisy = canvas + rng.normal(0.0, noise, canvas.shape)
    image: Image = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    return image


def true_centroid(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float64]:
    v, u = np.nonzero(mask)
    return np.array([u.mean(), v.mean()])


@pytest.fixture
def scene(rng: np.random.Generator) -> tuple[Image, dict[str, npt.NDArray[np.float64]]]:
    """All five colours on the floor, with a black link across the image: (image, centres)."""
    shape = (240, 320)
    canvas = background(*shape)
    centres = {}
    for k, colour in enumerate(BLOB_COLOURS):
        centre = np.array([40.0 + 60 * k, 80.0 + 30 * (k % 2)]) + rng.uniform(-0.5, 0.5, 2)
        paint(canvas, disc_mask(shape, centre, 9.0 + 2 * k), colour)
        centres[colour] = centre
    canvas[190:196, 10:310] = 0.0  # a black link: not a colour
    return finish(canvas, rng), centres


def test_every_colour_is_found_once_at_its_centre(
    scene: tuple[Image, dict[str, npt.NDArray[np.float64]]],
) -> None:
    image, centres = scene
    blobs = find_blobs(image)
    assert list(blobs) == list(BLOB_COLOURS)
    for colour, centre in centres.items():
        (blob,) = blobs[colour]
        assert blob.colour == colour
        assert np.linalg.norm(blob.centroid - centre) < 0.2
        assert blob.circle_fill > 0.85
        x, y, w, h = blob.bbox
        assert x <= centre[0] <= x + w and y <= centre[1] <= y + h
        assert blob.contour.shape[1] == 2 and blob.contour.dtype == np.int32


def test_centroids_are_the_drawn_centres_within_a_tenth_of_a_pixel(
    rng: np.random.Generator,
) -> None:
    """Discs of radius 20–30 px and boxes turned 5–85°, shaded from 35 % to full and noised.

    The blob is the rasterised shape pixel for pixel, so its centroid is the shape's exactly;
    that is within 0.1 px of the drawn centre but for the rasterisation's own error (up to
    0.11 px for these discs, 0.15 px for these boxes).
    """
    shape = (160, 160)
    errors = []
    for trial in range(60):
        centre = np.array([80.0, 80.0]) + rng.uniform(-0.5, 0.5, 2)
        canvas = background(*shape, level=rng.uniform(0.15, 0.8))
        colour = BLOB_COLOURS[trial % 5]
        if trial % 2:
            mask = disc_mask(shape, centre, rng.uniform(20, 30))
        else:
            size = (rng.uniform(16, 30), rng.uniform(30, 50))
            mask = box_mask(shape, centre, size, rng.uniform(5, 85))
        paint(canvas, mask, colour, angle=rng.uniform(0, 2 * np.pi))
        (blob,) = find_blobs(finish(canvas, rng), [colour])[colour]
        assert blob.area == mask.sum()
        np.testing.assert_allclose(blob.centroid, true_centroid(mask), atol=1e-9)
        errors.append(np.linalg.norm(blob.centroid - centre))
    assert np.median(errors) < 0.05
    assert np.percentile(errors, 90) < 0.1 and max(errors) < 0.15


def test_small_discs_centres_and_radii(rng: np.random.Generator) -> None:
    """Radii 6–20 px: the digital disc itself is off its drawn centre by up to 0.17 px."""
    shape = (64, 64)
    errors, radius_errors = [], []
    for _ in range(60):
        centre = np.array([32.0, 32.0]) + rng.uniform(-0.5, 0.5, 2)
        radius = rng.uniform(6, 20)
        canvas = background(*shape)
        paint(canvas, disc_mask(shape, centre, radius), "red")
        (blob,) = find_blobs(finish(canvas, rng), ["red"])["red"]
        errors.append(np.linalg.norm(sphere_centre(blob) - centre))
        radius_errors.append(blob.radius - radius)
        assert 0.84 < blob.circle_fill <= 1.0
    assert np.median(errors) < 0.1 and max(errors) < 0.2
    assert abs(np.mean(radius_errors)) < 0.05 and max(np.abs(radius_errors)) < 0.2


def test_edge_points_lie_on_the_cracks_around_the_pixels() -> None:
    contour = np.array([[5, 7]], dtype=np.int32)  # a single pixel
    edges = edge_points(contour)
    assert sorted(map(tuple, edges)) == [(4.5, 7.0), (5.0, 6.5), (5.0, 7.5), (5.5, 7.0)]
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], dtype=np.int32) + 10
    points = edge_points(square)  # 3 × 3 pixels: 12 cracks, half a pixel outside
    assert len(points) == 12
    assert np.abs(points - 11).max() == 1.5


def test_links_floor_and_backdrop_are_not_colours(rng: np.random.Generator) -> None:
    shape = (120, 160)
    for level in (0.1, 0.4, 0.7, 1.0):
        canvas = background(*shape, level=level)
        canvas[:40] = 255 * level * np.array([0.7, 0.72, 0.75])  # the bluish backdrop
        canvas[50:58, :] = 0.0  # a link
        canvas[70:110, 100:104] = 255 * level * 0.1  # a link with a little ambient light
        blobs = find_blobs(finish(canvas, rng, noise=3.0))
        assert all(not found for found in blobs.values()), (level, blobs)


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((50, 60, 3), np.uint8),
        np.full((50, 60, 3), 255, np.uint8),
        np.full((1, 1, 3), 128, np.uint8),
        np.random.default_rng(0).integers(0, 256, (60, 80, 3), dtype=np.uint8),
    ],
    ids=["black", "white", "one pixel", "random"],
)
def test_images_without_blobs_give_empty_lists(image: Image) -> None:
    blobs = find_blobs(image, min_area=30)
    assert set(blobs) == set(BLOB_COLOURS)
    assert all(found == [] for found in blobs.values())


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (None, "numpy array; got NoneType"),
        ([[[0, 0, 0]]], "numpy array; got list"),
        (np.zeros((10, 10, 3), np.float64), "dtype float64"),
        (np.zeros((10, 10), np.uint8), r"shape \(10, 10\)"),
        (np.zeros((10, 10, 4), np.uint8), r"shape \(10, 10, 4\)"),
        (np.zeros((0, 10, 3), np.uint8), r"shape \(0, 10, 3\)"),
        (np.zeros((10, 10, 3, 1), np.uint8), "shape"),
    ],
)
def test_bad_images_raise_input_error(image: object, message: str) -> None:
    with pytest.raises(InputError, match=message):
        find_blobs(image)  # type: ignore[arg-type]


def test_bad_arguments_raise_input_error() -> None:
    image = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(InputError, match="unknown colour"):
        find_blobs(image, ["purple"])
    with pytest.raises(InputError, match="min_area"):
        find_blobs(image, min_area=float("nan"))
    with pytest.raises(InputError, match=r"\(x, y, w, h\)"):
        find_blobs(image, regions=[(1, 2, 3)])  # type: ignore[list-item]
    with pytest.raises(InputError, match="≥ 0"):
        find_blobs(image, regions=[(1, 2, -3, 4)])
    with pytest.raises(InputError, match="expected radius of 'red'"):
        observe_spheres({}, {"red": 0.0})


def test_flipped_views_and_one_colour_are_accepted(
    scene: tuple[Image, dict[str, npt.NDArray[np.float64]]],
) -> None:
    image, _ = scene
    stored_bgr = np.ascontiguousarray(image[..., ::-1])
    rgb_view = stored_bgr[..., ::-1]  # negative strides: OpenCV cannot take it as it is
    assert rgb_view.strides[2] < 0
    assert same_blob(find_blobs(rgb_view, "green")["green"][0], find_blobs(image)["green"][0])
    assert list(find_blobs(image, ["red"])) == ["red"]


def test_regions_give_the_full_frame_blobs_in_full_frame_pixels(
    scene: tuple[Image, dict[str, npt.NDArray[np.float64]]],
) -> None:
    image, _ = scene
    full = find_blobs(image)
    rectangles = [
        (b.bbox[0] - 4, b.bbox[1] - 4, b.bbox[2] + 8, b.bbox[3] + 8)
        for found in full.values()
        for b in found
    ]
    searched = find_blobs(image, regions=rectangles)
    for colour in BLOB_COLOURS:
        assert len(searched[colour]) == len(full[colour]) == 1
        assert same_blob(searched[colour][0], full[colour][0])
    # overlapping and partly outside: merged, clipped, each blob once
    everything = find_blobs(image, regions=[(-50, -50, 200, 400), (100, 0, 400, 400)])
    assert all(same_blob(everything[c][0], full[c][0]) for c in BLOB_COLOURS)
    assert all(len(everything[c]) == 1 for c in BLOB_COLOURS)
    # only the regions are searched
    red = full["red"][0]
    only_red = find_blobs(image, regions=[rectangles[BLOB_COLOURS.index("red")]])
    assert [len(only_red[c]) for c in BLOB_COLOURS] == [0, 0, 0, 1, 0]
    assert same_blob(only_red["red"][0], red)
    assert all(not b for b in find_blobs(image, regions=[]).values())
    assert all(not b for b in find_blobs(image, regions=[(1000, 1000, 5, 5)]).values())


def test_many_blobs_and_many_regions(rng: np.random.Generator) -> None:
    """A hundred blobs, a hundred regions (merged by drawing them), the whole frame: the same."""
    shape = (220, 220)
    canvas = background(*shape)
    for row in range(10):
        for column in range(10):
            centre = (12 + 20 * column + rng.uniform(-0.5, 0.5), 12 + 20 * row)
            paint(canvas, disc_mask(shape, centre, rng.uniform(3, 6)), BLOB_COLOURS[row % 5])
    image = finish(canvas, rng)
    full = find_blobs(image)
    assert sum(len(found) for found in full.values()) == 100
    rectangles = [
        (b.bbox[0] - 5, b.bbox[1] - 5, b.bbox[2] + 10, b.bbox[3] + 10)
        for found in full.values()
        for b in found
    ]
    searched = find_blobs(image, regions=rectangles)
    whole = find_blobs(image, regions=[(0, 0, 220, 220)])  # no coarse search
    for colour in BLOB_COLOURS:
        assert len(searched[colour]) == len(whole[colour]) == len(full[colour]) == 20
        for a, b, c in zip(full[colour], searched[colour], whole[colour], strict=True):
            assert same_blob(a, b) and same_blob(a, c)


def test_blobs_are_sorted_largest_first_and_small_ones_dropped(rng: np.random.Generator) -> None:
    shape = (100, 200)
    canvas = background(*shape)
    for x, radius in ((30, 4.0), (80, 12.0), (140, 8.0), (180, 1.0)):
        paint(canvas, disc_mask(shape, (x, 50), radius), "blue")
    blobs = find_blobs(finish(canvas, rng), ["blue"], min_area=20)["blue"]
    assert [round(b.centroid[0]) for b in blobs] == [80, 140, 30]
    assert all(b.area >= 20 for b in blobs)


def test_a_cut_sphere_is_centred_by_its_outline(rng: np.random.Generator) -> None:
    """Links across the disc, another sphere in front, a chord off: the arc still knows."""
    shape = (96, 96)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    moments, free, fixed = [], [], []
    for trial in range(60):
        centre = np.array([48.0, 48.0]) + rng.uniform(-0.5, 0.5, 2)
        radius = rng.uniform(8, 16)
        mask = disc_mask(shape, centre, radius)
        direction = rng.uniform(0, 2 * np.pi)
        normal = np.array([np.cos(direction), np.sin(direction)])
        along = (xx - centre[0]) * normal[0] + (yy - centre[1]) * normal[1]
        if trial % 3 == 0:  # a link across, off centre
            mask &= np.abs(along - rng.uniform(-0.5, 0.5) * radius) > rng.uniform(1.5, 3.5)
        elif trial % 3 == 1:  # a sphere in front
            mask &= ~disc_mask(shape, centre + 1.3 * radius * normal, 0.8 * radius)
        else:  # a chord off (the image border, the base)
            mask &= along < rng.uniform(0.0, 0.6) * radius
        canvas = background(*shape)
        paint(canvas, mask, "green")
        blob = find_blobs(finish(canvas, rng), ["green"])["green"][0]
        if blob.area < 0.4 * np.pi * radius**2:
            continue
        moments.append(np.linalg.norm(blob.centroid - centre))
        free.append(np.linalg.norm(sphere_centre(blob) - centre))
        fixed.append(np.linalg.norm(sphere_centre(blob, radius) - centre))
        circle = fit_sphere_circle(blob, radius)
        assert circle is not None and circle.radius == radius
    assert len(fixed) >= 30
    assert np.median(moments) > 1.0  # the centroid is far off: the test is not vacuous
    assert np.median(free) < 0.3 and max(free) < 1.5
    assert np.median(fixed) < 0.15 and max(fixed) < 0.4


def cut_blob_scene(rng: np.random.Generator) -> Image:
    """Discs and turned boxes of every colour, cut by black links, noisy: outlines of any kind."""
    shape = (160, 200)
    canvas = background(*shape)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    for k in range(8):
        colour = BLOB_COLOURS[k % len(BLOB_COLOURS)]
        centre = rng.uniform((20, 20), (180, 140))
        if k % 2:
            mask = box_mask(shape, centre, tuple(rng.uniform(6, 30, 2)), rng.uniform(0, 180))
        else:
            mask = disc_mask(shape, centre, rng.uniform(3, 20))
        paint(canvas, mask, colour)
    for _ in range(3):
        angle = rng.uniform(0, np.pi)
        offset = (xx - 100) * np.cos(angle) + (yy - 80) * np.sin(angle) - rng.uniform(-60, 60)
        canvas[np.abs(offset) < rng.uniform(0.8, 3.0)] = 0.0
    return finish(canvas, rng)


def test_kept_edge_points_are_those_of_the_outline(rng: np.random.Generator) -> None:
    """Segmentation reads a blob's edge points off its mask: the same as from its outline."""
    blobs = 0
    for _ in range(25):
        image = cut_blob_scene(rng)
        for regions in (None, [(0, 0, 200, 160)], [(10, 10, 90, 70), (95, 60, 100, 90)]):
            for found in find_blobs(image, regions=regions).values():
                for blob in found:
                    assert blob.edges is not None
                    assert np.array_equal(blob.edges, edge_points(blob.contour))
                    blobs += 1
    assert blobs > 300


def test_narrow_rectangles_convert_to_hsv_like_the_whole_image(rng: np.random.Generator) -> None:
    """A rectangle narrower than OpenCV's vector width is converted over a wider one."""
    for width in (1, 5, 63, 64, 200):
        image = rng.integers(0, 256, (30, width, 3), dtype=np.uint8)
        whole = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        for _ in range(40):
            x = int(rng.integers(0, width))
            y = int(rng.integers(0, 30))
            rectangle = (x, y, int(rng.integers(1, width - x + 1)), int(rng.integers(1, 31 - y)))
            expected = whole[y : y + rectangle[3], x : x + rectangle[2]]
            assert np.array_equal(_hsv(image, rectangle), expected), rectangle


def reference_arc_fit(points: npt.NDArray[np.float64], expected_radius: float | None) -> Circle:
    """:func:`fit_arc` written plainly (2-D arithmetic, least squares by numpy): what the fast
    version (complex numbers, sums, skipped repeats) must agree with."""

    def kasa(p: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], float]:
        design = np.column_stack([2 * p, np.ones(len(p))])
        (a, b, c), *_ = np.linalg.lstsq(design, (p * p).sum(axis=1), rcond=None)
        return np.array([a, b]), float(np.sqrt(c + a * a + b * b))

    def refine(
        p: npt.NDArray[np.float64], centre: npt.NDArray[np.float64], radius: float
    ) -> tuple[npt.NDArray[np.float64], float]:
        for _ in range(2):
            offset = p - centre
            distance = np.linalg.norm(offset, axis=1)
            unit = offset / distance[:, None]
            design = unit if expected_radius else np.column_stack([unit, np.ones(len(p))])
            step, *_ = np.linalg.lstsq(design, distance - radius, rcond=None)
            centre = centre + step[:2]
            radius = radius if expected_radius else radius + step[2]
            if step @ step < 1e-6:
                break
        return centre, radius

    centre, radius = kasa(points)
    keep = np.ones(len(points), dtype=bool)
    trims, trim = [], radius / 2
    while trim > TRIM_PX:
        trims.append(trim)
        trim /= 2
    rounds = [*trims, *[TRIM_PX] * FINAL_ROUNDS]
    for index, trim in enumerate(rounds):
        final = index >= len(trims)
        candidate = np.linalg.norm(points - centre, axis=1) >= max(radius - trim, 0.0)
        if candidate.sum() < MIN_ARC_POINTS:
            break
        if np.array_equal(candidate, keep):
            if final:
                break
            continue
        keep = candidate
        if final and expected_radius:
            centre, radius = refine(points[keep], centre, expected_radius)
        else:
            centre, radius = kasa(points[keep])
    centre, radius = refine(points[keep], centre, expected_radius or radius)
    distance = np.linalg.norm(points - centre, axis=1)
    kept = distance - radius >= -TRIM_PX
    angles = np.arctan2(*(points[kept] - centre).T[::-1])
    bins = np.unique(((angles + np.pi) * ARC_BINS / (2 * np.pi)).astype(int) % ARC_BINS)
    return Circle(centre, radius, 1 - kept.mean(), 0.0, len(bins) / ARC_BINS, 0.0)


def test_the_fast_arc_fit_is_the_plain_one(rng: np.random.Generator) -> None:
    """Over the outlines of cut discs, boxes and slivers, with and without a radius."""
    fits = 0
    for _ in range(25):
        for found in find_blobs(cut_blob_scene(rng)).values():
            for blob in found:
                edges = blob_edges(blob)
                if len(edges) < MIN_ARC_POINTS:
                    continue
                for expected in (None, blob.radius * rng.uniform(0.9, 1.2)):
                    fast = fit_arc(edges, expected)
                    if fast is None:
                        continue
                    plain = reference_arc_fit(edges, expected)
                    assert np.abs(fast.centre - plain.centre).max() < 1e-3, (fast, plain)
                    assert abs(fast.radius - plain.radius) < 1e-3
                    assert abs(fast.cut_fraction - plain.cut_fraction) <= 2 / len(edges)
                    assert abs(fast.arc - plain.arc) <= 1 / ARC_BINS + 1e-9  # a bin edge
                    fits += 1
    assert fits > 300


def test_a_repeated_blob_keeps_its_centre_without_a_new_fit(rng: np.random.Generator) -> None:
    """``observe_spheres(..., previous)`` reuses a centre only for the same blob and radius."""
    shape = (100, 200)
    canvas = background(*shape)
    for k, colour in enumerate(("yellow", "blue", "green", "red")):
        mask = disc_mask(shape, (30 + 45 * k + rng.uniform(-0.5, 0.5), 50), 9 + k)
        mask &= ~box_mask(shape, (30 + 45 * k, 50 + 6 * k), (40, 3), 20.0 * k)  # a link
        paint(canvas, mask, colour)
    image = finish(canvas, rng)
    radii = {"yellow": 9.0, "blue": 10.0, "green": 11.0, "red": 12.0}
    first = observe_spheres(find_blobs(image), radii)
    again = observe_spheres(find_blobs(image), radii, first)  # new blobs, the same pixels
    fresh = observe_spheres(find_blobs(image), radii)
    for name, observation in again.items():
        assert observation.centroid is first[name].centroid  # reused, not refitted
        kept, refitted = observation.centroid, fresh[name].centroid
        assert kept is not None and refitted is not None
        assert np.array_equal(kept, refitted)
        assert observation.quality == fresh[name].quality
        assert observation.visible == fresh[name].visible
    moved = finish(np.roll(canvas, 1, axis=1), rng)  # every blob one pixel to the right
    other_radii = {**radii, "red": 12.5}
    for blobs, expected, changed in (
        (find_blobs(moved), radii, set(radii)),  # other blobs: every centre fitted anew
        (find_blobs(image), other_radii, {"red"}),  # another radius: that sphere's
    ):
        reused = observe_spheres(blobs, expected, first)
        for name, observation in reused.items():
            assert observation.centroid is not None
            assert (observation.centroid is first[name].centroid) == (name not in changed)
            computed = observe_spheres(blobs, expected)[name].centroid
            assert computed is not None and np.array_equal(observation.centroid, computed)


def test_observe_spheres_picks_the_largest_and_judges_visibility(rng: np.random.Generator) -> None:
    shape = (100, 200)
    canvas = background(*shape)
    paint(canvas, disc_mask(shape, (40, 50), 10.0), "yellow")
    paint(canvas, disc_mask(shape, (90, 50), 2.5), "yellow")  # a piece: smaller
    paint(canvas, disc_mask(shape, (150, 50), 3.0), "green")  # a sliver of a hidden sphere
    blobs = find_blobs(finish(canvas, rng))
    seen = observe_spheres(blobs, {"yellow": 10.0, "green": 10.0, "red": 6.0})
    assert list(seen) == list(JOINT_SPHERES)
    assert seen["yellow"].visible and seen["yellow"].centroid is not None
    assert np.linalg.norm(seen["yellow"].centroid - (40, 50)) < 0.2
    assert seen["yellow"].quality == pytest.approx(1.0, abs=0.05)
    assert not seen["green"].visible and seen["green"].centroid is None
    assert seen["green"].blob is not None and 0 < seen["green"].quality < 0.15
    assert not seen["red"].visible and seen["red"].quality == 0.0 and seen["red"].blob is None
    assert not seen["blue"].visible and np.isnan(seen["blue"].quality)
    unexpected = observe_spheres(blobs)
    assert unexpected["green"].visible and np.isnan(unexpected["green"].quality)


# -- rendered views ------------------------------------------------------------------------


def test_the_opening_and_reconstruction_in_one_dilation(rng: np.random.Generator) -> None:
    """Eroding by the cross and dilating once by cross ⊕ square is the opening by the cross
    followed by the dilation by the square, at the border too (random masks of any size)."""
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    for _ in range(2000):
        height, width = rng.integers(1, 40, 2)
        mask = (rng.random((height, width)) < rng.uniform(0.2, 0.95)).astype(np.uint8)
        expected = cv2.dilate(cv2.morphologyEx(mask, cv2.MORPH_OPEN, cross), np.ones((3, 3)))
        assert np.array_equal(cv2.dilate(cv2.erode(mask, cross), _RECONSTRUCT), expected)


def test_a_blob_memory_gives_the_same_blobs_and_reuses_repeated_regions(
    rng: np.random.Generator,
) -> None:
    """With a memory, regions that repeat the last call's keep their blobs (the same objects);
    the blobs are the ones found without it, frame after frame, as parts change and stay."""
    memory = BlobMemory()
    still = disc_mask((160, 200), (40.0, 40.0), 12.0)  # a sphere that never moves
    previous: dict[str, list[Blob]] | None = None
    for frame in range(12):
        canvas = background(160, 200, level=0.5 + 0.02 * frame)  # the light changes
        paint(canvas, still, "yellow")
        moving = disc_mask((160, 200), (100.0 + 3 * frame, 90.0), 10.0)
        paint(canvas, moving, "green")
        if frame % 4 == 0:
            paint(canvas, box_mask((160, 200), (150.0, 40.0), (20, 10), 15.0 * frame), "orange")
        image = np.clip(np.rint(canvas), 0, 255).astype(np.uint8)  # no noise: regions repeat
        for regions in (None, [(10, 10, 70, 70), (60, 50, 140, 100)]):
            plain = find_blobs(image, regions=regions)
            remembered = find_blobs(image, regions=regions, memory=memory)
            for colour in BLOB_COLOURS:
                assert len(plain[colour]) == len(remembered[colour])
                assert all(map(same_blob, plain[colour], remembered[colour]))
                assert all(
                    np.array_equal(a.edges, b.edges)  # type: ignore[arg-type]
                    for a, b in zip(plain[colour], remembered[colour], strict=True)
                )
        if previous is not None:
            (yellow,) = remembered["yellow"]
            assert yellow is previous["yellow"][0]  # the still sphere: not segmented again
            assert remembered["green"][0] is not previous["green"][0]  # the moving one is
        previous = remembered
    # other colours or another least area: nothing is taken from the memory
    image = np.clip(np.rint(canvas), 0, 255).astype(np.uint8)
    first = find_blobs(image, memory=memory)
    assert find_blobs(image, ["yellow"], memory=memory)["yellow"][0] is not first["yellow"][0]
    assert find_blobs(image, memory=memory, min_area=5)["yellow"][0] is not first["yellow"][0]


def test_shows_colour_checks_the_pixels_around_a_point() -> None:
    image = np.zeros((40, 40, 3), dtype=np.uint8)
    image[10:20, 10:20] = (230, 200, 0)  # yellow
    image[25:35, 25:35] = (20, 40, 220)  # blue
    assert shows_colour(image, np.array([15.0, 15.0]), "yellow")
    assert not shows_colour(image, np.array([15.0, 15.0]), "blue")
    assert shows_colour(image, np.array([30.2, 29.6]), "blue")
    assert not shows_colour(image, np.array([19.6, 15.0]), "yellow")  # nearest pixel outside
    # the verdict of OpenCV's HSV and the segmentation's thresholds, over random colours (a
    # rounding apart at the edges of the classes)
    colours = np.random.default_rng(0).integers(0, 256, size=(1, 4000, 3), dtype=np.uint8)
    hsv = cv2.cvtColor(colours, cv2.COLOR_RGB2HSV)[0]
    mismatches = 0
    for rgb, (hue, saturation, value) in zip(colours[0], hsv, strict=True):
        tile = np.ascontiguousarray(np.broadcast_to(rgb, (1, 1, 3)))
        for colour in ("yellow", "blue", "green", "red"):
            expected = bool(
                _HUE_CLASS[hue] == _COLOUR_CLASS[colour]
                and saturation >= MIN_SATURATION
                and value >= MIN_VALUE
            )
            mismatches += expected != shows_colour(tile, np.array([0.0, 0.0]), colour)
    assert mismatches <= 0.005 * 4 * len(hsv)
    assert not shows_colour(image, np.array([0.0, 15.0]), "yellow")  # off the image
    assert not shows_colour(np.zeros_like(image), np.array([15.0, 15.0]), "yellow")
