"""A rendered sphere's silhouette against the predicted one."""

import math

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.vision.silhouette import sphere_silhouette

CAMERA = CameraModel.from_vertical_fov(
    "camera", 800, 800, math.radians(80), [18, 0, 5.5], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]
)


def test_a_rendered_sphere_sunk_in_the_floor() -> None:
    # the original motion at t = 7.4 s folds the arm down until the red sphere dips into the
    # floor: a third of its outline is the floor's. Fitted as its perspective silhouette its
    # centre is much nearer the projected centre than fitted as a circle of radius f R / z
    from ivr_pin.sim import World
    from ivr_pin.trajectories import original_joint_motion
    from ivr_pin.vision.segmentation import find_blobs
    from ivr_pin.vision.sphere_observation import sphere_centre

    with World() as world:
        world.reset(original_joint_motion()(7.4))
        images = world.render()
        cameras = world.camera_models()
        red = world.arm.frame_position(world.truth().q, "red")
    for name, camera in cameras.items():
        blob = max(find_blobs(images[name])["red"], key=lambda b: b.area)
        truth = camera.project(red)
        silhouette = sphere_silhouette(camera, red, 0.3)
        assert silhouette is not None
        depth = (camera.R @ red + camera.t)[2]
        circle = sphere_centre(blob, camera.K[1, 1] * 0.3 / depth)
        ellipse = sphere_centre(blob, silhouette)
        assert np.linalg.norm(ellipse - truth) < 0.3
        assert np.linalg.norm(circle - truth) > np.linalg.norm(ellipse - truth) + 0.1
