"""Control: task-space PID, damped-least-squares resolved rate within limits, target tracking;
null-space control (clearance task, projector, weighted and strict QPs) for any Pinocchio model.

Pure steps with explicit state, numpy arrays in and out; never imports mujoco, never reads the
simulator's ground truth.
"""

from ivr_pin.control.clearance import Clearance, ClearanceParameters, ClearanceTerm
from ivr_pin.control.damping import Damping
from ivr_pin.control.hierarchical_qp import (
    PERSISTENT_OSQP,
    QPStep,
    QPWeights,
    StrictQP,
    WeightedQP,
    available_solvers,
)
from ivr_pin.control.kinematics import (
    AnalyticEndEffector,
    EndEffectorKinematics,
    PinocchioEndEffector,
)
from ivr_pin.control.limits import JointLimits, StepBounds, step_bounds
from ivr_pin.control.nullspace import NullSpaceProjector, NullSpaceStep, nullspace_projector
from ivr_pin.control.osqp_problem import OSQPResult, OSQPSettings, PersistentOSQP
from ivr_pin.control.pid import PIDGains, TaskSpacePID
from ivr_pin.control.resolved_rate import RateStep, ResolvedRate, damped_least_squares
from ivr_pin.control.tracker import JointCommand, TargetTracker

__all__ = [
    "PERSISTENT_OSQP",
    "AnalyticEndEffector",
    "Clearance",
    "ClearanceParameters",
    "ClearanceTerm",
    "Damping",
    "EndEffectorKinematics",
    "JointCommand",
    "JointLimits",
    "NullSpaceProjector",
    "NullSpaceStep",
    "OSQPResult",
    "OSQPSettings",
    "PIDGains",
    "PersistentOSQP",
    "PinocchioEndEffector",
    "QPStep",
    "QPWeights",
    "RateStep",
    "ResolvedRate",
    "StepBounds",
    "StrictQP",
    "TargetTracker",
    "TaskSpacePID",
    "WeightedQP",
    "available_solvers",
    "damped_least_squares",
    "nullspace_projector",
    "step_bounds",
]
