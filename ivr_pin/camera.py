r"""A calibrated pinhole camera as plain data, in OpenCV's conventions.

Camera axes: x right, y down, z forward (along the optical axis). Pixel coordinates (u, v) have
u to the right and v downwards, with pixel *centres* at integer coordinates, so the centre of
the top-left pixel is (0, 0) and the image centre of a W×H image is ((W − 1)/2, (H − 1)/2).

A point :math:`X` in the base frame maps to camera coordinates :math:`X_c = R X + t` and to
pixels by :math:`\lambda\,[u, v, 1]^T = K X_c = P\,[X; 1]` with :math:`P = K [R \mid t]`.
"""

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray


@dataclass(frozen=True, eq=False)
class CameraModel:
    """One calibrated camera: intrinsics, pose, image size. Arrays are read-only copies.

    Attributes:
        name: the camera's name in the world (``camera1``, ``camera2``).
        width: image width, px.
        height: image height, px.
        K: (3, 3) intrinsics: focal lengths fx, fy and principal point cx, cy, in px.
        R: (3, 3) rotation from the base frame to the camera frame.
        t: (3,) translation, m: ``X_c = R @ X + t``.
    """

    name: str
    width: int
    height: int
    K: FloatArray
    R: FloatArray
    t: FloatArray
    P: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        for attribute, shape in (("K", (3, 3)), ("R", (3, 3)), ("t", (3,))):
            value = np.array(getattr(self, attribute), dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise InputError(
                    f"camera {self.name!r}: {attribute} must be a finite array of shape {shape}; "
                    f"got {value!r}"
                )
            value.flags.writeable = False
            object.__setattr__(self, attribute, value)
        projection = self.K @ np.column_stack([self.R, self.t])
        projection.flags.writeable = False
        object.__setattr__(self, "P", projection)

    @classmethod
    def from_vertical_fov(
        cls,
        name: str,
        width: int,
        height: int,
        fovy: float,
        position: npt.ArrayLike,
        rotation: npt.ArrayLike,
    ) -> "CameraModel":
        """A camera with square pixels and a centred principal point.

        Args:
            name: the camera's name.
            width: image width, px.
            height: image height, px.
            fovy: vertical field of view, rad: ``fy = (height / 2) / tan(fovy / 2)``.
            position: the camera centre in the base frame, m.
            rotation: (3, 3) rotation from the base frame to the camera frame (OpenCV axes).
        """
        focal = (height / 2) / np.tan(fovy / 2)
        K = np.array(
            [[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]]
        )
        R = np.asarray(rotation, dtype=np.float64)
        return cls(name, width, height, K, R, -R @ np.asarray(position, dtype=np.float64))

    @property
    def position(self) -> FloatArray:
        """The camera centre in the base frame, m: ``-Rᵀ t``."""
        centre: FloatArray = -self.R.T @ self.t
        return centre

    def to_camera(self, points: npt.ArrayLike) -> FloatArray:
        """Camera-frame coordinates ``R X + t`` of base-frame points ``(3,)`` or ``(N, 3)``, m."""
        xyz = np.asarray(points, dtype=np.float64)
        if xyz.shape[-1:] != (3,) or xyz.ndim > 2:
            raise InputError(f"points must have shape (3,) or (N, 3); got {xyz.shape}")
        camera: FloatArray = xyz @ self.R.T + self.t
        return camera

    def project(self, points: npt.ArrayLike) -> FloatArray:
        """Pixel coordinates ``(u, v)`` of base-frame points ``(3,)`` or ``(N, 3)``.

        Points at or behind the camera (depth ≤ 0) have no image: they come out as NaN.
        """
        camera = self.to_camera(points)
        depth = camera[..., 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            pixels = (camera @ self.K.T)[..., :2] / depth
        pixels = np.where(depth > 0, pixels, np.nan)
        return pixels
