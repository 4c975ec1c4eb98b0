r"""Where a camera stands and what lens it has, as a user writes it: the scenario's cameras.

A :class:`CameraPlacement` is what a scenario file says about one camera (its position, the
point it looks at, which way is up, its field of view, its resolution, its lens distortion);
:meth:`CameraPlacement.model` is the :class:`~ivr_pin.camera.CameraModel` it gives, the true
camera of the simulated world. The world renders every placement's view; perception is given
camera models, the true ones or calibrated ones (``ivr-pin calibrate``).

Frames: positions are in the arm's base frame (joint 1, 0.5 m above the floor), metres, as in
the rest of a scenario. The camera looks from ``position`` towards ``look_at``; the image's
``v`` axis points down along ``-up`` as seen by the camera and ``u`` to its right:

.. math::
    z_c = \frac{a - p}{\lVert a - p \rVert}, \quad
    x_c = \frac{z_c \times u}{\lVert z_c \times u \rVert}, \quad
    y_c = z_c \times x_c, \qquad R = [x_c\; y_c\; z_c]^T

for position :math:`p`, look-at point :math:`a` and up vector :math:`u` (OpenCV's axes: x right,
y down, z forward). Square pixels, the principal point at the image centre, the vertical field
of view ``fovy`` giving :math:`f = (h / 2) / \tan(\text{fovy} / 2)`.
"""

import math
from dataclasses import dataclass

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

MAX_RESOLUTION = 4096
"""px: the largest image side a placement may ask for (the renderer's buffer grows to fit)."""
MAX_DISTORTION_TERMS = 3
"""Radial coefficients a placement may give: k1, k2, k3 (OpenCV's)."""
_FOLD_SAMPLES = 4096


