"""Numerical inverse kinematics for checking that a scenario does what its file says.

Shared by tests/unit/test_scenario_suite.py: Pinocchio's forward kinematics
(:class:`~ivr_pin.model.ArmModel`) and Levenberg–Marquardt within the joint limits, to find

- :func:`ik_path`: the configurations a controller that moves as little as it can would take
  along a target's path (each solve starts from the last answer, the first from ``q0``), and
- :func:`ik_family`: many configurations that all put the end effector on one point (random
  starts), to see what the spare degree of freedom allows there.
"""

import numpy as np
import numpy.typing as npt

from ivr_pin import ArmModel
from ivr_pin.joint_vectors import FloatArray

FRAME = "red"
"""The end effector's frame."""


def solve_ik(
    arm: ArmModel, target: npt.ArrayLike, start: npt.ArrayLike, iterations: int = 60
) -> tuple[FloatArray, float]:
    """Levenberg–Marquardt on ‖p(q) − x‖² from ``start`` within the limits; (q rad, residual m)."""
    goal = np.asarray(target, dtype=np.float64)
    q = np.clip(np.asarray(start, dtype=np.float64), arm.lower, arm.upper)
    residual = arm.frame_position(q, FRAME) - goal
    cost = float(residual @ residual)
    damping = 1e-4
    for _ in range(iterations):
        if cost < 1e-20:
            break
        jacobian = arm.frame_jacobian(q, FRAME)
        normal = jacobian.T @ jacobian + damping * np.eye(arm.nq)
        trial = np.clip(q + np.linalg.solve(normal, -jacobian.T @ residual), arm.lower, arm.upper)
        trial_residual = arm.frame_position(trial, FRAME) - goal
        trial_cost = float(trial_residual @ trial_residual)
        if trial_cost < cost:
            q, residual, cost = trial, trial_residual, trial_cost
            damping = max(damping / 3, 1e-12)
        else:
            damping *= 4
            if damping > 1e8:
                break
    return q, float(np.sqrt(cost))


def ik_path(arm: ArmModel, targets: npt.ArrayLike, q0: npt.ArrayLike | None = None) -> FloatArray:
    """(N, nq) configurations along ``targets`` (N, 3) m, each solved from the one before."""
    q = np.zeros(arm.nq) if q0 is None else np.asarray(q0, dtype=np.float64)
    path = []
    for target in np.asarray(targets, dtype=np.float64):
        q, _ = solve_ik(arm, target, q)
        path.append(q)
    return np.array(path)


def ik_family(
    arm: ArmModel, target: npt.ArrayLike, starts: int = 60, seed: int = 0, tolerance: float = 1e-6
) -> FloatArray:
    """(k, nq) configurations that put the end effector within ``tolerance`` m of ``target``,
    from ``starts`` random starts (seeded) across the joint range; k may be 0."""
    rng = np.random.default_rng(seed)
    found = []
    for start in rng.uniform(arm.lower, arm.upper, size=(starts, arm.nq)):
        q, residual = solve_ik(arm, target, start)
        if residual < tolerance:
            found.append(q)
    return np.array(found).reshape(-1, arm.nq)
