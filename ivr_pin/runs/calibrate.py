"""``ivr-pin calibrate``: the scenario's cameras calibrated from the arm, scored against the
simulator's true cameras.

The arm is moved through poses in two rounds: first :data:`FIRST_ROUND` of
:func:`~ivr_pin.calibration_poses.calibration_poses` (spread for any camera), from which a first
calibration is made, then the rest picked for the cameras so found
(:func:`~ivr_pin.calibration_poses.informative_poses`). At each pose the arm is held still until
its joints settle and they are read by its encoders (17-bit, as the torque drive's); every
camera's image of it is searched for the joint spheres
(:func:`~ivr_pin.vision.calibration_sightings.sphere_sightings`). The sightings of both rounds
go to :func:`~ivr_pin.camera_calibration.calibrate_cameras`; the cameras it finds refine the
sightings' centres (:func:`~ivr_pin.vision.calibration_sightings.refined_centre`), which
calibrate them again. The targets are parked under the floor for the whole run, out of every
view. The true cameras score the result (position, orientation, focal length, principal point)
and, through the same sightings, give the floor the reprojection error cannot go below: the
detections' own error.
"""

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ivr_pin.calibration_poses import (
    CalibrationPoses,
    calibration_poses,
    informative_poses,
    moving_spread,
)
from ivr_pin.camera import CameraModel
from ivr_pin.camera_calibration import (
    Calibration,
    CalibrationData,
    SphereSighting,
    calibrate_cameras,
    reprojection_errors,
    reprojection_residuals,
)
from ivr_pin.camera_file import camera_file_text
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel
from ivr_pin.runs.plots import plot_reprojection
from ivr_pin.scenario import Scenario
from ivr_pin.sim import JointEncoders, World
from ivr_pin.trajectories import WaypointTrajectory
from ivr_pin.vision.calibration_sightings import Sighting, refined_centre, sphere_sightings
from ivr_pin.vision.perception import SPHERE_RADII

ENCODER_RESOLUTION = 2 * math.pi / 2**17
"""rad per count of the encoders the poses are read with."""
SETTLE_S = 2.0
"""s: the longest the arm is given to settle at a pose after its move."""
SETTLED_RAD_S = 1e-4
"""rad/s: the arm counts as still at a pose once every joint is slower than this."""
FRAMES_PER_POSE = 8
"""Frames taken at each pose and averaged, with image noise (the arm is still): their mean has
a third of its noise, so that fewer of the shaded limb's pixels drop out of the segmentation
(under noise of 20 grey levels, one frame's sightings of the small red sphere lean 0.06 px
upwards). Without noise one frame is taken."""
REPROJECTION_ARROW_SCALE = 200.0
"""How many times longer than they are calibration.png draws the reprojection errors."""
FIRST_ROUND = 6
"""Poses of the first round, spread for any camera; the rest are picked for the cameras the
first round found. Of 20 poses, 6 and 14 placed the original cameras within 1.63 cm over 5
seeds with and without image noise, 8 and 12 within 2.14 cm, 12 and 8 within 2.03 cm."""
_PARKED = (0.0, 0.0, -20.0)  # the targets, under the floor: no camera sees them


@dataclass(frozen=True)
class CameraError:
    """A calibrated camera against the true one.

    Attributes:
        position_m: distance between the camera centres, m.
        orientation_deg: angle of the rotation between them, degrees.
        focal_percent: the focal length's error, % of the true one.
        principal_point_px: distance between the principal points, px.
    """

    position_m: float
    orientation_deg: float
    focal_percent: float
    principal_point_px: float


@dataclass(frozen=True)
class CalibrationRun:
    """A calibration run, its result and its score.

    Attributes:
        poses: the poses the arm was moved through.
        data: the joints read and the sightings.
        calibration: the estimated cameras.
        truth: the world's true cameras.
        errors: each calibrated camera against its true one.
        truth_reprojection_median_px: each true camera's median reprojection error on the
            same sightings: what the detections themselves are off by.
    """

    poses: CalibrationPoses
    data: CalibrationData
    calibration: Calibration
    truth: dict[str, CameraModel]
    errors: dict[str, CameraError]
    truth_reprojection_median_px: dict[str, float]


