"""What perception saw, drawn on a camera image: for videos and the README's pictures.

On a copy of one view: the fitted arm (its joint spheres at the estimated q, projected, joined
by lines), the orange sphere's and the box's detections in this view (a circle and a square at
their image centres), and the filtered sphere position projected (a cross). Drawing only; no
simulator here.
"""

import itertools
import math

import cv2
import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.model import JOINT_SPHERES, ArmModel
from ivr_pin.runs.video import RgbImage
from ivr_pin.vision.perception import Estimate

ARM_COLOUR = (255, 255, 255)
SPHERE_COLOUR = (0, 255, 255)
BOX_COLOUR = (255, 0, 255)
TARGET_COLOUR = (255, 255, 0)


def draw_detections(
    image: RgbImage, estimate: Estimate, camera: CameraModel, arm: ArmModel
) -> RgbImage:
    """A copy of ``image`` (RGB) with ``estimate`` drawn as ``camera`` would see it."""
    canvas = np.ascontiguousarray(image).copy()
    positions = arm.frame_positions(estimate.q)
    joints = camera.project(np.array([positions[name] for name in JOINT_SPHERES]))
    points = [_pixel(p) for p in joints]
    for start, end in itertools.pairwise(points):
        if start is not None and end is not None:
            cv2.line(canvas, start, end, ARM_COLOUR, 1, cv2.LINE_AA)
    for point in points:
        if point is not None:
            cv2.circle(canvas, point, 3, ARM_COLOUR, cv2.FILLED, cv2.LINE_AA)
    view = estimate.views.get(camera.name)
    if view is not None:
        sphere = _pixel(view.sphere_centre)
        if sphere is not None:
            radius = view.sphere_radius if math.isfinite(view.sphere_radius) else 10.0
            cv2.circle(canvas, sphere, max(2, round(radius)), SPHERE_COLOUR, 1, cv2.LINE_AA)
        box = _pixel(view.box_centre)
        if box is not None:
            corner = (box[0] - 8, box[1] - 8)
            cv2.rectangle(canvas, corner, (box[0] + 8, box[1] + 8), BOX_COLOUR, 1, cv2.LINE_AA)
    if np.all(np.isfinite(estimate.sphere.position)):
        target = _pixel(camera.project(estimate.sphere.position))
        if target is not None:
            cv2.drawMarker(canvas, target, TARGET_COLOUR, cv2.MARKER_CROSS, 14, 1, cv2.LINE_AA)
    return canvas


def _pixel(point: object) -> tuple[int, int] | None:
    """A finite (u, v) as OpenCV's integer point, or None."""
    if point is None:
        return None
    array = np.asarray(point, dtype=np.float64)
    if array.shape != (2,) or not np.all(np.isfinite(array)) or np.any(np.abs(array) > 1e5):
        return None
    return round(float(array[0])), round(float(array[1]))
