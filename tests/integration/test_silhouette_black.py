"""The black arm's joints from its rendered outline: cold and warm fits, faults, perception."""

import math
from collections.abc import Iterator

import numpy as np
import pytest

from ivr_pin.errors import InputError
from ivr_pin.faults import Fault, FaultInjector
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.sim import World
from ivr_pin.vision.perception import Perception
from ivr_pin.vision.silhouette_joint_state import SilhouetteJointEstimator


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    with World(robot="black", light_sweep=False) as black:
        yield black


def _random_poses(world: World, count: int, seed: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    # a little inside the limits: at ±π/2 the elbows fold onto the links
    return rng.uniform(world.arm.lower, world.arm.upper, size=(count, world.arm.nq)) * 0.95


def _error(q: FloatArray, truth: FloatArray) -> float:
    """The largest joint error, rad, against the nearer of the pose and its mirror twin
    (q₁ ± π, −q₂, −q₃, −q₄: the same silhouette)."""
    twin = np.array([q[0] - math.copysign(math.pi, q[0]), -q[1], -q[2], -q[3]])
    return min(float(np.abs(q - truth).max()), float(np.abs(twin - truth).max()))


def test_the_rendered_outline_lies_on_the_models_outline(world: World) -> None:
    estimator = SilhouetteJointEstimator(world.arm, world.camera_models())
    for q in _random_poses(world, 8, seed=1):
        world.reset(q)
        residuals, _ = estimator.residuals(q, world.render())
        assert len(residuals) > 300
        assert float(np.median(np.abs(residuals))) < 0.4
        assert float(np.mean(np.abs(residuals) < 1.5)) > 0.95


def test_a_cold_start_finds_random_poses_from_nothing(world: World) -> None:
    errors: list[float] = []
    tips: list[float] = []
    for q in _random_poses(world, 8, seed=2):
        world.reset(q)
        estimator = SilhouetteJointEstimator(world.arm, world.camera_models())
        assert estimator.cold
        fit = estimator.update(world.render(), t=0.0)
        assert not estimator.cold and fit.observations > 300
        errors.append(_error(fit.q, q))
        tips.append(
            float(
                np.linalg.norm(
                    world.arm.frame_position(fit.q, "end_effector")
                    - (world.arm.frame_position(q, "end_effector"))
                )
            )
        )
    assert max(errors) < 0.03 and float(np.median(errors)) < 0.005
    assert max(tips) < 0.02


def test_a_warm_fit_stays_on_its_branch_and_reaches_the_pose(world: World) -> None:
    rng = np.random.default_rng(3)
    poses = _random_poses(world, 12, seed=3)
    # the elbow bent: with links 2 and 3 in line joint 1 does not show, and is held
    for q in poses[np.abs(poses[:, 3]) > 0.3][:6]:
        world.reset(q)
        start = np.clip(q + rng.normal(0, 0.05, size=4), world.arm.lower, world.arm.upper)
        estimator = SilhouetteJointEstimator(world.arm, world.camera_models(), initial=start)
        fit = estimator.update(world.render(), t=0.0)
        # the warm start's own branch, not its twin
        assert float(np.abs(fit.q - q).max()) < 0.03
        assert fit.observations > 300 and fit.reprojection_rms_px < 1.0


@pytest.mark.parametrize(
    "fault",
    [
        Fault("noise", 0.0, 1.0, std=20.0),
        Fault("light", 0.0, 1.0, gain=3.0),
        Fault("light", 0.0, 1.0, gain=0.15),
    ],
    ids=["noise", "bright", "dark"],
)
def test_spoilt_frames_still_give_the_pose(world: World, fault: Fault) -> None:
    spoil = FaultInjector([fault], seed=5)
    poses = _random_poses(world, 8, seed=4)
    for q in poses[np.abs(poses[:, 3]) > 0.3][:3]:
        world.reset(q)
        images = spoil(0.5, world.render()).images
        estimator = SilhouetteJointEstimator(world.arm, world.camera_models(), initial=q + 0.02)
        fit = estimator.update(images, t=0.0)
        assert float(np.abs(fit.q - q).max()) < 0.03, fault


def test_a_black_frame_or_no_frame_leaves_the_prediction(world: World) -> None:
    q = np.array([0.3, 0.5, -0.4, 0.8])
    world.reset(q)
    estimator = SilhouetteJointEstimator(world.arm, world.camera_models(), initial=q)
    blank = {name: np.zeros_like(image) for name, image in world.render().items()}
    fit = estimator.update(blank, t=0.0)
    assert not fit.converged and fit.observations == 0
    assert np.array_equal(fit.q, q)
    fit = estimator.update(dict.fromkeys(world.camera_names), t=1 / 30)
    assert not fit.converged and np.abs(fit.q - q).max() < 1e-9
    # one camera alone still fits: the model's lengths fix the depth the other view lacked
    images = world.render()
    fit = estimator.update({"camera1": images["camera1"], "camera2": None}, t=2 / 30)
    assert fit.converged and float(np.abs(fit.q - q).max()) < 0.05


def test_bad_input_is_refused_by_name(world: World) -> None:
    estimator = SilhouetteJointEstimator(world.arm, world.camera_models())
    images = world.render()
    with pytest.raises(InputError, match="unknown camera"):
        estimator.update({**images, "camera9": images["camera1"]}, t=0.0)
    with pytest.raises(InputError, match="uint8"):
        estimator.update({"camera1": images["camera1"].astype(float)}, t=0.0)
    with pytest.raises(InputError, match="the camera's image is"):
        estimator.update({"camera1": images["camera1"][:400]}, t=0.0)
    with pytest.raises(InputError, match="finite"):
        estimator.update(images, t=math.nan)
    with pytest.raises(InputError, match="q_command"):
        estimator.update(images, t=0.0, q_command=[0.0, 1.0])


def test_perception_of_the_black_arm_gives_joints_and_targets(world: World) -> None:
    q = np.array([0.2, 0.7, -0.5, 0.6])
    world.reset(q, t=3.0)
    perception = Perception(world.camera_models(), world.arm)
    assert perception.dark_arm and isinstance(perception.joint_state, SilhouetteJointEstimator)
    perception.reset(q)
    for _ in range(3):
        estimate = perception.perceive(world.render(), world.t)
    truth = world.truth()
    assert float(np.abs(estimate.q - q).max()) < 0.02
    assert float(np.linalg.norm(estimate.sphere.position - truth.sphere)) < 0.02
    assert float(np.linalg.norm(estimate.box.position - truth.box)) < 0.05
    # the report's baseline needs the joints' colours
    assert np.isnan(estimate.q_baseline).all() and np.isnan(estimate.sphere_baseline).all()
    # a cold still, from nothing
    still = perception.perceive_still(world.render(), world.t)
    assert _error(still.q, q) < 0.03
