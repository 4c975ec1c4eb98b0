"""ArmModel's dynamics (Pinocchio on the URDF) against MuJoCo's on the world built from the same
URDF: M(q), h(q, v), g(q) and the marker frames' accelerations, to 1e-9 relative.

The MuJoCo model is built as :class:`ivr_pin.sim.World` builds it, by ``build_world_model``
with its defaults (the servo-driven world). Its arm bodies have ``gravcomp=1``: MuJoCo puts that
force in ``qfrc_gravcomp`` (and so in ``qfrc_passive``, as no joint has ``actuatorgravcomp``),
never in ``qfrc_bias``, which keeps the full gravity torque; the tests check that too, so the
comparison of ``qfrc_bias`` with Pinocchio's h is meaningful.
"""

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import MARKER_FRAMES
from ivr_pin.resources import data_dir
from ivr_pin.sim.build import ARM_PREFIX, WorldModel, build_world_model

STATES = 300
SPEED = 3.0
"""Joint velocities and accelerations are drawn uniformly within ±SPEED rad/s (rad/s²)."""
RTOL = 1e-9


def relative_difference(pinocchio: FloatArray, mujoco_value: FloatArray) -> float:
    """‖a − b‖ over the larger of ‖a‖, ‖b‖ and 1 (in the quantity's SI unit): relative for
    everything but vectors near zero (g at the upright pose), where it is absolute."""
    scale = max(float(np.linalg.norm(pinocchio)), float(np.linalg.norm(mujoco_value)), 1.0)
    return float(np.linalg.norm(pinocchio - mujoco_value)) / scale


@dataclass
class Worst:
    """The largest relative difference seen per quantity, and the state where it was seen."""

    value: float = 0.0
    state: tuple[FloatArray, ...] = ()

    def update(self, difference: float, *state: FloatArray) -> None:
        if difference > self.value:
            self.value, self.state = difference, state

    def check(self, name: str) -> None:
        assert self.value <= RTOL, (
            f"{name}: worst relative difference {self.value:.2e} at {self.state}"
        )


@pytest.fixture(scope="module")
def world() -> WorldModel:
    arm = ArmModel()
    # as ivr_pin.sim.World does it (with build_world_model's defaults: gravity compensated)
    return build_world_model(arm.urdf_path, data_dir("sim") / "world.xml")


@pytest.fixture(scope="module")
def states(arm: ArmModel) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
    rng = np.random.default_rng(20201204)
    qs = random_configurations(arm, rng, STATES)
    vs = rng.uniform(-SPEED, SPEED, size=(STATES, arm.nq))
    accelerations = rng.uniform(-SPEED, SPEED, size=(STATES, arm.nq))
    return list(zip(qs, vs, accelerations, strict=True))


class MujocoArm:
    """MuJoCo's dynamics of the arm at a state, in the URDF's joint order."""

    def __init__(self, world: WorldModel) -> None:
        self.model = world.model
        self.data = mujoco.MjData(self.model)
        self.qpos = np.array(world.qpos_address)
        self.dofs = np.array(world.dof_address)
        self._full = np.zeros((self.model.nv, self.model.nv))

    def forward(self, q: FloatArray, v: FloatArray) -> None:
        """Position and velocity stages at (q, v): qM, qfrc_bias, cvel, cdof_dot, passive."""
        self.data.qpos[self.qpos] = q
        self.data.qvel[:] = 0.0
        self.data.qvel[self.dofs] = v
        mujoco.mj_forward(self.model, self.data)

    def mass_matrix(self) -> FloatArray:
        mujoco.mj_fullM(self.model, self.data, self._full)
        mass: FloatArray = self._full[np.ix_(self.dofs, self.dofs)].copy()
        return mass

    def bias(self) -> FloatArray:
        bias: FloatArray = self.data.qfrc_bias[self.dofs].copy()
        return bias

    def accelerations(self, a: FloatArray, frames: tuple[str, ...]) -> FloatArray:
        r"""Linear accelerations ``(k, 3)`` of the bodies named ``frames`` at joint acceleration
        ``a`` (after :meth:`forward`), gravity's offset removed.

        ``mj_forward`` left its own qacc (that of the servos and gravity compensation);
        ``mj_rnePostConstraint`` propagates the qacc we set instead into cacc, which starts at
        the world body with :math:`-\mathbf g` (what an accelerometer feels) and is
        com-based. ``mj_objectAcceleration`` moves it to the body frame's origin (XBODY, not
        the body's centre of mass) and adds the ω × v term: the classical acceleration, in
        world axes, plus :math:`-\mathbf g`. The base is fixed, translated and not rotated, so
        that is also the classical acceleration in the arm's base frame.
        """
        self.data.qacc[:] = 0.0
        self.data.qacc[self.dofs] = a
        mujoco.mj_rnePostConstraint(self.model, self.data)
        result = np.zeros((len(frames), 3))
        spatial = np.zeros(6)
        for index, frame in enumerate(frames):
            body = self.model.body(ARM_PREFIX + frame).id
            mujoco.mj_objectAcceleration(
                self.model, self.data, mujoco.mjtObj.mjOBJ_XBODY, body, spatial, 0
            )
            result[index] = spatial[3:] + self.model.opt.gravity
        return result