def run_calibration(
    scenario: Scenario | None = None,
    poses: int = 20,
    image_noise_std: float = 0.0,
    seed: int = 0,
    distortion: str = "auto",
    principal_point: str = "auto",
    progress: Callable[[int, int], None] | None = None,
    light_sweep: bool = True,
    frames_per_pose: int = FRAMES_PER_POSE,
) -> CalibrationRun:
    """Calibrate ``scenario``'s cameras (default the original two) from ``poses`` poses of the
    coloured arm, with ``image_noise_std`` grey levels of noise on the images (the module's
    run; ``distortion`` and ``principal_point`` are
    :func:`~ivr_pin.camera_calibration.calibrate_cameras`'s). With image noise, each pose's
    image is the mean of ``frames_per_pose`` frames.

    Raises:
        InputError: a pose count outside 2..20, an unknown distortion or principal-point
            model, or a camera that sees too few joint spheres to be calibrated.
    """
    scenario = Scenario.original() if scenario is None else scenario
    parked = WaypointTrajectory((0.0,), (_PARKED,))
    first = calibration_poses_for(min(poses, FIRST_ROUND), seed)
    reads: list[FloatArray] = []
    # (pose, camera, sphere) -> its sightings, one per frame that showed it
    seen: dict[tuple[int, str, str], list[Sighting]] = {}
    with World(
        Scenario(parked, parked, scenario.cameras),
        image_noise_std=image_noise_std,
        seed=seed,
        light_sweep=light_sweep,
    ) as world:
        encoders = JointEncoders(world, 0.0, 0.0, ENCODER_RESOLUTION, seed=seed)
        arm = world.arm

        def visit(targets: FloatArray) -> None:
            for q in targets:
                _hold(world, q)
                reads.append(encoders.read().q)
                for name, image in _still_images(world, frames_per_pose).items():
                    for sphere, sighting in sphere_sightings(image).items():
                        seen.setdefault((len(reads) - 1, name, sphere), []).append(sighting)
                if progress is not None:
                    progress(len(reads), poses)

        def data(cameras: Mapping[str, CameraModel] | None = None) -> CalibrationData:
            """The sightings so far, each the mean over the frames that showed it: of the
            circles' centres, or with ``cameras`` of the centres refined for them."""
            sightings = []
            placed = [arm.frame_positions(q) for q in reads]
            for (pose, name, sphere), frames in seen.items():
                centres = [sighting.centre for sighting in frames]
                if cameras is not None:
                    refined = [
                        refined_centre(
                            s.blob, cameras[name], placed[pose][sphere], SPHERE_RADII[sphere]
                        )
                        for s in frames
                    ]
                    centres = [c for c in refined if c is not None]
                if centres:
                    sightings.append(SphereSighting(pose, name, sphere, np.mean(centres, axis=0)))
            return CalibrationData(
                poses=np.array(reads),
                sightings=tuple(sightings),
                image_sizes=world.resolutions,
                sphere_radii=SPHERE_RADII,
                joint_std=ENCODER_RESOLUTION / math.sqrt(12),
            )

        visit(first.poses)
        chosen = first.poses
        if poses > len(first.poses):
            rough = calibrate_cameras(arm, data(), distortion, "centre").models
            more = informative_poses(
                arm, rough, chosen, poses - len(chosen), seed=seed + 1, sphere_radii=SPHERE_RADII
            )
            visit(more)
            chosen = np.vstack([chosen, more])
        truth = world.camera_models()
        # the circles' centres calibrate the cameras; those cameras refine the centres (the
        # ellipses' shapes, vision.calibration_sightings), which calibrate them again
        first_pass = calibrate_cameras(arm, data(), distortion, principal_point)
        data_used = data(first_pass.models)
    calibration = calibrate_cameras(arm, data_used, distortion, principal_point)
    floor = reprojection_errors(arm, data_used, truth)
    return CalibrationRun(
        poses=CalibrationPoses(chosen, moving_spread(arm, chosen)),
        data=data_used,
        calibration=calibration,
        truth=truth,
        errors={
            name: camera_error(estimate.model, truth[name])
            for name, estimate in calibration.cameras.items()
        },
        truth_reprojection_median_px={name: float(np.median(e)) for name, e in floor.items()},
    )


