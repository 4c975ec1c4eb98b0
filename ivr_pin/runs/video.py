"""Writing rendered frames to a video file: MP4 through OpenCV, or an animated GIF if it can't.

Frames go in as RGB ``(height, width, 3)`` uint8 arrays, as :meth:`ivr_pin.sim.World.render`
hands them out. This module draws and encodes only; it never imports the simulator.
"""

import math
import os
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Literal

import cv2
import numpy as np
import numpy.typing as npt
from PIL import Image

from ivr_pin.errors import InputError

RgbImage = npt.NDArray[np.uint8]
"""An RGB image, ``(height, width, 3)`` uint8."""

SEPARATOR_WIDTH = 4
"""Width of the band between two views in :func:`side_by_side`, px."""

SEPARATOR_COLOUR = (255, 255, 255)
"""Colour of the band between two views, RGB."""

_MP4_FOURCC = "mp4v"


class VideoWriter:
    """Frames to ``<stem>.mp4`` (OpenCV, fourcc ``mp4v``), or to ``<stem>.gif`` if that fails.

    OpenCV is asked for an MP4 writer first; if it cannot open one (``isOpened()`` is false:
    no codec or back end on this machine), the frames go to an animated GIF written by Pillow
    when the writer is closed. GIF frames are held in memory until then, each reduced to a
    256-colour palette (one byte a pixel); and GIF frame delays are whole centiseconds, so
    the GIF plays at 100 / round(100 / fps) frames a second.

    Use it as a context manager, or call :meth:`close` yourself::

        with VideoWriter("out/render", fps=30, frame_size=(1604, 800)) as video:
            for frame in frames:
                video.write(frame)
        print(video.path)

    Args:
        stem: the output path without its extension; the parent directory must exist.
        fps: frames per second, > 0.
        frame_size: (width, height) of every frame, px.
        allow_mp4: try MP4 first; ``False`` goes straight to GIF.

    Raises:
        InputError: ``fps`` is not a finite number > 0 or ``frame_size`` is not two positive
            integers.
    """

    def __init__(
        self,
        stem: str | os.PathLike[str],
        fps: float,
        frame_size: tuple[int, int],
        *,
        allow_mp4: bool = True,
    ) -> None:
        if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be a finite number > 0; got {fps!r}")
        try:
            width, height = (int(v) for v in frame_size)
        except (TypeError, ValueError):
            raise InputError(
                f"frame_size must be (width, height) in px; got {frame_size!r}"
            ) from None
        if width < 1 or height < 1:
            raise InputError(f"frame_size must be positive; got {width} × {height}")
        self.fps = float(fps)
        self.frame_size = (width, height)
        self.frames_written = 0
        self._stem = Path(stem)
        self._gif_frames: list[Image.Image] = []
        self._cv_writer: cv2.VideoWriter | None = None
        self._closed = False
        self.format: Literal["mp4", "gif"] = "gif"
        self.fallback_reason: str | None = None
        """Why the frames go to a GIF although MP4 was allowed; ``None`` otherwise."""
        if allow_mp4:
            path = self._stem.with_name(self._stem.name + ".mp4")
            fourcc = cv2.VideoWriter.fourcc(*_MP4_FOURCC)
            writer = cv2.VideoWriter(str(path), fourcc, self.fps, self.frame_size)
            if writer.isOpened():
                self._cv_writer = writer
                self.format = "mp4"
            else:
                writer.release()
                self.fallback_reason = (
                    f"OpenCV could not open an MP4 ({_MP4_FOURCC}) writer for {path}"
                )
        self.path = self._stem.with_name(f"{self._stem.name}.{self.format}")
        """The file being written: ``<stem>.mp4`` or ``<stem>.gif``."""

    @property
    def description(self) -> str:
        """What is being written, for messages: the format, the codec and the size."""
        width, height = self.frame_size
        kind = f"MP4 ({_MP4_FOURCC})" if self.format == "mp4" else "animated GIF"
        return f"{kind}, {self.frames_written} frames of {width} × {height} px at {self.fps:g} fps"

    def write(self, frame_rgb: RgbImage) -> None:
        """Append one frame, RGB ``(height, width, 3)`` uint8 at :attr:`frame_size`.

        Raises:
            InputError: the frame has another shape or dtype, or the writer is closed.
        """
        if self._closed:
            raise InputError(f"the video writer of {self.path} is closed")
        width, height = self.frame_size
        frame = np.asarray(frame_rgb)
        if frame.shape != (height, width, 3) or frame.dtype != np.uint8:
            raise InputError(
                f"a frame must be RGB uint8 of shape {(height, width, 3)}; "
                f"got {frame.dtype} of shape {frame.shape}"
            )
        if self._cv_writer is not None:
            self._cv_writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        else:
            # Quantising now keeps one byte a pixel in memory instead of three.
            self._gif_frames.append(Image.fromarray(frame).quantize(colors=256))
        self.frames_written += 1

    def close(self) -> Path:
        """Finish the file and return its path; closing twice is harmless.

        Raises:
            InputError: no frame was written (an empty video is not a file worth having).
        """
        if not self._closed:
            self._closed = True
            if self._cv_writer is not None:
                self._cv_writer.release()
                self._cv_writer = None
            if self.frames_written == 0:
                self.path.unlink(missing_ok=True)
                raise InputError(f"no frames were written to {self.path}")
            if self.format == "gif":
                first, *rest = self._gif_frames
                first.save(
                    self.path,
                    save_all=True,
                    append_images=rest,
                    duration=round(1000 / self.fps),
                    loop=0,
                )
                self._gif_frames = []
        return self.path

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if error is None:
            self.close()
        else:
            # Don't let a "no frames" error hide the one that stopped the loop.
            self._abort()

    def _abort(self) -> None:
        self._closed = True
        if self._cv_writer is not None:
            self._cv_writer.release()
            self._cv_writer = None
        self._gif_frames = []


