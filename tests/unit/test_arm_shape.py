"""The arm's shape read from its URDF: the right parts, placed by Pinocchio, exact Jacobians."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ivr_pin.errors import InputError
from ivr_pin.model import ArmModel
from ivr_pin.resources import robot_urdf_path
from ivr_pin.vision.arm_shape import ArmShape, arm_is_dark

BLACK = ArmModel(robot_urdf_path("black"))
COLOURED = ArmModel(robot_urdf_path("coloured"))


def test_the_black_arm_is_spheres_and_capsules_of_the_urdfs_sizes() -> None:
    shape = ArmShape(BLACK)
    parts = {part.name.rsplit("_", 1)[0]: part for part in shape.parts}
    radii = {"yellow": 0.5, "blue": 0.5, "green": 0.3, "red": 0.3}
    for name, radius in radii.items():
        assert parts[name].is_sphere and parts[name].radius == radius
    links = {"link1": (0.35, 2.5), "link3": (0.2, 3.5), "link4": (0.1, 3.0)}
    for name, (radius, length) in links.items():
        part = parts[name]
        assert not part.is_sphere and part.radius == radius
        assert np.linalg.norm(part.end - part.start) == pytest.approx(length)
    # the grey base is not dark: not part of the silhouette
    assert "base" not in parts
    moving = {
        part.name.rsplit("_", 1)[0] for part, m in zip(shape.parts, shape.moving, strict=True) if m
    }
    assert moving == {"link3", "link4", "green", "red"}


def test_placed_parts_sit_on_the_models_frames_and_their_jacobians_match_differences() -> None:
    shape = ArmShape(BLACK)
    names = [part.name.rsplit("_", 1)[0] for part in shape.parts]
    rng = np.random.default_rng(16)
    step = 1e-6
    for _ in range(100):
        q = rng.uniform(BLACK.lower, BLACK.upper)
        placed = shape.place(q)
        frames = BLACK.frame_positions(q)
        for index, name in enumerate(names):
            if name in frames:
                assert np.abs(placed.starts[index] - frames[name]).max() < 1e-12
        link4 = names.index("link4")  # green to red
        assert np.abs(placed.starts[link4] - frames["green"]).max() < 1e-12
        assert np.abs(placed.ends[link4] - frames["red"]).max() < 1e-12
        for joint in range(BLACK.nq):
            dq = np.zeros(BLACK.nq)
            dq[joint] = step
            ahead, behind = shape.place(q + dq), shape.place(q - dq)
            for ends, jacobians in (
                ((ahead.starts, behind.starts), placed.start_jacobians),
                ((ahead.ends, behind.ends), placed.end_jacobians),
            ):
                numeric = (ends[0] - ends[1]) / (2 * step)
                assert np.abs(numeric - jacobians[..., joint]).max() < 1e-7


def test_only_the_black_arm_is_dark() -> None:
    assert arm_is_dark(BLACK)
    assert not arm_is_dark(COLOURED)
    # a model with no URDF file has no visuals to read
    assert not arm_is_dark(ArmModel.from_pinocchio(pin.buildSampleModelManipulator()))


def test_a_visual_that_is_neither_sphere_nor_cylinder_is_refused(tmp_path: Path) -> None:
    text = robot_urdf_path("black").read_text()
    urdf = tmp_path / "boxed.urdf"
    urdf.write_text(text.replace('<sphere radius="0.3"/>', '<box size="0.3 0.3 0.3"/>', 1))
    with pytest.raises(InputError, match="spheres and cylinders"):
        ArmShape(ArmModel(urdf))
