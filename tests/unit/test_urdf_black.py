"""The black-joint robot: the coloured arm's kinematics, black spheres of the coursework's radii."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from ivr_pin import analytic
from ivr_pin.errors import InputError
from ivr_pin.model import MARKER_FRAMES, ArmModel
from ivr_pin.resources import ROBOTS, robot_urdf_path

COLOURED = ArmModel(robot_urdf_path("coloured"))
BLACK = ArmModel(robot_urdf_path("black"))
RADII = {"yellow": 0.5, "blue": 0.5, "green": 0.3, "red": 0.3}
DENSITY = 10.0  # kg/m^3, the coloured URDF's


def test_the_black_robot_has_the_coloured_ones_kinematics_to_1e_12() -> None:
    assert BLACK.joint_names == COLOURED.joint_names
    for name in ("lower", "upper", "velocity_limit", "effort_limit"):
        assert np.array_equal(getattr(BLACK, name), getattr(COLOURED, name)), name
    assert BLACK.marker_frames == COLOURED.marker_frames == MARKER_FRAMES
    rng = np.random.default_rng(16)
    for _ in range(500):
        q = rng.uniform(COLOURED.lower, COLOURED.upper)
        black, coloured = BLACK.frame_positions(q), COLOURED.frame_positions(q)
        for frame in MARKER_FRAMES:
            assert np.abs(black[frame] - coloured[frame]).max() < 1e-12, frame
        assert np.abs(black["red"] - analytic.fk(q)).max() < 1e-12
        jacobian = BLACK.frame_jacobian(q, "end_effector")
        assert np.abs(jacobian - analytic.jacobian(q)).max() < 1e-12


def test_every_joint_sphere_is_black_with_the_coursework_radius_and_mass() -> None:
    tree = ET.parse(robot_urdf_path("black"))
    links = {link.get("name"): link for link in tree.getroot().iter("link")}
    black = next(m for m in tree.getroot().iter("material") if m.get("name") == "black")
    assert black.find("color").get("rgba") == "0 0 0 1"  # type: ignore[union-attr]
    for name, radius in RADII.items():
        link = links[name]
        shapes = [float(s.get("radius", "nan")) for s in link.iter("sphere")]
        assert shapes == [radius, radius], name  # the visual and the collision sphere
        assert link.find("visual/material").get("name") == "black"  # type: ignore[union-attr]
        mass = float(link.find("inertial/mass").get("value"))  # type: ignore[union-attr, arg-type]
        assert mass == pytest.approx(DENSITY * 4 / 3 * math.pi * radius**3, rel=1e-9)
        inertia = link.find("inertial/inertia")
        assert inertia is not None
        assert float(inertia.get("ixx", "nan")) == pytest.approx(0.4 * mass * radius**2, rel=1e-9)
    # nothing but the joint spheres differs from the coloured arm's links
    coloured = {link.get("name") for link in ET.parse(robot_urdf_path("coloured")).iter("link")}
    assert set(links) == coloured


def test_an_unknown_robot_is_refused_naming_them() -> None:
    with pytest.raises(InputError, match="coloured, black"):
        robot_urdf_path("chrome")
    assert set(ROBOTS) == {"coloured", "black"}
