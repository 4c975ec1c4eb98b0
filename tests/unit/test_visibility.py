"""Predicted occlusion (ivr_pin.vision.visibility) and the joint fit that leaves out what it
hides, or what its outlier gate finds inconsistent with the prior."""

import math

import numpy as np
import pytest
from test_joint_state import CAMERAS, angle_error, observe

from conftest import random_configurations
from ivr_pin import ArmModel
from ivr_pin.errors import InputError
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.vision.joint_state import GATE_PRIOR_STD, JointStateEstimator
from ivr_pin.vision.perception import LINK_RADII, SPHERE_RADII, _usable
from ivr_pin.vision.visibility import (
    Body,
    BoxBody,
    LinkBody,
    SphereBody,
    SphereVisibility,
    hidden_pairs,
    predict_visibility,
)

HALF = np.array(BOX_HALF_SIZES)
CAMERA1 = CAMERAS["camera1"]


def arm_bodies(arm: ArmModel, q: FloatArray) -> tuple[list[SphereBody], list[Body]]:
    """The joint spheres and the links at q."""
    positions = arm.frame_positions(q)
    spheres = [SphereBody(s, positions[s], r) for s, r in SPHERE_RADII.items()]
    links: list[Body] = [
        LinkBody(f"{a}-{b}", positions[a], positions[b], r, (a, b))
        for (a, b), r in LINK_RADII.items()
    ]
    return spheres, links


def box_in_front(camera_name: str, point: FloatArray, share: float = 0.25) -> BoxBody:
    """The box on the ray from the camera to ``point``, ``share`` of the way."""
    origin = CAMERAS[camera_name].position
    return BoxBody("box", origin + share * (point - origin), HALF)


def test_a_lone_sphere_shows_whole() -> None:
    sphere = SphereBody("green", np.array([0.0, 0.0, 5.0]), 0.4)
    seen = predict_visibility(CAMERA1, [sphere])["green"]
    assert seen.visible_fraction == 1.0 and seen.whole and seen.touched_by == ()
    assert seen.depth == pytest.approx(18.0)


def test_a_box_in_front_hides_a_sphere_and_one_behind_does_not() -> None:
    centre = np.array([0.0, 0.5, 6.0])
    sphere = SphereBody("red", centre, 0.3)
    front = predict_visibility(CAMERA1, [sphere], [box_in_front("camera1", centre)])["red"]
    assert front.visible_fraction == 0.0 and front.touched_by == ("box",)
    behind = BoxBody("box", centre + np.array([-3.0, 0.0, 0.0]), HALF)  # farther from camera1
    back = predict_visibility(CAMERA1, [sphere], [behind])["red"]
    assert back.visible_fraction == 1.0 and back.whole
    assert hidden_pairs({"camera1": {"red": front}}) == (("camera1", "red"),)


def test_half_covered_and_touching() -> None:
    # a big sphere in front, its image's edge through the middle of the far one's
    far = SphereBody("far", np.array([0.0, 0.0, 5.5]), 0.5)
    # at 9 m from camera1 a sphere of radius 1 m has 53 px of radius; far's is 13 px at 18 m.
    # Put the near one's edge through far's centre: its centre 53 px to the side
    near = SphereBody("near", np.array([9.0, 1.0, 5.5]), 1.0)
    seen = predict_visibility(CAMERA1, [far, near])
    assert seen["near"].visible_fraction == 1.0 and seen["near"].whole  # in front
    assert seen["far"].touched_by == ("near",)
    assert 0.35 < seen["far"].visible_fraction < 0.65
    # moved 2 px beyond touching it no longer touches; within the margin it does
    radius_px = CAMERA1.K[1, 1] * 0.5 / 18 + CAMERA1.K[1, 1] * 1.0 / 9
    for gap_px, touching in ((2.5, False), (0.5, True)):
        shift = (radius_px + gap_px) * 9 / CAMERA1.K[1, 1]
        moved = SphereBody("near", np.array([9.0, shift, 5.5]), 1.0)
        far_seen = predict_visibility(CAMERA1, [far, moved])["far"]
        assert far_seen.whole is not touching
        assert far_seen.visible_fraction == 1.0


