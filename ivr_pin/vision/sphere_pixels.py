"""One frame's joint-sphere pixels from every camera, checked and stacked for the joint fit.

Pixels are in the OpenCV convention (``u`` to the right, ``v`` down), px; each camera's 3 × 4
projection matrix P = K [R | t] maps base-frame points (m) to them.
"""

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

Observations = Mapping[str, Mapping[str, npt.ArrayLike | None]]
"""``observations[camera][sphere]``: the pixel (u, v) of the sphere's centre in that camera, px,
or None when it is hidden."""


@dataclass(frozen=True, eq=False)
class StackedPixels:
    """One frame's visible pixels, stacked: observation i is sphere ``spheres[sphere[i]]``.

    Each observation's camera matrix P is split for the projection: ``rotation`` = P[:, :3]
    ``(m, 3, 3)``, ``translation`` = P[:, 3] ``(m, 3)``; ``pixels`` is ``(m, 2)``.
    """

    spheres: tuple[str, ...]
    sphere: npt.NDArray[np.intp]
    cameras: tuple[str, ...]
    rotation: FloatArray
    translation: FloatArray
    pixels: FloatArray

    @classmethod
    def stack(
        cls,
        spheres: tuple[str, ...],
        sphere: list[int],
        cameras: tuple[str, ...],
        projections: list[FloatArray],
        pixels: FloatArray,
    ) -> "StackedPixels":
        """Observation i of sphere ``spheres[sphere[i]]`` seen by ``cameras[i]`` through
        ``projections[i]`` (3, 4) at ``pixels[i]``."""
        stacked = np.array(projections).reshape(-1, 3, 4)
        return cls(
            spheres,
            np.array(sphere, dtype=np.intp),
            cameras,
            np.ascontiguousarray(stacked[:, :, :3]),
            np.ascontiguousarray(stacked[:, :, 3]),
            pixels,
        )


class PixelStacker:
    """Checks and stacks each frame's observations for the cameras and spheres it was made for.

    The same cameras seeing the same spheres as in the last frame (the usual case) give the
    same stacked matrices: those are kept, and only the new pixels taken.

    Args:
        projections: each camera's projection matrix P (3, 4), by camera name.
        spheres: the sphere names an observation may hold.
    """

    def __init__(self, projections: Mapping[str, FloatArray], spheres: Sequence[str]) -> None:
        self.projections = dict(projections)
        self.spheres = tuple(spheres)
        self._last: tuple[object, StackedPixels] | None = None

    def stack(self, observations: Observations) -> StackedPixels:
        """The visible pixels of ``observations[camera][sphere]`` (a pixel (u, v) or None for
        hidden), stacked camera by camera, sphere by sphere.

        Raises:
            InputError: ``observations`` not a mapping of mappings, an unknown camera or
                sphere, or a pixel that is not a finite (u, v).
        """
        if not isinstance(observations, Mapping):
            raise InputError(
                "observations must map camera names to {sphere: pixel or None}; "
                f"got {type(observations).__name__}"
            )
        spheres: list[str] = []
        index: dict[str, int] = {}
        sphere_of: list[int] = []
        projections: list[FloatArray] = []
        cameras: list[str] = []
        pixels: list[npt.ArrayLike] = []
        for camera, seen in observations.items():
            projection = self.projections.get(camera)
            if projection is None:
                raise InputError(
                    f"observations name camera {camera!r}; the cameras are {list(self.projections)}"
                )
            if not isinstance(seen, Mapping):
                raise InputError(
                    f"observations[{camera!r}] must map sphere names to a pixel or None; "
                    f"got {type(seen).__name__}"
                )
            for sphere, pixel in seen.items():
                if sphere not in self.spheres:
                    raise InputError(
                        f"observations[{camera!r}] names sphere {sphere!r}; the spheres are "
                        f"{list(self.spheres)}"
                    )
                if pixel is None:
                    continue
                if sphere not in index:
                    index[sphere] = len(spheres)
                    spheres.append(sphere)
                sphere_of.append(index[sphere])
                projections.append(projection)
                cameras.append(camera)
                pixels.append(pixel)
        if not pixels:
            return StackedPixels.stack((), [], (), [], np.empty((0, 2)))
        try:
            stacked = np.asarray(pixels, dtype=np.float64)
        except (TypeError, ValueError):
            stacked = np.empty(0)  # ragged or not numbers: say which below
        if stacked.shape != (len(pixels), 2) or not np.isfinite(stacked).all():
            _explain_bad_pixel(observations)
        # the same cameras seeing the same spheres as last frame (the usual case) stack the
        # same matrices: keep them, and take only the new pixels
        pattern = (tuple(cameras), tuple(sphere_of), tuple(spheres))
        last = self._last
        if last is not None and last[0] == pattern:
            return dataclasses.replace(last[1], pixels=stacked)
        observed = StackedPixels.stack(
            tuple(spheres), sphere_of, tuple(cameras), projections, stacked
        )
        self._last = (pattern, observed)
        return observed


def _explain_bad_pixel(observations: Observations) -> None:
    """Raise the InputError that names the first bad pixel of ``observations``."""
    for camera, seen in observations.items():
        for sphere, pixel in seen.items():
            if pixel is None:
                continue
            try:
                array = np.asarray(pixel, dtype=np.float64)
            except (TypeError, ValueError):
                array = np.empty(0)
            if array.shape != (2,) or not np.all(np.isfinite(array)):
                raise InputError(
                    f"observations[{camera!r}][{sphere!r}] must be a finite pixel (u, v) or "
                    f"None; got {pixel!r}"
                )
    raise AssertionError("unreachable: some pixel was bad")  # pragma: no cover
