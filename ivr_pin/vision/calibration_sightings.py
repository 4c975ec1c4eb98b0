r"""The joint spheres in a calibration image: their centres, first without a camera model, then
refined with one.

A calibration (:mod:`ivr_pin.camera_calibration`) models each sighting as the centre of the
sphere's ellipse (:mod:`~ivr_pin.vision.silhouette`). Without a camera model
(:func:`sphere_sightings`), the centre is that of a circle fitted to the sphere's outline (the
trimmed fit of :mod:`~ivr_pin.vision.circle_fit`, which leaves out where a link crosses it):
for a whole ellipse, by symmetry, its centre. An outline cut by a link is not symmetric, and a
circle fitted to what is left of an ellipse leans towards it (the red sphere, small and far off
the image's centre, by 0.1 px RMS in this world's views). Once the cameras are roughly known,
:func:`refined_centre` undoes the camera's lens on the outline's points (where it has one: a
distorted ellipse is no ellipse), takes the ellipse's axes from the camera, squeezes the
outline into a circle by :math:`S = I - (1 - \rho)\,n n^T` (:math:`\rho` the axes' ratio,
:math:`n` the radial direction), fits the circle, maps its centre back (an affine map keeps
centres) and puts it through the lens again: the image of the ray through the ellipse's
centre, which is what the calibration models.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.vision.blob import Blob, blob_edges
from ivr_pin.vision.circle_fit import fit_arc
from ivr_pin.vision.segmentation import find_blobs
from ivr_pin.vision.silhouette import sphere_silhouette

MIN_ARC = 0.7
"""The least share of its circle a sphere's outline must follow to be a sighting."""
MIN_FILL = 0.7
"""The least ratio of a sphere's blob's area to its fitted circle's: less is a sphere mostly
hidden by something in front (the cut ones above it are centred as well as whole ones, to
0.07 px median in this world's views)."""
BORDER_PX = 2
"""A blob this close to the image's border may be cut by it: not a sighting."""


@dataclass(frozen=True, eq=False)
class Sighting:
    """One joint sphere as one image shows it.

    Attributes:
        centre: (2,) px, the fitted circle's centre.
        blob: the sphere's blob, for :func:`refined_centre`.
    """

    centre: FloatArray
    blob: Blob


def sphere_sightings(image: npt.NDArray[np.uint8]) -> dict[str, Sighting]:
    """The joint spheres ``image`` shows well enough to calibrate by, by colour.

    A sphere counts when its colour's largest blob keeps clear of the image's border by
    :data:`BORDER_PX`, its outline follows at least :data:`MIN_ARC` of the fitted circle and
    the blob fills at least :data:`MIN_FILL` of it.
    """
    height, width = image.shape[:2]
    found = {}
    blobs = find_blobs(image, JOINT_SPHERES)
    for colour in JOINT_SPHERES:
        candidates = blobs.get(colour, [])
        if not candidates:
            continue
        blob = candidates[0]
        x, y, w, h = blob.bbox
        inside = x >= BORDER_PX and x + w <= width - BORDER_PX
        if not (inside and y >= BORDER_PX and y + h <= height - BORDER_PX):
            continue
        circle = fit_arc(blob_edges(blob))
        if circle is None or circle.arc < MIN_ARC:
            continue
        if blob.area < MIN_FILL * math.pi * circle.radius**2:
            continue
        found[colour] = Sighting(np.asarray(circle.centre, dtype=np.float64), blob)
    return found


def refined_centre(
    blob: Blob, camera: CameraModel, centre: FloatArray, radius: float
) -> FloatArray | None:
    """The image, through ``camera``'s lens, of the centre of the ellipse of a sphere (centre
    (3,) m, base frame, radius m), from its ``blob``, with the ellipse's shape from the camera
    (the module's squeeze); None where the camera cannot see the whole sphere or the fit fails.
    """
    silhouette = sphere_silhouette(camera.pinhole, centre, radius)
    if silhouette is None:
        return None
    ratio = silhouette.tangential_semi_axis / silhouette.radial_semi_axis
    n = silhouette.radial
    points = camera.undistort(blob_edges(blob))
    squeezed = points - np.outer((1.0 - ratio) * (points @ n), n)
    circle = fit_arc(squeezed)
    if circle is None:
        return None
    fitted = np.asarray(circle.centre, dtype=np.float64)
    unsqueezed = fitted + (1.0 / ratio - 1.0) * float(fitted @ n) * n
    return camera.distort(unsqueezed)
