"""The simulated world (MuJoCo). The only part of ivr-pin that imports mujoco.

Vision and control never import this package: they take the images, camera models and ground
truth it hands out as plain numpy arrays and dataclasses.

Rendering needs an OpenGL context. MuJoCo reads ``MUJOCO_GL`` once, when it is first imported;
on a machine with no display (no ``DISPLAY`` or ``WAYLAND_DISPLAY``) and no choice made, this
package chooses ``egl`` (headless, Mesa's llvmpipe on a CPU) before importing it, since the
default (GLFW) cannot open a window there. A value already set is left alone.
"""

import os

if not (
    os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ["MUJOCO_GL"] = "egl"

# imported after MUJOCO_GL is chosen
from ivr_pin.sim.world import JOINT_SPHERES, World

__all__ = ["JOINT_SPHERES", "World"]
