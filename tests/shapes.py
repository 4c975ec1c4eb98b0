"""Test helpers: boolean masks of discs and turned rectangles, rasterised by pixel centres."""

import numpy as np
import numpy.typing as npt


def disc_mask(
    shape: tuple[int, int], centre: npt.ArrayLike, radius: float
) -> npt.NDArray[np.bool_]:
    """The pixels whose centres lie within ``radius`` (px) of ``centre`` (u, v)."""
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    cx, cy = np.asarray(centre, dtype=float)
    inside: npt.NDArray[np.bool_] = (xx - cx) ** 2 + (yy - cy) ** 2 <= radius**2
    return inside


def box_mask(
    shape: tuple[int, int], centre: npt.ArrayLike, size: tuple[float, float], angle: float
) -> npt.NDArray[np.bool_]:
    """A w × h rectangle turned by ``angle`` degrees (as cv2.boxPoints turns one)."""
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    cx, cy = np.asarray(centre, dtype=float)
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    along = (xx - cx) * c + (yy - cy) * s
    across = -(xx - cx) * s + (yy - cy) * c
    inside: npt.NDArray[np.bool_] = (np.abs(along) <= size[0] / 2) & (np.abs(across) <= size[1] / 2)
    return inside
