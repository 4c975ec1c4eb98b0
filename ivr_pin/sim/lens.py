r"""A camera's lens in the simulator: a distortion-free render, warped to the lens's image.

MuJoCo renders pinhole cameras only. A camera with radial distortion is rendered as a pinhole
with the same principal point, large enough to hold every ray the distorted image sees and at
:data:`SUPERSAMPLING` times its focal length, and each pixel of the lens's image then samples
the render bilinearly at its ray (OpenCV's ``remap``):

.. math::  (u_d, v_d) \mapsto c_r + s\,(K\,\mathrm{undistort}(K^{-1} (u_d, v_d, 1)) - c),

computed once per camera (``cv2.undistortPoints``, iterated to 1e-12 px). The factor is odd so
that the lens's pixel centres fall on the render's near the image's centre, and three so that a
pixel blends neighbours a third of a pixel away at most: measured on the joint spheres'
centres (20 calibration poses, a 960 × 720 view with k1 = −0.08), the lens's images place them
to 0.089 px RMS (0.058 median) against a pinhole view's 0.099 (0.060); rendered at the lens's
own scale, 0.19–0.22 px, and at twice it (pixel centres between the render's), biased 0.13 px
by the blending, which pulls a coloured outline towards a black link further than towards the
grey floor. The price: a distorted view draws nine times the pixels (136 ms a frame against
25 for the two original views, on this machine's llvmpipe). A camera without distortion
renders at its own size and is passed through untouched.
"""

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.camera_placement import MAX_RESOLUTION, CameraPlacement
from ivr_pin.errors import InputError

SUPERSAMPLING = 3
"""How many times finer than the lens's image its pinhole render is (1 where the finer render
would exceed :data:`~ivr_pin.camera_placement.MAX_RESOLUTION`)."""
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
        scale: how many times finer the render is than the lens's image (1 without
            distortion; :data:`SUPERSAMPLING` where it fits).
        maps: OpenCV's ``remap`` maps (nearest neighbour) from the lens's image to the
            render, or ``None`` without distortion.

    Raises:
        InputError: a distortion whose render would exceed :data:`MAX_RESOLUTION`.
    """

    placement: CameraPlacement
    render_size: tuple[int, int] = field(init=False)
    render_fovy_deg: float = field(init=False)
    scale: int = field(init=False)
    maps: tuple[npt.NDArray[np.int16], npt.NDArray[np.uint16]] | None = field(init=False)

    def __post_init__(self) -> None:
        placement = self.placement
        width, height = placement.resolution
        if not any(placement.radial_distortion):
            object.__setattr__(self, "render_size", (width, height))
            object.__setattr__(self, "render_fovy_deg", placement.fovy_deg)
            object.__setattr__(self, "scale", 1)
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
        scale = SUPERSAMPLING
        if max(render_width, render_height) * scale > MAX_RESOLUTION:
            scale = 1
        render_width, render_height = scale * render_width, scale * render_height
        if max(render_width, render_height) > MAX_RESOLUTION:
            raise InputError(
                f"camera {placement.name!r}: its distortion {placement.radial_distortion} needs "
                f"a {render_width} × {render_height} render, beyond {MAX_RESOLUTION} px; "
                "give a smaller distortion or field of view"
            )
        u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height))
        grid = np.column_stack([u.ravel(), v.ravel()])
        render_centre = np.array([(render_width - 1) / 2, (render_height - 1) / 2])
        source = render_centre + scale * (model.undistort(grid) - centre)
        maps = cv2.convertMaps(  # type: ignore[call-overload]
            source.astype(np.float32).reshape(height, width, 2),
            None,
            cv2.CV_16SC2,
            nninterpolation=False,
        )
        object.__setattr__(self, "render_size", (render_width, render_height))
        object.__setattr__(self, "scale", scale)
        object.__setattr__(
            self,
            "render_fovy_deg",
            math.degrees(2 * math.atan(render_height / 2 / (scale * focal))),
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
