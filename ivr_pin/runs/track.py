"""``ivr-pin track``: one run of the closed loop, logged frame by frame.

:func:`run_tracking` builds a World, runs :func:`~ivr_pin.runs.loop.closed_loop` for a duration
and returns the run's :class:`~ivr_pin.runs.tracking_log.TrackingLog`;
:func:`~ivr_pin.runs.tracking_metrics.tracking_metrics` scores it against the World's truth and
:func:`~ivr_pin.runs.tracking_outputs.write_tracking_outputs` writes it. The controller never
reads ground truth (unless ``state_feedback``, only to compare); the log records it for scoring,
with the whole arm's signed distance from the box each frame (one
:meth:`~ivr_pin.arm_clearance.ArmBoxClearance.evaluate` on the true q and box, outside the
loop's timings).
"""

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.camera import CameraModel
from ivr_pin.camera_file import matching_cameras
from ivr_pin.control import PIDGains
from ivr_pin.control.torque_tracker import TorqueTracker
from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import InputError
from ivr_pin.faults import FaultInjector
from ivr_pin.ground_truth import GroundTruth
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.loop import CAMERA_RATE, FrameFault, closed_loop, start_loop
from ivr_pin.runs.placo_tracker import PLACO, PlacoTracker
from ivr_pin.runs.recording import RunRecording
from ivr_pin.runs.torque_loop import TorqueController, torque_closed_loop
from ivr_pin.runs.tracking_log import LIMIT_TOLERANCE, TrackingLog, level_disturbance_array
from ivr_pin.runs.tracking_metrics import tracking_metrics
from ivr_pin.runs.tracking_outputs import open_tracking_video, tracking_video_frame
from ivr_pin.scenario import Scenario
from ivr_pin.sim import ACTUATIONS, JointEncoders, World
from ivr_pin.vision.perception import Estimate, Perception
from ivr_pin.workspace import reach_gap

__all__ = ["GAINS", "EncoderSettings", "TrackingLog", "run_tracking", "tracking_metrics"]

GAINS = {"default": PIDGains.default, "report": PIDGains.report}
"""The named gain presets."""


@dataclass(frozen=True)
class EncoderSettings:
    """The torque drive's joint encoders (:class:`~ivr_pin.sim.JointEncoders`).

    Attributes:
        angle_noise_std: rad.
        velocity_noise_std: rad/s.
        resolution: rad per count; the default is a 17-bit encoder's.
    """

    angle_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    resolution: float = 2 * math.pi / 2**17