def test_the_two_models_are_comparable(arm: ArmModel, world: WorldModel) -> None:
    model = world.model
    assert world.joint_names == arm.joint_names
    # the same gravity: Pinocchio's default and sim/world.xml's; the base is not rotated
    # (build_world_model checks that), so the root frame's axes are the world's
    np.testing.assert_array_equal(arm.model.gravity.linear, model.opt.gravity)
    np.testing.assert_array_equal(model.opt.gravity, [0.0, 0.0, -9.81])
    assert not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
    np.testing.assert_array_equal(world.base_position, [0.0, 0.0, 0.5])
    # nothing that MuJoCo would add to M or to the joint forces and Pinocchio does not know
    dofs = list(world.dof_address)
    for name in ("dof_armature", "dof_damping", "dof_frictionloss"):
        np.testing.assert_array_equal(getattr(model, name)[dofs], 0.0, err_msg=name)
    np.testing.assert_array_equal(model.jnt_stiffness, 0.0)
    assert not model.jnt_actgravcomp.any()
    # the arm's tree holds only the arm's dofs: the mocap targets have none
    assert model.nv == arm.nq


def test_marker_bodies_are_where_pinocchio_puts_them(
    arm: ArmModel, world: WorldModel, states: list[tuple[FloatArray, FloatArray, FloatArray]]
) -> None:
    # the frames compared below are the same points: positions to rounding, base translated
    mujoco_arm = MujocoArm(world)
    for q, v, _ in states[:50]:
        mujoco_arm.forward(q, v)
        for frame in MARKER_FRAMES:
            np.testing.assert_allclose(
                mujoco_arm.data.body(ARM_PREFIX + frame).xpos,
                world.base_position + arm.frame_position(q, frame),
                atol=1e-12,
                err_msg=frame,
            )


def test_dynamics_agree_with_mujoco(
    arm: ArmModel, world: WorldModel, states: list[tuple[FloatArray, FloatArray, FloatArray]]
) -> None:
    mujoco_arm = MujocoArm(world)
    worst = {name: Worst() for name in ("M", "h", "g", "gravcomp", "acceleration")}
    for q, v, a in states:
        # at rest, qfrc_bias is g(q) alone; the gravity compensation (gravcomp=1 on every arm
        # body) is the same torque +g(q), in qfrc_gravcomp and qfrc_passive, not in qfrc_bias
        mujoco_arm.forward(q, np.zeros(arm.nq))
        gravity = arm.gravity_torque(q)
        worst["g"].update(relative_difference(gravity, mujoco_arm.bias()), q)
        gravcomp = mujoco_arm.data.qfrc_gravcomp[mujoco_arm.dofs]
        np.testing.assert_array_equal(mujoco_arm.data.qfrc_passive[mujoco_arm.dofs], gravcomp)
        worst["gravcomp"].update(relative_difference(gravity, gravcomp), q)

        mujoco_arm.forward(q, v)
        worst["M"].update(relative_difference(arm.mass_matrix(q), mujoco_arm.mass_matrix()), q)
        worst["h"].update(relative_difference(arm.nonlinear_effects(q, v), mujoco_arm.bias()), q, v)
        theirs = mujoco_arm.accelerations(a, MARKER_FRAMES)
        for frame, acceleration in zip(MARKER_FRAMES, theirs, strict=True):
            ours = arm.frame_acceleration(q, v, a, frame)
            worst["acceleration"].update(relative_difference(ours, acceleration), q, v, a)
    for name, seen in worst.items():
        seen.check(name)


def test_equations_of_motion_agree_with_mujoco(
    arm: ArmModel, world: WorldModel, states: list[tuple[FloatArray, FloatArray, FloatArray]]
) -> None:
    # inverse dynamics M a + h against MuJoCo's: mj_inverse gives qfrc_inverse = M a +
    # qfrc_bias - qfrc_passive - qfrc_constraint at qacc = a. Its passive force is the gravity
    # compensation, +g(q); no constraint acts (no contacts, and a joint exactly at its limit
    # is not yet past it)
    model, data = world.model, mujoco.MjData(world.model)
    qpos, dofs = list(world.qpos_address), list(world.dof_address)
    worst = Worst()
    for q, v, a in states:
        data.qpos[qpos], data.qvel[dofs], data.qacc[dofs] = q, v, a
        mujoco.mj_inverse(model, data)
        assert data.nefc == 0
        theirs = data.qfrc_inverse[dofs] + data.qfrc_passive[dofs]
        ours = arm.mass_matrix(q) @ a + arm.nonlinear_effects(q, v)
        worst.update(relative_difference(ours, theirs), q, v, a)
    worst.check("M a + h")
