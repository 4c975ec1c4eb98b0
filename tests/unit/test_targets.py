"""Telling the orange sphere from the box: synthetic shapes, overlaps, cuts, and a rendered run."""

import math

import numpy as np
import numpy.typing as npt
import pytest

from ivr_pin.errors import InputError
from ivr_pin.vision.blob import Blob, blob_pixels
from ivr_pin.vision.circle_fit import Circle
from ivr_pin.vision.merged_targets import find_arc, split_merged
from ivr_pin.vision.segmentation import find_blobs
from ivr_pin.vision.target_shape import target_shape
from ivr_pin.vision.targets import TargetObservation, _outside_circle, classify_targets
from shapes import box_mask, disc_mask

Image = npt.NDArray[np.uint8]
ORANGE = np.array([1.0, 0.5, 0.0])
SHAPE = (120, 160)


def canvas(level: float = 0.5) -> npt.NDArray[np.float64]:
    return np.full((*SHAPE, 3), 255 * level * 0.8)


def disc(centre: npt.ArrayLike, radius: float) -> npt.NDArray[np.bool_]:
    return disc_mask(SHAPE, centre, radius)


def box(centre: npt.ArrayLike, size: tuple[float, float], angle: float) -> npt.NDArray[np.bool_]:
    return box_mask(SHAPE, centre, size, angle)


def link(start: npt.ArrayLike, angle: float, width: float) -> npt.NDArray[np.bool_]:
    """A black link: an infinite strip of ``width`` px through ``start`` at ``angle`` rad."""
    yy, xx = np.mgrid[: SHAPE[0], : SHAPE[1]]
    sx, sy = np.asarray(start, dtype=float)
    distance = np.abs(-(xx - sx) * math.sin(angle) + (yy - sy) * math.cos(angle))
    strip: npt.NDArray[np.bool_] = distance <= width / 2
    return strip


def render(
    rng: np.random.Generator,
    *masks: npt.NDArray[np.bool_],
    black: npt.NDArray[np.bool_] | None = None,
) -> Image:
    """Orange shapes, shaded top to bottom, a black link over them, noise σ = 3."""
    image = canvas(rng.uniform(0.2, 0.8))
    shade = np.linspace(1.0, 0.4, SHAPE[0])[:, None, None]
    for mask in masks:
        image = np.where(mask[..., None], 255 * shade * ORANGE, image)
    if black is not None:
        image[black] = 0.0
    noisy = image + rng.normal(0, 3.0, image.shape)
    out: Image = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
    return out


def orange(image: Image) -> list[Blob]:
    return find_blobs(image, ["orange"])["orange"]


def test_boxes_at_any_angle_are_boxes(rng: np.random.Generator) -> None:
    """The box's 1 : 2 silhouette (and squarer ones), 10–16 px wide, turned 0–180°."""
    for angle in np.arange(0.0, 180.0, 7.5):
        width = rng.uniform(10, 16)
        size = (width, width * rng.uniform(1.4, 2.1))
        image = render(rng, box(np.array([80.0, 60.0]) + rng.uniform(-0.5, 0.5, 2), size, angle))
        shape = target_shape(orange(image)[0])
        assert shape.longest_arc <= 0.3 and shape.circle_fill < 0.7, (angle, shape)
        seen = classify_targets(orange(image))
        assert seen.box is not None and seen.sphere is None and not seen.merged, angle
        assert seen.box_centre is not None


def test_discs_are_spheres_and_centred(rng: np.random.Generator) -> None:
    for radius in np.linspace(6, 16, 12):
        centre = np.array([80.0, 60.0]) + rng.uniform(-0.5, 0.5, 2)
        seen = classify_targets(orange(render(rng, disc(centre, radius))))
        assert seen.sphere is not None and seen.box is None and not seen.merged
        assert seen.sphere_centre is not None
        assert np.linalg.norm(seen.sphere_centre - centre) < 0.2
        assert seen.sphere_radius == pytest.approx(radius, abs=0.3)


