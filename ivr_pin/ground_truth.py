"""What really is in the world at one instant: for scoring, never for control."""

from collections.abc import Mapping
from dataclasses import dataclass

from ivr_pin.joint_vectors import FloatArray

BOX_HALF_SIZES: tuple[float, float, float] = (0.2, 0.2, 0.4)
"""The orange box's half sizes along its x, y, z, m: the box is 0.4 × 0.4 × 0.8 m, axis-aligned
(it only translates). ``sim/world.xml`` gives its geom the same ``size`` (MuJoCo's half sizes);
tests/unit/test_arm_clearance.py checks that they agree, and ``World.box_half_sizes`` reads
the compiled world's."""


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """The true state of the world; positions in the base frame (joint 1), metres.

    Attributes:
        t: simulation time, s.
        q: joint angles joint1..joint4, rad.
        joint_spheres: centres of the yellow, blue, green and red spheres.
        sphere: centre of the orange target sphere.
        box: centre of the orange box.
    """

    t: float
    q: FloatArray
    joint_spheres: Mapping[str, FloatArray]
    sphere: FloatArray
    box: FloatArray