def label(image: RgbImage, text: str) -> RgbImage:
    """A copy of ``image`` with ``text`` in white on a dark box in its top-left corner."""
    labelled = np.ascontiguousarray(image).copy()
    height = labelled.shape[0]
    # Scale with the image so the label is readable at 800 px and still fits at 120 px.
    scale = max(0.35, height / 1000)
    thickness = max(1, round(2 * scale))
    font = cv2.FONT_HERSHEY_SIMPLEX
    # A box rather than an outline: OpenCV 5 draws thicker text wider, so outlines misalign.
    (text_width, text_height), baseline = cv2.getTextSize(text, font, scale, thickness)
    margin = max(2, round(6 * scale))
    corner = (text_width + 2 * margin, text_height + baseline + 2 * margin)
    cv2.rectangle(labelled, (0, 0), corner, (0, 0, 0), thickness=cv2.FILLED)
    origin = (margin, margin + text_height)
    cv2.putText(labelled, text, origin, font, scale, (255, 255, 255), thickness, cv2.LINE_AA)
    return labelled


def side_by_side(views: Sequence[RgbImage]) -> RgbImage:
    """The views left to right, top-aligned, :data:`SEPARATOR_WIDTH` px of
    :data:`SEPARATOR_COLOUR` between them and below the shorter ones.

    Raises:
        InputError: no views, or views not RGB uint8.
    """
    if not views:
        raise InputError("side_by_side needs at least one view")
    arrays = [np.asarray(view) for view in views]
    for i, array in enumerate(arrays):
        if array.ndim != 3 or array.shape[2] != 3:
            raise InputError(f"views must be RGB (H, W, 3); view {i} has shape {array.shape}")
        if array.dtype != np.uint8:
            raise InputError(f"views must be uint8; view {i} is {array.dtype}")
    height = max(array.shape[0] for array in arrays)
    separator = np.empty((height, SEPARATOR_WIDTH, 3), dtype=np.uint8)
    separator[:] = SEPARATOR_COLOUR
    pieces: list[RgbImage] = []
    for i, array in enumerate(arrays):
        if i:
            pieces.append(separator)
        if array.shape[0] < height:
            below = np.empty((height - array.shape[0], array.shape[1], 3), dtype=np.uint8)
            below[:] = SEPARATOR_COLOUR
            array = np.vstack([array, below])
        pieces.append(array)
    joined: RgbImage = np.concatenate(pieces, axis=1)
    return joined
