"""ivr-pin: model-based vision and control for a redundant 4-DOF arm.

One URDF (``urdf/ivr_arm.urdf``) is the robot: :class:`ArmModel` reads it with Pinocchio for
frame positions and Jacobians, :mod:`ivr_pin.analytic` holds the 2020 report's hand-derived
K(q) and J(q) that it is checked against.
"""

from ivr_pin.errors import (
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
    "InputError",
    "IvrPinError",
    "SimulationError",
    "TrajectoryError",
    "UnknownFrameError",
    "UrdfError",
    "__version__",
    "arm_urdf_path",
]
