r"""The end effector's position and Jacobian, as the controller reads them.

The controller needs :math:`p(q)` (m, base frame), as floats for its PID, and
:math:`J(q) = \partial p / \partial q` (m/rad), as an array for its compiled resolved-rate
kernel, once a step. Two sources give the same numbers: :class:`PinocchioEndEffector`, the URDF
through Pinocchio (the controller's default), and :class:`AnalyticEndEffector`, the report's
hand-written :math:`K(q)` and :math:`J(q)` in numpy, for comparison.
"""

from typing import Protocol

import pinocchio as pin

from ivr_pin import analytic
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class EndEffectorKinematics(Protocol):
    """Anything that gives the end effector's position and Jacobian at ``q``."""

    def __call__(self, q: FloatArray) -> tuple[list[float], FloatArray]:
        """``(p, J)`` at ``q`` (a finite float64 array ``(nq,)``, rad, not checked again): ``p``
        3 floats (m, base frame) and ``J`` the ``(3, nq)`` float64 position Jacobian (m/rad),
        which may be a view into a workspace, valid until the next call."""
        ...


class PinocchioEndEffector:
    """A frame of an :class:`ArmModel`, through one Pinocchio call a step.

    ``computeFrameJacobian`` runs the kinematics of the frame's support and updates the frame's
    placement in the model's ``Data``, so the position comes with the Jacobian at no extra cost.
    It is read through a view of that placement kept from construction (the ``Data`` owns it,
    and it is never reallocated), which saves the lookup of ``data.oMf[id]`` each step.

    Args:
        arm: the model; its ``Data`` workspace is used (one arm, one thread).
        frame: the end-effector frame; ``"red"``, the red sphere's centre, for the bundled arm.
    """

    def __init__(self, arm: ArmModel, frame: str = "red") -> None:
        self.arm = arm
        self.frame = frame
        self.frame_id = arm.frame_id(frame)  # raises UnknownFrameError for a wrong name
        self._model = arm.model
        self._data = arm.data
        self._translation = arm.data.oMf[self.frame_id].translation

    def __call__(self, q: FloatArray) -> tuple[list[float], FloatArray]:
        """Position and position Jacobian of the frame at ``q``."""
        jacobian: FloatArray = pin.computeFrameJacobian(
            self._model, self._data, q, self.frame_id, _LOCAL_WORLD_ALIGNED
        )
        position: list[float] = self._translation.tolist()
        return position, jacobian[:3]


class AnalyticEndEffector:
    """The report's :math:`K(q)` and :math:`J(q)` (:mod:`ivr_pin.analytic`): the red sphere."""

    def __call__(self, q: FloatArray) -> tuple[list[float], FloatArray]:
        """Position and Jacobian of the end effector at ``q`` (4 joints)."""
        position: list[float] = analytic.fk(q).tolist()
        return position, analytic.jacobian(q)
