"""Control: task-space PID, damped-least-squares resolved rate within limits, target tracking;
task stacks of any length (the end effector, the arm's clearance from the box, the joints'
margins) by recursive projectors, a weighted QP and a strict QP, for any Pinocchio model.

Pure steps with explicit state, numpy arrays in and out; never imports mujoco, never reads the
simulator's ground truth.
"""

from ivr_pin.control.box_clearance_task import (
    BoxClearanceParameters,
    BoxClearanceRows,
    BoxClearanceTask,
)
from ivr_pin.control.clearance import Clearance, ClearanceParameters, ClearanceTerm
from ivr_pin.control.damping import Damping
from ivr_pin.control.joint_margin_task import JointMarginTask
from ivr_pin.control.kinematics import (
    AnalyticEndEffector,
    EndEffectorKinematics,
    PinocchioEndEffector,
)
from ivr_pin.control.limits import JointLimits, StepBounds, step_bounds
from ivr_pin.control.nullspace import nullspace_projector
from ivr_pin.control.pid import PIDGains, TaskSpacePID
from ivr_pin.control.resolved_rate import RateStep, ResolvedRate, damped_least_squares
from ivr_pin.control.stack_projector import ProjectorStackStep, StackProjector
from ivr_pin.control.stack_qp import QPStackStep, StrictStackQP, WeightedStackQP
from ivr_pin.control.stage_solvers import STAGE_SOLVERS, StageAnswer, StageSolver, stage_solver
from ivr_pin.control.task_level import LinearInequalities, TaskLevel
from ivr_pin.control.tracker import JointCommand, TargetTracker

__all__ = [
    "STAGE_SOLVERS",
    "AnalyticEndEffector",
    "BoxClearanceParameters",
    "BoxClearanceRows",
    "BoxClearanceTask",
    "Clearance",
    "ClearanceParameters",
    "ClearanceTerm",
    "Damping",
    "EndEffectorKinematics",
    "JointCommand",
    "JointLimits",
    "JointMarginTask",
    "LinearInequalities",
    "PIDGains",
    "PinocchioEndEffector",
    "ProjectorStackStep",
    "QPStackStep",
    "RateStep",
    "ResolvedRate",
    "StackProjector",
    "StageAnswer",
    "StageSolver",
    "StepBounds",
    "StrictStackQP",
    "TargetTracker",
    "TaskLevel",
    "TaskSpacePID",
    "WeightedStackQP",
    "damped_least_squares",
    "nullspace_projector",
    "stage_solver",
    "step_bounds",
]
