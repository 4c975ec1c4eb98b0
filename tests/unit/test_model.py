"""ArmModel (Pinocchio on the URDF) against K(q), J(q) and finite differences; bad input."""

from pathlib import Path

import numpy as np
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, UnknownFrameError, UrdfError, analytic, arm_urdf_path
from ivr_pin.model import MARKER_FRAMES


def chain(q: np.ndarray) -> dict[str, np.ndarray]:
    """The sphere centres by the chain of original-world.md, written independently of the URDF."""

    def rz(a: float) -> np.ndarray:
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    def rx(a: float) -> np.ndarray:
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a: float) -> np.ndarray:
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    z = np.array([0.0, 0.0, 1.0])
    r1, r3 = rz(q[0]), rz(q[0]) @ rx(q[1]) @ ry(q[2])
    blue = r1 @ (2.5 * z)
    green = blue + r3 @ (3.5 * z)
    red = green + r3 @ rx(q[3]) @ (3.0 * z)
    return {"yellow": np.zeros(3), "blue": blue, "green": green, "red": red, "end_effector": red}


def test_end_effector_equals_k_of_q_over_the_whole_range(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    qs = random_configurations(arm, rng, 2000)
    pinocchio = np.array([arm.frame_position(q, "end_effector") for q in qs])
    error = np.abs(pinocchio - analytic.fk(qs)).max()
    assert error <= 1e-9, f"max |Pinocchio - K(q)| = {error:.2e} m"
    np.testing.assert_allclose(pinocchio, [arm.frame_position(q, "red") for q in qs], atol=0)


def test_every_marker_frame_is_on_the_chain(arm: ArmModel, rng: np.random.Generator) -> None:
    assert arm.marker_frames == MARKER_FRAMES
    for q in random_configurations(arm, rng, 300):
        expected = chain(q)
        positions = arm.frame_positions(q)
        assert positions.keys() == expected.keys()
        for name, position in positions.items():
            np.testing.assert_allclose(position, expected[name], atol=1e-12, err_msg=name)
            np.testing.assert_array_equal(position, arm.frame_position(q, name))


def test_jacobian_equals_the_reports_columns(arm: ArmModel, rng: np.random.Generator) -> None:
    qs = random_configurations(arm, rng, 1000)
    pinocchio = np.array([arm.frame_jacobian(q, "end_effector") for q in qs])
    assert pinocchio.shape == (1000, 3, 4)
    error = np.abs(pinocchio - analytic.jacobian(qs)).max()
    assert error <= 1e-9, f"max |J_pinocchio - [A B C D]| = {error:.2e} m/rad"


@pytest.mark.parametrize("frame", MARKER_FRAMES)
def test_jacobian_equals_central_differences(
    arm: ArmModel, rng: np.random.Generator, frame: str
) -> None:
    h = 1e-6
    for q in random_configurations(arm, rng, 100):
        numeric = np.column_stack(
            [
                (arm.frame_position(q + h * e, frame) - arm.frame_position(q - h * e, frame))
                / (2 * h)
                for e in np.eye(arm.nq)
            ]
        )
        np.testing.assert_allclose(arm.frame_jacobian(q, frame), numeric, atol=1e-8)


def test_results_are_not_overwritten_by_later_calls(arm: ArmModel) -> None:
    q1, q2 = np.array([0.3, -0.4, 0.5, 0.2]), np.array([-1.0, 1.0, -1.0, 1.0])
    p, j, markers = (
        arm.frame_position(q1, "red"),
        arm.frame_jacobian(q1, "red"),
        arm.frame_positions(q1),
    )
    arm.frame_position(q2, "red"), arm.frame_jacobian(q2, "red"), arm.frame_positions(q2)
    np.testing.assert_allclose(p, analytic.fk(q1), atol=1e-12)
    np.testing.assert_allclose(j, analytic.jacobian(q1), atol=1e-12)
    np.testing.assert_allclose(markers["red"], analytic.fk(q1), atol=1e-12)


def test_joint_description(arm: ArmModel) -> None:
    assert arm.nq == 4
    assert arm.joint_names == ("joint1", "joint2", "joint3", "joint4")
    np.testing.assert_allclose(arm.lower, [-np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2])
    np.testing.assert_allclose(arm.upper, [np.pi, np.pi / 2, np.pi / 2, np.pi / 2])
    np.testing.assert_allclose(arm.velocity_limit, [5.0] * 4)
    np.testing.assert_allclose(arm.effort_limit, [1000.0] * 4)
    with pytest.raises(ValueError, match="read-only"):
        arm.lower[0] = 0.0
    assert arm.urdf_path == arm_urdf_path()


def test_lists_and_array_views_are_accepted(arm: ArmModel) -> None:
    expected = arm.frame_position(np.array([0.1, 0.2, 0.3, 0.4]), "green")
    np.testing.assert_array_equal(arm.frame_position([0.1, 0.2, 0.3, 0.4], "green"), expected)
    strided = np.array([0.1, 9.0, 0.2, 9.0, 0.3, 9.0, 0.4, 9.0])[::2]
    np.testing.assert_array_equal(arm.frame_position(strided, "green"), expected)
    np.testing.assert_array_equal(
        arm.frame_jacobian(strided, "green"), arm.frame_jacobian(strided.copy(), "green")
    )
    np.testing.assert_array_equal(
        arm.frame_position(np.array([0.1, 0.2, 0.3, 0.4], dtype=np.float32), "green"),
        arm.frame_position(np.array([0.1, 0.2, 0.3, 0.4], dtype=np.float32).astype(float), "green"),
    )


def test_unknown_frame_lists_the_valid_names(arm: ArmModel) -> None:
    q = np.zeros(4)
    for call in (
        lambda: arm.frame_position(q, "purple"),
        lambda: arm.frame_jacobian(q, "purple"),
        lambda: arm.frame_id("purple"),
    ):
        with pytest.raises(UnknownFrameError) as raised:
            call()
        message = str(raised.value)
        assert "'purple'" in message
        for name in (*MARKER_FRAMES, "link3", "base"):
            assert repr(name) in message
    with pytest.raises(KeyError):  # also a KeyError, for code that expects one
        arm.frame_position(q, "purple")
    with pytest.raises(UnknownFrameError, match=r"unknown frame \['red'\]"):
        arm.frame_jacobian(q, ["red"])  # type: ignore[arg-type]
    with pytest.raises(UnknownFrameError):
        ArmModel(marker_frames=["red", "purple"])


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros(3), r"shape \(4,\).*got an array of shape \(3,\)"),
        (np.zeros(5), r"shape \(4,\).*got an array of shape \(5,\)"),
        (np.zeros((1, 4)), r"shape \(4,\).*got an array of shape \(1, 4\)"),
        (np.float64(0.0), r"shape \(4,\).*got an array of shape \(\)"),
        (np.array([0.0, np.nan, 0.0, 0.0]), r"finite; got nan at index 1"),
        pytest.param(
            np.array([np.inf, 0.0, -np.inf, 0.0]),
            r"finite; got inf at index 0 \(2 non-finite",
            # inf + (-inf) in the fast finiteness check raises numpy's "invalid" flag
            marks=pytest.mark.filterwarnings("ignore:invalid value encountered in dot"),
        ),
        (np.array([1e200, 0.0, 0.0, 0.0]), None),  # finite, though q @ q overflows
        (["a", "b", "c", "d"], "array of joint angles"),
        (None, r"shape \(4,\)"),
    ],
)
def test_bad_configurations_raise_value_errors(
    arm: ArmModel, q: object, message: str | None
) -> None:
    calls = (
        lambda: arm.frame_position(q, "red"),  # type: ignore[arg-type]
        lambda: arm.frame_jacobian(q, "red"),  # type: ignore[arg-type]
        lambda: arm.frame_positions(q),  # type: ignore[arg-type]
    )
    for call in calls:
        if message is None:
            result = call()
            values = list(result.values()) if isinstance(result, dict) else [result]
            assert np.all(np.isfinite(values))
            continue
        with pytest.raises(InputError, match=message) as raised:
            call()
        assert isinstance(raised.value, ValueError)


