r"""The end effector's position and Jacobian, as the controller reads them: in Python floats.

The controller needs :math:`p(q)` (m, base frame) and the columns of :math:`J(q) = \partial p /
\partial q` (m/rad) once a step, and then works in floats (a 3 × 3 solve in numpy costs more than
the whole step). Two sources give the same numbers: :class:`PinocchioEndEffector`, the URDF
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
    """Anything that gives the end effector's position and Jacobian columns at ``q``."""

    def __call__(self, q: FloatArray) -> tuple[list[float], list[list[float]]]:
        """``(p, columns)`` at ``q`` (a finite float64 array ``(nq,)``, rad, not checked again):
        ``p`` 3 floats (m, base frame) and ``columns[j]`` = :math:`\\partial p/\\partial q_j`
        as ``[x, y, z]`` (m/rad)."""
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

    def __call__(self, q: FloatArray) -> tuple[list[float], list[list[float]]]:
        """Position and Jacobian columns of the frame at ``q``."""
        jacobian = pin.computeFrameJacobian(
            self._model, self._data, q, self.frame_id, _LOCAL_WORLD_ALIGNED
        )
        columns: list[list[float]] = jacobian[:3].T.tolist()
        position: list[float] = self._translation.tolist()
        return position, columns


class AnalyticEndEffector:
    """The report's :math:`K(q)` and :math:`J(q)` (:mod:`ivr_pin.analytic`): the red sphere."""

    def __call__(self, q: FloatArray) -> tuple[list[float], list[list[float]]]:
        """Position and Jacobian columns of the end effector at ``q`` (4 joints)."""
        position: list[float] = analytic.fk(q).tolist()
        columns: list[list[float]] = analytic.jacobian(q).T.tolist()
        return position, columns
