r"""Where the arm can reach: the distance from a point to the end effector's workspace.

The arm's reach has a hole: with :math:`|q_4| \le \pi/2` the elbow cannot fold past a right
angle, so the end effector stays at least :math:`\sqrt{3.5^2 + 3^2} = 4.61` m from the shoulder
(the blue joint), and at most 6.5 m. A target inside that hole (the original world's sphere
is, for about 45 % of its orbit) cannot be touched by any controller; :func:`reach_gap` is that
unavoidable error, the floor under any tracking error.
"""

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel


def reach_gap(
    arm: ArmModel,
    points: npt.ArrayLike,
    frame: str = "red",
    samples: int = 20000,
    seed: int = 0,
) -> FloatArray:
    r""":math:`\min_q \lVert p_{frame}(q) - x \rVert` over q within the joint limits, for each x.

    A coarse search over ``samples`` random configurations (seeded: the same answer every
    call) gives each point's :data:`STARTS` nearest starts, and Levenberg–Marquardt on
    :math:`\lVert p(q) - x \rVert^2` within the limits (a joint at a limit that a step would
    push out is held) refines each; the least distance found is the answer. Accurate to
    about a millimetre; 0 (to that accuracy) for reachable points.

    Args:
        arm: the robot model.
        points: (N, 3) or (3,) positions, m, in the model's root (base) frame.
        frame: the frame that should reach them (the end effector).
        samples: size of the coarse search.
        seed: of the coarse search's configurations.

    Returns:
        (N,) distances, m (a (1,) array for one point).

    Raises:
        InputError: points that are not finite (N, 3).
    """
    targets = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if targets.ndim != 2 or targets.shape[1] != 3 or not np.isfinite(targets).all():
        raise InputError(f"points must be finite (N, 3) positions, m; got shape {targets.shape}")
    rng = np.random.default_rng(seed)
    configurations = rng.uniform(arm.lower, arm.upper, size=(samples, arm.nq))
    reached = np.array([arm.frame_position(q, frame) for q in configurations])
    gaps = np.empty(len(targets))
    previous: FloatArray | None = None  # the last point's answer: a trajectory's next start
    for i, target in enumerate(targets):
        squared = np.sum((reached - target) ** 2, axis=1)
        nearest = int(np.argmin(squared))
        best, best_q = float(np.sqrt(squared[nearest])), configurations[nearest]
        if best > 1e-9:
            # several starts: outside the reach the distance has local minima
            starts = [configurations[k] for k in np.argpartition(squared, STARTS)[:STARTS]]
            for start in [*starts, *([] if previous is None else [previous])]:
                distance, q = _refined(arm, frame, start, target)
                if distance < best:
                    best, best_q = distance, q
        gaps[i], previous = best, best_q
    return gaps


STARTS = 4
"""Nearest coarse samples that :func:`reach_gap` refines for each point."""


def _refined(
    arm: ArmModel, frame: str, start: FloatArray, target: FloatArray
) -> tuple[float, FloatArray]:
    """Levenberg–Marquardt on ‖p(q) − x‖² from ``start`` within the limits: the distance (m)
    and the configuration."""
    q = start.copy()
    residual = arm.frame_position(q, frame) - target
    cost = float(residual @ residual)
    damping = 1e-3
    for _ in range(40):
        jacobian = arm.frame_jacobian(q, frame)
        trial = np.clip(q + _step_within(jacobian, residual, q, arm, damping), arm.lower, arm.upper)
        trial_residual = arm.frame_position(trial, frame) - target
        trial_cost = float(trial_residual @ trial_residual)
        if trial_cost < cost:
            converged = cost - trial_cost < 1e-12 * (1.0 + cost)
            q, residual, cost = trial, trial_residual, trial_cost
            damping = max(damping / 3, 1e-9)
            if converged:
                break
        else:
            damping *= 4
            if damping > 1e6:
                break
        if cost < 1e-18:
            break
    return float(np.sqrt(cost)), q


def _step_within(
    jacobian: FloatArray, residual: FloatArray, q: FloatArray, arm: ArmModel, damping: float
) -> FloatArray:
    """The damped least-squares step, joints at a limit that it would push outwards held."""
    free = np.ones(arm.nq, dtype=bool)
    step = np.zeros(arm.nq)
    for _ in range(arm.nq):
        step = np.zeros(arm.nq)
        if free.any():
            columns = jacobian[:, free]
            normal = columns.T @ columns + damping * np.eye(int(free.sum()))
            step[free] = np.linalg.solve(normal, -columns.T @ residual)
        outwards = ((q <= arm.lower) & (step < 0)) | ((q >= arm.upper) & (step > 0))
        if not (outwards & free).any():
            break
        free &= ~outwards
    return step
