"""Camera placements (the scenario's cameras) and lens distortion in the camera model: the
rotation a placement gives, OpenCV's distortion model against OpenCV itself, its inverse, and
every way a placement can be wrong."""

import math

import cv2
import numpy as np
import pytest

from ivr_pin.camera import CameraModel
from ivr_pin.camera_placement import ORIGINAL_CAMERAS, CameraPlacement
from ivr_pin.errors import InputError


def random_placement(rng: np.random.Generator, distortion: bool = False) -> CameraPlacement:
    position = rng.uniform(-20, 20, 3)
    look_at = position + rng.normal(size=3) * rng.uniform(1, 20)
    up = rng.normal(size=3)
    height = int(rng.integers(64, 1200))
    radial = (
        (float(rng.uniform(-0.08, 0.08)), float(rng.uniform(-0.01, 0.01))) if distortion else ()
    )
    return CameraPlacement(
        "c",
        tuple(position),
        tuple(look_at),
        tuple(up),
        # wide lenses with strong barrel distortion fold: keep the distorted ones narrower
        float(rng.uniform(30, 70 if distortion else 100)),
        (int(height * rng.uniform(0.5, 2.0)), height),
        radial,
    )


def test_a_placement_looks_at_its_point_with_its_up_showing_up(rng: np.random.Generator) -> None:
    for _ in range(200):
        placement = random_placement(rng)
        camera = placement.model()
        R = camera.R
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(camera.position, placement.position, atol=1e-9)
        centre = camera.project(np.array(placement.look_at))
        np.testing.assert_allclose(
            centre, [(camera.width - 1) / 2, (camera.height - 1) / 2], atol=1e-6
        )
        # a point a little along up from the look-at point shows higher (smaller v), not sideways
        up = np.array(placement.up) / np.linalg.norm(placement.up)
        along = up - (up @ R[2]) * R[2]
        above = camera.project(np.array(placement.look_at) + 1e-3 * along / np.linalg.norm(along))
        assert above[1] < centre[1]
        assert abs(above[0] - centre[0]) < 1e-6 * camera.K[0, 0]
        focal = camera.height / 2 / math.tan(math.radians(placement.fovy_deg) / 2)
        np.testing.assert_allclose(camera.K[[0, 1], [0, 1]], [focal, focal])


def test_the_original_placements_are_the_original_cameras() -> None:
    camera1, camera2 = (p.model() for p in ORIGINAL_CAMERAS)
    np.testing.assert_allclose(camera1.R, [[0, 1, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(camera2.R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(camera1.position, [18, 0, 5.5])
    np.testing.assert_allclose(camera2.position, [0, -18, 5.5])
    for camera in (camera1, camera2):
        assert (camera.width, camera.height) == (800, 800) and not camera.distorted
        assert camera.K[1, 1] == pytest.approx(400 / math.tan(math.radians(40)), rel=1e-15)


def test_distorted_projection_is_opencvs(rng: np.random.Generator) -> None:
    for _ in range(100):
        camera = random_placement(rng).model()
        coefficients = rng.normal(0, [0.1, 0.02, 0.002, 0.002, 0.005])
        distorted = CameraModel(
            "d", camera.width, camera.height, camera.K, camera.R, camera.t, coefficients
        )
        points = camera.position + (camera.R.T @ rng.uniform([-1, -1, 2], [1, 1, 30], (50, 3)).T).T
        expected, _ = cv2.projectPoints(
            points, cv2.Rodrigues(camera.R)[0], camera.t, camera.K, coefficients
        )
        np.testing.assert_allclose(distorted.project(points), expected.reshape(-1, 2), atol=1e-8)
        assert distorted.distorted and not distorted.pinhole.distorted
        np.testing.assert_array_equal(distorted.pinhole.P, distorted.P)


def test_undistort_inverts_the_distortion_across_the_image(rng: np.random.Generator) -> None:
    for _ in range(100):
        placement = random_placement(rng, distortion=True)
        camera = placement.model()
        corners = np.array([[0, 0], [camera.width - 1, camera.height - 1]], dtype=float)
        pixels = rng.uniform(corners[0], corners[1], (200, 2))
        pixels = np.vstack([pixels, corners])
        ideal = camera.undistort(pixels)
        # the ideal pixels' rays, projected through the distortion, land where they started
        rays = np.column_stack([ideal, np.ones(len(ideal))]) @ np.linalg.inv(camera.K).T
        points = camera.position + 10.0 * rays @ camera.R
        np.testing.assert_allclose(camera.project(points), pixels, atol=1e-7)


def test_a_camera_without_distortion_is_its_own_pinhole(rng: np.random.Generator) -> None:
    camera = random_placement(rng).model()
    assert camera.pinhole is camera
    pixels = rng.uniform(0, 500, (10, 2))
    np.testing.assert_array_equal(camera.undistort(pixels), pixels)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"look_at": (18.0, 0.0, 5.5)}, "is the camera's own position"),
        ({"up": (-1.0, 0.0, 0.0)}, "must not be zero or along the optical axis"),
        ({"up": (0.0, 0.0, 0.0)}, "must not be zero or along the optical axis"),
        ({"position": (math.nan, 0.0, 0.0)}, "position must be 3 finite numbers"),
        ({"look_at": (1.0, 2.0)}, "look_at must be 3 finite numbers"),
        ({"fovy_deg": 180.0}, r"fovy_deg must be in \(0, 180\)"),
        ({"fovy_deg": 0.0}, r"fovy_deg must be in \(0, 180\)"),
        ({"resolution": (0, 800)}, "resolution must be two whole numbers"),
        ({"resolution": (800.0, 800)}, "resolution must be two whole numbers"),
        ({"resolution": (5000, 800)}, "resolution must be two whole numbers"),
        ({"radial_distortion": (0.1, 0.0, 0.0, 0.0)}, "at most 3 finite coefficients"),
        ({"radial_distortion": (math.inf,)}, "at most 3 finite coefficients"),
        ({"radial_distortion": (-0.35,)}, "folds the image before its corners"),
        ({"name": ""}, "non-empty name"),
    ],
)
def test_a_bad_placement_is_refused(change: dict[str, object], message: str) -> None:
    values: dict[str, object] = {
        "name": "camera1",
        "position": (18.0, 0.0, 5.5),
        "look_at": (0.0, 0.0, 5.5),
    }
    values.update(change)
    with pytest.raises(InputError, match=message):
        CameraPlacement(**values)  # type: ignore[arg-type]


def test_bad_distortion_coefficients_and_pixels_are_refused() -> None:
    with pytest.raises(InputError, match="at most 5 finite coefficients"):
        CameraModel("c", 10, 10, np.eye(3), np.eye(3), np.zeros(3), np.zeros(6))
    camera = CameraModel("c", 10, 10, np.eye(3), np.eye(3), np.zeros(3), np.array([0.1]))
    np.testing.assert_array_equal(camera.distortion, [0.1, 0, 0, 0, 0])
    with pytest.raises(InputError, match="with NaN or infinity"):
        camera.undistort([np.nan, 1.0])
    with pytest.raises(InputError, match=r"shape \(3,\)"):
        camera.undistort(np.zeros(3))