def test_a_link_in_front_takes_its_share() -> None:
    sphere = SphereBody("blue", np.array([0.0, 0.0, 2.5]), 0.6)
    # a thick bar across the sphere's image, nearer to camera1, along z
    bar = LinkBody("bar", np.array([6.0, 0.0, 0.0]), np.array([6.0, 0.0, 5.0]), 0.2)
    seen = predict_visibility(CAMERA1, [sphere], [bar])["blue"]
    assert seen.touched_by == ("bar",)
    # 12 m away the bar is 8 px either side of the disc's middle; the disc, 15.9 px in radius,
    # keeps 1 − (2/π)(asin h + h √(1 − h²)) = 0.39 of its area, h = 8/15.9
    h = (CAMERA1.K[1, 1] * 0.2 / 12) / (CAMERA1.K[1, 1] * 0.6 / 18)
    expected = 1 - 2 / math.pi * (math.asin(h) + h * math.sqrt(1 - h * h))
    assert seen.visible_fraction == pytest.approx(expected, abs=0.06)


def test_behind_the_camera_shows_nothing() -> None:
    sphere = SphereBody("red", np.array([20.0, 0.0, 5.5]), 0.3)
    assert predict_visibility(CAMERA1, [sphere])["red"].visible_fraction == 0.0


def test_bad_bodies_are_refused() -> None:
    good = SphereBody("red", np.zeros(3), 0.3)
    with pytest.raises(InputError, match="unique"):
        predict_visibility(CAMERA1, [good, good])
    with pytest.raises(InputError, match=r"red\.radius"):
        predict_visibility(CAMERA1, [SphereBody("red", np.zeros(3), -1.0)])
    with pytest.raises(InputError, match=r"box\.half_sizes"):
        predict_visibility(CAMERA1, [good], [BoxBody("box", np.zeros(3), np.array([1.0, 0.0]))])
    with pytest.raises(InputError, match=r"bar\.end"):
        predict_visibility(
            CAMERA1, [good], [LinkBody("bar", np.zeros(3), np.array([0, 0, math.nan]), 0.1)]
        )
    with pytest.raises(InputError, match="margin_px"):
        predict_visibility(CAMERA1, [good], margin_px=-1.0)
    with pytest.raises(InputError, match="SphereBody"):
        predict_visibility(CAMERA1, [good], ["box"])  # type: ignore[list-item]


def usable_observations(
    arm: ArmModel, q: FloatArray, box: BoxBody | None
) -> tuple[dict[str, dict[str, FloatArray | None]], dict[str, dict[str, SphereVisibility]]]:
    """The exact pixels at q, with the pairs the prediction calls unusable left out."""
    spheres, scene = arm_bodies(arm, q)
    if box is not None:
        scene = [*scene, box]
    visibility = {name: predict_visibility(c, spheres, scene) for name, c in CAMERAS.items()}
    blocked = tuple(
        (camera, sphere)
        for camera, seen in visibility.items()
        for sphere, view in seen.items()
        if not _usable(view)
    )
    return observe(arm, q, hidden=blocked), visibility