def run_tracking(
    duration: float = 30.0,
    gains: PIDGains | None = None,
    scenario: Scenario | None = None,
    state_feedback: bool = False,
    q0: FloatArray | None = None,
    video: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    fault: FrameFault | None = None,
    variant: str = "none",
    image_noise_std: float = 0.0,
    seed: int = 0,
    drive: str = "servo",
    torque_controller: str = "osc",
    joint_source: str = "encoders",
    encoders: EncoderSettings | None = None,
    robot: str = "coloured",
    record: RunRecording | None = None,
    record_prefix: str = "",
    cameras: Mapping[str, CameraModel] | None = None,
) -> TrackingLog:
    """Run the closed loop for ``duration`` seconds and log it.

    Args:
        duration: s.
        gains: the PID's gains (default :meth:`PIDGains.default`).
        scenario: the targets' trajectories (default the original world's orbits).
        state_feedback: control on the true joint angles instead of the estimated ones.
        q0: the starting pose, rad (default q = 0, the arm upright: a singular pose).
        video: write both camera views with the detections drawn to ``<video>.mp4`` (or .gif).
        progress: called with (frames done, frames in all) after every frame.
        fault: applied to each frame pair (time s, images by camera) before perception sees
            it, to inject a fault: a dropped or darkened view, a target painted out, ...; a
            :class:`~ivr_pin.faults.FaultInjector`'s faults are also logged frame by frame
            and counted in the metrics.
        variant: the null-space controller, by name
            (:func:`~ivr_pin.control.variants.null_space_controller`): ``none``,
            ``projector``, ``qp-weighted`` or ``qp-strict``.
        image_noise_std: Gaussian noise on every rendered pixel, grey levels (World's).
        seed: the image noise's seed: the same seed, the same run.
        drive: ``servo`` (the servos follow joint position commands) or ``torque`` (a
            torque-level controller drives the joints at the physics rate:
            :mod:`ivr_pin.runs.torque_loop`; ``gains``, ``state_feedback`` and ``video`` are
            then unused, and ``variant`` ``none`` leaves the lower levels out, any other keeps
            the stack).
        torque_controller: with the torque drive, one of
            :data:`~ivr_pin.control.torque_tracker.TORQUE_CONTROLLERS`.
        joint_source: with the torque drive, ``encoders`` or ``cameras``.
        encoders: with the torque drive, the encoders' noise and resolution (default
            :class:`EncoderSettings`'s).
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`).
        record: a recording to log every frame into (the views, the arm and the targets, true
            and estimated, the errors; :class:`~ivr_pin.runs.recording.RunRecording`), under
            ``record_prefix``.
        cameras: the camera models perception is given (calibrated ones,
            :mod:`ivr_pin.camera_file`) instead of the world's true ones.

    Raises:
        InputError: an unknown ``variant``, drive, torque controller, joint source or robot.
    """
    if drive not in ACTUATIONS:
        raise InputError(f"unknown drive {drive!r}; the drives are {', '.join(ACTUATIONS)}")
    if drive == "torque":
        return _run_torque_tracking(
            duration,
            scenario,
            q0,
            progress,
            fault,
            variant,
            image_noise_std,
            seed,
            torque_controller,
            joint_source,
            EncoderSettings() if encoders is None else encoders,
            robot,
            record,
            record_prefix,
            cameras,
        )
    frames = max(1, round(duration * CAMERA_RATE))
    rows: list[dict[str, object]] = []
    with World(scenario=scenario, image_noise_std=image_noise_std, seed=seed, robot=robot) as world:
        perception, tracker = start_loop(world, q0, gains, variant, cameras)
        cameras = perception.cameras
        clearance = ArmBoxClearance(world.arm)
        box_half_sizes = tuple(float(h) for h in world.box_half_sizes)
        closest: list[str] = []
        # a controller that reports how much each lower level disturbed the one above gives it
        # as JointCommand.level_disturbance, (levels,); none does yet (the log then has None)
        levels: list[npt.ArrayLike | None] = []
        writer = open_tracking_video(video, world)
        if record is not None:
            record.begin(record_prefix, world.arm, cameras)
        try:
            for index, frame in enumerate(
                closed_loop(world, perception, tracker, frames, state_feedback, fault)
            ):
                truth, estimate, command = frame.truth, frame.estimate, frame.command
                arm_box = clearance.evaluate(truth.q, truth.box, box_half_sizes)
                closest.append(arm_box.geometry)
                levels.append(getattr(command, "level_disturbance", None))
                rows.append(
                    _logged_row(truth, estimate, arm_box.distance, frame.step_us, frame.vision_ms)
                    | {
                        "q_estimated": estimate.q,
                        "q_command": command.q,
                        "faults": len(frame.faults),
                        "refused": command.refused,
                        "saturated": command.saturated,
                        "detour": command.detour,
                    }
                )
                if writer is not None:
                    writer.write(tracking_video_frame(frame, cameras, world))
                if record is not None:
                    record.log_frame(
                        index, truth.t, frame.seen, estimate, truth.q, truth.sphere, truth.box,
                        arm_box.distance,
                    )  # fmt: skip
                if progress is not None:
                    progress(index + 1, frames)
        finally:
            if writer is not None:
                writer.close()
        arrays = {name: np.array([row[name] for row in rows], dtype=float) for name in rows[0]}
        q_true = arrays["q_true"]
        lower, upper = world.arm.lower - LIMIT_TOLERANCE, world.arm.upper + LIMIT_TOLERANCE
        return TrackingLog(
            **arrays,
            reach_gap=reach_gap(world.arm, arrays["sphere_true"]),
            joint_limit_violations=int(((q_true < lower) | (q_true > upper)).any(axis=1).sum()),
            clipped_commands=world.clipped_commands,
            velocity_limit_exceeded_steps=world.velocity_limit_exceeded_steps,
            solver_failures=tracker.solver_failures,
            variant=variant,
            fault_frames_by_kind=(
                dict(fault.frames_by_kind) if isinstance(fault, FaultInjector) else {}
            ),
            arm_box_closest=tuple(closest),
            level_disturbance=level_disturbance_array(levels),
            drive="servo",
            robot=robot,
        )