def test_sphere_and_box_apart_are_told_apart(rng: np.random.Generator) -> None:
    for trial in range(24):
        radius = rng.uniform(8, 13)
        sphere_at = np.array([45.0, 60.0]) + rng.uniform(-3, 3, 2)
        box_at = np.array([115.0, 60.0]) + rng.uniform(-3, 3, 2)
        if trial % 2:
            sphere_at, box_at = box_at, sphere_at
        size = (radius * rng.uniform(1.0, 1.4), 2 * radius)
        image = render(rng, disc(sphere_at, radius), box(box_at, size, rng.uniform(0, 180)))
        seen = classify_targets(orange(image))
        assert not seen.merged and seen.sphere_centre is not None and seen.box_centre is not None
        assert np.linalg.norm(seen.sphere_centre - sphere_at) < 0.3
        assert np.linalg.norm(seen.box_centre - box_at) < 0.3


def test_overlapping_sphere_and_box_are_one_merged_blob_with_both_centres(
    rng: np.random.Generator,
) -> None:
    """The sphere in front of the box, hiding 10–45 % of it.

    Tolerances: the sphere's centre within 0.5 px (its circle is found in the outline); the
    box's within 0.3 of the box's height: it is the centroid of what is left outside the
    circle, pulled away from the sphere by the part the sphere hides (in proportion to it).
    """
    sphere_errors, box_errors = [], []
    for _ in range(24):
        radius = rng.uniform(9, 12)
        sphere_at = np.array([72.0, 60.0]) + rng.uniform(-0.5, 0.5, 2)
        direction = rng.uniform(0, 2 * np.pi)
        offset = (
            rng.uniform(1.1, 1.4) * radius * np.array([math.cos(direction), math.sin(direction)])
        )
        box_at = sphere_at + offset
        size = (radius * rng.uniform(1.0, 1.4), 2 * radius)
        both = disc(sphere_at, radius) | box(box_at, size, rng.uniform(-20, 20))
        blobs = orange(render(rng, both))
        assert len(blobs) == 1
        for seen in (
            classify_targets(blobs),
            classify_targets(blobs, expected_radius_px={"sphere": radius}),
        ):
            assert seen.merged and seen.sphere is seen.box is blobs[0]
            assert seen.sphere_centre is not None and seen.box_centre is not None
            sphere_errors.append(np.linalg.norm(seen.sphere_centre - sphere_at))
            box_errors.append(np.linalg.norm(seen.box_centre - box_at) / size[1])
    assert max(sphere_errors) < 0.5, sphere_errors
    assert max(box_errors) < 0.3 and np.median(box_errors) < 0.2, box_errors


def test_a_link_across_either_target_does_not_swap_them(rng: np.random.Generator) -> None:
    swapped = 0
    for trial in range(40):
        radius = rng.uniform(9, 12)
        sphere_at = np.array([45.0, 60.0]) + rng.uniform(-3, 3, 2)
        box_at = np.array([115.0, 60.0]) + rng.uniform(-3, 3, 2)
        size = (radius * rng.uniform(1.0, 1.4), 2 * radius)
        cut = sphere_at if trial % 2 else box_at
        strip = link(cut + rng.uniform(-0.4, 0.4, 2) * radius, rng.uniform(0, np.pi), 4.0)
        image = render(rng, disc(sphere_at, radius), box(box_at, size, 0.0), black=strip)
        seen = classify_targets(orange(image))
        if seen.sphere_centre is None or seen.box_centre is None:
            swapped += 1
            continue
        right = np.linalg.norm(seen.sphere_centre - sphere_at) + np.linalg.norm(
            seen.box_centre - box_at
        )
        wrong = np.linalg.norm(seen.sphere_centre - box_at) + np.linalg.norm(
            seen.box_centre - sphere_at
        )
        swapped += int(wrong <= right)
        if trial % 2:  # the cut sphere's pieces still fit its circle
            assert np.linalg.norm(seen.sphere_centre - sphere_at) < 1.0, trial
    assert swapped <= 1


def test_one_target_alone_and_nothing_at_all(rng: np.random.Generator) -> None:
    assert classify_targets([]) == TargetObservation(None, None, False, None, None)
    blob = orange(render(rng, disc((80, 60), 10)))
    seen = classify_targets(blob)
    assert seen.sphere is blob[0] and seen.box is None and seen.box_centre is None
    blob = orange(render(rng, box((80, 60), (12, 22), 10)))
    seen = classify_targets(blob)
    assert seen.box is blob[0] and seen.sphere is None and seen.sphere_centre is None
    assert math.isnan(seen.sphere_radius)