def test_random_poses_a_box_over_one_sphere_in_one_view(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    """The box placed to cover green or red in one view: that pair is predicted unusable
    (hidden and touched by the box); the fit from the rest stays on the pose; and with no box,
    nothing a target touches is left out."""
    estimator = JointStateEstimator(arm, CAMERAS)
    covered = 0
    for q in random_configurations(arm, rng, 60):
        positions = arm.frame_positions(q)
        camera = str(rng.choice(list(CAMERAS)))
        sphere = str(rng.choice(["green", "red"]))
        box = box_in_front(camera, positions[sphere])
        seen, visibility = usable_observations(arm, q, box)
        view = visibility[camera][sphere]
        assert "box" in view.touched_by and not _usable(view)
        assert seen[camera][sphere] is None
        # a sphere that the prediction keeps shows at least MIN_VISIBLE_FRACTION, nothing
        # orange in front touching it
        for name, by_sphere in visibility.items():
            for other, v in by_sphere.items():
                if seen[name][other] is not None:
                    assert v.visible_fraction >= 0.4 and "box" not in v.touched_by
        covered += view.visible_fraction == 0.0
        estimator.reset(np.clip(q + rng.normal(0.0, 0.01, 4), arm.lower, arm.upper))
        fit = estimator.update(seen)
        assert np.isfinite(fit.covariance).all()
        if fit.joint1_observable:
            assert np.abs(angle_error(fit.q, q)).max() < 0.02
        else:
            assert np.abs(angle_error(fit.q, q))[1:].max() < 0.05
        # with no box nothing orange touches any sphere
        _, clear = usable_observations(arm, q, None)
        assert all("box" not in v.touched_by for by in clear.values() for v in by.values())
    assert covered >= 40  # the box, 4.5 m from the camera, hides the sphere whole mostly


def tracked(arm: ArmModel, q: FloatArray, frames: int = 15) -> JointStateEstimator:
    """An estimator that has followed the still arm at q for some frames (a tight prior)."""
    estimator = JointStateEstimator(arm, CAMERAS)
    estimator.reset(q)
    for frame in range(frames):
        estimator.update(observe(arm, q), t=frame / 30)
    return estimator


def test_the_gate_rejects_a_pixel_the_prior_cannot_explain(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    """A pixel moved 8 px (a blob cut by something unforeseen) is gated out and reported; the
    fit keeps to the pose. The same pixel moved 0.3 px passes."""
    rejected = 0
    for q in random_configurations(arm, rng, 60):
        estimator = tracked(arm, q)
        if estimator.joint_filter.angle_variance.max() > (GATE_PRIOR_STD / 5) ** 2:
            # a joint the views show less well: its prediction spreads its spheres' images by
            # pixels, and an 8 px error may be within the gate
            continue
        seen = observe(arm, q)
        camera, sphere = str(rng.choice(list(CAMERAS))), str(rng.choice(["green", "red"]))
        pixel = seen[camera][sphere]
        assert pixel is not None
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        seen[camera][sphere] = pixel + 8.0 * direction
        fit = estimator.update(seen, t=0.5)
        assert fit.rejected == ((camera, sphere),)
        assert fit.observations == 7
        assert np.abs(angle_error(fit.q, q)).max() < 1e-3
        rejected += 1
        # a consistent pixel passes
        small = observe(arm, q)
        small[camera][sphere] = pixel + 0.3 * direction
        assert estimator.update(small, t=0.6).rejected == ()
    assert rejected >= 15


def test_the_gate_stands_aside_when_the_prediction_is_what_is_wrong(arm: ArmModel) -> None:
    """Every pixel off the prediction (the arm moved unforeseen): nothing is gated."""
    q = np.array([0.3, 0.5, -0.4, 0.8])
    estimator = tracked(arm, q)
    moved = q + np.array([0.0, 0.1, 0.1, -0.1])
    fit = estimator.update(observe(arm, moved), t=0.5)
    assert fit.rejected == ()
    assert np.abs(angle_error(fit.q, moved)).max() < 1e-3


def test_the_covariance_says_how_sure_the_fit_is(arm: ArmModel) -> None:
    """Symmetric, positive definite; hiding views makes it grow; it matches the scatter of fits
    to noisy pixels within a factor of two."""
    q = np.array([0.3, 0.5, -0.4, 0.8])
    estimator = JointStateEstimator(arm, CAMERAS)
    estimator.reset(q)
    both = estimator.update(observe(arm, q)).covariance
    assert np.allclose(both, both.T) and np.all(np.linalg.eigvalsh(both) > 0)
    estimator.reset(q)
    hidden = tuple(("camera2", s) for s in JOINT_SPHERES)
    one = estimator.update(observe(arm, q, hidden=hidden)).covariance
    assert np.all(np.diagonal(one) > np.diagonal(both))
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(200):
        estimator.reset(q)
        errors.append(estimator.update(observe(arm, q, rng, 0.3)).q - q)
    scatter = np.std(np.array(errors), axis=0)
    ratio = scatter / np.sqrt(np.diagonal(both))
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
