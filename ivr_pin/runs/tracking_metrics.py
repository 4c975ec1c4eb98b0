"""The figures of a closed-loop run, from its :class:`~ivr_pin.runs.tracking_log.TrackingLog`.

The tracking error is the distance from the true end effector to the true sphere. Part of it no
controller can remove: the original sphere leaves the arm's reach for part of its orbit
(:mod:`ivr_pin.workspace`), so every run also reports that floor and the error above it. With a
null-space variant the true green-to-box distance is scored too; with injected faults, the error
during each fault and the :data:`RECOVERY_S` after it, against the rest.
"""

import math

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.tracking_log import TrackingLog

SETTLE_S = 5.0
"""Seconds at the start that the tracking metrics leave out (the approach from the start pose)."""
RECOVERY_S = 1.0
"""Seconds after a fault that still count as its frames in the degradation figures."""
GIMBAL_LOCK_JOINT = 1
"""Index of joint 2 in q: at q2 = ±π/2 the upper arm is horizontal and the axes
of joints 1 and 3 coincide (the gimbal lock of the shoulder's z-x-y angles)."""
GIMBAL_LOCK_MARGIN_RAD = 0.1
"""A frame is near the gimbal lock when the true |q2| is within this of π/2,
rad."""


def tracking_metrics(log: TrackingLog, settle_s: float = SETTLE_S) -> dict[str, object]:
    """The run's figures, after the first ``settle_s`` seconds where it says so.

    ``tracking_rms_m`` and ``tracking_max_m`` are the true end effector's distance to the true
    sphere; ``reach_floor_rms_m`` is what no controller can do better than (the sphere's
    distance from the reachable workspace), ``tracking_excess_rms_m`` the error above it, and
    ``tracking_reachable_rms_m`` the error over the frames where the sphere is within reach.
    ``green_box_min_m`` and ``green_box_mean_m`` are the true green joint's distance from the
    true box centre. A run no longer than ``settle_s`` is scored over every frame.

    ``arm_box_min_m`` is the whole arm's least signed distance from the box (every collision
    geometry of the URDF, true q and box; negative: inside it), ``arm_box_min_geometry`` the
    geometry that came closest, and ``arm_box_penetration_frames`` the frames where the signed
    distance was below zero: the world has no contacts, so the arm passes through the box and
    the run counts it. These three are over every frame, the approach included (a collision
    while settling is still one), as are ``joint_limit_violations`` and
    ``gimbal_lock_frames`` (:func:`gimbal_lock_frames`, the true |q2| within
    :data:`GIMBAL_LOCK_MARGIN_RAD` of π/2).

    ``level_disturbance_max`` is, for each lower level of the controller's hierarchy, the
    largest figure it logged (NaN-skipping; NaN for a level with no figure), over the scored
    frames; ``None`` when the log has none (:attr:`TrackingLog.level_disturbance`).
    """
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    settled = log.t >= log.t[0] + settle_s
    if not settled.any():
        settled = np.ones_like(settled)
    reachable = settled & (log.reach_gap < 1e-3)
    excess = np.maximum(error - log.reach_gap, 0.0)
    green_box = np.linalg.norm(log.green - log.box_true, axis=1)[settled]
    return {
        "variant": log.variant,
        "robot": log.robot,
        "tracking_rms_m": _rms(error[settled]),
        "tracking_max_m": float(error[settled].max()),
        "reach_floor_rms_m": _rms(log.reach_gap[settled]),
        "tracking_excess_rms_m": _rms(excess[settled]),
        "tracking_excess_max_m": float(excess[settled].max()),
        "tracking_reachable_rms_m": _rms(error[reachable]) if reachable.any() else math.nan,
        "reachable_fraction": float(reachable.sum() / settled.sum()),
        "green_box_min_m": float(green_box.min()),
        "green_box_mean_m": float(green_box.mean()),
        **_arm_box_metrics(log),
        "joint_limit_violations": log.joint_limit_violations,
        "gimbal_lock_frames": gimbal_lock_frames(log.q_true),
        "gimbal_lock_margin_rad": GIMBAL_LOCK_MARGIN_RAD,
        "level_disturbance_max": _level_disturbance_max(log, settled),
        "solver_failures": log.solver_failures,
        "clipped_commands": log.clipped_commands,
        "velocity_limit_exceeded_steps": log.velocity_limit_exceeded_steps,
        "refused_steps": int(log.refused.sum()),
        "red_hidden_frames": int(np.count_nonzero(log.red_hidden[settled] == 2)),
        "saturated_steps": int(log.saturated.sum()),
        "detour_steps": 0 if log.detour is None else int(log.detour.sum()),
        **_fault_metrics(log, settled, excess),
        **_occlusion_metrics(log),
        **_torque_metrics(log, settled),
        "step_median_us": float(np.median(log.step_us)),
        "step_p99_us": float(np.percentile(log.step_us, 99)),
        "vision_ms_median": float(np.median(log.vision_ms)),
        "frames": len(log.t),
        "settle_s": settle_s,
    }