def _still_images(world: World, frames: int) -> dict[str, npt.NDArray[np.uint8]]:
    """Each camera's image of the still arm: the mean of ``frames`` renders, rounded (their
    noise averaged down; without noise the first render alone)."""
    first = world.render()
    if world.image_noise_std == 0 or frames <= 1:
        return first
    sums = {name: image.astype(np.float64) for name, image in first.items()}
    for _ in range(frames - 1):
        for name, image in world.render().items():
            sums[name] += image
    return {name: np.rint(total / frames).astype(np.uint8) for name, total in sums.items()}


def calibration_poses_for(count: int, seed: int) -> CalibrationPoses:
    """The poses of the bundled coloured arm for a calibration of ``count`` poses."""
    return calibration_poses(ArmModel(), count, seed=seed, sphere_radii=SPHERE_RADII)


def _hold(world: World, q: FloatArray) -> None:
    """Command ``q`` and step until the arm has got there and is still (at most the move's
    time and :data:`SETTLE_S` more)."""
    # the drive's reference runs at its velocity limit: the move takes at most this long
    travel = float(np.max(np.abs(q - world.joint_position) / world.drive.velocity_limit))
    world.step(q, travel + 0.5)
    for _ in range(round(SETTLE_S / 0.1)):
        if np.all(np.abs(world.joint_velocity) < SETTLED_RAD_S):
            return
        world.step(q, 0.1)


def camera_error(estimate: CameraModel, truth: CameraModel) -> CameraError:
    """``estimate`` against ``truth`` (the same camera)."""
    # the angle of R_e R_tᵀ from its distance to I: ‖R - I‖_F = 2√2 sin(θ/2) (the trace's
    # acos loses half the digits near 0)
    distance = float(np.linalg.norm(estimate.R @ truth.R.T - np.eye(3)))
    angle = math.degrees(2 * math.asin(min(1.0, distance / (2 * math.sqrt(2)))))
    focal = (estimate.K[0, 0] + estimate.K[1, 1]) / 2
    true_focal = (truth.K[0, 0] + truth.K[1, 1]) / 2
    return CameraError(
        position_m=float(np.linalg.norm(estimate.position - truth.position)),
        orientation_deg=angle,
        focal_percent=float(100 * (focal - true_focal) / true_focal),
        principal_point_px=float(np.linalg.norm(estimate.K[:2, 2] - truth.K[:2, 2])),
    )


def calibration_metrics(run: CalibrationRun) -> dict[str, object]:
    """The run's figures as plain data (what ``metrics.json`` holds)."""
    cameras = {}
    for name, estimate in run.calibration.cameras.items():
        error = run.errors[name]
        cameras[name] = {
            "sightings": estimate.sightings,
            "rejected": estimate.rejected,
            "reprojection_rms_px": estimate.reprojection_rms_px,
            "reprojection_median_px": estimate.reprojection_median_px,
            "true_cameras_reprojection_median_px": run.truth_reprojection_median_px[name],
            "position_std_m": estimate.position_std_m,
            "orientation_std_deg": estimate.orientation_std_deg,
            "focal_std_percent": estimate.focal_std_percent,
            "condition_number": estimate.condition_number,
            "distortion_terms": estimate.distortion_terms,
            "position_error_m": error.position_m,
            "orientation_error_deg": error.orientation_deg,
            "focal_error_percent": error.focal_percent,
            "principal_point_error_px": error.principal_point_px,
        }
    return {
        "poses": len(run.poses.poses),
        "poses_condition_number": run.poses.condition_number,
        "pixel_std": run.calibration.pixel_std,
        "joint_corrections_max_rad": float(np.max(np.abs(run.calibration.joint_corrections))),
        "cameras": cameras,
    }


