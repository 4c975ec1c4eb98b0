"""urdf/ivr_arm.urdf: valid, the arm of original-world.md, one robot in Pinocchio and MuJoCo."""

import xml.etree.ElementTree as ET
from math import pi

import mujoco
import numpy as np
import pytest
import yourdfpy

from conftest import random_configurations
from ivr_pin import ArmModel, arm_urdf_path

AXES = {"joint1": (0, 0, 1), "joint2": (1, 0, 0), "joint3": (0, 1, 0), "joint4": (1, 0, 0)}
LIMITS = {"joint1": pi, "joint2": pi / 2, "joint3": pi / 2, "joint4": pi / 2}
SPHERES = {"yellow": 0.7, "blue": 0.6, "green": 0.4, "red": 0.3}
LINK_CYLINDERS = {"link1": (0.35, 2.5), "link3": (0.2, 3.5), "link4": (0.1, 3.0)}
COLOURS = {"yellow": (1, 1, 0), "blue": (0, 0, 1), "green": (0, 1, 0), "red": (1, 0, 0)}
DENSITY = 10.0  # kg/m^3, as the URDF's header says


@pytest.fixture(scope="module")
def robot() -> ET.Element:
    return ET.parse(arm_urdf_path()).getroot()


def numbers(text: str | None) -> list[float]:
    return [float(x) for x in (text or "").split()]


def attribute(element: ET.Element | None, key: str, path: str = ".") -> str:
    """The attribute ``key`` of the sub-element at ``path``, which must be there."""
    found = None if element is None else element.find(path)
    assert found is not None and key in found.attrib, f"missing {path}/@{key}"
    return found.attrib[key]


def test_yourdfpy_validates_it_with_no_errors(caplog: pytest.LogCaptureFixture) -> None:
    urdf = yourdfpy.URDF.load(str(arm_urdf_path()), load_meshes=False, build_scene_graph=True)
    with caplog.at_level("ERROR"):
        assert urdf.validate()
    assert not [r for r in caplog.records if r.levelname == "ERROR"]
    assert urdf.actuated_joint_names == list(AXES)
    # the scene graph agrees with the chain: q = 0 points straight up
    assert np.allclose(urdf.get_transform("end_effector", "base")[:3, 3], [0, 0, 9])


def test_joints_axes_limits_and_origins(robot: ET.Element) -> None:
    joints = {
        attribute(j, "name"): j for j in robot.findall("joint") if j.get("type") == "revolute"
    }
    assert list(joints) == list(AXES)
    heights = {"joint1": 0.0, "joint2": 2.5, "joint3": 0.0, "joint4": 3.5}
    for name, joint in joints.items():
        assert numbers(attribute(joint, "xyz", "axis")) == list(AXES[name])
        assert numbers(attribute(joint, "xyz", "origin")) == [0, 0, heights[name]]
        assert numbers(attribute(joint, "rpy", "origin")) == [0, 0, 0]
        assert float(attribute(joint, "lower", "limit")) == -LIMITS[name]
        assert float(attribute(joint, "upper", "limit")) == LIMITS[name]
        assert float(attribute(joint, "velocity", "limit")) == 5.0
        assert float(attribute(joint, "effort", "limit")) == 1000.0


def shapes(link: ET.Element, tag: str) -> list[tuple[str, dict[str, float], list[float]]]:
    out = []
    for element in link.findall(tag):
        geometry = element.find("geometry")
        assert geometry is not None and len(geometry) == 1
        shape = geometry[0]
        origin = element.find("origin")
        xyz = numbers(origin.get("xyz")) if origin is not None else [0.0, 0.0, 0.0]
        out.append((shape.tag, {k: float(v) for k, v in shape.attrib.items()}, xyz))
    return out


def material_rgb(robot: ET.Element, link: ET.Element) -> tuple[float, ...]:
    name = attribute(link, "name", "visual/material")
    for material in robot.findall("material"):
        if material.get("name") == name:
            return tuple(numbers(attribute(material, "rgba", "color"))[:3])
    raise AssertionError(f"material {name} is not defined")


def test_geometry_colours_and_uniform_solid_inertias(robot: ET.Element) -> None:
    links = {attribute(link, "name"): link for link in robot.findall("link")}
    for name, radius in SPHERES.items():
        assert shapes(links[name], "visual") == [("sphere", {"radius": radius}, [0, 0, 0])]
        assert shapes(links[name], "collision") == shapes(links[name], "visual")
        assert material_rgb(robot, links[name]) == COLOURS[name]
    for name, (radius, length) in {**LINK_CYLINDERS, "base": (1.5, 0.5)}.items():
        centre = -length / 2 if name == "base" else length / 2
        assert shapes(links[name], "visual") == [
            ("cylinder", {"radius": radius, "length": length}, [0, 0, centre])
        ]
        if name != "base":
            assert material_rgb(robot, links[name]) == (0, 0, 0)

    for name, link in links.items():
        inertial = link.find("inertial")
        if inertial is None:
            assert name in ("link2", "end_effector")  # frames without a body of their own
            continue
        kind, size, geometry_origin = shapes(link, "visual")[0]
        r = size["radius"]
        inertia: list[float]
        if kind == "sphere":
            mass = DENSITY * 4 / 3 * pi * r**3
            inertia = [2 / 5 * mass * r**2] * 3
        else:
            h = size["length"]
            mass = DENSITY * pi * r**2 * h
            inertia = [mass * (3 * r**2 + h**2) / 12] * 2 + [mass * r**2 / 2]
        assert float(attribute(inertial, "value", "mass")) == pytest.approx(mass, rel=1e-9)
        moments = [float(attribute(inertial, k, "inertia")) for k in ("ixx", "iyy", "izz")]
        assert moments == pytest.approx(inertia, rel=1e-9)
        products = [float(attribute(inertial, k, "inertia")) for k in ("ixy", "ixz", "iyz")]
        assert products == [0, 0, 0]
        assert numbers(attribute(inertial, "xyz", "origin")) == geometry_origin


def test_mujoco_compiler_block_keeps_frames_and_visuals(robot: ET.Element) -> None:
    compiler = robot.find("mujoco/compiler")
    assert compiler is not None
    assert compiler.get("discardvisual") == "false"
    assert compiler.get("fusestatic") == "false"
    model = mujoco.MjModel.from_xml_path(str(arm_urdf_path()))
    bodies = {model.body(i).name for i in range(model.nbody)}
    assert {*SPHERES, "end_effector"} <= bodies
    # a visual (no contact) and a collision geom for each of 4 spheres, 3 links and the base
    assert model.ngeom == 16
    visual_rgba = {
        tuple(model.geom_rgba[i][:3])
        for i in range(model.ngeom)
        if model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 0
    }
    assert set(COLOURS.values()) <= visual_rgba


def test_pinocchio_and_mujoco_have_the_same_joints_and_positions(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    model = mujoco.MjModel.from_xml_path(str(arm_urdf_path()))
    data = mujoco.MjData(model)
    assert model.njnt == arm.nq == model.nq
    assert tuple(model.joint(i).name for i in range(model.njnt)) == arm.joint_names
    np.testing.assert_allclose(model.jnt_range, np.column_stack([arm.lower, arm.upper]))
    np.testing.assert_array_equal(model.jnt_axis, [AXES[n] for n in arm.joint_names])
    for q in random_configurations(arm, rng, 500):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        positions = arm.frame_positions(q)
        for sphere in SPHERES:
            np.testing.assert_allclose(
                data.body(sphere).xpos, positions[sphere], atol=1e-9, err_msg=sphere
            )
