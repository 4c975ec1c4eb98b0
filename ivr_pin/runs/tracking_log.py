"""The log of a closed-loop run: per-frame arrays of what was true, estimated and commanded."""

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

LIMIT_TOLERANCE = 1e-3
"""How far past a joint limit (rad) a true joint angle may be before it counts as a violation:
MuJoCo's limits are soft, and a joint driven into one fast sinks in a little."""


@dataclass(frozen=True, eq=False)
class TrackingLog:
    """Per-frame arrays of one closed-loop run (N frames); positions in the base frame.

    Attributes:
        t: (N,) s, when the frame was taken.
        end_effector: (N, 3) the true end effector, m.
        sphere_true, sphere_estimated: (N, 3) m.
        green: (N, 3) the true green joint (joint 4), m.
        box_true: (N, 3) the true box centre, m.
        q_true, q_estimated, q_command: (N, 4) rad.
        reach_gap: (N,) how far the true sphere is outside the arm's reach, m.
        step_us: (N,) the controller's step, µs.
        vision_ms: (N,) perception per frame pair, ms.
        hidden: (N,) how many (camera, sphere or target) pairs perception did not see.
        dropped: (N,) how many cameras delivered no frame.
        stale: (N,) how many cameras delivered a frame taken too long before (left out).
        faults: (N,) how many kinds of fault spoilt the frame pair (a FaultInjector's).
        red_hidden: (N,) in how many views the red sphere (the end effector) was not seen:
            tracking well puts it inside the orange sphere, which is larger.
        reprojection_rms_px: (N,) how well the fitted arm explains the sphere blobs, px.
        sphere_coasting: (N,) 1 where no camera pair saw the sphere and its filter predicted it.
        refused: (N,) 1 where the controller refused a non-finite estimate.
        saturated: (N,) 1 where the joints could not deliver the task velocity.
        arm_box_clearance: (N,) the true arm's signed distance from the true box, m: its every
            collision geometry's (:class:`~ivr_pin.arm_clearance.ArmBoxClearance`), negative
            where the arm is inside the box (the world has no contacts: it passes through).
        joint_limit_violations: frames where a true joint angle was outside its limits (by
            more than :data:`LIMIT_TOLERANCE`).
        clipped_commands: commands the World clipped to the joint limits, over the run.
        velocity_limit_exceeded_steps: physics steps with a joint over its velocity limit.
        solver_failures: steps whose QP failed and sent the safe command (0 without a QP).
        variant: how the spare degree of freedom was spent (``none``: it was not).
        fault_frames_by_kind: frame pairs each kind of injected fault touched.
        arm_box_closest: (N,) names of the arm's geometry closest to the box, frame by frame.
        level_disturbance: (N, L) or ``None``: how much each lower level of the controller's
            task hierarchy disturbed the level above it, frame by frame (level 1 the first
            below the primary), in the controller's units; NaN in a frame it gave no figure
            for. ``None`` when the controller gives none at all (every controller today):
            see :func:`level_disturbance_array`.
        occluded: (N,) or ``None``: how many (camera, sphere) pairs perception left out before
            fitting, frame by frame (:attr:`~ivr_pin.vision.perception.Estimate.occluded`: a
            joint sphere predicted hidden or touched by a target in front, or a view of the
            orange sphere the box in front spoils).
        rejected: (N,) or ``None``: how many (camera, sphere) pixels the joint fit's outlier
            gates left out (:attr:`~ivr_pin.vision.perception.Estimate.rejected`).
        sphere_views: (N,) or ``None``: how many views' measurements the orange sphere's
            filter took (2 a triangulated fix, 1 one view's pixel, 0 none:
            :attr:`~ivr_pin.vision.target_filter.FilteredTarget.views`).
        detour: (N,) or ``None``: 1 where the controller was on a stall detour, in joint space
            towards a pose that reaches the sphere (:mod:`ivr_pin.control.reach_detour`).
        drive: ``servo`` (joint position commands) or ``torque`` (a torque-level controller,
            :mod:`ivr_pin.runs.torque_loop`).
        torque_rms, torque_peak: (N, n) or ``None`` (servo drive): each joint's RMS torque
            over the frame's physics steps and its largest applied (within the effort limit), N m.
        torque_saturated: (N,) or ``None``: the frame's physics steps with a torque clipped to
            its effort limit.
        energy: (N,) or ``None``: the frame's mechanical work, J: the sum over its physics
            steps of the step times the absolute power, τ · q̇.
        secondary_acceleration: (N,) or ``None``: the largest end-effector acceleration the
            lower levels' torque caused over the frame's steps, m/s².
        robot: the bundled robot the world was built with (:data:`~ivr_pin.resources.ROBOTS`).
    """

    t: FloatArray
    end_effector: FloatArray
    sphere_true: FloatArray
    sphere_estimated: FloatArray
    green: FloatArray
    box_true: FloatArray
    q_true: FloatArray
    q_estimated: FloatArray
    q_command: FloatArray
    reach_gap: FloatArray
    step_us: FloatArray
    vision_ms: FloatArray
    hidden: FloatArray
    dropped: FloatArray
    stale: FloatArray
    faults: FloatArray
    red_hidden: FloatArray
    reprojection_rms_px: FloatArray
    sphere_coasting: FloatArray
    refused: FloatArray
    saturated: FloatArray
    arm_box_clearance: FloatArray
    joint_limit_violations: int
    clipped_commands: int
    velocity_limit_exceeded_steps: int
    solver_failures: int = 0
    variant: str = "none"
    fault_frames_by_kind: dict[str, int] = field(default_factory=dict)
    arm_box_closest: tuple[str, ...] = ()
    level_disturbance: FloatArray | None = None
    occluded: FloatArray | None = None
    rejected: FloatArray | None = None
    sphere_views: FloatArray | None = None
    detour: FloatArray | None = None
    drive: str = "servo"
    torque_rms: FloatArray | None = None
    torque_peak: FloatArray | None = None
    torque_saturated: FloatArray | None = None
    energy: FloatArray | None = None
    secondary_acceleration: FloatArray | None = None
    robot: str = "coloured"


def level_disturbance_array(
    per_frame: Sequence[npt.ArrayLike | None],
) -> FloatArray | None:
    """The (N, L) :attr:`TrackingLog.level_disturbance` from one entry per frame.

    Args:
        per_frame: for each of the N frames, the controller's per-level figures (a sequence of
            L numbers, level 1 first) or ``None`` where it gave none.

    Returns:
        ``None`` if no frame has figures; else (N, L) float64 with the frames' figures, NaN in
        the rows of the frames without (and in the trailing columns of a frame that gave fewer
        levels than the most any frame gave).

    Raises:
        InputError: an entry that is not a flat sequence of numbers.
    """
    rows: list[FloatArray | None] = []
    for index, entry in enumerate(per_frame):
        if entry is None:
            rows.append(None)
            continue
        try:
            row: FloatArray = np.asarray(entry, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(
                f"level_disturbance of frame {index} must be numbers, one per level; got {entry!r}"
            ) from None
        if row.ndim != 1:
            raise InputError(
                f"level_disturbance of frame {index} must be 1-D (one number per level); got "
                f"shape {row.shape}"
            )
        rows.append(row)
    levels = max((row.shape[0] for row in rows if row is not None), default=0)
    if not any(row is not None for row in rows):
        return None
    table = np.full((len(rows), levels), np.nan)
    for index, given in enumerate(rows):
        if given is not None:
            table[index, : given.shape[0]] = given
    return table
