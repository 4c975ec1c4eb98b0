"""Cameras calibrated from sightings of the arm's joint spheres (ivr_pin.camera_calibration),
on synthetic sightings: the model's own pixels of random cameras, with and without noise,
distortion and outliers; and the poses it is fed (ivr_pin.calibration_poses)."""

import dataclasses
import math

import numpy as np
import pytest

from ivr_pin.calibration_poses import (
    MAX_POSES,
    calibration_poses,
    candidate_poses,
    informative_poses,
)
from ivr_pin.camera import CameraModel
from ivr_pin.camera_calibration import (
    CalibrationData,
    SphereSighting,
    _camera_vector,
    _ellipse_centres,
    calibrate_cameras,
    position_variance,
    reprojection_errors,
    sighting_jacobian,
)
from ivr_pin.camera_placement import CameraPlacement
from ivr_pin.errors import InputError
from ivr_pin.model import ArmModel
from ivr_pin.vision.silhouette import sphere_silhouettes

RADII = {"yellow": 0.7, "blue": 0.6, "green": 0.4, "red": 0.3}


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return ArmModel()


@pytest.fixture(scope="module")
def poses(arm: ArmModel) -> np.ndarray:
    return calibration_poses(arm, MAX_POSES, sphere_radii=RADII).poses


def cameras_around(
    rng: np.random.Generator, count: int, distortion: bool
) -> dict[str, CameraModel]:
    cameras = {}
    for i in range(count):
        azimuth = rng.uniform(0, 2 * math.pi)
        distance = rng.uniform(14, 20)
        placement = CameraPlacement(
            f"cam{i}",
            (distance * math.cos(azimuth), distance * math.sin(azimuth), rng.uniform(2, 10)),
            tuple(rng.uniform([-1, -1, 3], [1, 1, 6])),
            fovy_deg=float(rng.uniform(60, 80)),
            resolution=(800, 800),
            radial_distortion=(float(rng.uniform(-0.1, -0.07)),) if distortion else (),
        )
        cameras[placement.name] = placement.model()
    return cameras


def sightings_of(
    arm: ArmModel,
    cameras: dict[str, CameraModel],
    poses: np.ndarray,
    rng: np.random.Generator,
    noise: float,
) -> CalibrationData:
    sightings = []
    for index, q in enumerate(poses):
        placed = arm.frame_positions(q)
        for name, camera in cameras.items():
            for sphere in ("blue", "green", "red"):
                pixel = _ellipse_centres(
                    _camera_vector(camera), placed[sphere][None], np.array([RADII[sphere]])
                )[0]
                sightings.append(
                    SphereSighting(index, name, sphere, pixel + rng.normal(0, noise, 2))
                )
    return CalibrationData(
        poses=poses,
        sightings=tuple(sightings),
        image_sizes={name: (c.width, c.height) for name, c in cameras.items()},
        sphere_radii=RADII,
        joint_std=2 * math.pi / 2**17 / math.sqrt(12),
    )


def errors(estimate: CameraModel, truth: CameraModel) -> tuple[float, float, float]:
    # the angle of R_e R_tᵀ from its distance to I (acos of the trace loses 8 digits near 0)
    distance = float(np.linalg.norm(estimate.R @ truth.R.T - np.eye(3)))
    angle = math.degrees(2 * math.asin(min(1.0, distance / (2 * math.sqrt(2)))))
    focal = 100 * abs(estimate.K[0, 0] / truth.K[0, 0] - 1)
    return float(np.linalg.norm(estimate.position - truth.position)), angle, focal


def test_the_model_pixels_are_the_silhouettes_ellipse_centres(
    rng: np.random.Generator, arm: ArmModel
) -> None:
    for camera in cameras_around(rng, 5, distortion=False).values():
        centres = rng.uniform([-3, -3, 1], [3, 3, 8], (20, 3))
        radii = rng.uniform(0.2, 0.8, 20)
        silhouettes = sphere_silhouettes(camera, centres, radii)
        expected = [s.centre for s in silhouettes if s is not None]
        assert len(expected) == len(silhouettes)
        got = _ellipse_centres(_camera_vector(camera), centres, radii)
        np.testing.assert_allclose(got, expected, atol=1e-9)


def test_exact_sightings_give_the_cameras_back(
    rng: np.random.Generator, arm: ArmModel, poses: np.ndarray
) -> None:
    for distortion in (False, True):
        truth = cameras_around(rng, 3, distortion)
        data = sightings_of(arm, truth, poses, rng, noise=0.0)
        calibration = calibrate_cameras(
            arm, data, "k1" if distortion else "none", principal_point="free"
        )
        for name, estimate in calibration.cameras.items():
            position, angle, focal = errors(estimate.model, truth[name])
            assert position < 1e-6 and angle < 1e-6 and focal < 1e-6, (name, position, angle)
            assert estimate.reprojection_rms_px < 1e-6
            np.testing.assert_allclose(estimate.model.distortion, truth[name].distortion, atol=1e-7)


def test_noisy_sightings_land_within_their_stated_uncertainty(
    rng: np.random.Generator, arm: ArmModel, poses: np.ndarray
) -> None:
    ratios = []
    for _ in range(3):
        truth = cameras_around(rng, 2, distortion=False)
        data = sightings_of(arm, truth, poses, rng, noise=0.05)
        calibration = calibrate_cameras(arm, data)
        assert 0.03 < calibration.pixel_std < 0.08
        for name, estimate in calibration.cameras.items():
            position, angle, focal = errors(estimate.model, truth[name])
            ratios.append(position / estimate.position_std_m)
            assert position < 0.05 and angle < 0.1 and focal < 0.3
            # no lens: what the criterion keeps (by chance, a few % of the time) is next to none
            assert np.all(np.abs(estimate.model.distortion) < 0.005)
            assert np.linalg.norm(estimate.model.K[:2, 2] - truth[name].K[:2, 2]) < 2.0
    # the errors are of the size the covariance says (not all within one sigma, none beyond 4)
    assert max(ratios) < 4.0 and np.median(ratios) < 2.0, ratios