def _run_torque_tracking(
    duration: float,
    scenario: Scenario | None,
    q0: FloatArray | None,
    progress: Callable[[int, int], None] | None,
    fault: FrameFault | None,
    variant: str,
    image_noise_std: float,
    seed: int,
    controller: str,
    joint_source: str,
    encoders: EncoderSettings,
    robot: str,
    record: RunRecording | None,
    record_prefix: str,
    cameras: Mapping[str, CameraModel] | None = None,
) -> TrackingLog:
    """:func:`run_tracking` with the torque drive (its arguments there)."""
    if variant not in VARIANTS:
        raise InputError(f"unknown variant {variant!r}; the variants are {', '.join(VARIANTS)}")
    frames = max(1, round(duration * CAMERA_RATE))
    rows: list[dict[str, object]] = []
    with World(
        scenario=scenario,
        image_noise_std=image_noise_std,
        seed=seed,
        actuation="torque",
        robot=robot,
    ) as world:
        start = np.zeros(world.arm.nq) if q0 is None else np.asarray(q0, dtype=np.float64)
        world.reset(start)
        models = (
            world.camera_models()
            if cameras is None
            else matching_cameras(cameras, world.resolutions)
        )
        perception = Perception(models, world.arm)
        perception.reset(start)
        tracker: TorqueController
        if controller == PLACO:
            tracker = PlacoTracker(world.arm)
        else:
            tracker = TorqueTracker(world.arm, controller, null_space=variant != "none")
        sensors = JointEncoders(
            world,
            encoders.angle_noise_std,
            encoders.velocity_noise_std,
            encoders.resolution,
            seed=seed,
        )
        clearance = ArmBoxClearance(world.arm)
        box_half_sizes = tuple(float(h) for h in world.box_half_sizes)
        closest: list[str] = []
        loop = torque_closed_loop(world, perception, tracker, frames, sensors, joint_source, fault)
        if record is not None:
            record.begin(record_prefix, world.arm, perception.cameras)
        try:
            for index, frame in enumerate(loop):
                truth, estimate, command = frame.truth, frame.estimate, frame.command
                arm_box = clearance.evaluate(truth.q, truth.box, box_half_sizes)
                closest.append(arm_box.geometry)
                rows.append(
                    _logged_row(truth, estimate, arm_box.distance, frame.step_us, frame.vision_ms)
                    | {
                        "q_estimated": frame.q_control,
                        "q_command": np.full(world.arm.nq, np.nan),  # torques, not positions
                        "faults": (
                            len(fault.active(truth.t)) if isinstance(fault, FaultInjector) else 0
                        ),
                        "refused": False,
                        "saturated": command.saturated,
                        "torque_rms": frame.torque_rms,
                        "torque_peak": frame.torque_peak,
                        "torque_saturated": frame.saturated_steps,
                        "energy": frame.energy,
                        "secondary_acceleration": frame.secondary_acceleration,
                    }
                )
                if record is not None:
                    record.log_frame(
                        index, truth.t, frame.seen, estimate, truth.q, truth.sphere, truth.box,
                        arm_box.distance,
                    )  # fmt: skip
                if progress is not None:
                    progress(index + 1, frames)
        finally:
            if isinstance(tracker, PlacoTracker):
                tracker.close()
        arrays = {name: np.array([row[name] for row in rows], dtype=float) for name in rows[0]}
        q_true = arrays["q_true"]
        lower, upper = world.arm.lower - LIMIT_TOLERANCE, world.arm.upper + LIMIT_TOLERANCE
        return TrackingLog(
            **arrays,
            reach_gap=reach_gap(world.arm, arrays["sphere_true"]),
            joint_limit_violations=int(((q_true < lower) | (q_true > upper)).any(axis=1).sum()),
            clipped_commands=0,
            velocity_limit_exceeded_steps=world.velocity_limit_exceeded_steps,
            variant=(
                controller
                if variant != "none" or controller == PLACO
                else f"{controller} (no lower levels)"
            ),
            fault_frames_by_kind=(
                dict(fault.frames_by_kind) if isinstance(fault, FaultInjector) else {}
            ),
            arm_box_closest=tuple(closest),
            solver_failures=getattr(tracker, "solver_failures", 0),  # PlaCo's are its own
            drive="torque",
            robot=robot,
        )


def _logged_row(
    truth: GroundTruth, estimate: Estimate, clearance: float, step_us: float, vision_ms: float
) -> dict[str, object]:
    """The log's columns that the servo and the torque loop fill alike, for one frame: the
    truth, what perception made of it, the whole arm's clearance (m) and the timings."""
    return {
        "t": truth.t,
        "end_effector": truth.joint_spheres["red"],
        "sphere_true": truth.sphere,
        "sphere_estimated": estimate.sphere.position,
        "green": truth.joint_spheres["green"],
        "box_true": truth.box,
        "q_true": truth.q,
        "step_us": step_us,
        "vision_ms": vision_ms,
        "hidden": len(estimate.hidden),
        "dropped": len(estimate.dropped),
        "stale": len(estimate.stale),
        "red_hidden": sum(obj == "red" for _, obj in estimate.hidden),
        "reprojection_rms_px": estimate.reprojection_rms_px,
        "sphere_coasting": estimate.sphere.coasting,
        "arm_box_clearance": clearance,
        "occluded": len(estimate.occluded),
        "rejected": len(estimate.rejected),
        "sphere_views": estimate.sphere.views,
    }
