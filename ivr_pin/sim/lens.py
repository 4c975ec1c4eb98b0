r"""A camera's lens in the simulator: a distortion-free render, warped to the lens's image.

MuJoCo renders pinhole cameras only. A camera with radial distortion is rendered as a pinhole
with the same focal length and principal point, large enough to hold every ray the distorted
image sees, and the image is then resampled (OpenCV's ``remap``, bilinear) at the pinhole
pixel of each distorted pixel:

.. math::  (u_d, v_d) \mapsto K\,\mathrm{undistort}(K^{-1} (u_d, v_d, 1)),

computed once per camera (``cv2.undistortPoints``, iterated to 1e-12 px). A camera without
distortion renders at its own size and is passed through untouched.
"""

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.camera_placement import MAX_RESOLUTION, CameraPlacement
from ivr_pin.errors import InputError

_BORDER_SAMPLES = 4096  # points along each image edge whose rays the render must hold
_INTERPOLATION_MARGIN = 2  # px beyond the outermost ray: bilinear sampling reads a neighbour


@dataclass(frozen=True, eq=False)
class Lens:
    """How the world renders one placement's view.

    Attributes:
        placement: the camera.
        render_size: (width, height) of the pinhole render, px (the placement's own without
            distortion).
        render_fovy_deg: the render's vertical field of view, degrees.
        maps: OpenCV's fixed-point ``remap`` maps from the lens's image to the render, or
            ``None`` without distortion.

    Raises:
        InputError: a distortion whose render would exceed :data:`MAX_RESOLUTION`.
    """

    placement: CameraPlacement
    render_size: tuple[int, int] = field(init=False)
    render_fovy_deg: float = field(init=False)
    maps: tuple[npt.NDArray[np.int16], npt.NDArray[np.uint16]] | None = field(init=False)

    def __post_init__(self) -> None:
        placement = self.placement
        width, height = placement.resolution
        if not any(placement.radial_distortion):
            object.__setattr__(self, "render_size", (width, height))
            object.__setattr__(self, "render_fovy_deg", placement.fovy_deg)
            object.__setattr__(self, "maps", None)
            return
        model = placement.model()
        focal = float(model.K[1, 1])
        border = _border_pixels(width, height)
        ideal = model.undistort(border)
        centre = np.array([(width - 1) / 2, (height - 1) / 2])
        reach = np.abs(ideal - centre).max(axis=0) + _INTERPOLATION_MARGIN
        pad = np.maximum(np.ceil(reach - centre), 0).astype(int)
        render_width, render_height = width + 2 * int(pad[0]), height + 2 * int(pad[1])
        if max(render_width, render_height) > MAX_RESOLUTION:
            raise InputError(
                f"camera {placement.name!r}: its distortion {placement.radial_distortion} needs "
                f"a {render_width} × {render_height} render, beyond {MAX_RESOLUTION} px; "
                "give a smaller distortion or field of view"
            )
        u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height))
        grid = np.column_stack([u.ravel(), v.ravel()])
        source = (model.undistort(grid) + pad).astype(np.float32).reshape(height, width, 2)
        maps = cv2.convertMaps(source, None, cv2.CV_16SC2)  # type: ignore[call-overload]
        object.__setattr__(self, "render_size", (render_width, render_height))
        object.__setattr__(
            self, "render_fovy_deg", math.degrees(2 * math.atan(render_height / 2 / focal))
        )
        object.__setattr__(self, "maps", (maps[0], maps[1]))

    def image(self, rendered: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
        """The lens's image ``(height, width, 3)`` from the render (itself without
        distortion)."""
        if self.maps is None:
            return rendered
        warped = cv2.remap(
            rendered, self.maps[0], self.maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return np.asarray(warped, dtype=np.uint8)


def _border_pixels(width: int, height: int) -> npt.NDArray[np.float64]:
    along_u = np.linspace(0, width - 1, _BORDER_SAMPLES)
    along_v = np.linspace(0, height - 1, _BORDER_SAMPLES)
    return np.vstack(
        [
            np.column_stack([along_u, np.zeros_like(along_u)]),
            np.column_stack([along_u, np.full_like(along_u, height - 1)]),
            np.column_stack([np.zeros_like(along_v), along_v]),
            np.column_stack([np.full_like(along_v, width - 1), along_v]),
        ]
    )
