"""The targets' Kalman filters: constant velocity, acceleration and jerk."""

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.camera import CameraModel
from ivr_pin.trajectories import original_sphere
from ivr_pin.vision.silhouette import sphere_silhouette
from ivr_pin.vision.target_filter import (
    REACQUIRE_S,
    ConstantVelocityFilter,
    TargetFilter,
    TargetView,
)

SPHERE_MOTIONS = ("acceleration", "jerk")
"""The models a sphere's filter runs on (perception's is ``"jerk"``): each test of them holds
for both."""
FOCAL = 476.70143703768406  # this world's cameras: 800 × 800 px, 80° vertical field of view


def _camera(name: str, position: list[float], rotation: list[list[float]]) -> CameraModel:
    """A synthetic camera like the world's (OpenCV axes), at ``position`` (m, base frame)."""
    k = np.array([[FOCAL, 0.0, 399.5], [0.0, FOCAL, 399.5], [0.0, 0.0, 1.0]])
    r = np.array(rotation, dtype=np.float64)
    return CameraModel(name, 800, 800, k, r, -r @ np.array(position, dtype=np.float64))


CAMERA1 = _camera("camera1", [18.0, 0.0, 5.5], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]])  # looks −x
CAMERA2 = _camera("camera2", [0.0, -18.0, 5.5], [[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # looks +y


def _orbit(t: float) -> np.ndarray:
    """within-reach.toml's sphere: an ellipse of period 30 s, accelerating at 0.11 m/s²."""
    w = 2 * np.pi / 30
    return np.array([0.5 + 2.5 * np.cos(w * t), 2.5 * np.sin(w * t), 7.3 + 0.5 * np.sin(w * t)])


def _tracked(track: TargetFilter, t0: float, rng: np.random.Generator) -> None:
    """10 s of two-view fixes (4 mm of noise, as triangulated in the world) up to ``t0``."""
    for k in range(round(t0 * 30) - 300, round(t0 * 30)):
        track.update(k / 30, _orbit(k / 30) + rng.normal(0, 0.004, 3))


def _ray(camera: CameraModel, point: np.ndarray) -> np.ndarray:
    direction = point - camera.position
    return direction / np.linalg.norm(direction)


def test_a_constant_velocity_track_is_recovered_from_noisy_fixes() -> None:
    rng = np.random.default_rng(0)
    track = ConstantVelocityFilter(measurement_noise=0.02)
    start, velocity = np.array([1.0, -2.0, 6.0]), np.array([0.3, 0.1, -0.2])
    errors = []
    for k in range(300):
        t = k / 30
        estimate = track.update(t, start + velocity * t + rng.normal(0, 0.02, 3))
        if k >= 100:
            errors.append(np.linalg.norm(estimate.position - (start + velocity * t)))
    # a single fix errs by 0.035 m (0.02 m per axis); the filter by far less
    assert np.median(errors) < 0.015
    np.testing.assert_allclose(estimate.velocity, velocity, atol=0.05)
    assert not estimate.coasting and estimate.seconds_since_seen == 0


def test_the_original_orbit_is_tracked_with_its_velocity() -> None:
    rng = np.random.default_rng(1)
    sphere = original_sphere()
    track = ConstantVelocityFilter()
    errors, velocity_errors = [], []
    h = 1e-4
    for k in range(900):
        t = k / 30
        estimate = track.update(t, sphere(t) + rng.normal(0, 0.02, 3))
        if t > 5:
            errors.append(np.linalg.norm(estimate.position - sphere(t)))
            true_velocity = (sphere(t + h) - sphere(t - h)) / (2 * h)
            velocity_errors.append(np.linalg.norm(estimate.velocity - true_velocity))
    assert np.median(errors) < 0.02
    assert np.median(velocity_errors) < 0.08  # the orbit's speed is about 0.55 m/s


def test_a_hidden_target_coasts_on_the_prediction_and_is_flagged() -> None:
    track = ConstantVelocityFilter(measurement_noise=0.001)
    velocity = np.array([0.5, 0.0, 0.0])
    for k in range(60):
        track.update(k / 30, velocity * k / 30)
    hidden = [track.update(k / 30, None) for k in range(60, 90)]  # one second out of sight
    assert all(h.coasting for h in hidden)
    assert hidden[-1].seconds_since_seen == pytest.approx(30 / 30 - 1 / 30 + 1 / 30, abs=1e-9)
    np.testing.assert_allclose(hidden[-1].position, velocity * 89 / 30, atol=0.01)
    seen = track.update(90 / 30, velocity * 90 / 30)
    assert not seen.coasting and seen.seconds_since_seen == 0


def test_before_any_fix_the_position_is_unknown() -> None:
    track = ConstantVelocityFilter()
    estimate = track.update(0.0, None)
    assert estimate.coasting and np.all(np.isnan(estimate.position))
    assert not track.initialised and np.all(np.isnan(track.predict(1.0)))


@pytest.mark.parametrize(
    "measurement", [np.array([0.0, np.nan, 0.0]), np.zeros(2), "here"], ids=["nan", "2d", "str"]
)
def test_bad_measurements_are_refused(measurement: object) -> None:
    track = ConstantVelocityFilter()
    with pytest.raises(InputError, match="3 finite numbers"):
        track.update(0.0, measurement)  # type: ignore[arg-type]


def test_time_must_not_go_backwards_and_settings_must_be_positive() -> None:
    track = ConstantVelocityFilter()
    track.update(1.0, np.zeros(3))
    with pytest.raises(InputError, match="backwards"):
        track.update(0.5, np.zeros(3))
    with pytest.raises(InputError, match="measurement_noise"):
        ConstantVelocityFilter(measurement_noise=0.0)


def test_one_view_of_a_curved_path_for_three_seconds_stays_near_it() -> None:
    """The orbit seen by one camera alone for 3 s, from a dozen points of it and either camera:
    across the ray the view holds it to 2 cm (0.5 px); along it, the depth left to the
    prediction, the constant-acceleration filter errs by under 0.3 m (constant velocity, as
    the filter had before, errs by up to 0.6 m: ½ a t² along the depth) and within 3 σ of its
    own covariance there."""
    rng = np.random.default_rng(3)
    worst = {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0}
    for motion in worst:
        for camera in (CAMERA1, CAMERA2):
            for t0 in np.arange(0.0, 30.0, 2.5):
                track = TargetFilter(motion)
                _tracked(track, t0, rng)
                for k in range(round(t0 * 30), round(t0 * 30) + 90):
                    t = k / 30
                    truth = _orbit(t)
                    pixel = camera.project(truth) + rng.normal(0, 0.15, 2)
                    estimate = track.update(t, None, [TargetView(camera, pixel)])
                    assert estimate.coasting and estimate.views == 1 and estimate.gated == 0
                    offset = estimate.position - truth
                    ray = _ray(camera, truth)
                    along = float(offset @ ray)
                    assert np.linalg.norm(offset - along * ray) < 0.02
                    if motion != "velocity":
                        covariance = estimate.position_covariance
                        assert abs(along) <= 3 * np.sqrt(ray @ covariance @ ray)
                    worst[motion] = max(worst[motion], float(np.linalg.norm(offset)))
    assert worst["acceleration"] < 0.3 and worst["jerk"] < 0.3
    assert worst["velocity"] > 0.3  # the bound the constant-velocity filter cannot keep


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_one_view_lets_the_covariance_grow_along_the_depth_only(motion: str) -> None:
    """Seen by one camera, the position's variance grows along that camera's ray, frame after
    frame, and stays at the view's precision across it; unseen, it grows every way."""
    rng = np.random.default_rng(4)
    track = TargetFilter(motion)
    _tracked(track, 10.0, rng)
    before = track.covariance[:3, :3]
    depth = []
    for k in range(300, 390):
        t = k / 30
        pixel = CAMERA1.project(_orbit(t))
        estimate = track.update(t, None, [TargetView(CAMERA1, pixel)])
        covariance = estimate.position_covariance
        ray = _ray(CAMERA1, estimate.position)
        across = np.linalg.svd(np.eye(3) - np.outer(ray, ray))[0][:, :2]
        depth.append(float(ray @ covariance @ ray))
        # across the ray: one view's 0.5 px at 17 m, about 2 cm, and no more
        assert np.linalg.eigvalsh(across.T @ covariance @ across).max() < 0.02**2
    assert np.all(np.diff(depth) > 0)
    assert depth[-1] > 100 * float(ray @ before @ ray)
    hidden = track.update(13.1, None).position_covariance
    assert np.linalg.eigvalsh(hidden - covariance).min() > 0  # unseen: it grows every way


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_a_wrong_blob_is_gated(motion: str) -> None:
    """The box's blob taken for the sphere: in one view of two, the fix it makes is gated and
    the other view alone is used; in the only view, it is gated and the filter predicts."""
    rng = np.random.default_rng(5)
    track = TargetFilter(motion)
    _tracked(track, 10.0, rng)
    t = 10.0
    truth, box = _orbit(t), _orbit(t) + np.array([1.0, -0.8, -1.5])
    pixels = [CAMERA1.project(truth), CAMERA2.project(box)]
    rays = [CAMERA1.position, CAMERA2.position]
    wrong = _nearest_point(rays, [_ray(CAMERA1, truth), _ray(CAMERA2, box)])
    views = [TargetView(CAMERA1, pixels[0]), TargetView(CAMERA2, pixels[1])]
    estimate = track.update(t, wrong, views)
    assert estimate.views == 1 and estimate.gated == 2  # the fix, then camera2's pixel
    assert np.linalg.norm(estimate.position - truth) < 0.02
    t += 1 / 30
    estimate = track.update(t, None, [TargetView(CAMERA2, CAMERA2.project(box))])
    assert estimate.views == 0 and estimate.gated == 1
    assert np.linalg.norm(estimate.position - _orbit(t)) < 0.02
    # the old filter took the fix: 1.1 m off
    assert np.linalg.norm(wrong - truth) > 1.0


def _nearest_point(origins: list[np.ndarray], directions: list[np.ndarray]) -> np.ndarray:
    """The point nearest two rays (least squares), what triangulating their pixels gives."""
    a = sum(np.eye(3) - np.outer(d, d) for d in directions)
    b = sum((np.eye(3) - np.outer(d, d)) @ o for o, d in zip(origins, directions, strict=True))
    point: np.ndarray = np.linalg.solve(a, b)
    return point


def test_a_lost_filter_starts_again() -> None:
    """A target that jumps 3 m is gated at first, and taken up again after REACQUIRE_S."""
    track = TargetFilter()
    for k in range(60):
        track.update(k / 30, np.array([1.0, 2.0, 6.0]))
    moved = np.array([4.0, 2.0, 6.0])
    k = 60
    while True:
        estimate = track.update(k / 30, moved)
        assert estimate.gated == 1
        if not estimate.coasting:
            break  # taken up again (the gated fix starts the filter)
        assert np.linalg.norm(estimate.position - moved) > 2.0
        k += 1
    assert (k - 60) / 30 == pytest.approx(REACQUIRE_S, abs=1 / 30 + 1e-9)
    assert np.allclose(estimate.position, moved) and not estimate.coasting


def test_bad_views_are_refused() -> None:
    track = TargetFilter()
    track.update(0.0, np.zeros(3))
    with pytest.raises(InputError, match="TargetView"):
        track.update(0.1, None, [(CAMERA1, np.zeros(2))])  # type: ignore[list-item]
    with pytest.raises(InputError, match="pixel"):
        track.update(0.1, None, [TargetView(CAMERA1, np.array([np.nan, 1.0]))])
    with pytest.raises(InputError, match="motion"):
        TargetFilter("snap")


@pytest.mark.parametrize("motion", ["velocity", "acceleration", "jerk"])
def test_the_filter_is_the_kalman_filter_of_its_matrices(motion: str) -> None:
    """Fixes at uneven intervals, with gaps: what the 6 × 6 (9 × 9, 12 × 12) Kalman filter's
    matrices give, written out. (The jerk model's gaps are its coasting model's, another
    filter: it gets a fix every time.)"""
    rng = np.random.default_rng(7)
    q, sigma, velocity_std, acceleration_std = 0.05, 0.03, 1.5, 0.5
    track = TargetFilter(
        motion, q, sigma, velocity_std, 0.5, acceleration_std, coast_process_noise=q
    )
    order = {"velocity": 2, "acceleration": 3, "jerk": 4}[motion]
    t, x, p = 0.0, np.zeros(3 * order), np.eye(3 * order)
    started = False
    for _ in range(300):
        t += rng.choice([1 / 30, 1 / 15, 0.2])
        truth = np.array([np.sin(0.3 * t), np.cos(0.2 * t), 0.2 * t])
        gap = rng.random() < 0.3 and motion != "jerk"
        z = None if gap else truth + rng.normal(0.0, sigma, 3)
        estimate = track.update(t, z)
        assert estimate.gated == 0
        if not started:
            if z is None:
                continue
            started, last = True, t
            x = np.concatenate([z, np.zeros(3 * order - 3)])
            stds = [sigma] * 3 + [velocity_std] * 3 + [acceleration_std] * 3 * (order > 2)
            stds += [5.0] * 3 * (order == 4)  # the jerk's default std, m/s³
            p = np.diag(np.square(stds))
            continue
        dt, last = t - last, t
        if order == 2:
            f1 = np.array([[1, dt], [0, 1]])
            q1 = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        elif order == 3:
            f1 = np.array([[1, dt, dt**2 / 2], [0, 1, dt], [0, 0, 1]])
            q1 = np.array(
                [
                    [dt**5 / 20, dt**4 / 8, dt**3 / 6],
                    [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                    [dt**3 / 6, dt**2 / 2, dt],
                ]
            )
        else:
            f1 = np.array(
                [[1, dt, dt**2 / 2, dt**3 / 6], [0, 1, dt, dt**2 / 2], [0, 0, 1, dt], [0, 0, 0, 1]]
            )
            q1 = np.array(
                [
                    [dt**7 / 252, dt**6 / 72, dt**5 / 30, dt**4 / 24],
                    [dt**6 / 72, dt**5 / 20, dt**4 / 8, dt**3 / 6],
                    [dt**5 / 30, dt**4 / 8, dt**3 / 3, dt**2 / 2],
                    [dt**4 / 24, dt**3 / 6, dt**2 / 2, dt],
                ]
            )
        f, noise = np.kron(f1, np.eye(3)), q * np.kron(q1, np.eye(3))
        x, p = f @ x, f @ p @ f.T + noise
        if z is not None:
            h = np.zeros((3, 3 * order))
            h[:, :3] = np.eye(3)
            r = sigma**2 * np.eye(3)
            gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
            x = x + gain @ (z - h @ x)
            a = np.eye(3 * order) - gain @ h
            p = a @ p @ a.T + gain @ r @ gain.T
        np.testing.assert_allclose(estimate.position, x[:3], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(estimate.velocity, x[3:6], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(track.covariance, p, rtol=1e-8, atol=1e-13)


def test_fixes_are_followed_by_the_agile_model_and_gaps_by_the_coasting_one() -> None:
    """With its two models the filter is, frame by frame, one of two plain Kalman filters fed
    the same fixes: the agile one (its ``process_noise``) in a frame with a fix, the smooth one
    (its ``coast_process_noise``) in a frame without, from which the agile one carries on."""
    rng = np.random.default_rng(11)
    track = TargetFilter("acceleration", process_noise=0.5, coast_process_noise=0.005)
    agile = TargetFilter("acceleration", process_noise=0.5, coast_process_noise=0.5)
    smooth = TargetFilter("acceleration", process_noise=0.005, coast_process_noise=0.005)
    gaps = 0
    for k in range(600):
        t = k / 30
        z = _orbit(t) + rng.normal(0, 0.004, 3) if (k // 20) % 3 else None
        estimate, expected_smooth = track.update(t, z), smooth.update(t, z)
        if z is None:
            if not track.initialised:
                continue
            gaps += 1
            expected = expected_smooth
            agile._x, agile._p = smooth._x.copy(), smooth._p.copy()  # carries on from there
            agile._t = t
        else:
            expected = agile.update(t, z)
        np.testing.assert_allclose(estimate.position, expected.position, atol=1e-12)
        np.testing.assert_allclose(estimate.velocity, expected.velocity, atol=1e-12)
    assert gaps > 100


def test_the_agile_model_follows_a_fast_turn_that_the_smooth_one_lags() -> None:
    """The joint-limits scenario's sphere: 1.48 m/s round a circle of 3.4 m, fixes with 3 mm of
    noise. The smooth model alone (the filter before issue 14's suite) leads the sphere by
    1.2 cm along its path (its constant acceleration cannot follow the turning acceleration);
    the filter's estimate is within 1 cm."""
    rng = np.random.default_rng(2)
    w = np.radians(25.0) / 1.0  # rad/s

    def circle(t: float) -> np.ndarray:
        return np.array([3.4 * np.cos(w * t), 3.4 * np.sin(w * t), 5.635])

    errors: dict[float, list[float]] = {0.5: [], 0.005: []}
    for q, found in errors.items():
        track = TargetFilter("acceleration", process_noise=q)
        for k in range(450):
            estimate = track.update(k / 30, circle(k / 30) + rng.normal(0, 0.003, 3))
            if k >= 150:
                found.append(float(np.linalg.norm(estimate.position - circle(k / 30))))
    assert np.sqrt(np.mean(np.square(errors[0.5]))) < 0.01
    assert np.sqrt(np.mean(np.square(errors[0.005]))) > 0.01


def test_the_jerk_model_follows_a_fast_circle_that_the_acceleration_model_leads() -> None:
    """A 1 m circle at 1.5 m/s (the fast-circle scenario's: a turning jerk of 3.4 m/s³), fixes
    with the world's 2 mm of noise. What a controller with Kp = 10/s is left with, (p̂ − p) +
    (v̂ − v)/Kp: the constant-acceleration model at its default runs ahead along the path by
    about a centimetre; the jerk model at its default by a third of that, its error RMS under
    0.7 of the other's. On a slow orbit (within-reach's) the two are within 10 %. In a frame
    without a fix the jerk model's estimate is its coasting model's (constant acceleration)."""
    rng = np.random.default_rng(12)

    def circle(t: float) -> tuple[np.ndarray, np.ndarray]:
        c, s = np.cos(1.5 * t), np.sin(1.5 * t)
        return np.array([3.4, s, 6.8 + c]), 1.5 * np.array([0.0, c, -s])

    def slow(t: float) -> tuple[np.ndarray, np.ndarray]:
        return _orbit(t), (_orbit(t + 1e-4) - _orbit(t - 1e-4)) / 2e-4

    found: dict[tuple[str, str], tuple[float, float]] = {}
    for path_name, path in (("circle", circle), ("slow", slow)):
        for motion in SPHERE_MOTIONS:
            track, left, along = TargetFilter(motion), [], []
            for k in range(600):
                position, velocity = path(k / 30)
                estimate = track.update(k / 30, position + rng.normal(0, 0.002, 3))
                if k >= 150:
                    miss = estimate.position - position + (estimate.velocity - velocity) / 10
                    left.append(float(np.linalg.norm(miss)))
                    along.append(float(miss @ velocity / np.linalg.norm(velocity)))
            rms = float(np.sqrt(np.mean(np.square(left))))
            found[path_name, motion] = (rms, float(np.mean(along)))
    assert found["circle", "acceleration"][1] > 0.007
    assert found["circle", "jerk"][1] < found["circle", "acceleration"][1] / 3
    assert found["circle", "jerk"][0] < 0.7 * found["circle", "acceleration"][0]
    assert found["slow", "jerk"][0] < 1.1 * found["slow", "acceleration"][0]
    track, coast = TargetFilter("jerk"), TargetFilter("acceleration", process_noise=0.005)
    for k in range(120):
        z = None if 60 <= k < 70 else circle(k / 30)[0] + rng.normal(0, 0.002, 3)
        estimate, coasting = track.update(k / 30, z), coast.update(k / 30, z)
        if z is None:
            np.testing.assert_allclose(estimate.position, coasting.position, atol=1e-12)


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_a_sudden_reversal_is_followed_and_a_faster_one_picked_up_at_its_new_velocity(
    motion: str,
) -> None:
    """A target at 1.5 m/s that turns back at once (its velocity changes by 3 m/s): every fix
    is taken (the second after the turn as a manoeuvre), the estimate is at most 7 cm off and
    within 1 cm 0.1 s later. At 3 m/s (a change of 6 m/s, 2 σ of MANOEUVRE_SPEED_STD) the first
    fix after the turn is gated and the second taken as a manoeuvre: 0.2 m off at worst (0.61
    when σ was 1 m/s and the filter had to start again). At 10 m/s (a change of 20 m/s) the
    fixes fail the gate for REACQUIRE_S and the filter starts again moving at the velocity of
    the last two, within 1 cm at once (starting at rest, as it did, left it 0.3-0.6 m off for a
    second). A single fix 0.2 m off is still gated, the track kept."""
    rng = np.random.default_rng(4)
    for speed, worst, gated_fixes in ((1.5, 0.07, 0), (3.0, 0.21, 1), (10.0, 2.1, 4)):
        velocity = np.array([speed, 0.0, 0.0])

        def path(t: float, velocity: np.ndarray = velocity) -> np.ndarray:
            return np.array([0.0, 0.0, 6.0]) + velocity * (t if t < 5.0 else 10.0 - t)

        track = TargetFilter(motion)
        gated = 0
        for k in range(240):
            t = k / 30
            estimate = track.update(t, path(t) + rng.normal(0, 0.003, 3))
            gated += estimate.gated
            error = np.linalg.norm(estimate.position - path(t))
            assert error < (worst if t < 5.0 + 1 / 30 + REACQUIRE_S + 1e-9 else 0.01), (speed, t)
        assert gated == gated_fixes  # at 10 m/s: 3 frames, and the fix it restarts at
    estimate = track.update(8.0, path(8.0) + np.array([0.0, 0.2, 0.0]))
    assert estimate.gated == 1
    estimate = track.update(8.0 + 1 / 30, path(8.0 + 1 / 30))
    assert estimate.gated == 0 and np.linalg.norm(estimate.position - path(8.0 + 1 / 30)) < 0.01


def _outline_radius(camera: CameraModel, point: np.ndarray, radius: float) -> float:
    """The mean of the perspective silhouette's semi-axes, px: what a free circle fit reads."""
    silhouette = sphere_silhouette(camera, point, radius)
    assert silhouette is not None
    return 0.5 * (silhouette.radial_semi_axis + silhouette.tangential_semi_axis)


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_the_outline_radius_holds_the_depth_of_one_view(motion: str) -> None:
    """With the sphere's outline radius (biased by −0.05 px, 0.04 px of scatter, as fitted in
    the world's renders) the filter learns the bias while two views fix it, and then one view
    holds the depth to under 0.1 m over 3 s (0.07 m) where the prediction alone errs by decimetres
    (the orbit's worst phases)."""
    rng = np.random.default_rng(6)
    bias, scatter = -0.05, 0.04
    worst = {False: 0.0, True: 0.0}
    for with_radius in worst:
        for t0 in np.arange(0.0, 30.0, 5.0):
            track = TargetFilter(motion, target_radius=0.4)
            for k in range(round(t0 * 30) - 300, round(t0 * 30)):
                t = k / 30
                truth = _orbit(t)
                views = [
                    TargetView(c, c.project(truth), _outline_radius(c, truth, 0.4) + bias)
                    for c in (CAMERA1, CAMERA2)
                ]
                track.update(t, truth + rng.normal(0, 0.004, 3), views)
            assert track.radius_bias["camera1"] == pytest.approx(bias, abs=0.01)
            for k in range(round(t0 * 30), round(t0 * 30) + 90):
                t = k / 30
                truth = _orbit(t)
                radius = _outline_radius(CAMERA1, truth, 0.4) + bias + rng.normal(0, scatter)
                pixel = CAMERA1.project(truth) + rng.normal(0, 0.15, 2)
                view = TargetView(CAMERA1, pixel, radius if with_radius else np.nan)
                estimate = track.update(t, None, [view])
                worst[with_radius] = max(
                    worst[with_radius], float(np.linalg.norm(estimate.position - truth))
                )
    assert worst[True] < 0.1
    assert worst[False] > 2 * worst[True]


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_a_target_that_stops_dead_in_one_view_is_found_again(motion: str) -> None:
    """The soak's sphere: a hop at 4.7 m/s seen by both cameras, then by camera1 alone (the box
    spoils camera2's view) as it stops dead, then by nobody for 1.5 s, then by camera1 again
    (with its outline's radius) and later by both. Before, the lone view failed the gate once
    the sphere stopped, the filter coasted on at 4.7 m/s and never took a view again: 14 m off
    by 4 s. Now the lone view is taken as a manoeuvre and, once the track has run too far
    for that, the filter starts again on its ray."""
    rng = np.random.default_rng(8)
    start, velocity, stop = np.array([0.0, 3.0, 7.5]), np.array([1.6, -4.4, 0.4]), 1.0

    def path(t: float) -> np.ndarray:
        return start + velocity * min(t, stop)

    for gap in (False, True):
        track = TargetFilter(motion, target_radius=0.4)
        errors = []
        for k in range(150):
            t = k / 30
            truth = path(t)
            both = t < stop - 0.5 or t > 4.0
            seen = [CAMERA1, CAMERA2] if both else [] if gap and 1.2 < t < 2.7 else [CAMERA1]
            views = [
                TargetView(
                    c,
                    c.project(truth) + rng.normal(0, 0.2, 2),
                    _outline_radius(c, truth, 0.4) - 0.05,
                )
                for c in seen
            ]
            fix = truth + rng.normal(0, 0.004, 3) if both else None
            errors.append(float(np.linalg.norm(track.update(t, fix, views).position - truth)))
        errors_at = np.array(errors)
        if not gap:
            assert errors_at[round(1.5 * 30) :].max() < 0.05  # one view, stopped (7 mm)
        assert errors_at[round(3.2 * 30) : round(4.0 * 30)].max() < 0.05  # found again (7 mm)
        assert errors_at[round(4.2 * 30) :].max() < 0.02  # and by two


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_a_less_precise_second_view_fixes_the_depth_that_one_view_leaves_free(motion: str) -> None:
    """The soak's hold at 394 s: the sphere stops dead beside the box; camera1 sees it with its
    outline cut (no radius), camera2 only through the box's touch (the pixel of the sphere's
    arc, within 0.4 px, given 1 px). The stop leaves the track a velocity of 0.5 m/s along
    camera1's ray: alone, camera1 lets it run on along that ray; with camera2's pixel (not
    triangulated, its own σ) the depth is held."""
    rng = np.random.default_rng(9)
    still = np.array([0.5, 2.0, 7.3])
    worst = {}
    for second in (False, True):
        track = TargetFilter(motion, target_radius=0.4)
        for k in range(60):  # two views, at rest
            track.update(k / 30, still + rng.normal(0, 0.004, 3))
        # a wrong velocity along camera1's ray (x), as a stop seen badly leaves it
        for model in (track, track._coast):
            assert model is not None
            model._x[3] += 0.5
        errors = []
        for k in range(60, 150):
            t = k / 30
            views = [TargetView(CAMERA1, CAMERA1.project(still) + rng.normal(0, 0.2, 2))]
            if second:
                pixel = CAMERA2.project(still) + rng.normal(0, 0.3, 2)
                views.append(TargetView(CAMERA2, pixel, pixel_std=1.0))
            estimate = track.update(t, None, views)
            assert estimate.views == (2 if second else 1)
            errors.append(float(np.linalg.norm(estimate.position - still)))
        worst[second] = (max(errors), max(errors[60:]))
    assert worst[False][1] > 1.0  # alone, the depth runs on (0.5 m/s for 3 s: 1.3 m)
    # with the second view: 10 cm at worst as the velocity is corrected, 4 cm in the last second
    assert worst[True][0] < 0.15 and worst[True][1] < 0.05


@pytest.mark.parametrize("std", [0.0, -1.0, np.inf, "1"])
def test_a_view_s_pixel_std_must_be_a_positive_number_or_nan(std: object) -> None:
    track = TargetFilter()
    track.update(0.0, np.zeros(3))
    view = TargetView(CAMERA1, CAMERA1.project(np.zeros(3)), pixel_std=std)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="pixel_std"):
        track.update(0.1, None, [view])


@pytest.mark.parametrize("motion", SPHERE_MOTIONS)
def test_two_views_without_a_fix_that_disagree_do_not_let_the_depth_run_off(motion: str) -> None:
    """The soak's hold at 395 s (seed 2): the sphere stops dead at the end of a 2.9 m/s hop
    beside the box; camera2 sees it through the box's touch (its pixel alone, 1 px), camera1
    clear, so there is no fix. The stop leaves the track moving along camera2's ray: camera2's
    pixel keeps passing the gate, camera1's fails it every frame. Taking the passing view as a
    track confirmed let the estimate run 5 m down camera2's ray; a disagreement now runs the
    clock, and camera1's view is then taken as a manoeuvre."""
    rng = np.random.default_rng(4)
    still = np.array([0.1, -2.3, 7.3])
    track = TargetFilter(motion, target_radius=0.4)
    for k in range(60):  # two views, at rest
        track.update(k / 30, still + rng.normal(0, 0.004, 3))
    for model in (track, track._coast):
        assert model is not None
        model._x[3:6] += 3.0 * _ray(CAMERA2, still)
    errors = []
    for k in range(60, 150):
        views = [
            TargetView(CAMERA1, CAMERA1.project(still) + rng.normal(0, 0.2, 2)),
            TargetView(CAMERA2, CAMERA2.project(still) + rng.normal(0, 0.3, 2), pixel_std=1.0),
        ]
        estimate = track.update(k / 30, None, views)
        errors.append(float(np.linalg.norm(estimate.position - still)))
    # the track comes back within a few frames and stays (5 m off by the end before)
    assert max(errors[15:]) < 0.05
    assert estimate.views == 2


@pytest.mark.parametrize("model", ["velocity", "acceleration", "jerk"])
def test_the_predicted_motion_is_the_derivative_of_the_predicted_position(model: str) -> None:
    rng = np.random.default_rng(5)
    track = TargetFilter(model)
    nan_motion = track.predict_motion(0.0)
    assert all(np.isnan(part).all() for part in nan_motion)
    for k in range(60):
        t = k / 30
        track.update(t, np.array([np.sin(t), 2 * t, t * t]) + rng.normal(0, 0.002, 3))
    h = 1e-4
    for ahead in (0.0, 0.01, 0.03):
        t = 59 / 30 + ahead
        position, velocity, acceleration = track.predict_motion(t)
        assert np.allclose(position, track.predict(t), atol=1e-12)
        slope = (track.predict(t + h) - track.predict(t - h)) / (2 * h)
        assert np.allclose(velocity, slope, atol=1e-6)
        if model == "velocity":
            assert not acceleration.any()
        else:
            curvature = (track.predict(t + h) - 2 * track.predict(t) + track.predict(t - h)) / h**2
            assert np.allclose(acceleration, curvature, atol=1e-3)
            assert abs(acceleration[2] - 2.0) < 0.5  # z = t² accelerates at 2 m/s²
