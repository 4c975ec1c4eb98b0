"""Control: task-space PID, damped-least-squares resolved rate within limits, target tracking.

Pure steps with explicit state, numpy arrays in and out; never imports mujoco, never reads the
simulator's ground truth.
"""

from ivr_pin.control.kinematics import (
    AnalyticEndEffector,
    EndEffectorKinematics,
    PinocchioEndEffector,
)
from ivr_pin.control.pid import PIDGains, TaskSpacePID
from ivr_pin.control.resolved_rate import (
    Damping,
    JointLimits,
    RateStep,
    ResolvedRate,
    damped_least_squares,
)
from ivr_pin.control.tracker import JointCommand, TargetTracker

__all__ = [
    "AnalyticEndEffector",
    "Damping",
    "EndEffectorKinematics",
    "JointCommand",
    "JointLimits",
    "PIDGains",
    "PinocchioEndEffector",
    "RateStep",
    "ResolvedRate",
    "TargetTracker",
    "TaskSpacePID",
    "damped_least_squares",
]