def write_calibration_outputs(run: CalibrationRun, out: Path, cameras_file: Path) -> None:
    """Write the calibrated cameras to ``cameras_file``, the run's figures to
    ``out/metrics.json`` and its reprojection errors, camera by camera, to
    ``out/calibration.png``.

    Raises:
        InputError: a file that cannot be written.
    """
    notes: dict[str, Mapping[str, float | int | str]] = {
        name: {
            "poses": len(run.poses.poses),
            "sightings": estimate.sightings,
            "reprojection_rms_px": round(estimate.reprojection_rms_px, 4),
            "reprojection_median_px": round(estimate.reprojection_median_px, 4),
            "position_std_m": round(estimate.position_std_m, 6),
            "orientation_std_deg": round(estimate.orientation_std_deg, 6),
            "focal_std_percent": round(estimate.focal_std_percent, 6),
            "condition_number": round(estimate.condition_number, 1),
            "distortion_terms": estimate.distortion_terms,
        }
        for name, estimate in run.calibration.cameras.items()
    }
    header = (
        f"Cameras calibrated by ivr-pin calibrate from {len(run.poses.poses)} poses of the arm "
        "(ivr_pin.camera_calibration).\nFrames: the arm's base frame, m; OpenCV's camera axes "
        "and pixel convention (ivr_pin.camera_file)."
    )
    text = camera_file_text(run.calibration.models, notes, header)
    for path, content in (
        (cameras_file, text),
        (out / "metrics.json", json.dumps(calibration_metrics(run), indent=2) + "\n"),
    ):
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(content)
        except OSError as error:
            raise InputError(f"cannot write {path}: {error.strerror or error}") from None
    residuals = reprojection_residuals(
        ArmModel(), run.data, run.calibration.models, run.calibration.joint_corrections
    )
    plot_reprojection(
        out / "calibration.png",
        {name: (run.data.image_sizes[name], *residuals[name]) for name in residuals},
        REPROJECTION_ARROW_SCALE,
        f"ivr-pin calibrate: {len(run.poses.poses)} poses, the calibrated cameras' reprojection",
    )


def calibration_summary(run: CalibrationRun) -> str:
    """The run in a few lines: per camera, its fit and its errors against the truth."""
    lines = [
        f"{len(run.poses.poses)} poses (spread: condition number "
        f"{run.poses.condition_number:.1f}), pixel noise {run.calibration.pixel_std:.3f} px"
    ]
    header = (
        f"{'camera':<10} {'seen':>4} {'reproj med/rms px':>18} {'position':>17} "
        f"{'orientation':>17} {'focal':>15} {'cond':>6}"
    )
    lines.append(header)
    for name, estimate in run.calibration.cameras.items():
        error = run.errors[name]
        lines.append(
            f"{name:<10} {estimate.sightings:>4} "
            f"{estimate.reprojection_median_px:>8.3f} / {estimate.reprojection_rms_px:<7.3f} "
            f"{100 * error.position_m:>6.2f} ± {100 * estimate.position_std_m:<4.2f} cm "
            f"{error.orientation_deg:>6.3f} ± {estimate.orientation_std_deg:<5.3f}° "
            f"{error.focal_percent:>+6.3f} ± {estimate.focal_std_percent:<5.3f}% "
            f"{estimate.condition_number:>6.0f}"
        )
    lines.append(
        "(errors against the simulator's true cameras ± the calibration's own standard "
        "deviations; the true cameras reproject the same sightings to "
        + ", ".join(f"{v:.3f}" for v in run.truth_reprojection_median_px.values())
        + " px median)"
    )
    return "\n".join(lines)