def test_expected_positions_break_ties(rng: np.random.Generator) -> None:
    """Two equally round blobs: the one nearer the predicted sphere is the sphere."""
    left, right = np.array([40.0, 60.0]), np.array([120.0, 60.0])
    blobs = orange(render(rng, disc(left, 10), disc(right, 10)))
    for sphere_at, box_at in ((left, right), (right, left)):
        seen = classify_targets(
            blobs, {"sphere": sphere_at + 2, "box": box_at - 2}, {"sphere": 10.0}
        )
        assert seen.sphere_centre is not None
        assert np.linalg.norm(seen.sphere_centre - sphere_at) < 0.5
    # a clear shape is not overruled by a wrong prediction
    clear = orange(render(rng, disc(left, 10), box(right, (12, 20), 0)))
    seen = classify_targets(clear, {"sphere": right, "box": left}, {"sphere": 10.0})
    assert seen.sphere_centre is not None and np.linalg.norm(seen.sphere_centre - left) < 0.5
    # unknown predictions are ignored
    nan = np.full(2, np.nan)
    same = classify_targets(clear, {"sphere": nan}, {"sphere": float("nan")})
    assert same.sphere is classify_targets(clear).sphere


def test_bad_expectations_raise_input_error(rng: np.random.Generator) -> None:
    blobs = orange(render(rng, disc((80, 60), 10)))
    with pytest.raises(InputError, match=r"expected\['sphere'\]"):
        classify_targets(blobs, {"sphere": np.zeros(3)})
    with pytest.raises(InputError, match=r"expected\['box'\]"):
        classify_targets(blobs, {"box": np.array([1.0, np.inf])})
    with pytest.raises(InputError, match="expected radius of 'sphere'"):
        classify_targets(blobs, None, {"sphere": -2.0})


def test_find_arc_and_split_need_an_outline(rng: np.random.Generator) -> None:
    tiny = orange(render(rng, box((80, 60), (3, 3), 0)))
    assert tiny and find_arc(tiny[0]) is None and split_merged(tiny[0]) is None
    alone = orange(render(rng, disc((80, 60), 10)))[0]
    found = find_arc(alone)
    assert found is not None
    circle, on = found
    assert circle.longest_arc == 1.0 and on.mean() > 0.95
    split = split_merged(alone)
    assert split is not None and split.box_centre is None and split.outside < 0.05


def test_the_box_centre_skips_the_pixels_only_where_the_circle_cannot_reach(
    rng: np.random.Generator,
) -> None:
    """``_outside_circle`` skips a blob whose box the circle cannot reach: the same centre as
    counting every pixel (and expectations given as floats in numpy or as lists alike)."""
    for _ in range(200):
        size = (rng.uniform(8, 30), rng.uniform(8, 30))
        blobs = orange(render(rng, box((80, 60), size, rng.uniform(0, 180))))
        if not blobs:
            continue
        circle = Circle(rng.uniform((40, 20), (120, 100)), rng.uniform(3, 30), 0, 0, 1, 1)
        u, v = blob_pixels(blobs[0])
        distance = np.hypot(u - circle.centre[0], v - circle.centre[1])
        counted = blobs[0].centroid
        if np.count_nonzero(distance < circle.radius - 1.0) >= 0.05 * len(u):
            outside = distance > circle.radius + 1.0
            if np.count_nonzero(outside) >= 0.5 * len(u):
                counted = np.array([u[outside].mean(), v[outside].mean()])
        found = _outside_circle(blobs[0], circle, blobs[0].centroid)
        np.testing.assert_allclose(found, counted, rtol=0, atol=1e-12)
    blobs = orange(render(rng, disc((40, 60), 10), box((110, 60), (20, 10), 30)))
    as_arrays = classify_targets(blobs, {"sphere": np.array([40.0, 60.0])})
    as_lists = classify_targets(blobs, {"sphere": [40, 60]})  # type: ignore[dict-item]
    assert as_arrays.sphere is as_lists.sphere and as_arrays.box is as_lists.box
    assert classify_targets(blobs, {"sphere": np.array([np.nan, 60.0])}).sphere is not None
