r"""The arm's poses for calibrating cameras from it: spread so that they pin the cameras down.

A camera is fixed by where it sees known points; its projection is fitted best (D-optimally, in
the linear sense) by points whose moments

.. math::  M = \sum_i \tilde X_i \tilde X_i^T, \qquad \tilde X_i = [(X_i - \bar X)/s;\ 1],

have the largest determinant: points spread in all three directions, not on a plane or a line.
Of the four joint spheres only the green and the red move (yellow sits on the base, blue on
joint 1's axis), so each pose adds two points. From a seeded sample of candidate poses, each
keeping the moving spheres clear of the floor (so that no camera sees it cut by the floor) and the
green and red spheres clear of the base and of each other, the poses are picked greedily, each
the one that raises :math:`\log\det M` most. :attr:`CalibrationPoses.condition_number` is
:math:`M`'s condition number: how evenly they spread.

Once the cameras are roughly known (a first calibration from the first of these poses), the
rest can be picked for them (:func:`informative_poses`): from the same candidates, greedily,
the pose whose sightings most lower the sum over the cameras of the variance of each camera's
centre (A-optimal design on the adjustment's linearised information,
:func:`~ivr_pin.camera_calibration.sighting_jacobian`), counting only the spheres each camera
is predicted to see whole (:func:`~ivr_pin.vision.visibility.predict_views` against the other
spheres and the links, at least :data:`WHOLE_FRACTION` showing, inside the image). The weak
direction of a camera some metres away is its distance along its axis, which trades against
its focal length; poses that put the spheres near and far along each camera's axis, off its
centre, pin it.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.camera_calibration import position_variance, sighting_jacobian
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel
from ivr_pin.vision.visibility import Body, LinkBody, SphereBody, predict_views

MAX_POSES = 20
"""The most poses :func:`calibration_poses` gives (the calibration's budget)."""
FLOOR_CLEARANCE = 0.5
"""m: the least height of a sphere's lowest point above the floor."""
SPHERE_GAP = 1.0
"""m: the least gap between the green and red spheres, and between them and the base's."""
JOINT_MARGIN = 0.1
"""rad: candidate joints keep this far inside their limits."""
WHOLE_FRACTION = 0.97
"""The share of a sphere's image a camera must be predicted to show for it to count as a
sighting in :func:`informative_poses`."""
IMAGE_MARGIN_PX = 4.0
"""px: a sphere's image must keep this far inside the image to count."""
LINK_RADII = {("yellow", "blue"): 0.35, ("blue", "green"): 0.2, ("green", "red"): 0.1}
"""The links between the joint spheres and their radii, m (the bundled arm's)."""
_RADII = {"yellow": 0.7, "blue": 0.6, "green": 0.4, "red": 0.3}
_FLOOR = -0.5  # the floor's height in the base frame, m
_SCALE = 5.0  # m: the moments' length unit, about the arm's reach


@dataclass(frozen=True)
class CalibrationPoses:
    """Poses for a calibration, and how well they spread the spheres.

    Attributes:
        poses: (P, 4) joint angles, rad.
        condition_number: of the moments of the moving spheres' centres (the module's M).
    """

    poses: FloatArray
    condition_number: float


def calibration_poses(
    arm: ArmModel,
    count: int = MAX_POSES,
    candidates: int = 3000,
    seed: int = 0,
    sphere_radii: dict[str, float] | None = None,
) -> CalibrationPoses:
    """``count`` poses of ``arm`` picked from ``candidates`` random ones (the module's method).

    Args:
        arm: the robot model.
        count: how many poses, 2..:data:`MAX_POSES`.
        candidates: how many random poses to choose from.
        seed: the candidates' seed: the same seed, the same poses.
        sphere_radii: the joint spheres' radii, m (default the bundled arm's).

    Raises:
        InputError: ``count`` outside 2..:data:`MAX_POSES`, or fewer candidates that keep
            clear of the floor and of each other than ``count``.
    """
    if not (isinstance(count, int) and 2 <= count <= MAX_POSES):
        raise InputError(f"count must be a whole number in 2..{MAX_POSES}; got {count!r}")
    radii = sphere_radii or _RADII
    kept = candidate_poses(arm, candidates, seed, radii)
    points = []
    for q in kept:
        placed = arm.frame_positions(q)
        points.append(np.array([placed["green"], placed["red"]]))
    if len(kept) < count:
        raise InputError(
            f"only {len(kept)} of {candidates} random poses keep the spheres clear of the floor "
            f"and of each other; {count} are needed: give more candidates"
        )
    moving = np.array(points)  # (C, 2, 3)
    centre = moving.reshape(-1, 3).mean(axis=0)
    lifted = np.concatenate(
        [(moving - centre) / _SCALE, np.ones((len(moving), 2, 1))], axis=2
    )  # (C, 2, 4)
    # the still spheres start the moments: they are in every pose's images
    still = [arm.frame_positions(kept[0])[s] for s in ("yellow", "blue")]
    moments = sum(
        (np.outer(v, v) for v in (np.append((p - centre) / _SCALE, 1.0) for p in still)),
        start=np.zeros((4, 4)),
    )
    moments = moments + 1e-6 * np.eye(4)  # regular from the first pick on
    chosen: list[int] = []
    for _ in range(count):
        gains = np.full(len(kept), -np.inf)
        inverse = np.linalg.inv(moments)
        for i in range(len(kept)):
            if i in chosen:
                continue
            # det(M + V Vᵀ) = det(M) det(I + Vᵀ M⁻¹ V), V the pose's two lifted points
            V = lifted[i].T
            gains[i] = math.log(np.linalg.det(np.eye(2) + V.T @ inverse @ V))
        best = int(np.argmax(gains))
        chosen.append(best)
        moments = moments + lifted[best].T @ lifted[best]
    poses = np.array([kept[i] for i in chosen])
    return CalibrationPoses(poses, float(np.linalg.cond(moments)))


def moving_spread(arm: ArmModel, poses: FloatArray) -> float:
    """The condition number of the moments of the moving spheres' centres over ``poses`` (P, 4)
    alone (the module's M without the still spheres): how evenly a set of poses, chosen by
    any means, spreads them."""
    points = np.array([arm.frame_positions(q)[s] for q in poses for s in ("green", "red")])
    lifted = np.column_stack([(points - points.mean(axis=0)) / _SCALE, np.ones(len(points))])
    return float(np.linalg.cond(lifted.T @ lifted))


def candidate_poses(
    arm: ArmModel, candidates: int, seed: int, sphere_radii: Mapping[str, float] | None = None
) -> list[FloatArray]:
    """The seeded random poses, within the joint limits by :data:`JOINT_MARGIN`, that keep the
    moving spheres clear of the floor and of the other spheres (the module's candidates)."""
    radii = dict(sphere_radii or _RADII)
    rng = np.random.default_rng(seed)
    lower = np.asarray(arm.lower) + JOINT_MARGIN
    upper = np.asarray(arm.upper) - JOINT_MARGIN
    sampled = rng.uniform(lower, upper, size=(candidates, arm.nq))
    return [q for q in sampled if _clear(arm.frame_positions(q), radii)]


def informative_poses(
    arm: ArmModel,
    cameras: Mapping[str, CameraModel],
    chosen: FloatArray,
    count: int,
    candidates: int = 600,
    seed: int = 1,
    sphere_radii: Mapping[str, float] | None = None,
) -> FloatArray:
    """``count`` more poses after ``chosen`` (P, 4), picked for ``cameras`` (the module's
    A-optimal design; the cameras are a first calibration's).

    Raises:
        InputError: ``count`` < 1, or fewer usable candidates than ``count``.
    """
    if count < 1:
        raise InputError(f"count must be at least 1; got {count}")
    radii = dict(sphere_radii or _RADII)
    pool = candidate_poses(arm, candidates, seed, radii)
    if len(pool) < count:
        raise InputError(f"only {len(pool)} usable candidate poses; {count} are needed")
    rows = {
        name: [_pose_rows(arm, name, camera, q, radii) for q in pool]
        for name, camera in cameras.items()
    }
    information = {
        name: sum(
            (m.T @ m for q in chosen for m in [_pose_rows(arm, name, camera, q, radii)]),
            start=1e-9 * np.eye(_columns(camera)),
        )
        for name, camera in cameras.items()
    }
    picked: list[int] = []
    for _ in range(count):
        best, best_variance = -1, math.inf
        for i in range(len(pool)):
            if i in picked:
                continue
            variance = sum(
                position_variance(information[name] + rows[name][i].T @ rows[name][i], camera)
                for name, camera in cameras.items()
            )
            if variance < best_variance:
                best, best_variance = i, variance
        picked.append(best)
        for name in cameras:
            information[name] = information[name] + rows[name][best].T @ rows[name][best]
    return np.array([pool[i] for i in picked])


def _pose_rows(
    arm: ArmModel,
    name: str,
    camera: CameraModel,
    q: FloatArray,
    radii: Mapping[str, float],
) -> FloatArray:
    """The whitened Jacobian rows of the spheres ``camera`` would see whole at ``q``."""
    placed = arm.frame_positions(q)
    spheres = [SphereBody(s, placed[s], radii[s]) for s in ("blue", "green", "red")]
    scene: list[Body] = [
        SphereBody("yellow", placed["yellow"], radii["yellow"]),
        *(
            LinkBody(f"{a}-{b}", placed[a], placed[b], r, (a, b))
            for (a, b), r in LINK_RADII.items()
        ),
    ]
    seen = predict_views({name: camera}, spheres, scene)[name]
    whole = []
    for sphere in ("green", "red"):
        if seen[sphere].visible_fraction < WHOLE_FRACTION:
            continue
        u, v = camera.project(placed[sphere])
        reach = camera.K[1, 1] * radii[sphere] / max(seen[sphere].depth, 1e-9) + IMAGE_MARGIN_PX
        if reach <= u <= camera.width - 1 - reach and reach <= v <= camera.height - 1 - reach:
            whole.append(sphere)
    if not whole:
        return np.zeros((0, _columns(camera)))
    centres = np.array([placed[s] for s in whole])
    return sighting_jacobian(camera, centres, np.array([radii[s] for s in whole]))


def _columns(camera: CameraModel) -> int:
    """The parameters :func:`~ivr_pin.camera_calibration.sighting_jacobian` has for
    ``camera``."""
    k1, k2 = camera.distortion[:2]
    return 7 + (2 if k2 else (1 if k1 else 0))


def _clear(placed: dict[str, FloatArray], radii: dict[str, float]) -> bool:
    """Whether the moving spheres clear the floor, each other and the still ones."""
    for moving in ("green", "red"):
        if placed[moving][2] - radii[moving] < _FLOOR + FLOOR_CLEARANCE:
            return False
        for other in ("yellow", "blue", "green"):
            if other == moving:
                continue
            gap = np.linalg.norm(placed[moving] - placed[other]) - radii[moving] - radii[other]
            if gap < SPHERE_GAP:
                return False
    return True
