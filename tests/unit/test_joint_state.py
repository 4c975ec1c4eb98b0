"""Joint angles from sphere pixels: the model fit (LM on the reprojection error), the baseline."""

import math

import numpy as np
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel
from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import JOINT_SPHERES
from ivr_pin.vision.joint_state import JointStateEstimate, JointStateEstimator
from ivr_pin.vision.link_angles import joint_angles_arctan2

FOVY = math.radians(80)
Observations = dict[str, dict[str, FloatArray | None]]


def world_cameras() -> dict[str, CameraModel]:
    """The world's two cameras (base frame), as plain data."""
    return {
        "camera1": CameraModel.from_vertical_fov(
            "camera1", 800, 800, FOVY, [18, 0, 5.5], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]
        ),
        "camera2": CameraModel.from_vertical_fov(
            "camera2", 800, 800, FOVY, [0, -18, 5.5], [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
        ),
    }


CAMERAS = world_cameras()


@pytest.fixture
def estimator(arm: ArmModel) -> JointStateEstimator:
    return JointStateEstimator(arm, CAMERAS)


def observe(
    arm: ArmModel,
    q: FloatArray,
    rng: np.random.Generator | None = None,
    sigma: float = 0.0,
    hidden: tuple[tuple[str, str], ...] = (),
) -> Observations:
    """Every sphere's projected centre in both cameras (+ Gaussian noise); ``hidden`` → None."""
    positions = arm.frame_positions(q)
    seen: Observations = {}
    for name, camera in CAMERAS.items():
        seen[name] = {}
        for sphere in JOINT_SPHERES:
            pixel = camera.project(positions[sphere])
            if rng is not None and sigma > 0:
                pixel = pixel + rng.normal(0.0, sigma, 2)
            seen[name][sphere] = None if (name, sphere) in hidden else pixel
    return seen


def angle_error(a: FloatArray, b: FloatArray) -> FloatArray:
    """a − b with joint 1's difference wrapped into [−π, π) (±π is one pose)."""
    d = np.asarray(a - b, dtype=np.float64)
    d[0] = (d[0] + math.pi) % (2 * math.pi) - math.pi
    return d


def sphere_error(arm: ArmModel, a: FloatArray, b: FloatArray) -> float:
    """The largest distance between the spheres of two configurations, m."""
    pa, pb = arm.frame_positions(a), arm.frame_positions(b)
    return max(float(np.linalg.norm(pa[s] - pb[s])) for s in JOINT_SPHERES)


def warm_start(arm: ArmModel, q: FloatArray, rng: np.random.Generator, spread: float) -> FloatArray:
    return np.clip(q + rng.uniform(-spread, spread, arm.nq), arm.lower, arm.upper)


def within_limits(arm: ArmModel, fit: JointStateEstimate) -> bool:
    return bool(np.all(fit.q >= arm.lower) and np.all(fit.q <= arm.upper))


# -- the report's arctan2 baseline ----------------------------------------------------------------


def sphere_centres(arm: ArmModel, q: FloatArray) -> dict[str, FloatArray]:
    positions = arm.frame_positions(q)
    return {name: positions[name] for name in JOINT_SPHERES}


def test_arctan2_signs_follow_the_chain(arm: ArmModel) -> None:
    # a positive q2 tilts blue→green towards −y, a positive q3 towards +x
    for q, axis, sign in (([0, 0.3, 0, 0], 1, -1), ([0, 0, 0.3, 0], 0, +1)):
        centres = sphere_centres(arm, np.array(q, dtype=float))
        assert np.sign(centres["green"][axis]) == sign
        np.testing.assert_allclose(joint_angles_arctan2(centres), q, atol=1e-12)
    # a positive q4 turns red towards −y (with q2 = q3 = 0)
    centres = sphere_centres(arm, np.array([0, 0, 0, 0.3]))
    assert centres["red"][1] < 0
    np.testing.assert_allclose(joint_angles_arctan2(centres), [0, 0, 0, 0.3], atol=1e-12)


