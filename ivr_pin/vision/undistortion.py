"""A distorted camera's images, resampled to the images its distortion-free pinhole would take.

Vision works in pinhole images: every fit (the spheres' circles, the outline, the projections of
the arm model) assumes straight rays through ``P``. A camera with lens distortion
(:attr:`~ivr_pin.camera.CameraModel.distortion`) has each image resampled first, bilinearly
(OpenCV's ``initUndistortRectifyMap`` and ``remap``, the map computed once), to the pixels of
:attr:`~ivr_pin.camera.CameraModel.pinhole`: the same intrinsics and pose, no distortion. Where
a pinhole pixel's ray falls outside the distorted image (the corners of a pincushion lens), the
image's nearest border pixel is repeated.
"""

from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel


@dataclass(frozen=True, eq=False)
class Undistortion:
    """The resampling of one camera's images to its pinhole's.

    Attributes:
        camera: the distorted camera.
        maps: OpenCV's fixed-point ``remap`` maps, pinhole pixel to distorted pixel.
    """

    camera: CameraModel
    maps: tuple[npt.NDArray[np.int16], npt.NDArray[np.uint16]] = field(init=False)

    def __post_init__(self) -> None:
        camera = self.camera
        first, second = cv2.initUndistortRectifyMap(
            camera.K,
            camera.distortion,
            None,
            camera.K,
            (camera.width, camera.height),
            cv2.CV_16SC2,
        )
        object.__setattr__(self, "maps", (first, second))

    def image(self, image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
        """The pinhole's image ``(height, width, 3)`` from the camera's own."""
        pinhole = cv2.remap(
            image, self.maps[0], self.maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return np.asarray(pinhole, dtype=np.uint8)
