"""Building the MuJoCo model of the world: sim/world.xml with urdf/ivr_arm.urdf attached.

The arm is never copied into an MJCF file: its URDF is loaded as an ``MjSpec`` and attached at
the world's ``arm_mount`` site at run time, so the URDF stays the single source of truth. The
cameras are the scenario's (:mod:`ivr_pin.camera_placement`), added the same way: the world
file has none of its own. Each camera gets a grey backdrop behind the arm as it sees it (a
vertical plane :data:`BACKDROP_DISTANCE` beyond the base axis, facing the camera), so that the
black links stand out against something other than the empty background; a camera right above
the base axis sees the floor behind the arm and gets none.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ivr_pin.errors import SimulationError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.sim.lens import Lens

ARM_PREFIX = "arm/"
"""Prefix of the arm's bodies, joints and geoms inside the world model."""

ARM_MOUNT_SITE = "arm_mount"

BACKDROP_DISTANCE = 25.0
"""m from the base axis to each camera's backdrop, horizontally, away from the camera."""
BACKDROP_HALF_SIZE = (50.0, 25.0)
"""m: the backdrop plane's half width and half height; its centre is at its half height
minus 3 m above the floor."""
BACKDROP_RGBA = (0.7, 0.72, 0.75, 1.0)

VELOCITY_MARGIN = 0.97
"""Share of each joint's URDF velocity limit the servo references may use, so that the servos'
small tracking errors keep the joints themselves under the limit."""

ACCELERATION_MARGIN = 0.7
"""Share of each joint's effort limit the servo references may use to accelerate the joint's
largest inertia; the rest is left for the servo to correct tracking errors without saturating."""

# The arm touches nothing: not itself (neighbouring spheres and links overlap by design), not
# the targets (they are goals, not obstacles) and not the floor, which the folded arm can reach;
# contacts would turn a tracking experiment into a collision one. The URDF's collision geoms
# repeat its visuals; in group 3 the cameras do not draw them twice.
_HIDDEN_GROUP = 3


@dataclass(frozen=True, eq=False)
class WorldModel:
    """The compiled world and what the simulation needs to know about the arm in it.

    Attributes:
        model: the compiled MuJoCo model, servo gains set.
        joint_names: the arm's joints, in the URDF's order (without the prefix).
        qpos_address: index in ``qpos`` of each arm joint.
        dof_address: index in ``qvel`` of each arm joint.
        servo_actuators: index in ``ctrl`` of each arm joint's position servo.
        feedforward_actuators: index in ``ctrl`` of each arm joint's feedforward torque input.
        largest_inertia: each joint's largest joint-space inertia over the workspace, kg m².
        acceleration_limit: the servo references' acceleration limit per joint, rad/s².
        base_position: the arm's base frame origin in the floor frame, m.
    """

    model: mujoco.MjModel
    joint_names: tuple[str, ...]
    qpos_address: tuple[int, ...]
    dof_address: tuple[int, ...]
    servo_actuators: tuple[int, ...]
    feedforward_actuators: tuple[int, ...]
    largest_inertia: FloatArray
    acceleration_limit: FloatArray
    base_position: FloatArray


