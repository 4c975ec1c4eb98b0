"""ivr-pin: model-based vision and control for a redundant 4-DOF arm.

One URDF (``urdf/ivr_arm.urdf``) is the robot: :class:`ArmModel` reads it with Pinocchio for
frame positions and Jacobians, :mod:`ivr_pin.analytic` holds the 2020 report's hand-derived
K(q) and J(q) that it is checked against.

Rendering needs an OpenGL context. MuJoCo reads ``MUJOCO_GL`` once, when it is first imported,
by whichever module imports it first (the simulator, a benchmark, a user's script after
``import ivr_pin``). So on a machine with no display (no ``DISPLAY`` or ``WAYLAND_DISPLAY``) and
no choice made, importing this package chooses ``egl`` (headless; Mesa's llvmpipe on a CPU): the
default, GLFW, cannot open a window there. A value already set is left alone.
"""

import os

if not (
    os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ["MUJOCO_GL"] = "egl"

# after MUJOCO_GL: nothing may import mujoco before it is chosen
from ivr_pin.errors import (
    CameraFileError,
    InputError,
    IvrPinError,
    SimulationError,
    TrajectoryError,
    UnknownFrameError,
    UrdfError,
)
from ivr_pin.model import MARKER_FRAMES, ArmModel
from ivr_pin.resources import arm_urdf_path

__version__ = "0.1.0"

__all__ = [
    "MARKER_FRAMES",
    "ArmModel",
    "CameraFileError",
    "InputError",
    "IvrPinError",
    "SimulationError",
    "TrajectoryError",
    "UnknownFrameError",
    "UrdfError",
    "__version__",
    "arm_urdf_path",
]
