"""Camera models against MuJoCo's rendering: placement, intrinsics, and rendered blob centroids."""

import math
from collections.abc import Iterator

import cv2
import mujoco
import numpy as np
import pytest

from ivr_pin.camera import CameraModel
from ivr_pin.sim import World
from segmentation import geom_ids, object_geoms

# OpenCV hue (0..180) of each colour, for the colour-threshold check of the RGB images
HUES = {"yellow": 30, "blue": 120, "green": 60, "red": 0, "sphere": 15, "box": 15}


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    with World(light_sweep=False) as world:
        yield world


def test_cameras_are_placed_and_aimed_as_in_the_original(world: World) -> None:
    cameras = world.camera_models()
    assert list(cameras) == ["camera1", "camera2"]
    focal = 400 / math.tan(math.radians(40))
    for camera in cameras.values():
        assert (camera.width, camera.height) == (800, 800)
        expected_k = np.array([[focal, 0, 399.5], [0, focal, 399.5], [0, 0, 1]])
        np.testing.assert_allclose(camera.K, expected_k)
        np.testing.assert_allclose(camera.R @ camera.R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(camera.R) == pytest.approx(1.0)
        np.testing.assert_allclose(camera.P, camera.K @ np.column_stack([camera.R, camera.t]))
    # floor-frame (18, 0, 6) and (0, -18, 6) are 0.5 m lower in the base frame
    np.testing.assert_allclose(cameras["camera1"].position, [18, 0, 5.5], atol=1e-12)
    np.testing.assert_allclose(cameras["camera2"].position, [0, -18, 5.5], atol=1e-12)
    # camera1 looks along -x with u along +y; camera2 along +y with u along +x; v downwards
    np.testing.assert_allclose(
        cameras["camera1"].R, [[0, 1, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-12
    )
    np.testing.assert_allclose(cameras["camera2"].R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    # the base origin, 18 m in front of both cameras at their height minus 5.5 m
    for camera in cameras.values():
        u, v = camera.project(np.zeros(3))
        assert u == pytest.approx(399.5)
        assert v == pytest.approx(399.5 + focal * 5.5 / 18)


def test_projection_of_points_behind_a_camera_is_nan(world: World) -> None:
    camera = world.camera_models()["camera1"]
    pixels = camera.project(np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 5.5]]))
    assert np.all(np.isfinite(pixels[0])) and np.all(np.isnan(pixels[1]))


def centroid(mask: np.ndarray) -> np.ndarray:
    moments = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    return np.array([moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]])


def colour_mask(image_rgb: np.ndarray, hue: int) -> np.ndarray:
    hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
    distance = np.abs(((hsv[..., 0].astype(int) - hue + 90) % 180) - 90)
    mask: np.ndarray = (distance <= 8) & (hsv[..., 1] >= 120) & (hsv[..., 2] >= 40)
    return mask


def test_rendered_blobs_are_where_the_camera_models_project_them(
    world: World, rng: np.random.Generator
) -> None:
    geoms = object_geoms(world.model)
    renderer = mujoco.Renderer(world.model, 800, 800)
    renderer.enable_segmentation_rendering()
    checked, errors = 0, []
    try:
        for _ in range(8):
            world.reset(rng.uniform(world.arm.lower, world.arm.upper), t=float(rng.uniform(0, 60)))
            truth = world.truth()
            centres = {**truth.joint_spheres, "sphere": truth.sphere, "box": truth.box}
            images = world.render()
            for name, camera in world.camera_models().items():
                visible = geom_ids(renderer, world, name)
                for obj, geom in geoms.items():
                    alone = geom_ids(renderer, world, name, only=geom) == geom
                    seen = visible == geom
                    touches_border = alone[[0, -1]].any() or alone[:, [0, -1]].any()
                    # the links leaving a sphere hide a thin rim of it: up to 3 % is not occlusion
                    if alone.sum() < 20 or touches_border or seen.sum() < 0.97 * alone.sum():
                        continue  # occluded, cut by the image border, or too small to measure
                    expected = camera.project(centres[obj])
                    errors.append(np.linalg.norm(centroid(seen) - expected))
                    # the RGB image shows the same blob: its colour-thresholded centroid
                    near = cv2.dilate(alone.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
                    coloured = colour_mask(images[name], HUES[obj]) & near
                    assert coloured.sum() >= 0.8 * alone.sum(), (obj, name)
                    errors.append(np.linalg.norm(centroid(coloured) - expected))
                    checked += 1
    finally:
        renderer.close()
    assert checked >= 40  # of 96 (object, camera) pairs: the test is not vacuous
    assert max(errors) <= 1.0, f"worst centroid error {max(errors):.2f} px"


def test_camera_model_rejects_bad_arrays() -> None:
    with pytest.raises(ValueError, match="R must be a finite array of shape"):
        CameraModel("c", 10, 10, np.eye(3), np.eye(2), np.zeros(3))
    with pytest.raises(ValueError, match="t must be a finite"):
        CameraModel("c", 10, 10, np.eye(3), np.eye(3), np.array([0.0, np.nan, 0.0]))
    camera = CameraModel("c", 10, 10, np.eye(3), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"shape \(3,\) or \(N, 3\)"):
        camera.project(np.zeros(4))