def build_world_model(
    urdf: Path,
    world_xml: Path,
    lenses: Sequence[Lens] = (),
    samples: int = 512,
    gravity_compensation: bool = True,
) -> WorldModel:
    """Compile ``world_xml`` with the arm of ``urdf`` attached and a camera per lens, and tune
    its servos.

    Each lens's camera stands at its placement (base frame, moved to the floor frame by the
    mount's offset) with its render's field of view and size; the offscreen buffer is made
    large enough for the largest render.

    Each joint's position servo is made a critically damped second-order system with the natural
    frequency ω of the world's ``servo_natural_frequency`` at the largest inertia
    :math:`I_{max}` that joint sees (sampled over ``samples`` configurations and the corners of
    the joint range): :math:`k_p = I_{max} ω^2`, :math:`k_v = 2 I_{max} ω`. At smaller inertias it
    is overdamped, so it never overshoots. Every arm body gets gravity compensation (unless
    ``gravity_compensation`` is false: a torque-driven arm's controller carries its own weight),
    and the arm's collision geoms are switched off.
    """
    world = _spec(world_xml)
    arm = _spec(urdf)
    mount = world.site(ARM_MOUNT_SITE)
    if mount is None:
        raise SimulationError(f"{world_xml} has no site {ARM_MOUNT_SITE!r} to attach the arm to")
    arm_root = mount.attach_body(arm.worldbody.first_body(), prefix=ARM_PREFIX)
    if world.cameras:
        raise SimulationError(
            f"{world_xml} has cameras of its own ({', '.join(c.name for c in world.cameras)}); "
            "the cameras come from the scenario (ivr_pin.camera_placement)"
        )
    for lens in lenses:
        _add_camera(world, lens, np.asarray(mount.pos, dtype=np.float64))
    for lens in lenses:
        _add_backdrop(world, lens, np.asarray(mount.pos, dtype=np.float64))
    world.visual.global_.offwidth = max((lens.render_size[0] for lens in lenses), default=1)
    world.visual.global_.offheight = max((lens.render_size[1] for lens in lenses), default=1)
    for body in world.bodies:
        if body.name.startswith(ARM_PREFIX):
            body.gravcomp = 1.0 if gravity_compensation else 0.0
    for joint in world.joints:
        if joint.name.startswith(ARM_PREFIX):
            # MuJoCo's joint limits are soft; its stiffest stable setting (a time constant of
            # two steps) keeps a joint pressed against its limit within about 2e-5 rad of it
            joint.solref_limit = [2 * world.option.timestep, 1.0]
    for geom in world.geoms:
        if _in_arm(geom) and (geom.contype or geom.conaffinity):
            geom.contype, geom.conaffinity = 0, 0
            geom.group = _HIDDEN_GROUP
    try:
        model = world.compile()
    except ValueError as error:
        raise SimulationError(
            f"MuJoCo could not compile {world_xml} with {urdf}: {error}"
        ) from None

    joint_ids = [j for j in range(model.njnt) if model.joint(j).name.startswith(ARM_PREFIX)]
    joint_names = tuple(model.joint(j).name.removeprefix(ARM_PREFIX) for j in joint_ids)
    dofs = np.array([model.jnt_dofadr[j] for j in joint_ids])
    largest = _largest_inertia(model, joint_ids, dofs, samples)
    servos = _actuators_per_joint(model, joint_ids, mujoco.mjtBias.mjBIAS_AFFINE)
    motors = _actuators_per_joint(model, joint_ids, mujoco.mjtBias.mjBIAS_NONE)
    for kind, found in (("<position>", servos), ("<motor>", motors)):
        if any(len(actuators) != 1 for actuators in found):
            counts = {name: len(a) for name, a in zip(joint_names, found, strict=True)}
            raise SimulationError(
                f"{world_xml} must have exactly one {kind} actuator per arm joint; found {counts}"
            )
    frequency = _numeric(model, "servo_natural_frequency")
    for (actuator,), inertia in zip(servos, largest, strict=True):
        kp, kv = inertia * frequency**2, 2 * inertia * frequency
        model.actuator_gainprm[actuator, 0] = kp
        model.actuator_biasprm[actuator, :3] = (0.0, -kp, -kv)
    effort = np.array([model.jnt_actfrcrange[j, 1] for j in joint_ids])
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    base = data.body(arm_root.name)
    if not np.allclose(base.xmat, np.eye(3).ravel()):
        # positions are exported in the base frame by a translation only
        raise SimulationError(f"the arm's base {arm_root.name!r} must not be rotated in the world")
    return WorldModel(
        model=model,
        joint_names=joint_names,
        qpos_address=tuple(int(model.jnt_qposadr[j]) for j in joint_ids),
        dof_address=tuple(int(d) for d in dofs),
        servo_actuators=tuple(found[0] for found in servos),
        feedforward_actuators=tuple(found[0] for found in motors),
        largest_inertia=largest,
        acceleration_limit=ACCELERATION_MARGIN * effort / largest,
        base_position=base.xpos.copy(),
    )