@dataclass(frozen=True)
class CameraPlacement:
    """One camera of a scenario: where, looking where, with what lens.

    Attributes:
        name: the camera's name (the images, the faults and the camera files use it).
        position: the camera centre in the base frame, m.
        look_at: a point on the optical axis in front of the camera, base frame, m.
        up: the direction that shows as up in the image (``-v``); not along the optical axis.
        fovy_deg: the vertical field of view of the distortion-free camera, degrees, in (0, 180).
        resolution: (width, height), px.
        radial_distortion: OpenCV's radial coefficients ``(k1[, k2[, k3]])``; empty for none.

    Raises:
        InputError: a non-finite number, the look-at point at the camera, ``up`` along the
            optical axis or zero, a field of view outside (0, 180)°, a resolution outside
            1..:data:`MAX_RESOLUTION`, more than :data:`MAX_DISTORTION_TERMS` coefficients, a
            distortion that folds the image (its radius not increasing out to the image's
            corners: rays beyond the fold would show twice).
    """

    name: str
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fovy_deg: float = 80.0
    resolution: tuple[int, int] = (800, 800)
    radial_distortion: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise InputError(f"a camera needs a non-empty name; got {self.name!r}")
        for attribute in ("position", "look_at", "up"):
            value = np.asarray(getattr(self, attribute), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise InputError(
                    f"camera {self.name!r}: {attribute} must be 3 finite numbers (m); "
                    f"got {getattr(self, attribute)!r}"
                )
            object.__setattr__(self, attribute, tuple(float(v) for v in value))
        axis = np.subtract(self.look_at, self.position)
        if np.linalg.norm(axis) < 1e-9:
            raise InputError(
                f"camera {self.name!r}: look_at {self.look_at} is the camera's own position"
            )
        up = np.asarray(self.up)
        if np.linalg.norm(np.cross(axis / np.linalg.norm(axis), up)) < 1e-6 * max(
            1.0, float(np.linalg.norm(up))
        ):
            raise InputError(
                f"camera {self.name!r}: up {self.up} must not be zero or along the optical "
                f"axis (from {self.position} to {self.look_at})"
            )
        if not (math.isfinite(self.fovy_deg) and 0.0 < self.fovy_deg < 180.0):
            raise InputError(
                f"camera {self.name!r}: fovy_deg must be in (0, 180) degrees; got {self.fovy_deg!r}"
            )
        width, height = self.resolution
        if not all(
            isinstance(v, int | np.integer) and 1 <= v <= MAX_RESOLUTION for v in (width, height)
        ):
            raise InputError(
                f"camera {self.name!r}: resolution must be two whole numbers of pixels in "
                f"1..{MAX_RESOLUTION} (width, height); got {self.resolution!r}"
            )
        object.__setattr__(self, "resolution", (int(width), int(height)))
        coefficients = tuple(float(k) for k in self.radial_distortion)
        if len(coefficients) > MAX_DISTORTION_TERMS or not all(
            math.isfinite(k) for k in coefficients
        ):
            raise InputError(
                f"camera {self.name!r}: radial_distortion must be at most "
                f"{MAX_DISTORTION_TERMS} finite coefficients (k1, k2, k3); got "
                f"{self.radial_distortion!r}"
            )
        object.__setattr__(self, "radial_distortion", coefficients)
        if any(coefficients):
            _check_one_to_one(self)

    @property
    def rotation(self) -> FloatArray:
        """(3, 3) rotation from the base frame to the camera frame (OpenCV axes)."""
        forward = np.subtract(self.look_at, self.position)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        return np.array([right, np.cross(forward, right), forward])

    @property
    def distortion(self) -> FloatArray:
        """OpenCV's five distortion coefficients ``(k1, k2, p1, p2, k3)`` of the lens."""
        k = (*self.radial_distortion, 0.0, 0.0, 0.0)
        return np.array([k[0], k[1], 0.0, 0.0, k[2]])

    def model(self) -> CameraModel:
        """The camera model this placement gives: the world's true camera."""
        width, height = self.resolution
        pinhole = CameraModel.from_vertical_fov(
            self.name, width, height, math.radians(self.fovy_deg), self.position, self.rotation
        )
        return CameraModel(
            self.name, width, height, pinhole.K, pinhole.R, pinhole.t, self.distortion
        )

    def with_resolution(self, resolution: tuple[int, int]) -> "CameraPlacement":
        """The same placement and field of view at another resolution, px."""
        return CameraPlacement(
            self.name,
            self.position,
            self.look_at,
            self.up,
            self.fovy_deg,
            resolution,
            self.radial_distortion,
        )


def _check_one_to_one(placement: "CameraPlacement") -> None:
    """Raise unless the distorted radius ``r (1 + k1 r² + k2 r⁴ + k3 r⁶)`` of an ideal ray
    increases until it passes the image corner's radius (normalised), so that every pixel of
    the lens's image sees one ray."""
    width, height = placement.resolution
    focal = (height / 2) / math.tan(math.radians(placement.fovy_deg) / 2)
    corner_radius = math.hypot(width, height) / 2 / focal
    k1, k2, k3 = (*placement.radial_distortion, 0.0, 0.0, 0.0)[:3]
    r = np.linspace(0.0, 10.0 * max(corner_radius, 1.0), _FOLD_SAMPLES)
    r2 = r * r
    distorted = r * (1 + r2 * (k1 + r2 * (k2 + r2 * k3)))
    slope = 1 + r2 * (3 * k1 + r2 * (5 * k2 + r2 * 7 * k3))
    reached = np.flatnonzero(distorted >= corner_radius)
    if reached.size == 0 or np.any(slope[: reached[0] + 1] <= 0):
        raise InputError(
            f"camera {placement.name!r}: the radial distortion {placement.radial_distortion} "
            f"folds the image before its corners (normalised radius {corner_radius:.3f}): "
            "rays beyond the fold would show twice; give smaller coefficients"
        )


ORIGINAL_CAMERAS = (
    CameraPlacement("camera1", position=(18.0, 0.0, 5.5), look_at=(0.0, 0.0, 5.5)),
    CameraPlacement("camera2", position=(0.0, -18.0, 5.5), look_at=(0.0, 0.0, 5.5)),
)
"""The original world's two cameras (docs/original-world.md): 18 m from the base axis, 6 m above
the floor, looking along −x (image ``u`` along +y) and +y (``u`` along +x), 80° vertical field
of view, 800 × 800 px, no distortion."""
