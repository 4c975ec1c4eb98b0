"""The simulated world (MuJoCo). The only part of ivr-pin that imports mujoco.

Vision and control never import this package: they take the images, camera models and ground
truth it hands out as plain numpy arrays and dataclasses.

Rendering needs an OpenGL context: ``import ivr_pin`` chooses MuJoCo's headless ``egl`` backend
where there is no display (see :mod:`ivr_pin`).
"""

from ivr_pin.model import JOINT_SPHERES
from ivr_pin.sim.encoders import JointEncoders, JointReading
from ivr_pin.sim.world import ACTUATIONS, World

__all__ = ["ACTUATIONS", "JOINT_SPHERES", "JointEncoders", "JointReading", "World"]
