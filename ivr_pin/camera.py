r"""A calibrated pinhole camera as plain data, in OpenCV's conventions.

Camera axes: x right, y down, z forward (along the optical axis). Pixel coordinates (u, v) have
u to the right and v downwards, with pixel *centres* at integer coordinates, so the centre of
the top-left pixel is (0, 0) and the image centre of a W×H image is ((W − 1)/2, (H − 1)/2).

A point :math:`X` in the base frame maps to camera coordinates :math:`X_c = R X + t` and to
pixels by :math:`\lambda\,[u, v, 1]^T = K X_c = P\,[X; 1]` with :math:`P = K [R \mid t]`.

A camera may also have lens distortion, in OpenCV's model with coefficients
:math:`(k_1, k_2, p_1, p_2, k_3)`: the normalised point :math:`(x, y) = (X_c / Z_c, Y_c / Z_c)`,
:math:`r^2 = x^2 + y^2`, moves to

.. math::
    x' = x (1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + 2 p_1 x y + p_2 (r^2 + 2 x^2), \\
    y' = y (1 + k_1 r^2 + k_2 r^4 + k_3 r^6) + p_1 (r^2 + 2 y^2) + 2 p_2 x y,

before :math:`K` takes it to pixels. ``P`` is the distortion-free part: a distorted camera's
pixels are first undistorted (:meth:`CameraModel.undistort`) to the pixels of its
:attr:`CameraModel.pinhole`, where ``P`` holds.
"""

from dataclasses import dataclass, field

import cv2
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
        distortion: (5,) OpenCV's distortion coefficients ``(k1, k2, p1, p2, k3)``; zeros (the
            default) for an ideal pinhole. Fewer than five are padded with zeros.
        P: (3, 4) ``K [R | t]``, the projection of the distortion-free part.
    """

    name: str
    width: int
    height: int
    K: FloatArray
    R: FloatArray
    t: FloatArray
    distortion: FloatArray = field(default_factory=lambda: np.zeros(5))
    P: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        coefficients = np.array(self.distortion, dtype=np.float64).ravel()
        if coefficients.size > 5 or not np.all(np.isfinite(coefficients)):
            raise InputError(
                f"camera {self.name!r}: distortion must be at most 5 finite coefficients "
                f"(k1, k2, p1, p2, k3); got {self.distortion!r}"
            )
        object.__setattr__(self, "distortion", np.pad(coefficients, (0, 5 - coefficients.size)))
        for attribute, shape in (("K", (3, 3)), ("R", (3, 3)), ("t", (3,)), ("distortion", (5,))):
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
    def distorted(self) -> bool:
        """Whether the camera has lens distortion (any coefficient non-zero)."""
        return bool(np.any(self.distortion != 0.0))

    @property
    def pinhole(self) -> "CameraModel":
        """The same camera without its distortion (itself when it has none)."""
        if not self.distorted:
            return self
        return CameraModel(self.name, self.width, self.height, self.K, self.R, self.t)

    def distort(self, pixels: npt.ArrayLike) -> FloatArray:
        """The pixels ``(2,)`` or ``(N, 2)`` of this camera's image that see the rays its
        :attr:`pinhole` sees at ``pixels`` (the inverse of :meth:`undistort`).

        Raises:
            InputError: not of shape (2,) or (N, 2), or not finite.
        """
        uv = _checked_pixels(pixels)
        if not self.distorted:
            return uv.copy()
        rays = np.linalg.solve(
            self.K, np.column_stack([uv.reshape(-1, 2), np.ones(uv.size // 2)]).T
        ).T
        normalised = _distorted(rays[:, :2] / rays[:, 2:3], self.distortion)
        distorted: FloatArray = (normalised @ self.K[:2, :2].T + self.K[:2, 2]).reshape(uv.shape)
        return distorted

    def undistort(self, pixels: npt.ArrayLike) -> FloatArray:
        """The pixels ``(2,)`` or ``(N, 2)`` of this camera's image where its :attr:`pinhole`
        would see the same rays (the inverse of the distortion, iterated to 1e-12 px).

        Raises:
            InputError: not of shape (2,) or (N, 2), or not finite.
        """
        uv = _checked_pixels(pixels)
        if not self.distorted:
            return uv.copy()
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
        ideal = cv2.undistortPoints(
            uv.reshape(-1, 1, 2), self.K, self.distortion, R=None, P=self.K, criteria=criteria
        )
        undistorted: FloatArray = np.asarray(ideal, dtype=np.float64).reshape(uv.shape)
        return undistorted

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

        Points at or behind the camera (depth ≤ 0) have no image: they come out as NaN. A
        distorted camera's pixels carry its distortion (the module's model).
        """
        camera = self.to_camera(points)
        depth = camera[..., 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.distorted:
                camera = np.concatenate(
                    [_distorted(camera[..., :2] / depth, self.distortion), np.ones_like(depth)],
                    axis=-1,
                )
                depth = np.where(depth > 0, 1.0, depth)
            pixels = (camera @ self.K.T)[..., :2] / depth
        pixels = np.where(depth > 0, pixels, np.nan)
        return pixels


def _checked_pixels(pixels: npt.ArrayLike) -> FloatArray:
    """``pixels`` as a float array (2,) or (N, 2), or InputError naming what is wrong."""
    uv = np.asarray(pixels, dtype=np.float64)
    if uv.shape[-1:] != (2,) or uv.ndim > 2 or not np.all(np.isfinite(uv)):
        raise InputError(
            f"pixels must be finite, of shape (2,) or (N, 2); got shape {uv.shape}"
            f"{'' if np.all(np.isfinite(uv)) else ' with NaN or infinity'}"
        )
    checked: FloatArray = uv
    return checked


def _distorted(normalised: FloatArray, coefficients: FloatArray) -> FloatArray:
    """OpenCV's distortion (the module's model) of normalised image points ``(..., 2)``."""
    k1, k2, p1, p2, k3 = coefficients
    x, y = normalised[..., 0], normalised[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xy = x * y
    return np.stack(
        [
            x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x * x),
            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * xy,
        ],
        axis=-1,
    )
