"""The cameras' renderers: one per camera, the views of a frame drawn side by side in threads.

Mesa's llvmpipe rasterises each view on every core, but the rest of a render (MuJoCo's scene
update and draw calls, llvmpipe's vertex work, the pixels read back) runs on the calling thread
alone, and a camera rendered after the other waits for it. With a renderer (an OpenGL context)
per camera, each camera's render runs in a thread of its own while the other's runs: MuJoCo's
Python bindings release the interpreter's lock around ``mjv_updateScene``, ``mjr_render`` and
``mjr_readPixels``. The images are the same to the bit as one renderer's in turn
(tests/integration/test_world.py); docs/performance.md has the timings.

An EGL context is current in at most one thread at a time: each render makes its context
current in the thread that runs it (``mujoco.Renderer.render`` does) and releases it after
(``eglReleaseThread``), so any thread, the garbage collector's included, can close it later.
That is EGL's (``MUJOCO_GL=egl``, the headless back end); with another back end (a display's
GLFW, OSMesa) the cameras are rendered in turn on the calling thread.
"""

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
import numpy.typing as npt

Image = npt.NDArray[np.uint8]


def _egl_release() -> Callable[[], None] | None:
    """``eglReleaseThread`` where MuJoCo renders through EGL, else ``None``."""
    if os.environ.get("MUJOCO_GL", "").lower() != "egl":
        return None
    from mujoco.egl import egl_ext  # loaded only where EGL is the back end

    release: Callable[[], None] = egl_ext.eglReleaseThread
    return release


class CameraRenderers:
    """One ``mujoco.Renderer`` per camera of ``model``, rendering a frame's views at once.

    Args:
        model: the world's MuJoCo model.
        width, height: the images' size, px.
        cameras: the cameras' names.

    Raises:
        Exception: whatever ``mujoco.Renderer`` raises without an OpenGL context (the World
            turns it into a :class:`~ivr_pin.errors.SimulationError`).
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, cameras: Sequence[str]):
        self._release = _egl_release()
        self._renderers: dict[str, mujoco.Renderer] = {}
        try:
            for name in cameras:
                self._renderers[name] = mujoco.Renderer(model, height=height, width=width)
                if self._release is not None:
                    self._release()  # made current here: free for the thread that renders it
        except Exception:
            self.close()
            raise
        concurrent = self._release is not None and len(cameras) > 1
        self._pool = (
            ThreadPoolExecutor(len(cameras), thread_name_prefix="ivr-pin-render")
            if concurrent
            else None
        )

    @property
    def renderers(self) -> dict[str, mujoco.Renderer]:
        """Each camera's renderer, by name (to inspect, not to render with: see the module)."""
        return dict(self._renderers)

    def render(self, data: mujoco.MjData, cameras: Sequence[str]) -> dict[str, Image]:
        """Each named camera's RGB image ``(height, width, 3)`` uint8 of ``data``'s state, by
        name in the order given. ``data`` must not change until this returns."""
        if self._pool is None or len(cameras) < 2:
            return {name: self._render(data, name) for name in cameras}
        futures = [self._pool.submit(self._render, data, name) for name in cameras]
        return {name: future.result() for name, future in zip(cameras, futures, strict=True)}

    def _render(self, data: mujoco.MjData, name: str) -> Image:
        renderer = self._renderers[name]
        try:
            renderer.update_scene(data, camera=name)
            image: Image = renderer.render()
        finally:
            if self._release is not None:
                self._release()
        return image

    def close(self) -> None:
        """Free the renderers' OpenGL contexts and the threads."""
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=True)
            self._pool = None
        for renderer in self._renderers.values():
            renderer.close()
            if self._release is not None:
                self._release()
        self._renderers = {}
