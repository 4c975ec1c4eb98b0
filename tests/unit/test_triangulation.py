"""Triangulation: DLT and Gauss–Newton on exact and noisy projections; the report's baseline."""

import math

import numpy as np
import numpy.typing as npt
import pytest

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.triangulation import (
    REPORT_METRES_PER_PIXEL,
    Triangulation,
    _two_views,
    orthographic_fusion,
    refine_point,
    triangulate,
    triangulate_dlt,
)

FOVY = math.radians(80)
FOCAL = 400 / math.tan(FOVY / 2)
# the scale at which the orthographic model is exact on the base axis, 18 m from both cameras
AXIS_SCALE = 18 / FOCAL


def world_cameras() -> tuple[CameraModel, CameraModel]:
    """The world's two cameras (base frame), as plain data."""
    camera1 = CameraModel.from_vertical_fov(
        "camera1", 800, 800, FOVY, [18, 0, 5.5], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]
    )
    camera2 = CameraModel.from_vertical_fov(
        "camera2", 800, 800, FOVY, [0, -18, 5.5], [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    )
    return camera1, camera2


def random_points(rng: np.random.Generator, n: int) -> FloatArray:
    """Points around the arm's workspace (reach 9 m about the base), in front of both cameras."""
    return rng.uniform([-9.0, -9.0, -3.0], [9.0, 9.0, 9.0], size=(n, 3))


def views(cameras: tuple[CameraModel, ...], point: npt.ArrayLike) -> list[FloatArray]:
    return [camera.project(point) for camera in cameras]


def pair(cameras: tuple[CameraModel, ...], point: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The point's pixels in the first two cameras, for orthographic_fusion."""
    return cameras[0].project(point), cameras[1].project(point)


def reprojection_cost(
    cameras: tuple[CameraModel, ...], pixels: list[FloatArray], X: FloatArray
) -> float:
    return float(sum(np.sum((c.project(X) - p) ** 2) for c, p in zip(cameras, pixels, strict=True)))


def test_exact_projections_are_recovered_exactly(rng: np.random.Generator) -> None:
    cameras = world_cameras()
    for point in random_points(rng, 300):
        pixels = views(cameras, point)
        assert np.linalg.norm(triangulate_dlt(cameras, pixels) - point) <= 1e-9
        result = triangulate(cameras, pixels)
        assert np.linalg.norm(result.point - point) <= 1e-9
        assert result.reprojection_rms_px <= 1e-9
        assert result.views == 2
        # from a start half a metre off, Gauss–Newton alone gets there too
        start = point + rng.normal(0.0, 0.5, 3)
        assert np.linalg.norm(refine_point(cameras, pixels, start) - point) <= 1e-9


def test_three_views_and_a_pixel_list(rng: np.random.Generator) -> None:
    above = CameraModel.from_vertical_fov(
        "above", 640, 480, FOVY, [1, 2, 30], [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    )
    cameras = (*world_cameras(), above)
    point = np.array([1.5, -2.0, 3.0])
    pixels = [p.tolist() for p in views(cameras, point)]  # plain lists are fine
    result = triangulate(cameras, pixels)
    assert isinstance(result, Triangulation) and result.views == 3
    assert np.linalg.norm(result.point - point) <= 1e-9


def test_noisy_pixels_give_small_errors_and_refinement_never_hurts(
    rng: np.random.Generator,
) -> None:
    cameras = world_cameras()
    sigma = 0.3  # px
    errors, dlt_errors = [], []
    for point in random_points(rng, 500):
        pixels = [p + rng.normal(0.0, sigma, 2) for p in views(cameras, point)]
        dlt = triangulate(cameras, pixels, refine=False)
        refined = triangulate(cameras, pixels)
        # the refined point never reprojects worse than the linear one it started from
        assert refined.reprojection_rms_px <= dlt.reprojection_rms_px + 1e-12
        assert refined.reprojection_rms_px**2 * 2 == pytest.approx(
            reprojection_cost(cameras, pixels, refined.point)
        )
        errors.append(np.linalg.norm(refined.point - point))
        dlt_errors.append(np.linalg.norm(dlt.point - point))
    rms = math.sqrt(np.mean(np.square(errors)))
    # 0.3 px at 18 ± 9 m with f = 477 px is 6–17 mm per axis
    assert rms < 0.03
    assert max(errors) < 0.15
    assert rms <= math.sqrt(np.mean(np.square(dlt_errors))) + 1e-4


def test_refinement_from_a_bad_start_lowers_the_error(rng: np.random.Generator) -> None:
    cameras = world_cameras()
    for point in random_points(rng, 100):
        pixels = [p + rng.normal(0.0, 2.0, 2) for p in views(cameras, point)]
        start = point + rng.normal(0.0, 1.0, 3)
        before = reprojection_cost(cameras, pixels, start)
        for iterations in (0, 1, 2, 10):
            refined = refine_point(cameras, pixels, start, iterations=iterations)
            after = reprojection_cost(cameras, pixels, refined)
            assert after <= before * (1 + 1e-12)
        # converged: a further refinement does not move it
        again = refine_point(cameras, pixels, refined)
        assert np.linalg.norm(again - refined) <= 1e-8


def test_orthographic_fusion_is_exact_on_the_base_axis_only(rng: np.random.Generator) -> None:
    cameras = world_cameras()
    yellow = pair(cameras, np.zeros(3))
    # on the base axis both cameras are 18 m away: with that scale the fusion is exact
    for z in np.linspace(-3.0, 9.0, 13):
        point = np.array([0.0, 0.0, z])
        fused = orthographic_fusion(*pair(cameras, point), *yellow, metres_per_pixel=AXIS_SCALE)
        np.testing.assert_allclose(fused, point, atol=1e-9)
    # the axes and signs: +y moves right in camera1, +x right in camera2, +z up in both. Off
    # the axis by d the point is nearer one camera, which lifts the yellow reference (5.5 m
    # below that camera) by 5.5 d / 18: the error grows as 0.15 d (half of it, as z is averaged)
    for axis in range(3):
        point = np.zeros(3)
        point[axis] = 0.05
        fused = orthographic_fusion(*pair(cameras, point), *yellow, metres_per_pixel=AXIS_SCALE)
        assert fused[axis] == pytest.approx(0.05, rel=1e-3)
        np.testing.assert_allclose(fused, point, atol=0.16 * 0.05)
    # far from the axis the nearer camera magnifies: tens of cm, much worse than triangulation
    points = random_points(rng, 300)
    far = points[np.hypot(points[:, 0], points[:, 1]) > 4.0]
    ortho, dlt = [], []
    for point in far:
        first, second = (p + rng.normal(0.0, 0.3, 2) for p in pair(cameras, point))
        yellow1, yellow2 = (p + rng.normal(0.0, 0.3, 2) for p in yellow)
        fused = orthographic_fusion(first, second, yellow1, yellow2, metres_per_pixel=AXIS_SCALE)
        pixels = [first, second]
        ortho.append(np.linalg.norm(fused - point))
        dlt.append(np.linalg.norm(triangulate(cameras, pixels).point - point))
    assert np.median(ortho) > 0.1
    assert np.median(ortho) > 10 * np.median(dlt)
    assert np.mean(np.array(ortho) > np.array(dlt)) > 0.95


def test_orthographic_fusion_with_the_reports_scale() -> None:
    cameras = world_cameras()
    yellow = pair(cameras, np.zeros(3))
    point = np.array([0.0, 0.0, 6.0])  # green, arm upright
    fused = orthographic_fusion(*pair(cameras, point), *yellow)
    # the report's 0.0368 m/px is 2.5 % smaller than this world's 0.0378 m/px on the axis
    assert fused[2] == pytest.approx(6.0 * REPORT_METRES_PER_PIXEL / AXIS_SCALE)
    assert 0.1 < 6.0 - fused[2] < 0.2
    # a batch of points in, a batch out
    batch = np.array([pair(cameras, p) for p in ([0, 0, 2.5], [0, 0, 6.0])])
    fused_batch = orthographic_fusion(batch[:, 0], batch[:, 1], *yellow)
    assert fused_batch.shape == (2, 3)
    np.testing.assert_allclose(fused_batch[1], fused)


def test_bad_input_is_refused_with_a_message() -> None:
    camera1, _ = cameras = world_cameras()
    pixels = views(cameras, np.array([1.0, 2.0, 3.0]))
    with pytest.raises(InputError, match="at least 2 views"):
        triangulate([camera1], pixels[:1])
    with pytest.raises(InputError, match="2 cameras and 1 pixels"):
        triangulate(cameras, pixels[:1])
    with pytest.raises(InputError, match=r"pixels\[1\] must be finite"):
        triangulate(cameras, [pixels[0], np.array([np.nan, 3.0])])
    with pytest.raises(InputError, match=r"pixels\[0\] must have shape \(2,\)"):
        triangulate_dlt(cameras, [[1.0, 2.0, 3.0], pixels[1]])
    with pytest.raises(InputError, match="must be a CameraModel"):
        triangulate([camera1, "camera2"], pixels)  # type: ignore[list-item]
    with pytest.raises(InputError, match="coincide"):
        triangulate([camera1, camera1], [pixels[0], pixels[0]])
    # pixels consistent only with a point behind camera1 (12 m behind it, 18 m before camera2)
    behind = np.array([30.0, 0.0, 5.5])
    h = [camera.P @ np.append(behind, 1.0) for camera in cameras]
    with pytest.raises(InputError, match=r"behind camera\(s\) \['camera1'\]"):
        triangulate(cameras, [x[:2] / x[2] for x in h])
    with pytest.raises(InputError, match=r"initial .* is behind camera"):
        refine_point(cameras, pixels, behind)
    with pytest.raises(InputError, match=r"initial must be a finite point of shape \(3,\)"):
        refine_point(cameras, pixels, [1.0, 2.0])
    with pytest.raises(InputError, match="iterations must be an int"):
        refine_point(cameras, pixels, [1.0, 2.0, 3.0], iterations=-1)
    origin = pixels[0]
    with pytest.raises(InputError, match="metres_per_pixel must be a finite number > 0"):
        orthographic_fusion(pixels[0], pixels[1], origin, origin, metres_per_pixel=0.0)
    with pytest.raises(InputError, match="origin2 must be finite"):
        orthographic_fusion(pixels[0], pixels[1], origin, [np.inf, 1.0])
    with pytest.raises(InputError, match="same shape"):
        orthographic_fusion(pixels[0], [pixels[1], pixels[1]], origin, origin)
    with pytest.raises(InputError, match=r"origin1 must have shape \(2,\)"):
        orthographic_fusion(pixels[0], pixels[1], [origin, origin], origin)


def test_two_views_in_floats_give_the_general_paths_point(rng: np.random.Generator) -> None:
    """The two-view fast path reaches the point DLT + Gauss–Newton (numpy) reaches."""
    above = CameraModel.from_vertical_fov(
        "above", 640, 480, FOVY, [1, 2, 30], [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    )
    camera1, camera2 = world_cameras()
    taken = 0
    for cameras in ((camera1, camera2), (camera2, camera1), (camera1, above)):
        for point in random_points(rng, 200):
            noise = rng.choice([0.0, 0.3, 3.0])
            pixels = [p + rng.normal(0.0, noise, 2) for p in views(cameras, point)]
            general = refine_point(cameras, pixels, triangulate_dlt(cameras, pixels))
            fast = _two_views(cameras, pixels)
            if fast is None:
                continue
            taken += 1
            assert np.linalg.norm(fast.point - general) <= 1e-7  # where each one stops
            assert fast.reprojection_rms_px**2 * 2 == pytest.approx(
                reprojection_cost(cameras, pixels, general), rel=1e-9, abs=1e-18
            )
            assert triangulate(cameras, pixels).point.tolist() == fast.point.tolist()
    assert taken >= 590  # the fast path is the one taken
    # tuples and lists of numbers take it too; anything else is left to the checks
    pixels = views((camera1, camera2), [1.0, 2.0, 3.0])
    assert _two_views((camera1, camera2), [tuple(p) for p in pixels]) is not None
    assert _two_views((camera1, camera2), [p[None, :] for p in pixels]) is None
    assert _two_views((camera1, camera2), [pixels[0], [np.nan, 1.0]]) is None
