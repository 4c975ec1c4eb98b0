"""World: the arm in MuJoCo with the scenario's cameras, two moving targets, light and ground
truth."""

import math
import os
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

import cv2
import mujoco
import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.camera_placement import MAX_RESOLUTION, CameraPlacement
from ivr_pin.drive import DriveProfile, JointReference
from ivr_pin.drive_kernels import exceeds, servo_controls
from ivr_pin.errors import InputError, SimulationError
from ivr_pin.ground_truth import GroundTruth
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import JOINT_SPHERES, ArmModel
from ivr_pin.resources import data_dir, robot_urdf_path
from ivr_pin.scenario import Scenario
from ivr_pin.sim.build import ARM_PREFIX, VELOCITY_MARGIN, build_world_model
from ivr_pin.sim.lens import Lens
from ivr_pin.sim.lighting import AmbientSweep

ACTUATIONS: tuple[str, ...] = ("servo", "torque")
"""How the World's joints are driven: ``servo`` follows joint position commands
(:meth:`World.step`), ``torque`` applies a controller's joint torques
(:meth:`World.apply_torque`)."""

# MuJoCo's camera looks along its -z with y up; OpenCV's along +z with y down.
_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


NOISE_TABLE_SIZE = 1 << 23
"""Gaussian samples in a world's table of image noise (16 MB): four 800 × 800 views' worth."""