def write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


LINKS_AB = '<link name="a"/><link name="b"/>'
REVOLUTE_K = (
    '<joint name="k" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
    '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
)
REVOLUTE = (
    '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
    '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<robot name='x'><link name='a'>", "not well-formed XML.*line 1"),
        ("", "not well-formed XML"),
        ("<sdf/>", "root element is <sdf>; expected <robot>"),
        ("<robot name='x'/>", "has no <link>"),
        (
            f"<robot name='x'><link name='a'/>{REVOLUTE}</robot>",
            "child link 'b', which is not defined",
        ),
        (
            f"<robot name='x'>{LINKS_AB}{REVOLUTE.replace('revolute', 'hinge')}</robot>",
            "type 'hinge'",
        ),
        (
            f"<robot name='x'>{LINKS_AB}<link name='a'/>{REVOLUTE}</robot>",
            r"more than once: \['a'\]",
        ),
        (
            f"<robot name='x'>{LINKS_AB}{REVOLUTE}{REVOLUTE_K}</robot>",
            "child of two joints",
        ),
        (f"<robot name='x'>{LINKS_AB}</robot>", r"one root; roots found: \['a', 'b'\]"),
        (
            f"<robot name='x'>{LINKS_AB}{REVOLUTE.replace('revolute', 'fixed')}</robot>",
            "no movable joints",
        ),
        (
            f"<robot name='x'>{LINKS_AB}{REVOLUTE.replace('revolute', 'continuous')}</robot>",
            "only revolute and prismatic.*j \\(nq=2, nv=1\\)",
        ),
        (
            f"<robot name='x'>{LINKS_AB}<joint name='j' type='revolute'><parent link='a'/>"
            "<child link='b'/></joint></robot>",
            "rejected by Pinocchio",
        ),
    ],
)
def test_malformed_urdf_names_the_file_and_the_problem(
    tmp_path: Path, text: str, message: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(UrdfError, match=message) as raised:
        ArmModel(path)
    assert str(path) in str(raised.value)


def test_missing_urdf_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(UrdfError, match="does not exist") as raised:
        ArmModel(tmp_path / "nowhere.urdf")
    assert "nowhere.urdf" in str(raised.value)
    with pytest.raises(UrdfError, match="is a directory"):
        ArmModel(tmp_path)


def test_any_urdf_loads(tmp_path: Path) -> None:
    """A 7-DOF Panda from example-robot-data: no marker frames unless asked for."""
    from example_robot_data.robots_loader import PandaLoader

    panda = ArmModel(PandaLoader().df_path, marker_frames=["panda_hand"])
    assert panda.nq == 9 and panda.joint_names[0] == "panda_joint1"
    q = (panda.lower + panda.upper) / 2
    assert set(panda.frame_positions(q)) == {"panda_hand"}
    assert panda.frame_jacobian(q, "panda_hand").shape == (3, 9)
    assert ArmModel(PandaLoader().df_path).marker_frames == ()


def test_frame_kinematics_is_frame_position_and_jacobian_in_one_pass(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    frames = ("green", "red", "blue", "green")
    for q in rng.uniform(arm.lower, arm.upper, size=(200, arm.nq)):
        positions, jacobians = arm.frame_kinematics(q, frames)
        assert positions.shape == (4, 3) and jacobians.shape == (4, 3, arm.nq)
        for index, frame in enumerate(frames):
            np.testing.assert_allclose(positions[index], arm.frame_position(q, frame), atol=1e-12)
            np.testing.assert_allclose(jacobians[index], arm.frame_jacobian(q, frame), atol=1e-12)
    with pytest.raises(UnknownFrameError):
        arm.frame_kinematics(np.zeros(arm.nq), ("red", "purple"))


def test_from_pinocchio_wraps_a_model_built_elsewhere(arm: ArmModel) -> None:
    import pinocchio as pin

    wrapped = ArmModel.from_pinocchio(pin.buildModelFromUrdf(str(arm_urdf_path())))
    q = np.array([0.3, -0.4, 0.5, 0.2])
    assert wrapped.nq == arm.nq and wrapped.marker_frames == arm.marker_frames
    np.testing.assert_array_equal(wrapped.frame_position(q, "red"), arm.frame_position(q, "red"))
    np.testing.assert_array_equal(
        wrapped.frame_jacobian(q, "green"), arm.frame_jacobian(q, "green")
    )
    with pytest.raises(UrdfError, match="not read from a URDF"):
        _ = wrapped.urdf_path
    with pytest.raises(UnknownFrameError, match="pinocchio model"):
        wrapped.frame_id("nowhere")
    with pytest.raises(InputError, match=r"pinocchio\.Model"):
        ArmModel.from_pinocchio("ivr_arm.urdf")
    assert arm.urdf_path == arm_urdf_path()
