"""ArmModel: the arm's frame positions, Jacobians and dynamics, from one URDF, through Pinocchio."""

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ivr_pin.errors import InputError, UnknownFrameError, UrdfError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.resources import arm_urdf_path
from ivr_pin.urdf import joints_not_one_dof, load_pinocchio_model

JOINT_SPHERES: tuple[str, ...] = ("yellow", "blue", "green", "red")
"""The arm's joint spheres, base to tip: their colours, and the robot model's frames at their
centres."""
MARKER_FRAMES: tuple[str, ...] = (*JOINT_SPHERES, "end_effector")
"""The arm's marker frames: the centres of the joint spheres, and the tool point (at red)."""

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ArmModel:
    r"""Kinematics and dynamics of a fixed-base robot read from a URDF (by default the 4-DOF arm).

    Positions are metres in the URDF's root frame. For the bundled arm that is the *base* frame:
    the frame of joint 1, 0.5 m above the floor, where the report's :math:`K(q)` lives, so
    ``frame_position(q, "red")`` equals ``ivr_pin.analytic.fk(q)``.

    Configurations ``q`` are float64 arrays of shape ``(nq,)`` in radians (metres for prismatic
    joints), in the URDF's joint order (joint1..joint4 for the arm); joint velocities ``v`` and
    accelerations ``a`` likewise, in rad/s and rad/s². A wrong shape or a non-finite entry raises
    :class:`~ivr_pin.errors.InputError` (a ``ValueError``); an unknown frame raises
    :class:`~ivr_pin.errors.UnknownFrameError` listing the valid names.

    The dynamics (:meth:`mass_matrix`, :meth:`nonlinear_effects`, :meth:`gravity_torque`) are
    those of :math:`M(q)\,\ddot q + h(q, \dot q) = \tau` with the URDF's inertias and the
    model's gravity, ``model.gravity`` (Pinocchio's default, :math:`(0, 0, -9.81)` m/s², that of
    ``sim/world.xml``); ``tests/integration/test_dynamics_against_mujoco.py`` checks them against
    MuJoCo's. Every result is a new array, never a view into the ``pinocchio.Data`` workspace.

    :meth:`from_pinocchio` wraps a Pinocchio model built elsewhere (any fixed-base robot).

    One ``ArmModel`` owns one ``pinocchio.Data`` workspace: it is cheap to create one per thread,
    and not safe to share one between threads.

    Args:
        urdf: path of a URDF file; ``None`` loads the bundled ``urdf/ivr_arm.urdf``.
        marker_frames: the frames that :meth:`frame_positions` returns; ``None`` takes those of
            :data:`MARKER_FRAMES` that the model has (all five for the bundled arm).
    """

    def __init__(
        self,
        urdf: str | os.PathLike[str] | None = None,
        marker_frames: Sequence[str] | None = None,
    ) -> None:
        path = arm_urdf_path() if urdf is None else Path(urdf)
        self._setup(load_pinocchio_model(path), marker_frames, path, path.name)

    @classmethod
    def from_pinocchio(
        cls, model: pin.Model, marker_frames: Sequence[str] | None = None
    ) -> "ArmModel":
        """Wrap a Pinocchio model built elsewhere (a reduced model, example-robot-data's Panda).

        The model is used as given (not copied); the wrapper makes its own ``Data``. Every
        method works as for a URDF's model, with positions in the model's root frame. Such an
        arm has no URDF file: :attr:`urdf_path` raises :class:`~ivr_pin.errors.UrdfError`
        (the simulated world is built from a file).

        Args:
            model: a fixed-base ``pinocchio.Model`` whose joints have one degree of freedom
                each (``nq == nv`` joint by joint), e.g. after
                ``pinocchio.buildReducedModel`` has locked a gripper's fingers.
            marker_frames: as for the constructor.

        Raises:
            InputError: ``model`` is not a ``pinocchio.Model``, has no joints, or has a joint
                with more or fewer than one degree of freedom.
        """
        if not isinstance(model, pin.Model):
            raise InputError(f"model must be a pinocchio.Model; got {type(model).__name__}")
        if model.nq == 0:
            raise InputError(f"model {model.name!r} has no movable joints")
        multi = joints_not_one_dof(model)
        if multi:
            raise InputError(
                f"model {model.name!r}: every joint must have one degree of freedom; got {multi}"
            )
        arm = cls.__new__(cls)
        arm._setup(model, marker_frames, None, f"pinocchio model {model.name!r}")
        return arm

    def _setup(
        self,
        model: pin.Model,
        marker_frames: Sequence[str] | None,
        urdf_path: Path | None,
        source: str,
    ) -> None:
        self._urdf_path = urdf_path
        self._source = source
        self.model: pin.Model = model
        self.data: pin.Data = self.model.createData()
        self.nq: int = int(self.model.nq)
        self.joint_names: tuple[str, ...] = tuple(self.model.names[1:])
        self.lower: FloatArray = _read_only(self.model.lowerPositionLimit)
        self.upper: FloatArray = _read_only(self.model.upperPositionLimit)
        self.velocity_limit: FloatArray = _read_only(self.model.velocityLimit)
        self.effort_limit: FloatArray = _read_only(self.model.effortLimit)

        # A link and a joint may share a name; the link (BODY frame) is the one users mean.
        ids: dict[str, int] = {}
        for frame_id, frame in enumerate(self.model.frames):
            if frame.name not in ids or frame.type == pin.FrameType.BODY:
                ids[frame.name] = frame_id
        self._frame_ids = ids
        self.frame_names: tuple[str, ...] = tuple(ids)

        if marker_frames is None:
            marker_frames = [name for name in MARKER_FRAMES if name in ids]
        self.marker_frames: tuple[str, ...] = tuple(marker_frames)
        self._marker_ids = tuple(self.frame_id(name) for name in self.marker_frames)

    @property
    def urdf_path(self) -> Path:
        """The URDF file the model was read from.

        Raises:
            UrdfError: the model was wrapped by :meth:`from_pinocchio` and has no file.
        """
        if self._urdf_path is None:
            raise UrdfError(f"{self._source} was not read from a URDF file")
        return self._urdf_path

    def __repr__(self) -> str:
        return (
            f"ArmModel({self._describe()}: {self.nq} joints {list(self.joint_names)}, "
            f"markers {list(self.marker_frames)})"
        )

    def _describe(self) -> str:
        return self._source if self._urdf_path is None else repr(str(self._urdf_path))

    def frame_id(self, frame: str) -> int:
        """Pinocchio's index of the frame named ``frame``.

        Raises:
            UnknownFrameError: the model has no such frame (the message lists the valid names;
                Pinocchio's own ``getFrameId`` would silently return ``nframes``).
        """
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise UnknownFrameError(
                f"unknown frame {frame!r}; the markers are {list(self.marker_frames)} and "
                f"every frame of {self._source} is one of {list(self.frame_names)}"
            ) from None

    def frame_position(self, q: npt.ArrayLike, frame: str) -> FloatArray:
        """Position :math:`p(q)` of ``frame``'s origin in the root frame, shape ``(3,)``, metres."""
        q = as_joint_vector(q, self.nq)
        try:
            frame_id = self._frame_ids[frame]
        except (KeyError, TypeError):
            frame_id = self.frame_id(frame)  # raises, naming the valid frames
        pin.forwardKinematics(self.model, self.data, q)
        # The translation is a view into Data, overwritten by the next call: hand out a copy.
        position: FloatArray = pin.updateFramePlacement(self.model, self.data, frame_id).translation
        return position.copy()

    def frame_positions(self, q: npt.ArrayLike) -> dict[str, FloatArray]:
        """Positions of every marker frame at ``q``, from one kinematics pass; ``(3,)`` each, m."""
        q = as_joint_vector(q, self.nq)
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q)
        return {
            name: pin.updateFramePlacement(model, data, frame_id).translation.copy()
            for name, frame_id in zip(self.marker_frames, self._marker_ids, strict=True)
        }

    def frame_jacobian(self, q: npt.ArrayLike, frame: str) -> FloatArray:
        r"""Linear Jacobian :math:`J = \partial p / \partial q` of ``frame``'s origin, ``(3, nq)``.

        This is the linear part of Pinocchio's frame Jacobian in ``LOCAL_WORLD_ALIGNED`` (axes of
        the root frame, origin at the frame), so :math:`\dot p = J(q)\,\dot q` in m/s for
        :math:`\dot q` in rad/s. For ``frame="red"`` on the bundled arm it equals the report's
        :math:`J = [A\;B\;C\;D]` (``ivr_pin.analytic.jacobian``).
        """
        q = as_joint_vector(q, self.nq)
        try:
            frame_id = self._frame_ids[frame]
        except (KeyError, TypeError):
            frame_id = self.frame_id(frame)  # raises, naming the valid frames
        jacobian: FloatArray = pin.computeFrameJacobian(
            self.model, self.data, q, frame_id, _LOCAL_WORLD_ALIGNED
        )[:3]
        return jacobian

    def frame_kinematics(
        self, q: npt.ArrayLike, frames: Sequence[str]
    ) -> tuple[FloatArray, FloatArray]:
        """Positions ``(k, 3)`` m and linear Jacobians ``(k, 3, nq)`` of ``frames`` at ``q``.

        The same as :meth:`frame_position` and :meth:`frame_jacobian` frame by frame, from one
        kinematics pass (``computeJointJacobians``) for them all: what an estimator evaluating
        several markers at once wants.
        """
        q = as_joint_vector(q, self.nq)
        ids = [self.frame_id(f) for f in frames]
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        positions = np.empty((len(ids), 3))
        jacobians = np.empty((len(ids), 3, self.nq))
        for index, frame_id in enumerate(ids):
            positions[index] = data.oMf[frame_id].translation
            jacobians[index] = pin.getFrameJacobian(model, data, frame_id, _LOCAL_WORLD_ALIGNED)[:3]
        return positions, jacobians

    def mass_matrix(self, q: npt.ArrayLike) -> FloatArray:
        r"""Joint-space inertia matrix :math:`M(q)`, shape ``(nq, nq)``, kg m² (rad, s).

        :math:`M(q) = \sum_i J_i(q)^\top \mathcal{I}_i J_i(q)` over the links, with
        :math:`J_i` the spatial Jacobian of link :math:`i` and :math:`\mathcal{I}_i` its
        spatial inertia from the URDF's ``<inertial>``; so the kinetic energy is
        :math:`T = \tfrac12 \dot q^\top M(q)\, \dot q` and the equations of motion read
        :math:`M(q)\,\ddot q + h(q, \dot q) = \tau`. It is symmetric positive definite.

        Computed by Pinocchio's composite-rigid-body algorithm (``pinocchio.crba``), which
        works out the upper triangle; Pinocchio 4's Python binding copies it into the lower
        one, not every version has. The matrix returned is built from the upper triangle
        alone, so it is exactly symmetric whatever the version, and it is a new array, not a
        view into ``data.M``.
        """
        q = as_joint_vector(q, self.nq)
        upper = np.triu(pin.crba(self.model, self.data, q))
        mass: FloatArray = upper + np.triu(upper, 1).T
        return mass

    def nonlinear_effects(self, q: npt.ArrayLike, v: npt.ArrayLike) -> FloatArray:
        r"""Bias torques :math:`h(q, \dot q) = C(q, \dot q)\,\dot q + g(q)`, shape ``(nq,)``, N m.

        The joint torques that hold the arm at zero acceleration while it moves at ``v``
        (rad/s, the URDF's joint order): Coriolis and centrifugal torques plus
        :meth:`gravity_torque`, so :math:`\tau = M(q)\,\ddot q + h(q, \dot q)`, and
        :math:`h(q, 0) = g(q)`. Equal to inverse dynamics at zero acceleration,
        ``pinocchio.rnea(model, data, q, v, 0)``, here by ``pinocchio.nonLinearEffects``;
        gravity is the model's (``model.gravity``, by default :math:`(0, 0, -9.81)` m/s² in
        the root frame, which for the bundled arm is the world's vertical).

        Raises:
            InputError: ``q`` or ``v`` has the wrong shape or a non-finite entry.
        """
        q = as_joint_vector(q, self.nq)
        v = as_joint_vector(v, self.nq, "v")
        bias: FloatArray = pin.nonLinearEffects(self.model, self.data, q, v)
        return bias.copy()

    def gravity_torque(self, q: npt.ArrayLike) -> FloatArray:
        r"""Gravity torques :math:`g(q) = \partial V / \partial q`, shape ``(nq,)``, N m.

        :math:`V(q) = -\sum_i m_i\, \mathbf{g}^\top c_i(q)` is the potential energy of the links
        (masses :math:`m_i`, centres of mass :math:`c_i` in the root frame) in the model's
        gravity :math:`\mathbf{g}` (``model.gravity``, by default :math:`(0, 0, -9.81)` m/s²).
        A joint torque of :math:`g(q)` holds the arm still at ``q``: it is
        :meth:`nonlinear_effects` at zero velocity. By
        ``pinocchio.computeGeneralizedGravity``.
        """
        q = as_joint_vector(q, self.nq)
        gravity: FloatArray = pin.computeGeneralizedGravity(self.model, self.data, q)
        return gravity.copy()

    def frame_acceleration(
        self, q: npt.ArrayLike, v: npt.ArrayLike, a: npt.ArrayLike, frame: str
    ) -> FloatArray:
        r"""Linear acceleration :math:`\ddot p` of ``frame``'s origin, shape ``(3,)``, m/s².

        The classical acceleration (the second time derivative of the origin's position
        :math:`p(q)`, in the root frame's axes) when the joints move with velocity ``v``
        (rad/s) and acceleration ``a`` (rad/s²) at ``q``:

        .. math:: \ddot p = J(q)\,\ddot q + \dot J(q, \dot q)\,\dot q,

        with :math:`J` the linear Jacobian of :meth:`frame_jacobian`. It is not the linear
        part of the spatial acceleration, which lacks the centripetal term
        :math:`\omega \times \dot p`. With ``a = 0`` it is the drift term
        :math:`\dot J(q, \dot q)\,\dot q` alone, what an operational-space or QP
        controller needs (cheaper than forming :math:`\dot J`). It is kinematics only:
        gravity plays no part (unlike MuJoCo's ``cacc``, which carries :math:`-\mathbf{g}`).

        By second-order ``pinocchio.forwardKinematics`` and
        ``pinocchio.getFrameClassicalAcceleration`` in ``LOCAL_WORLD_ALIGNED``.

        Raises:
            InputError: ``q``, ``v`` or ``a`` has the wrong shape or a non-finite entry.
            UnknownFrameError: the model has no such frame.
        """
        q = as_joint_vector(q, self.nq)
        v = as_joint_vector(v, self.nq, "v")
        a = as_joint_vector(a, self.nq, "a")
        try:
            frame_id = self._frame_ids[frame]
        except (KeyError, TypeError):
            frame_id = self.frame_id(frame)  # raises, naming the valid frames
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        acceleration: FloatArray = pin.getFrameClassicalAcceleration(
            model, data, frame_id, _LOCAL_WORLD_ALIGNED
        ).linear
        return acceleration.copy()


def _read_only(values: FloatArray) -> FloatArray:
    array = np.array(values, dtype=np.float64)
    array.flags.writeable = False
    return array