class World:
    r"""The simulated world: physics at 2 ms steps, cameras rendered headless, ground truth.

    Positions going in and out are in the arm's *base* frame (joint 1, 0.5 m above the floor).

    The arm follows joint position commands through drives made of a position servo (critically
    damped at the joint's largest inertia) with inverse-dynamics feedforward, and gravity
    compensation. Their reference follows the command, interpolated over each control period,
    within 97 % of the URDF's velocity limit and 70 % of the acceleration its effort limit gives
    the joint's largest inertia. So a step settles without overshoot, within 0.5 s for 0.1 rad on
    joints 1–3 and 0.5 rad on joint 4 (larger steps move at the limits), and a smooth command
    stream at 30 Hz is followed within a few milliradians. The arm touches nothing (no
    contacts).

    Documented behaviours:

    * a command outside the joint limits is clipped to them and counted in
      :attr:`clipped_commands`;
    * the effort limit (1000 N m, the original world's) cannot carry fast motions of several
      heavy joints at once (their coupling and centrifugal torques exceed it): the arm then lags
      its reference and may exceed its velocity limit, and every physics step on which a joint
      moves faster than 1 % over its limit is counted in :attr:`velocity_limit_exceeded_steps`.

    Both counters start again from zero at every :meth:`reset`.

    With ``actuation="torque"`` the joints are driven by the torques a controller sends instead
    (:meth:`apply_torque`, a physics step at a time): motors on the joints, no servo, no
    gravity compensation (the controller carries the arm's weight), each torque clipped to the
    URDF's effort limit and every physics step with a torque clipped counted in
    :attr:`saturated_torque_steps`. :meth:`step` then raises, as :meth:`apply_torque` does
    with servos.

    The cameras are the scenario's (:attr:`Scenario.cameras
    <ivr_pin.scenario.Scenario.cameras>`, the original two by default), each rendered at its
    own resolution; one with lens distortion is rendered as a larger pinhole view and warped
    (:class:`~ivr_pin.sim.lens.Lens`).

    Args:
        scenario: the targets' trajectories and the cameras; ``None`` gives the original
            world's orbits and cameras.
        light_sweep: sweep the ambient light between 0.1 and 0.7 (on by default, as in the
            original); off keeps it at the ``sim/world.xml`` value.
        image_noise_std: standard deviation of Gaussian noise added to every rendered pixel, in
            8-bit levels (0 for none). Each image takes its noise, rounded to whole levels and
            clipped with the image to 0–255, from a seeded table of :data:`NOISE_TABLE_SIZE`
            Gaussian samples at a seeded random offset (:meth:`render`).
        seed: seed of the image noise.
        resolution: (width, height) of every camera's images, px, in place of the
            scenario's (each camera keeps its field of view); ``None`` keeps them.
        urdf: the arm's URDF; ``None`` is the bundled one.
        world_xml: the world around the arm; ``None`` is the bundled ``sim/world.xml``.
        actuation: one of :data:`ACTUATIONS`.
        robot: a bundled robot by name (:data:`~ivr_pin.resources.ROBOTS`: ``coloured``, the
            default, or ``black``), instead of ``urdf``.

    Raises:
        InputError: an unknown actuation or robot, both ``robot`` and ``urdf``, a negative or
            non-finite noise, a resolution that is not two whole numbers of pixels in
            1..4096.
        SimulationError: the world and the URDF do not build together.
    """

    def __init__(
        self,
        scenario: Scenario | None = None,
        *,
        light_sweep: bool = True,
        image_noise_std: float = 0.0,
        seed: int = 0,
        resolution: tuple[int, int] | None = None,
        urdf: str | os.PathLike[str] | None = None,
        world_xml: str | os.PathLike[str] | None = None,
        actuation: str = "servo",
        robot: str | None = None,
    ) -> None:
        if robot is not None:
            if urdf is not None:
                raise InputError(f"give a robot or a urdf, not both; got {robot!r} and {urdf!r}")
            urdf = robot_urdf_path(robot)
        if actuation not in ACTUATIONS:
            raise InputError(
                f"unknown actuation {actuation!r}; the actuations are {', '.join(ACTUATIONS)}"
            )
        self.actuation = actuation
        self.arm = ArmModel(urdf)
        self.scenario = Scenario.original() if scenario is None else scenario
        self.camera_placements: tuple[CameraPlacement, ...] = (
            self.scenario.cameras
            if resolution is None
            else tuple(
                p.with_resolution(self._checked_resolution(resolution))
                for p in self.scenario.cameras
            )
        )
        """The cameras as the scenario places them (at ``resolution`` where one is given)."""
        self._lenses = {p.name: Lens(p) for p in self.camera_placements}
        world_path = data_dir("sim") / "world.xml" if world_xml is None else Path(world_xml)
        self._world = build_world_model(
            self.arm.urdf_path,
            world_path,
            tuple(self._lenses.values()),
            gravity_compensation=actuation == "servo",
        )
        if self._world.joint_names != self.arm.joint_names:
            raise SimulationError(
                f"MuJoCo's joints {self._world.joint_names} differ from Pinocchio's "
                f"{self.arm.joint_names}"
            )
        self.model: mujoco.MjModel = self._world.model
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self.ambient = AmbientSweep() if light_sweep else None
        if not (math.isfinite(image_noise_std) and image_noise_std >= 0):
            raise InputError(f"image_noise_std must be a finite number ≥ 0; got {image_noise_std}")
        self.image_noise_std = float(image_noise_std)
        self._rng = np.random.default_rng(seed)
        self._noise_table: npt.NDArray[np.int16] | None = None
        self._noise_table_std = 0.0
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self.camera_names: tuple[str, ...] = tuple(
            self.model.camera(i).name for i in range(self.model.ncam)
        )

        self._qpos = np.array(self._world.qpos_address)
        self._dofs = np.array(self._world.dof_address, dtype=np.int64)
        self._servos = np.array(self._world.servo_actuators, dtype=np.int64)
        self._feedforward = np.array(self._world.feedforward_actuators, dtype=np.int64)
        kp = self.model.actuator_gainprm[self._servos, 0]
        # ctrl = x + (kv / kp) v makes the servo's damping act on v_ref - v, not on v; x is the
        # reference at the step's start, where MuJoCo takes the servo's position error, and
        # x_start = x_end - h v_end (the reference's own Euler step), so ctrl = x_end + (kv / kp
        # - h) v_end: set to x_end, the servo pulled the arm a step ahead of its reference
        self._velocity_lead = -self.model.actuator_biasprm[self._servos, 2] / kp - self.timestep
        if actuation == "torque":
            # the servos off: their force kp (ctrl - q) - kv v is then zero
            self.model.actuator_gainprm[self._servos, 0] = 0.0
            self.model.actuator_biasprm[self._servos, :3] = 0.0
        self._effort = np.array(self.arm.effort_limit, dtype=np.float64)
        self._kinematics_stale = False
        self._inertia = np.zeros((self.model.nv, self.model.nv))
        self._sphere_bodies = [self.model.body(ARM_PREFIX + name).id for name in JOINT_SPHERES]
        self._sphere_mocap = self._mocap_id("sphere")
        self._box_mocap = self._mocap_id("box")
        self._base = self._world.base_position
        self.drive = DriveProfile(
            VELOCITY_MARGIN * self.arm.velocity_limit,
            self._world.acceleration_limit,
            float(self.model.opt.timestep),
            self.arm.lower,
            self.arm.upper,
        )
        """The servos' trajectory generator: its limits and step (what a
        :class:`~ivr_pin.drive.DriveReplica` needs to replay it from the commands)."""
        self._reference = JointReference(
            self.drive.velocity_limit,
            self.drive.acceleration_limit,
            self.drive.lower,
            self.drive.upper,
        )
        self._command = np.zeros(self.arm.nq)
        self._end_time = 0.0
        self.clipped_commands = 0
        """Commands clipped to the joint limits since the last :meth:`reset`."""
        self.velocity_limit_exceeded_steps = 0
        """Physics steps since the last :meth:`reset` on which a joint exceeded its velocity
        limit by more than 1 %."""
        self.saturated_torque_steps = 0
        """Physics steps since the last :meth:`reset` on which a torque sent to
        :meth:`apply_torque` was clipped to its effort limit."""
        self.torque_steps = 0
        """Physics steps since the last :meth:`reset` driven by :meth:`apply_torque`."""
        self._speed_bound = 1.01 * self.arm.velocity_limit
        self.reset()

    # -- state ---------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self.model.opt.timestep)

    @property
    def box_half_sizes(self) -> FloatArray:
        """The orange box's half sizes along its x, y, z, m, as the world has them (its geom's
        ``size``); the bundled world's are :data:`~ivr_pin.ground_truth.BOX_HALF_SIZES`."""
        return np.array(self.model.geom("box").size, dtype=np.float64)

    def reset(self, q: npt.ArrayLike | None = None, t: float = 0.0) -> None:
        """Place the arm at ``q`` (at rest, commanded to stay) and the targets at time ``t``.

        Also sets the counters :attr:`clipped_commands` and
        :attr:`velocity_limit_exceeded_steps` back to zero.

        Raises:
            InputError: ``q`` has the wrong shape, is not finite or is outside the joint limits.
        """
        position = np.zeros(self.arm.nq) if q is None else as_joint_vector(q, self.arm.nq)
        outside = (position < self.arm.lower) | (position > self.arm.upper)
        if outside.any():
            names = [n for n, o in zip(self.arm.joint_names, outside, strict=True) if o]
            raise InputError(
                f"q = {position.tolist()} is outside the joint limits at {names} "
                f"(lower {self.arm.lower.tolist()}, upper {self.arm.upper.tolist()})"
            )
        if not math.isfinite(t):
            raise InputError(f"t must be finite; got {t}")
        mujoco.mj_resetData(self.model, self.data)
        self.data.time = t
        self.data.qpos[self._qpos] = position
        self.data.ctrl[self._servos] = position
        self.data.ctrl[self._feedforward] = 0.0
        self._reference.reset(position)
        self._command = position.copy()
        self._end_time = t
        self.clipped_commands = 0
        self.velocity_limit_exceeded_steps = 0
        self.saturated_torque_steps = 0
        self.torque_steps = 0
        self._place_targets()
        mujoco.mj_forward(self.model, self.data)
        self._kinematics_stale = False

    def step(self, q_command: npt.ArrayLike, dt: float) -> None:
        r"""Command joint positions ``q_command`` (rad) and advance the physics by ``dt`` (s).

        As a drive fed at the control rate does, the servos' target moves linearly from the
        previous command to this one over ``dt`` (a held command is a still target), and their
        reference follows it within the velocity and acceleration limits. Each physics step the
        servo gets the reference position and velocity, and the feedforward torque
        :math:`M(q)\,a_{ref} + c(q, \dot q)` (the inertia and Coriolis terms; gravity is
        compensated separately), so the joints ride on the reference.

        The physics runs in whole steps of :attr:`timestep`; ``dt`` need not be a multiple of it
        (a 30 Hz loop steps 16 or 17 times): the world keeps its own end time, so rounding never
        accumulates. A command outside the joint limits is clipped and counted.

        Raises:
            InputError: ``q_command`` has the wrong shape or is not finite, or ``dt`` ≤ 0.
            SimulationError: the World is torque-driven.
        """
        if self.actuation != "servo":
            raise SimulationError(
                "this World is torque-driven: send torques with apply_torque, or build it with "
                'actuation="servo" for position commands'
            )
        command = as_joint_vector(q_command, self.arm.nq, name="q_command")
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a finite number of seconds > 0; got {dt}")
        clipped = np.clip(command, self.arm.lower, self.arm.upper)
        if not np.array_equal(clipped, command):
            self.clipped_commands += 1
        previous, self._command = self._command, clipped
        self._end_time += dt
        steps = round((self._end_time - self.data.time) / self.timestep)
        if steps > 0:
            self._run_servos(previous, clipped, steps)
        self._place_targets()
        # mj_step leaves positions of the previous step in xpos: bring everything to data.time
        mujoco.mj_forward(self.model, self.data)

    def apply_torque(self, tau: npt.ArrayLike, steps: int = 1) -> None:
        """Apply joint torques ``tau`` (N m) for ``steps`` physics steps (held), torque drive.

        Each torque is clipped to the joint's effort limit first (a step with one clipped counts
        in :attr:`saturated_torque_steps`). The targets move with the clock; the positions the
        cameras and :meth:`truth` see are brought up to date when they are next read.

        Raises:
            InputError: ``tau`` has the wrong shape or is not finite, or ``steps`` is not an
                integer ≥ 1.
            SimulationError: the World is servo-driven.
        """
        if self.actuation != "torque":
            raise SimulationError(
                'apply_torque needs a torque-driven World (actuation="torque"); this one follows '
                "position commands (step)"
            )
        torque = as_joint_vector(tau, self.arm.nq, name="tau")
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise InputError(f"steps must be an integer >= 1; got {steps!r}")
        clipped = np.clip(torque, -self._effort, self._effort)
        saturated = not np.array_equal(clipped, torque)
        model, data, dofs, bound = self.model, self.data, self._dofs, self._speed_bound
        data.ctrl[self._feedforward] = clipped
        for _ in range(steps):
            mujoco.mj_step(model, data)
            if (np.abs(data.qvel[dofs]) > bound).any():
                self.velocity_limit_exceeded_steps += 1
        self.torque_steps += steps
        if saturated:
            self.saturated_torque_steps += steps
        self._end_time = float(data.time)
        self._kinematics_stale = True

    def _fresh(self) -> None:
        """Bring the bodies' and targets' positions to :attr:`t` after torque steps (mj_step
        leaves those of the step before)."""
        if self._kinematics_stale:
            self._place_targets()
            mujoco.mj_forward(self.model, self.data)
            self._kinematics_stale = False

    def _run_servos(self, start: FloatArray, end: FloatArray, steps: int) -> None:
        model, data, reference, h = self.model, self.data, self._reference, self.timestep
        servos, feedforward, dofs = self._servos, self._feedforward, self._dofs
        lead, inertia, bound = self._velocity_lead, self._inertia, self._speed_bound
        velocity = (end - start) / (steps * h)
        span = end - start
        ctrl, bias, gravity, qvel = data.ctrl, data.qfrc_bias, data.qfrc_gravcomp, data.qvel
        for k in range(1, steps + 1):
            position = reference.advance_along(start, span, k / steps, velocity, h)
            mujoco.mj_step1(model, data)  # positions and velocities: M(q), c(q, v) of now
            mujoco.mj_fullM(model, data, inertia)
            servo_controls(
                position, reference.velocity, lead, inertia @ reference.acceleration, bias,
                gravity, dofs, servos, feedforward, ctrl,
            )  # fmt: skip
            mujoco.mj_step2(model, data)
            if exceeds(qvel, dofs, bound):
                self.velocity_limit_exceeded_steps += 1

    def truth(self) -> GroundTruth:
        """The true joint angles, sphere centres and target centres at :attr:`t`, base frame."""
        self._fresh()
        positions = self.data.xpos[self._sphere_bodies] - self._base
        return GroundTruth(
            t=self.t,
            q=self.data.qpos[self._qpos].copy(),
            joint_spheres=dict(zip(JOINT_SPHERES, positions, strict=True)),
            sphere=self.data.mocap_pos[self._sphere_mocap] - self._base,
            box=self.data.mocap_pos[self._box_mocap] - self._base,
        )

    @property
    def reference_position(self) -> FloatArray:
        """(4,) rad: where the drives' references are (the servos' set points, which the joints
        follow to their tracking error); a copy."""
        return self._reference.position.copy()

    @property
    def joint_position(self) -> FloatArray:
        """The arm's joint angles, rad (the true ones: what :meth:`truth` reports as ``q``,
        without bringing the bodies' positions up to date)."""
        position: FloatArray = self.data.qpos[self._qpos].copy()
        return position

    @property
    def joint_velocity(self) -> FloatArray:
        """The arm's joint velocities, rad/s."""
        velocity: FloatArray = self.data.qvel[self._dofs].copy()
        return velocity

    # -- cameras -------------------------------------------------------------------------

    @property
    def resolutions(self) -> dict[str, tuple[int, int]]:
        """Each camera's image size (width, height), px, by name."""
        return {p.name: p.resolution for p in self.camera_placements}

    def camera_models(self) -> dict[str, CameraModel]:
        """Every camera as plain data (intrinsics, distortion, pose in the base frame, size),
        by name: the true cameras, their poses as MuJoCo places them."""
        models = {}
        for index, name in enumerate(self.camera_names):
            rotation_mj = self.data.cam_xmat[index].reshape(3, 3)
            lens = self._lenses[name]
            width, height = lens.render_size
            render = CameraModel.from_vertical_fov(
                name,
                width,
                height,
                math.radians(float(self.model.cam_fovy[index])),
                position=self.data.cam_xpos[index] - self._base,
                rotation=_MUJOCO_TO_OPENCV @ rotation_mj.T,
            )
            true = lens.placement.model()
            # the render's focal length (at the lens's scale) with the lens's own image size
            # and distortion
            K = true.K.copy()
            K[0, 0] = K[1, 1] = render.K[1, 1] / lens.scale
            models[name] = CameraModel(
                name, true.width, true.height, K, render.R, render.t, true.distortion
            )
        return models

    def render(self, cameras: Iterable[str] | None = None) -> dict[str, npt.NDArray[np.uint8]]:
        """RGB images ``(height, width, 3)`` uint8 of the named cameras (default: all), headless.

        Raises:
            SimulationError: an unknown camera name, or no OpenGL for offscreen rendering.
        """
        names = self.camera_names if cameras is None else tuple(cameras)
        unknown = [name for name in names if name not in self.camera_names]
        if unknown:
            raise SimulationError(
                f"unknown camera(s) {unknown}; the world's cameras are {list(self.camera_names)}"
            )
        self._fresh()
        if self.ambient is not None:
            self.model.vis.headlight.ambient[:] = self.ambient(self.t)
        images = {}
        for name in names:
            lens = self._lenses[name]
            renderer = self._renderer_for(lens.render_size)
            renderer.update_scene(self.data, camera=name)
            image = lens.image(renderer.render())
            if self.image_noise_std > 0:
                image = self._noisy(image)
            images[name] = image
        return images

    def _noisy(self, image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
        """``image`` with the world's noise: a window of the seeded table of rounded Gaussian
        samples at a seeded offset, added and clipped to 0–255.

        Rounding the noise and adding it to the whole levels of a rendered image is rounding
        their sum (``rint(i + n) = i + rint(n)`` for an integer i), so each pixel's noise is
        what a fresh draw would give; drawing 1.9 million fresh samples per view cost 42 ms,
        the window 1.2 ms. Two images' windows overlap only at random shifts, so no pixel sees
        the same draw twice in a row but by chance. The same seed gives the same images."""
        table = self._noise_table
        if table is None or self._noise_table_std != self.image_noise_std:
            size = max(NOISE_TABLE_SIZE, 2 * image.size)
            draw = self._rng.normal(0.0, self.image_noise_std, size)
            table = self._noise_table = np.rint(draw).clip(-255, 255).astype(np.int16)
            self._noise_table_std = self.image_noise_std
        if table.size < image.size:
            self._noise_table = None
            return self._noisy(image)
        offset = int(self._rng.integers(0, table.size - image.size + 1))
        window = table[offset : offset + image.size].reshape(image.shape)
        return np.asarray(cv2.add(image, window, dtype=cv2.CV_8U), dtype=np.uint8)

    def close(self) -> None:
        """Free the renderers' OpenGL contexts (the world can still step, and render again)."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers = {}

    def __enter__(self) -> "World":
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    # -- internals -----------------------------------------------------------------------

    @staticmethod
    def _checked_resolution(resolution: tuple[int, int]) -> tuple[int, int]:
        try:
            width, height = (int(v) for v in resolution)
        except (TypeError, ValueError):
            raise InputError(
                f"resolution must be (width, height) in px; got {resolution!r}"
            ) from None
        if not (1 <= width <= MAX_RESOLUTION and 1 <= height <= MAX_RESOLUTION):
            raise InputError(
                f"resolution must be positive and at most {MAX_RESOLUTION} px a side; got "
                f"{width} × {height}"
            )
        return width, height

    def _renderer_for(self, size: tuple[int, int]) -> mujoco.Renderer:
        """The renderer of images of ``size`` (width, height), made on first use."""
        renderer = self._renderers.get(size)
        if renderer is None:
            width, height = size
            try:
                renderer = mujoco.Renderer(self.model, height=height, width=width)
            except Exception as error:  # MuJoCo raises bare exceptions from its GL back ends
                backend = os.environ.get("MUJOCO_GL", "(unset)")
                raise SimulationError(
                    f"no OpenGL context for offscreen rendering (MUJOCO_GL={backend}): {error}; "
                    "on a machine without a display set MUJOCO_GL=egl (Mesa's EGL)"
                ) from error
            self._renderers[size] = renderer
        return renderer

    def _mocap_id(self, body: str) -> int:
        mocap = int(self.model.body(body).mocapid[0])
        if mocap < 0:
            raise SimulationError(f"the world's body {body!r} must be a mocap body")
        return mocap

    def _place_targets(self) -> None:
        t = self.t
        self.data.mocap_pos[self._sphere_mocap] = self._base + self.scenario.sphere(t)
        self.data.mocap_pos[self._box_mocap] = self._base + self.scenario.box(t)