def test_arctan2_recovers_q2_q3_q4_with_joint1_at_zero(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    # valid while cos q3 > 0; keep 0.05 rad away from |q3| = π/2, where q2 is lost
    margin = 0.05
    qs = rng.uniform(arm.lower + margin, arm.upper - margin, size=(500, arm.nq))
    qs[:, 0] = 0.0
    report_q4_errors = []
    for q in qs:
        centres = sphere_centres(arm, q)
        np.testing.assert_allclose(joint_angles_arctan2(centres, joint4="exact"), q, atol=1e-9)
        report = joint_angles_arctan2(centres)
        np.testing.assert_allclose(report[:3], q[:3], atol=1e-9)
        report_q4_errors.append(abs(report[3] - q[3]))
        # the report's q4 is exact when joint 3 is straight
        q_flat = np.array([0.0, q[1], 0.0, q[3]])
        np.testing.assert_allclose(
            joint_angles_arctan2(sphere_centres(arm, q_flat)), q_flat, atol=1e-9
        )
    # ... and otherwise off: it treats joints 2 and 4 as one rotation about x
    errors = np.array(report_q4_errors)
    bent = np.abs(qs[:, 2]) > 0.5
    assert np.median(errors[bent]) > 0.05
    assert np.median(errors[bent]) > 5 * np.median(errors[np.abs(qs[:, 2]) < 0.05])


def test_arctan2_cannot_see_joint1_or_q3_at_pi_over_2(arm: ArmModel) -> None:
    # a turn of joint 1 is read as other joints (the method assumes q1 = 0)
    q = np.array([0.4, 0.3, 0.2, 0.1])
    estimate = joint_angles_arctan2(sphere_centres(arm, q), joint4="exact")
    assert estimate[0] == 0.0 and np.max(np.abs(estimate[1:] - q[1:])) > 0.05
    # near |q3| = π/2 the blue→green link lies along x, and 1 cm of noise swings q2 wildly
    q = np.array([0.0, 0.5, math.pi / 2 - 1e-3, 0.2])
    centres = sphere_centres(arm, q)
    centres["green"] = centres["green"] + np.array([0.0, 0.01, 0.0])
    assert abs(joint_angles_arctan2(centres)[1] - q[1]) > 0.5


def test_arctan2_bad_input(arm: ArmModel) -> None:
    centres = sphere_centres(arm, np.zeros(4))
    with pytest.raises(InputError, match="'green'"):
        joint_angles_arctan2({k: v for k, v in centres.items() if k != "green"})
    with pytest.raises(InputError, match=r"spheres\['red'\] must be a finite \(3,\) point"):
        joint_angles_arctan2({**centres, "red": [np.nan, 0.0, 9.0]})
    with pytest.raises(InputError, match="same point"):
        joint_angles_arctan2({**centres, "red": centres["green"]})
    with pytest.raises(InputError, match="joint4 must be"):
        joint_angles_arctan2(centres, joint4="other")  # type: ignore[arg-type]


# -- the model fit --------------------------------------------------------------------------------


def test_residual_jacobian_matches_central_differences(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    step = 1e-6
    for q in rng.uniform(arm.lower + 0.1, arm.upper - 0.1, size=(20, arm.nq)):
        seen = observe(arm, q + 0.05, rng, 0.5)
        residual, jacobian = estimator.residual_and_jacobian(q, seen)
        assert residual.shape == (16,) and jacobian.shape == (16, 4)
        numeric = np.empty_like(jacobian)
        for j in range(arm.nq):
            dq = np.zeros(arm.nq)
            dq[j] = step
            plus = estimator.residual_and_jacobian(q + dq, seen)[0]
            minus = estimator.residual_and_jacobian(q - dq, seen)[0]
            numeric[:, j] = (plus - minus) / (2 * step)
        scale = np.max(np.abs(jacobian))
        np.testing.assert_allclose(jacobian, numeric, atol=1e-6 * scale)
        # and the residual is the projection minus the observation
        positions = arm.frame_positions(q)
        u, v = CAMERAS["camera2"].project(positions["red"]) - seen["camera2"]["red"]  # type: ignore[operator]
        assert residual[14:16] == pytest.approx([u, v])


# After a reset the fit is the maximum a posteriori pose under a weak prior: σ_px/σ₀ = 0.3 px/rad
# towards the warm start, against the tens to hundreds of px/rad of a joint that shows well. So
# exact pixels give q to within about (0.3/σᵢ)² of the warm start's offset: ≤ 1e-3 rad for
# σᵢ ≥ 5 px/rad and offsets ≤ 0.2 rad.
PRIOR_BIAS = 1e-3


def test_exact_pixels_give_q_from_a_perturbed_warm_start(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    qs = random_configurations(arm, rng, 400)
    weak = 0
    for q in qs:
        start = warm_start(arm, q, rng, 0.2)
        estimator.reset(start)
        fit = estimator.update(observe(arm, q))
        assert fit.converged and fit.observations == 8 and within_limits(arm, fit)
        if not fit.joint1_observable:
            # joint 1 hardly shows in this pose (σ₁ < 1 px/rad): it is held at its prediction
            # (the warm start, or the closed-form restart's pose when that was too far off),
            # and the rest of the arm explains the pixels within a pixel
            weak += 1
            assert fit.reprojection_rms_px * math.sqrt(fit.observations) <= 1.0
        elif abs(abs(q[1]) - math.pi / 2) < 1e-9:
            # gimbal lock (the corners of the range): R_x(±π/2) R_y(q3) = R_z(±q3) R_x(±π/2),
            # so only q1 ± q3 shows; the pose is found, if not q1 and q3 apart
            assert sphere_error(arm, fit.q, q) <= 1e-3
        else:
            # the maximum a posteriori pose, to first order: q + (JᵀJ + w²I)⁻¹ w² (start − q)
            _, jacobian = estimator.residual_and_jacobian(q, observe(arm, q))
            w2 = (estimator.pixel_noise_px / estimator.joint_filter.initial_angle_std) ** 2
            normal = jacobian.T @ jacobian + w2 * np.eye(arm.nq)
            bias = np.linalg.solve(normal, w2 * angle_error(start, q))
            # (to 5 % of it: the second-order terms), or exact where a warm start too far off
            # was replaced by the closed-form restart, on which the prior then sits
            error = angle_error(fit.q, q)
            tolerance = 1e-6 + 0.05 * np.abs(bias).max()
            assert np.max(np.abs(error - bias)) <= tolerance or np.max(np.abs(error)) <= 1e-9
            assert fit.reprojection_rms_px <= 0.01
        assert np.array_equal(estimator.q, fit.q)  # the next warm start
    # a weak joint 1 needs links 2 and 3 nearly in line or q2 near ±π/2: a minority
    assert weak < 0.2 * len(qs)


def test_well_conditioned_poses_are_always_recovered(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    # away from the weak sets (|q4| small, |q2| near π/2), joint 1 is always fitted, and exactly
    qs = rng.uniform([-math.pi, -1.0, -1.0, 0.6], [math.pi, 1.0, 1.0, 1.5], size=(200, 4))
    qs[:, 3] *= rng.choice([-1.0, 1.0], size=200)
    for q in qs:
        estimator.reset(warm_start(arm, q, rng, 0.2))
        fit = estimator.update(observe(arm, q))
        assert fit.joint1_observable and fit.converged
        assert np.max(np.abs(angle_error(fit.q, q))) <= PRIOR_BIAS


def test_pixel_noise_gives_small_joint_errors(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    sigma = 0.3  # px
    errors, good, efficiency = [], [], []
    unconverged = 0
    qs = random_configurations(arm, rng, 400)
    for q in qs:
        estimator.reset(warm_start(arm, q, rng, 0.2))
        fit = estimator.update(observe(arm, q, rng, sigma))
        assert within_limits(arm, fit)
        unconverged += not fit.converged
        # 8 pixels, 4 joints: E ≈ σ² χ²(16 − 4), so the RMS is about σ √(12/16)·√2
        assert fit.reprojection_rms_px < 4 * sigma
        if not fit.joint1_observable:
            continue
        error = angle_error(fit.q, q)
        errors.append(error)
        _, jacobian = estimator.residual_and_jacobian(q, observe(arm, q))
        if np.linalg.svd(jacobian, compute_uv=False)[-1] > 10.0:  # every joint ≥ 10 px/rad
            good.append(error)
            # the fit is efficient: its error is what the Cramér–Rao bound σ²(JᵀJ)⁻¹ predicts
            efficiency.append(error @ jacobian.T @ jacobian @ error / sigma**2)
    # a flat valley (q2 near ±π/2 and q4 near 0 at once) can outlast the iteration budget
    assert unconverged <= 0.01 * len(qs)
    errors_abs = np.abs(errors)
    rms_good = np.sqrt(np.mean(np.square(good), axis=0))
    # every pose where joint 1 is fitted (the RMS is carried by a few poses near the weak
    # sets, so median and 90th percentile); poses where every joint shows by ≥ 10 px/rad, RMS
    assert np.all(np.median(errors_abs, axis=0) < 0.01)
    assert np.all(np.percentile(errors_abs, 90, axis=0) < 0.05)
    assert np.all(rms_good < 0.015)
    assert len(good) > 0.5 * len(errors)
    # E[eᵀ JᵀJ e / σ²] = 4 (a χ² with 4 degrees of freedom) for an efficient estimator
    assert 3.0 < np.mean(efficiency) < 5.5


def test_hidden_spheres_and_views(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    qs = rng.uniform([-math.pi, -1.2, -1.2, 0.4], [math.pi, 1.2, 1.2, 1.5], size=(50, 4))
    weak = exact = 0
    for q in qs:
        start = warm_start(arm, q, rng, 0.1)
        # one sphere hidden in one camera, or yellow (which never moves) in both: still exact
        for hidden in (
            (("camera1", "red"),),
            (("camera2", "green"),),
            (("camera1", "yellow"), ("camera2", "yellow"), ("camera1", "blue")),
        ):
            estimator.reset(start)
            fit = estimator.update(observe(arm, q, hidden=hidden))
            assert fit.observations == 8 - len(hidden) and fit.converged
            if fit.joint1_observable:
                assert fit.reprojection_rms_px <= 0.01
                # seen by one camera a sphere lies on a ray, which meets the sphere its link
                # sweeps at two points: a second exact pose, found when it is the nearer one
                exact += np.max(np.abs(angle_error(fit.q, q))) <= PRIOR_BIAS
            else:
                # one view fewer can leave joint 1 weak (σ₁ < 1 px/rad): then it is held
                weak += 1
                assert abs(angle_error(fit.q, start)[0]) < 1e-12
                assert fit.reprojection_rms_px * math.sqrt(fit.observations) <= 1.0
        # green hidden in both views: red alone (3 coordinates for 4 joints) still fits exactly
        estimator.reset(start)
        fit = estimator.update(observe(arm, q, hidden=(("camera1", "green"), ("camera2", "green"))))
        assert fit.converged and fit.reprojection_rms_px < 0.01
        red = arm.frame_position(fit.q, "red")
        np.testing.assert_allclose(red, arm.frame_position(q, "red"), atol=1e-3)
        # red hidden in both: joint 1 trades off against joints 2, 3 exactly (σ₁ = 0), so the
        # prior keeps it where it was; green fits
        estimator.reset(start)
        fit = estimator.update(observe(arm, q, hidden=(("camera1", "red"), ("camera2", "red"))))
        assert fit.converged and not fit.joint1_observable
        assert abs(angle_error(fit.q, start)[0]) < 1e-3
        green = arm.frame_position(fit.q, "green")
        np.testing.assert_allclose(green, arm.frame_position(q, "green"), atol=1e-3)
        # whole cameras missing from the mapping are hidden too
        estimator.reset(start)
        seen = observe(arm, q)
        fit = estimator.update({"camera2": seen["camera2"]})
        assert fit.observations == 4
        # one camera: 4 equations for 4 joints, joint 1 usually weak: the prior has a say, and
        # a flat valley may leave the fit a little short of zero
        assert fit.reprojection_rms_px * math.sqrt(fit.observations) <= 1.1
    assert weak < 0.25 * 3 * len(qs)
    assert exact > 0.6 * 3 * len(qs)


def test_nothing_to_fit_returns_the_previous_estimate(
    arm: ArmModel, estimator: JointStateEstimator
) -> None:
    previous = np.array([0.3, -0.2, 0.4, 0.5])
    estimator.reset(previous)
    q = np.array([0.5, 0.1, 0.2, -0.3])
    seen = observe(arm, q)
    frames: tuple[Observations, ...] = (
        {},
        {"camera1": {}},
        {name: dict.fromkeys(JOINT_SPHERES) for name in CAMERAS},
        # yellow and blue never move: they say nothing about q
        {name: {s: seen[name][s] for s in ("yellow", "blue")} for name in CAMERAS},
    )
    for observations in frames:
        fit = estimator.update(observations)
        assert not fit.converged and not fit.joint1_observable and fit.iterations == 0
        np.testing.assert_array_equal(fit.q, previous)
        np.testing.assert_array_equal(estimator.q, previous)
    assert math.isnan(estimator.update({}).reprojection_rms_px)
    assert estimator.update({}).observations == 0
    assert fit.observations == 4 and fit.reprojection_rms_px < 1e-9


def test_nothing_to_fit_with_a_command_follows_the_command(
    arm: ArmModel, estimator: JointStateEstimator
) -> None:
    """The arm inside the box, every moving sphere hidden, the servos following the controller's
    commands: the estimate is where the commands took the joints (clipped into the limits),
    not the last pose seen, and the next seen frame fits from there."""
    start = np.array([-0.6, 0.3, 1.2, -1.3])
    estimator.reset(start)
    estimator.update(observe(arm, start), t=0.0, q_command=start)
    q = start.copy()
    hidden = {name: {s: None for s in JOINT_SPHERES} for name in CAMERAS}
    for k in range(1, 31):
        q = q + np.array([0.01, 0.005, -0.01, 0.02])
        fit = estimator.update(hidden, t=k / 30, q_command=q)
        assert not fit.converged and fit.iterations == 0
        np.testing.assert_allclose(fit.q, q, atol=1e-12)
    beyond = np.array([0.0, 3.0, 0.0, 0.0])  # past joint 2's limit: where the servo stops
    fit = estimator.update(hidden, t=31 / 30, q_command=beyond)
    np.testing.assert_allclose(fit.q, np.clip(beyond, arm.lower, arm.upper), atol=1e-12)
    # seen again: the fit starts from the commands' pose and finds the true one
    fit = estimator.update(observe(arm, q), t=32 / 30, q_command=q)
    np.testing.assert_allclose(fit.q, q, atol=1e-6)


def test_upright_arm_keeps_joint1(arm: ArmModel, rng: np.random.Generator) -> None:
    estimator = JointStateEstimator(arm, CAMERAS)
    for sigma in (0.0, 0.3):
        for q1_true, q1_previous in ((0.4, 1.0), (-2.0, 2.5), (3.0, -3.0)):
            q = np.array([q1_true, 0.002, -0.003, 0.004])
            estimator.reset([q1_previous, 0.05, 0.05, -0.05])
            for _ in range(3):  # frame after frame: joint 1 stays put, flagged
                fit = estimator.update(observe(arm, q, rng, sigma))
                assert not fit.joint1_observable and fit.converged
                assert abs(fit.q[0] - q1_previous) < 0.01
                assert sphere_error(arm, fit.q, q) < 0.02 + 0.1 * sigma
                assert fit.reprojection_rms_px < 0.1 + 2 * sigma


def test_joint1_is_tracked_again_when_the_arm_leans_away(arm: ArmModel) -> None:
    # the arm rises through upright while joint 1 turns: coasting near upright, then followed
    estimator = JointStateEstimator(arm, CAMERAS)
    estimator.reset([0.0, -0.6, 0.0, 0.6])
    flags, errors = [], []
    for k, s in enumerate(np.linspace(-1.0, 1.0, 41)):
        q = np.array([0.5 * s, 0.6 * s, 0.0, -0.6 * s])
        fit = estimator.update(observe(arm, q), t=k / 30)
        flags.append(fit.joint1_observable)
        errors.append(abs(fit.q[0] - q[0]))
        assert sphere_error(arm, fit.q, q) < 0.01
        assert within_limits(arm, fit)
    # free again, joint 1 catches up within a few frames
    assert errors[0] <= 1e-3 and errors[-1] <= 5e-3
    assert not all(flags) and flags[0] and flags[-1]


def test_an_unseen_joint1_coasts_on_its_rate_instead_of_stopping(arm: ArmModel) -> None:
    # joint 1 turns at 0.3 rad/s throughout; the arm leans (joint 1 seen) for 2 s, stands up
    # over the next 1 s and stays upright for 1 s (joint 1 unseen): the estimate goes on at the
    # rate it had learnt, decaying with τ, where holding it would stop it dead
    estimator = JointStateEstimator(arm, CAMERAS)
    lean = np.array([0.0, 0.5, 0.3, 0.8])
    estimator.reset(lean)
    lost_at: tuple[float, float] | None = None  # (t, q1 estimate) when joint 1 went unseen
    previous = -math.inf
    for k in range(120):
        t = k / 30
        q = lean * min(1.0, max(0.0, 3.0 - t))
        q[0] = 0.3 * t
        fit = estimator.update(observe(arm, q), t=t)
        if not fit.joint1_observable:
            lost_at = lost_at or (t, float(fit.q[0]))
            assert fit.q[0] > previous  # still turning
        previous = float(fit.q[0])
    assert lost_at is not None and lost_at[0] <= 3.0 + 1e-9
    held_error = 0.3 * t - lost_at[1]
    assert held_error > 0.2
    assert abs(fit.q[0] - 0.3 * t) < 0.5 * held_error


def test_joint_limits_and_the_seam_of_joint1(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    # truths on the limits of joints 2–4, warm starts past them on the other side, noise
    for _ in range(100):
        q = rng.uniform(arm.lower, arm.upper)
        q[1:] = rng.choice([-1.0, 1.0], 3) * (math.pi / 2 - rng.uniform(0, 0.02, 3))
        estimator.reset(warm_start(arm, q, rng, 0.3))
        fit = estimator.update(observe(arm, q, rng, 0.3))
        assert within_limits(arm, fit)
        assert fit.reprojection_rms_px < 1.0
    # joint 1 has end stops at ±π (one pose, but the joint cannot pass between them): a fit
    # from just inside -π of a pose just inside +π stops at -π, as near as that side allows,
    # the others making up the rest (within a pixel); it never wraps round
    q = np.array([math.pi - 0.05, 0.5, -0.4, 0.8])
    estimator.reset([-math.pi + 0.05, 0.5, -0.4, 0.8])
    fit = estimator.update(observe(arm, q))
    assert within_limits(arm, fit) and fit.q[0] == -math.pi
    assert fit.reprojection_rms_px < estimator.restart_rms_px
    # and tracking up to the stop stays on its side
    estimator.reset([math.pi - 0.2, 0.5, -0.4, 0.8])
    for k, q1 in enumerate(np.linspace(math.pi - 0.2, math.pi, 10)):
        q = np.array([q1, 0.5, -0.4, 0.8])
        fit = estimator.update(observe(arm, q), t=k / 30)
        assert abs(fit.q[0] - q1) < 0.01 and within_limits(arm, fit)


def test_the_mirror_twin_explains_the_same_pixels(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    for q in rng.uniform(arm.lower, arm.upper, size=(50, arm.nq)):
        twin = np.array([q[0] - math.copysign(math.pi, q[0]), -q[1], -q[2], -q[3]])
        assert sphere_error(arm, q, twin) < 1e-12
    # the fit stays on the warm start's branch
    q = np.array([0.4, 0.6, -0.5, 0.9])
    twin = np.array([0.4 - math.pi, -0.6, 0.5, -0.9])
    for target, start in ((q, q + 0.1), (twin, twin + 0.1)):
        estimator.reset(start)
        fit = estimator.update(observe(arm, q))
        assert np.max(np.abs(angle_error(fit.q, target))) <= PRIOR_BIAS


def test_cold_starts_explain_the_pixels(
    arm: ArmModel, estimator: JointStateEstimator, rng: np.random.Generator
) -> None:
    # from the upright default with no idea of the pose: the closed-form restart finds it
    exact = 0
    qs = random_configurations(arm, rng, 100)
    for q in qs:
        estimator.reset()
        fit = estimator.update(observe(arm, q))
        assert within_limits(arm, fit)
        assert fit.reprojection_rms_px < estimator.restart_rms_px
        exact += sphere_error(arm, fit.q, q) < 1e-3
    # the rest are poses where joint 1 hardly shows, kept near the default 0 within 1 px
    assert exact > 0.8 * len(qs)


def test_bad_input_is_refused(arm: ArmModel, estimator: JointStateEstimator) -> None:
    seen = observe(arm, np.zeros(4))
    with pytest.raises(InputError, match="camera 'camera3'; the cameras are"):
        estimator.update({"camera3": seen["camera1"]})
    with pytest.raises(InputError, match="sphere 'purple'; the spheres are"):
        estimator.update({"camera1": {"purple": np.zeros(2)}})
    with pytest.raises(InputError, match=r"observations\['camera1'\]\['red'\] must be a finite"):
        estimator.update({"camera1": {**seen["camera1"], "red": np.array([np.nan, 1.0])}})
    with pytest.raises(InputError, match=r"\['camera2'\]\['green'\] must be a finite pixel"):
        estimator.update({"camera2": {"green": [1.0, 2.0, 3.0]}})
    with pytest.raises(InputError, match="must map camera names"):
        estimator.update([("camera1", {})])  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"observations\['camera1'\] must map sphere names"):
        estimator.update({"camera1": [1.0, 2.0]})  # type: ignore[dict-item]
    with pytest.raises(InputError, match="within the joint limits"):
        estimator.reset([0.0, 2.0, 0.0, 0.0])
    with pytest.raises(InputError, match=r"shape \(4,\)"):
        estimator.reset([0.0, 0.0])
    with pytest.raises(InputError, match="must be a CameraModel"):
        JointStateEstimator(arm, {"camera1": "not a camera"})  # type: ignore[dict-item]
    with pytest.raises(InputError, match="not marker frames"):
        JointStateEstimator(arm, CAMERAS, spheres=("yellow", "purple"))
    with pytest.raises(InputError, match="max_iterations"):
        JointStateEstimator(arm, CAMERAS, max_iterations=0)
    with pytest.raises(InputError, match="joint1_min_sensitivity"):
        JointStateEstimator(arm, CAMERAS, joint1_min_sensitivity=math.nan)
    with pytest.raises(InputError, match="at least one camera"):
        JointStateEstimator(arm, {})
    # a refused frame leaves the estimate alone
    estimator.reset([0.1, 0.2, 0.3, 0.4])
    with pytest.raises(InputError):
        estimator.update({"camera1": {**seen["camera1"], "blue": "left"}})
    np.testing.assert_array_equal(estimator.q, [0.1, 0.2, 0.3, 0.4])


def test_the_command_the_arm_follows_is_its_prediction(arm: ArmModel) -> None:
    # at rest for a second, then a commanded step of 0.05 rad on joint 2 (a servo reaches it
    # within the frame): told the command, the fit is on the new pose at once; left to its
    # smooth-motion model, the prior holds it back
    q = np.array([0.4, 0.3, -0.2, 0.7])
    errors = {}
    for told in (False, True):
        estimator = JointStateEstimator(arm, CAMERAS)
        estimator.reset(q)
        for k in range(30):
            estimator.update(observe(arm, q), t=k / 30, q_command=q if told else None)
        moved = q + np.array([0.0, 0.05, 0.0, 0.0])
        fit = estimator.update(observe(arm, moved), t=1.0, q_command=moved if told else None)
        errors[told] = float(np.max(np.abs(angle_error(fit.q, moved))))
    assert errors[True] < 1e-6
    assert errors[False] > 100 * errors[True]
    with pytest.raises(InputError, match="q_command"):
        JointStateEstimator(arm, CAMERAS).update(observe(arm, q), q_command=[0.0, np.nan, 0, 0])


def test_two_pixels_and_the_command_hold_four_joints(arm: ArmModel) -> None:
    """Green seen by camera2 alone and red hidden in both views (inside the orange sphere), for
    5 s of a slow commanded motion with 0.3 px of noise: two pixels for four joints. The servo
    follows the command (short of it by 0.14 of each step, as in the world); the command's
    spread holds the joints the pixels do not move within 0.008 rad (measured 0.0055). Without
    that bound the unseen joints' variances grew to whole radians (σ 2.3 rad reported) and the
    pixels' noise moved them by 0.011 rad."""
    rng = np.random.default_rng(14)
    hidden = (("camera1", "green"), ("camera1", "red"), ("camera2", "red"))
    start = np.array([0.9, 1.1, -0.3, -1.3])
    estimator = JointStateEstimator(arm, CAMERAS)
    estimator.reset(start)
    q, worst = start.copy(), 0.0
    for k in range(150):
        t = k / 30
        command = start + 0.05 * np.sin(np.array([0.5, 0.7, 0.9, 1.1]) * t)
        q = q + 0.86 * (command - q)  # the servo, a frame later
        fit = estimator.update(observe(arm, q, rng, 0.3, hidden), t=t, q_command=command)
        worst = max(worst, float(np.max(np.abs(angle_error(fit.q, q)))))
    assert worst < 0.008
    assert np.all(fit.std < 0.02)  # and it says so