def test_a_lens_is_found_and_outliers_are_outvoted(
    rng: np.random.Generator, arm: ArmModel, poses: np.ndarray
) -> None:
    truth = cameras_around(rng, 2, distortion=True)
    data = sightings_of(arm, truth, poses, rng, noise=0.03)
    spoiled = list(data.sightings)
    for index in (3, 17, 40):
        spoiled[index] = dataclasses.replace(spoiled[index], pixel=spoiled[index].pixel + 15.0)
    calibration = calibrate_cameras(arm, dataclasses.replace(data, sightings=tuple(spoiled)))
    rejected = 0
    for name, estimate in calibration.cameras.items():
        assert estimate.distortion_terms >= 1
        assert abs(estimate.model.distortion[0] - truth[name].distortion[0]) < 0.01
        position, angle, _ = errors(estimate.model, truth[name])
        assert position < 0.1 and angle < 0.1
        rejected += estimate.rejected
    assert rejected >= 3
    # the true cameras reproject the clean sightings to the noise, the outliers by 21 px
    floor = reprojection_errors(arm, data, truth)
    assert all(np.median(e) < 0.1 for e in floor.values())


def test_calibration_refuses_what_it_cannot_use(
    rng: np.random.Generator, arm: ArmModel, poses: np.ndarray
) -> None:
    truth = cameras_around(rng, 2, distortion=False)
    data = sightings_of(arm, truth, poses, rng, noise=0.0)
    with pytest.raises(InputError, match="unknown distortion model 'k3'"):
        calibrate_cameras(arm, data, "k3")
    with pytest.raises(InputError, match="unknown principal-point model"):
        calibrate_cameras(arm, data, principal_point="corner")
    few = dataclasses.replace(data, sightings=data.sightings[:5])
    with pytest.raises(InputError, match="needs at least 8"):
        calibrate_cameras(arm, few)
    stray = dataclasses.replace(
        data, sightings=(*data.sightings, SphereSighting(0, "cam9", "red", np.zeros(2)))
    )
    with pytest.raises(InputError, match="unknown camera 'cam9'"):
        calibrate_cameras(arm, stray)
    nan = dataclasses.replace(
        data, sightings=(SphereSighting(0, "cam0", "red", np.array([np.nan, 1.0])),)
    )
    with pytest.raises(InputError, match="2 finite numbers"):
        calibrate_cameras(arm, nan)
    # one pose over and over: the blue, green and red centres, three points, fix no camera
    still = dataclasses.replace(
        data,
        poses=np.repeat(poses[:1], len(poses), axis=0),
        sightings=sightings_of(arm, truth, np.repeat(poses[:1], 4, axis=0), rng, 0.0).sightings,
    )
    with pytest.raises(InputError, match="do not determine it"):
        calibrate_cameras(arm, still)


def test_the_poses_keep_clear_spread_and_repeat(arm: ArmModel) -> None:
    chosen = calibration_poses(arm, 12, seed=4, sphere_radii=RADII)
    again = calibration_poses(arm, 12, seed=4, sphere_radii=RADII)
    np.testing.assert_array_equal(chosen.poses, again.poses)
    assert chosen.poses.shape == (12, 4)
    assert np.all(chosen.poses >= arm.lower) and np.all(chosen.poses <= arm.upper)
    for q in chosen.poses:
        placed = arm.frame_positions(q)
        assert placed["red"][2] - RADII["red"] > 0.0 and placed["green"][2] - RADII["green"] > 0

    # spread: the moments of the chosen poses' moving spheres beat those of random poses
    def log_det(qs: list[np.ndarray]) -> float:
        points = np.array([arm.frame_positions(q)[s] for q in qs for s in ("green", "red")])
        lifted = np.column_stack([points / 5.0, np.ones(len(points))])
        return float(np.linalg.slogdet(lifted.T @ lifted)[1])

    pool = candidate_poses(arm, 400, seed=9, sphere_radii=RADII)
    random_sets = [log_det(pool[i : i + 12]) for i in range(0, 240, 12)]
    assert log_det(list(chosen.poses)) > max(random_sets)
    for bad in (1, MAX_POSES + 1):
        with pytest.raises(InputError, match="count must be a whole number"):
            calibration_poses(arm, bad)


def test_informative_poses_pin_the_cameras_better_than_more_spread(
    rng: np.random.Generator, arm: ArmModel
) -> None:
    truth = cameras_around(rng, 2, distortion=False)
    first = calibration_poses(arm, 8, sphere_radii=RADII).poses
    spread = calibration_poses(arm, 20, sphere_radii=RADII).poses
    picked = np.vstack([first, informative_poses(arm, truth, first, 12, sphere_radii=RADII)])

    def variance(poses: np.ndarray) -> float:
        total = 0.0
        for camera in truth.values():
            rows = [
                sighting_jacobian(
                    camera,
                    np.array([arm.frame_positions(q)[s] for s in ("green", "red")]),
                    np.array([0.4, 0.3]),
                )
                for q in poses
            ]
            information = sum((r.T @ r for r in rows), start=np.zeros((7, 7)))
            total += position_variance(information, camera)
        return total

    assert variance(picked) < variance(spread)