def _add_camera(world: mujoco.MjSpec, lens: Lens, mount: FloatArray) -> None:
    placement = lens.placement
    camera = world.worldbody.add_camera()
    camera.name = placement.name
    camera.pos = mount + np.asarray(placement.position)
    # MuJoCo's camera axes in the world: OpenCV's x, -y, -z (it looks along its -z, y up)
    axes = placement.rotation.T @ np.diag([1.0, -1.0, -1.0])
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, axes.ravel())
    camera.quat = quaternion
    camera.fovy = lens.render_fovy_deg
    camera.resolution = list(lens.render_size)


def _add_backdrop(world: mujoco.MjSpec, lens: Lens, mount: FloatArray) -> None:
    away = -np.asarray(lens.placement.position[:2])  # from the camera towards the base axis
    if np.linalg.norm(away) < 1e-6:
        return
    away /= np.linalg.norm(away)
    half_width, half_height = BACKDROP_HALF_SIZE
    backdrop = world.worldbody.add_geom()
    backdrop.name = f"backdrop-{lens.placement.name}"
    backdrop.type = mujoco.mjtGeom.mjGEOM_PLANE
    backdrop.size = [half_width, half_height, 5.0]
    backdrop.pos = [*(mount[:2] + BACKDROP_DISTANCE * away), half_height - 3.0]
    # the plane's x axis horizontal, y up: its normal, x × y, points back at the camera
    axes = np.column_stack([[away[1], -away[0], 0.0], [0.0, 0.0, 1.0], [-away[0], -away[1], 0.0]])
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, axes.ravel())
    backdrop.quat = quaternion
    backdrop.rgba = list(BACKDROP_RGBA)
    backdrop.contype, backdrop.conaffinity = 0, 0


def _actuators_per_joint(
    model: mujoco.MjModel, joint_ids: list[int], bias: mujoco.mjtBias
) -> list[list[int]]:
    """For each joint, the actuators on it with this bias type (affine: servo; none: motor)."""
    return [
        [
            a
            for a in range(model.nu)
            if model.actuator_trnid[a, 0] == joint and model.actuator_biastype[a] == bias
        ]
        for joint in joint_ids
    ]


def _spec(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as error:
        raise SimulationError(f"MuJoCo could not read {path}: {error}") from None


def _in_arm(geom: mujoco.MjsGeom) -> bool:
    body = geom.parent
    return isinstance(body, mujoco.MjsBody) and body.name.startswith(ARM_PREFIX)


def _numeric(model: mujoco.MjModel, name: str) -> float:
    try:
        numeric = model.numeric(name)
    except KeyError:
        raise SimulationError(f"the world model has no <numeric name={name!r}>") from None
    return float(numeric.data[0])


def _largest_inertia(
    model: mujoco.MjModel, joint_ids: list[int], dofs: FloatArray, samples: int
) -> FloatArray:
    """Largest diagonal entry of the joint-space inertia matrix per joint, over the workspace."""
    lower = np.array([model.jnt_range[j, 0] for j in joint_ids])
    upper = np.array([model.jnt_range[j, 1] for j in joint_ids])
    # a fixed seed: the same model always gets the same gains
    rng = np.random.default_rng(0)
    corners = np.array(np.meshgrid(*zip(lower, upper, strict=True))).reshape(len(lower), -1).T
    poses = np.vstack([corners, rng.uniform(lower, upper, size=(samples, len(lower)))])
    data = mujoco.MjData(model)
    full = np.zeros((model.nv, model.nv))
    largest = np.zeros(len(joint_ids))
    for pose in poses:
        data.qpos[[model.jnt_qposadr[j] for j in joint_ids]] = pose
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full)
        largest = np.maximum(largest, full[dofs, dofs])
    return largest
