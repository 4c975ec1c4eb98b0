r"""The image of a sphere under a pinhole camera: an ellipse, not a circle, and not centred on
the image of the sphere's centre.

A sphere of radius R whose centre is at X in the camera frame (distance d = |X|) is seen as
the cone of rays at angle :math:`\alpha = \arcsin(R/d)` around the ray to X, which makes the
angle θ with the optical axis. The cone meets the image plane in an ellipse whose major axis
points radially, along n, away from the principal point c; with f the focal length (px),

.. math::
    a &= \frac{f}{2}\,\bigl(\tan(\theta + \alpha) - \tan(\theta - \alpha)\bigr)
        \quad\text{(radial semi-axis)}, \\
    b &= \frac{f \sin\alpha}{\sqrt{\cos^2\theta - \sin^2\alpha}}
        \quad\text{(tangential semi-axis)}, \\
    e &= c + \frac{f}{2}\,\bigl(\tan(\theta + \alpha) + \tan(\theta - \alpha)\bigr)\, n
        \quad\text{(its centre)},

while the sphere's centre projects to :math:`c + f \tan\theta\, n`. Off the axis a > b ≈ f R/z
and e lies outward of the projected centre: in this world's 800 × 800 views, for the red joint
sphere 200 px off centre, a is 8 % larger than f R / z. Fitting a circle of radius f R / z to a
partly hidden silhouette then pulls the centre towards the visible arc by a sizeable part of a
pixel; :func:`sphere_image_centre` instead maps the outline by the affine stretch that makes
this ellipse a circle of radius b, fits that circle, and maps its centre back (affine maps keep
centres), then steps from e to the projected centre.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.joint_vectors import FloatArray


@dataclass(frozen=True, eq=False)
class SphereSilhouette:
    """The ellipse that a sphere makes in one camera's image, px.

    Attributes:
        centre: (2,) the ellipse's centre e.
        projected_centre: (2,) the image of the sphere's centre.
        radial: (2,) unit vector n of the major axis (away from the principal point).
        radial_semi_axis: a.
        tangential_semi_axis: b (≤ a).
    """

    centre: FloatArray
    projected_centre: FloatArray
    radial: FloatArray
    radial_semi_axis: float
    tangential_semi_axis: float


def sphere_silhouette(
    camera: CameraModel, centre: FloatArray, radius: float
) -> SphereSilhouette | None:
    """The ellipse of a sphere (centre (3,) m in the world frame, radius m) in ``camera``.

    Assumes square pixels (fx = fy; the World's cameras have them) and uses fy.

    Returns:
        The silhouette, or None when the camera cannot see the whole sphere in front of it (the
        camera inside the sphere, or the cone reaching 90° off the optical axis).
    """
    return sphere_silhouettes(camera, np.reshape(centre, (1, 3)), np.array([radius]))[0]


def sphere_silhouettes(
    camera: CameraModel, centres: FloatArray, radii: FloatArray
) -> list[SphereSilhouette | None]:
    """:func:`sphere_silhouette` of k spheres at once: centres (k, 3) m, radii (k,) m."""
    local = centres @ camera.R.T + camera.t
    distance = np.linalg.norm(local, axis=1)
    off_axis = np.hypot(local[:, 0], local[:, 1])
    theta = np.arctan2(off_axis, local[:, 2])
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.arcsin(np.minimum(radii / distance, 1.0))
        seen = (distance > radii) & (radii > 0) & (local[:, 2] > 0) & (theta + alpha < np.pi / 2)
        near, far = np.tan(theta - alpha), np.tan(theta + alpha)
        tangential = np.sin(alpha) / np.sqrt(np.cos(theta) ** 2 - np.sin(alpha) ** 2)
        radial = np.where(
            off_axis[:, None] > 0, local[:, :2] / off_axis[:, None], np.array([1.0, 0.0])
        )
    focal = float(camera.K[1, 1])
    principal = camera.K[:2, 2]
    silhouettes: list[SphereSilhouette | None] = []
    for i in range(len(local)):
        if not seen[i]:
            silhouettes.append(None)
            continue
        silhouettes.append(
            SphereSilhouette(
                centre=principal + focal * (far[i] + near[i]) / 2 * radial[i],
                projected_centre=principal + focal * math.tan(theta[i]) * radial[i],
                radial=radial[i],
                radial_semi_axis=focal * float(far[i] - near[i]) / 2,
                tangential_semi_axis=focal * float(tangential[i]),
            )
        )
    return silhouettes


CircleFit = Callable[[FloatArray, float], FloatArray | None]
"""Fits a circle of a given radius (px) to outline points (M, 2) px; its centre (2,) or None."""


def sphere_image_centre(
    points: FloatArray, expected: SphereSilhouette, fit_circle: CircleFit
) -> FloatArray | None:
    r"""The image of a sphere's centre, px, from points (M, 2) px of its (maybe cut) outline.

    ``expected`` is the silhouette predicted from a nearby estimate of the sphere's position:
    its axes and the step from e to the projected centre change slowly with position, so
    they are taken from it, while the centre comes from the points. With
    :math:`S = I - (1 - b/a)\,n n^T`, the points :math:`S p` lie on a circle of radius b;
    ``fit_circle`` (e.g. the trimmed fit of :mod:`~ivr_pin.vision.circle_fit`) finds its centre
    c′, and the result is :math:`S^{-1} c' + (\text{projected centre} - e)` of ``expected``.

    Returns:
        (2,) px, or None when ``fit_circle`` finds no circle.
    """
    n = expected.radial
    ratio = expected.tangential_semi_axis / expected.radial_semi_axis
    along = points @ n
    squeezed = points - np.outer((1.0 - ratio) * along, n)
    centre = fit_circle(squeezed, expected.tangential_semi_axis)
    if centre is None:
        return None
    ellipse_centre = centre + (1.0 / ratio - 1.0) * float(centre @ n) * n
    image: FloatArray = ellipse_centre + (expected.projected_centre - expected.centre)
    return image