def gimbal_lock_frames(
    q: npt.ArrayLike,
    margin: float = GIMBAL_LOCK_MARGIN_RAD,
    joint: int = GIMBAL_LOCK_JOINT,
) -> int:
    """How many frames have ``|q[:, joint]|`` within ``margin`` of π/2.

    Args:
        q: (N, nq) joint angles, rad, one row per frame.
        margin: rad, ≥ 0.
        joint: the index of the joint whose ±π/2 is the gimbal lock (joint 2).

    Raises:
        InputError: ``q`` not (N, nq) with ``joint`` < nq, or ``margin`` negative or not finite.
    """
    angles = np.asarray(q, dtype=np.float64)
    if angles.ndim != 2 or not 0 <= joint < angles.shape[1]:
        raise InputError(
            f"q must be (N, nq) joint angles with joint {joint} among them; got shape "
            f"{angles.shape}"
        )
    if not (math.isfinite(margin) and margin >= 0.0):
        raise InputError(f"margin must be a finite angle ≥ 0 rad; got {margin!r}")
    return int(np.count_nonzero(np.abs(angles[:, joint]) >= math.pi / 2 - margin))


def _level_disturbance_max(log: TrackingLog, settled: npt.NDArray[np.bool_]) -> list[float] | None:
    """The largest disturbance each lower level logged over the scored frames, or ``None``."""
    if log.level_disturbance is None:
        return None
    scored = log.level_disturbance[settled]
    maxima = []
    for column in scored.T:
        finite = column[~np.isnan(column)]
        maxima.append(float(finite.max()) if finite.size else math.nan)
    return maxima


def _arm_box_metrics(log: TrackingLog) -> dict[str, object]:
    """The whole arm's clearance from the box over every frame (see :func:`tracking_metrics`)."""
    closest = int(np.argmin(log.arm_box_clearance))
    return {
        "arm_box_min_m": float(log.arm_box_clearance[closest]),
        "arm_box_min_geometry": log.arm_box_closest[closest] if log.arm_box_closest else "",
        "arm_box_penetration_frames": int(np.count_nonzero(log.arm_box_clearance < 0.0)),
    }


def _occlusion_metrics(log: TrackingLog) -> dict[str, object]:
    """What perception left out, over every frame (nothing where the log does not say):
    ``occluded_views`` and ``occluded_frames``, the (camera, sphere) pairs left out before the
    fit (:attr:`TrackingLog.occluded`) and the frames with any; ``rejected_views`` and
    ``rejected_frames`` likewise for the joint fit's outlier gates; ``sphere_one_view_frames``
    and ``sphere_unseen_frames``, the frames in which the orange sphere's filter took one
    view's pixel, or nothing (:attr:`TrackingLog.sphere_views`)."""
    figures: dict[str, object] = {}
    for name, values in (("occluded", log.occluded), ("rejected", log.rejected)):
        if values is not None:
            figures[f"{name}_views"] = int(values.sum())
            figures[f"{name}_frames"] = int(np.count_nonzero(values))
    if log.sphere_views is not None:
        figures["sphere_one_view_frames"] = int(np.count_nonzero(log.sphere_views == 1))
        figures["sphere_unseen_frames"] = int(np.count_nonzero(log.sphere_views == 0))
    return figures


def _fault_metrics(
    log: TrackingLog, settled: npt.NDArray[np.bool_], excess: FloatArray
) -> dict[str, object]:
    """What the faults touched, and the tracking error above the reach floor during each
    fault and the :data:`RECOVERY_S` after it, against the rest of the scored frames.

    Args:
        log: the run.
        settled: (N,) the frames scored.
        excess: (N,) the tracking error above the reach floor, m.
    """
    faulted = log.faults > 0
    times = log.t[faulted]
    last = np.searchsorted(times, log.t, side="right") - 1
    recent = (
        (last >= 0) & (log.t - times[np.maximum(last, 0)] <= RECOVERY_S) if times.size else faulted
    )
    during, clean = settled & recent, settled & ~recent
    return {
        "fault_frames": int(faulted.sum()),
        "fault_frames_by_kind": dict(log.fault_frames_by_kind),
        "fault_recovery_s": RECOVERY_S,
        "dropped_views": int(log.dropped.sum()),
        "stale_views": int(log.stale.sum()),
        "hidden_views": int(log.hidden.sum()),
        "tracking_excess_rms_during_faults_m": _rms(excess[during]) if during.any() else math.nan,
        "tracking_excess_rms_without_faults_m": _rms(excess[clean]) if clean.any() else math.nan,
    }


def _torque_metrics(log: TrackingLog, settled: npt.NDArray[np.bool_]) -> dict[str, object]:
    """A torque-driven run's torques (RMS per joint after settling, peak per joint over the
    run), saturated physics steps, energy and the end-effector acceleration its lower levels
    caused (largest after settling); nothing for a servo-driven one."""
    if log.torque_rms is None or log.torque_peak is None:
        return {"drive": log.drive}
    assert log.torque_saturated is not None and log.energy is not None
    assert log.secondary_acceleration is not None
    return {
        "drive": log.drive,
        "torque_rms_nm": np.sqrt(np.mean(log.torque_rms[settled] ** 2, axis=0)).tolist(),
        "torque_rms_max_nm": float(np.sqrt(np.mean(log.torque_rms[settled] ** 2, axis=0)).max()),
        "torque_peak_nm": log.torque_peak.max(axis=0).tolist(),
        "torque_peak_max_nm": float(log.torque_peak.max()),
        "torque_saturated_steps": int(log.torque_saturated.sum()),
        "energy_j": float(log.energy.sum()),
        "secondary_acceleration_max": float(log.secondary_acceleration[settled].max()),
    }


def _rms(values: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))
