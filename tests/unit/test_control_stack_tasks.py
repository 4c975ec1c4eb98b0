"""The stack's task levels and the tracker that builds the stack: BoxClearanceTask's gradients
against finite differences of the signed distances, its task and damper rows, the box's
velocity; JointMarginTask's rows; TargetTracker with each variant on random states."""

import numpy as np
import pytest

from ivr_pin import ArmModel
from ivr_pin.control import (
    BoxClearanceParameters,
    BoxClearanceTask,
    JointLimits,
    JointMarginTask,
    TargetTracker,
    step_bounds,
)
from ivr_pin.control.clearance import activation
from ivr_pin.control.variants import null_space_controller
from ivr_pin.joint_vectors import FloatArray

DT = 1.0 / 30.0
SPHERE_GRADIENT = 1e-6
"""m/rad: a sphere's gradient against central differences, h = 1e-5 (measured 1.3e-9)."""
CYLINDER_GRADIENT = 5e-4
"""m/rad: a cylinder's (measured 1.4e-4, the same at h = 1e-4, 1e-5 and 1e-6: not the
differences' error). GJK meets its 1e-9 tolerance on the distance, but where the closest
features are nearly parallel (a cap or side against a box face) the distance hardly depends on
where along them the witness point lies, so GJK's witness can be ~1e-4 m off along the face;
the gradient's rotational part −nᵀ[p − o]×J_ω takes that error as a lever arm."""


@pytest.fixture(scope="module")
def task(arm: ArmModel) -> BoxClearanceTask:
    return BoxClearanceTask(arm)


def distances(task: BoxClearanceTask, q: FloatArray, box: FloatArray) -> FloatArray:
    return np.array([c.distance for c in task.clearance.evaluate_all(q, box, task.half_sizes)])


def test_the_gradients_are_the_central_differences_of_the_signed_distances(
    arm: ArmModel, task: BoxClearanceTask
) -> None:
    rng = np.random.default_rng(1414)
    kinds = [
        "sphere" if name.split("_")[0] in ("blue", "green", "red", "yellow") else "other"
        for name in task.clearance.geometry_names
    ]
    h = 1e-5
    worst = {"sphere": 0.0, "other": 0.0}
    for _ in range(60):
        q = rng.uniform(arm.lower, arm.upper)
        # near the arm, so that most geometries are within reach
        frame = ("blue", "green", "red")[int(rng.integers(0, 3))]
        box = arm.frame_position(q, frame) + rng.normal(size=3) * 1.5
        rows = task.rows(q, box)
        every = distances(task, q, box)
        # measured within the task's and the damper's reach, inf (and no gradient) beyond
        reach = max(task.parameters.activation_distance, task.parameters.influence_distance)
        near = every <= reach
        np.testing.assert_allclose(rows.distances[near], every[near], atol=1e-12)
        assert np.isinf(rows.distances[~near]).all()
        assert not rows.gradients[~near].any()
        numeric = np.empty_like(rows.gradients)
        for j in range(arm.nq):
            step = np.zeros(arm.nq)
            step[j] = h
            numeric[:, j] = (distances(task, q + step, box) - distances(task, q - step, box)) / (
                2 * h
            )
        for i, kind in enumerate(kinds):
            if near[i]:
                worst[kind] = max(worst[kind], float(np.abs(numeric[i] - rows.gradients[i]).max()))
    assert worst["sphere"] <= SPHERE_GRADIENT, worst
    assert worst["other"] <= CYLINDER_GRADIENT, worst
    assert worst["other"] > 0.0


def test_the_rows_switch_at_their_distances_and_the_box_velocity_enters_as_documented(
    arm: ArmModel,
) -> None:
    rng = np.random.default_rng(1415)
    p = BoxClearanceParameters()
    task = BoxClearanceTask(arm, p)
    counts = {"free": 0, "damped": 0, "task off": 0, "task on": 0}
    for _ in range(150):
        q = rng.uniform(arm.lower, arm.upper)
        frame = ("blue", "green", "red")[int(rng.integers(0, 3))]
        box = arm.frame_position(q, frame) + rng.normal(size=3) * 1.2
        velocity = rng.normal(size=3)
        still, moving = task.rows(q, box), task.rows(q, box, velocity)
        found = task.clearance.evaluate_all(q, box, task.half_sizes)
        for i, measured in enumerate(found):
            d, gradient = still.distances[i], still.gradients[i]
            if measured.joint == 0:  # the base: nothing moves it, a free row
                assert not gradient.any() and still.damper.bound[i] == np.inf
                continue
            approach = float(measured.normal @ velocity)
            if d >= p.influence_distance:
                counts["free"] += 1
                assert still.damper.bound[i] == np.inf and moving.damper.bound[i] == np.inf
                assert not still.damper.matrix[i].any()
            else:
                counts["damped"] += 1
                np.testing.assert_array_equal(still.damper.matrix[i], -gradient)
                assert still.damper.bound[i] == pytest.approx(
                    (d - p.safety_distance) / p.time_constant, abs=1e-12
                )
                # the box moving along n (away) lets the arm approach that much faster
                assert moving.damper.bound[i] - still.damper.bound[i] == pytest.approx(
                    approach, abs=1e-12
                )
            weight = activation(d, p.activation_distance)
            if d >= p.activation_distance:
                counts["task off"] += 1
                assert not still.level.matrix[i].any() and still.level.target[i] == 0.0
                assert not moving.level.matrix[i].any() and moving.level.target[i] == 0.0
            else:
                counts["task on"] += weight > 0
                np.testing.assert_allclose(still.level.matrix[i], weight * gradient, atol=1e-15)
                wanted = weight * p.gain * (p.activation_distance - d)
                assert still.level.target[i] == pytest.approx(wanted, abs=1e-12)
                assert moving.level.target[i] - still.level.target[i] == pytest.approx(
                    -weight * approach, abs=1e-12
                )
    assert min(counts.values()) > 20, counts


def test_the_normal_is_the_distances_rate_as_the_box_moves(
    arm: ArmModel, task: BoxClearanceTask
) -> None:
    # the damper's feed-forward n·v is ḋ for the box moving at v: checked by differences
    rng = np.random.default_rng(1416)
    h = 1e-6
    for _ in range(40):
        q = rng.uniform(arm.lower, arm.upper)
        box = rng.uniform([-5.0, -5.0, 0.0], [5.0, 5.0, 9.0])
        v = rng.normal(size=3)
        found = task.clearance.evaluate_all(q, box, task.half_sizes)
        rate = (distances(task, q, box + h * v) - distances(task, q, box - h * v)) / (2 * h)
        normals = np.array([c.normal for c in found])
        np.testing.assert_allclose(normals @ v, rate, atol=1e-4 * float(np.linalg.norm(v)))


def test_the_margin_rows_are_zero_inside_push_away_from_the_nearer_stop_and_are_continuous(
    arm: ArmModel,
) -> None:
    limits = JointLimits.from_arm(arm)
    margins = JointMarginTask(limits)
    lower, upper, m = np.array(limits.lower), np.array(limits.upper), margins.margins
    rng = np.random.default_rng(1417)
    for _ in range(300):
        q = rng.uniform(lower, upper)
        level = margins.level(q)
        assert level.damping == margins.damping
        nearer = np.minimum(q - lower, upper - q)
        for j in range(arm.nq):
            assert not np.delete(level.matrix[j], j).any()
            if nearer[j] >= m[j]:
                assert level.matrix[j, j] == 0.0 and level.target[j] == 0.0
            else:
                assert level.matrix[j, j] > 0.0
                away = 1.0 if q[j] - lower[j] <= upper[j] - q[j] else -1.0
                assert np.sign(level.target[j]) == away
                assert level.target[j] == pytest.approx(
                    level.matrix[j, j] * away * margins.gain * (m[j] - nearer[j]), abs=1e-12
                )
    # at the margin's edge the row fades continuously, with the activation's (d_a − d)²
    for j in range(arm.nq):
        for delta in (1e-2, 1e-3, 1e-4):
            q = (lower + upper) / 2
            q[j] = lower[j] + m[j] - delta
            level = margins.level(q)
            assert level.matrix[j, j] == pytest.approx(3 * (delta / m[j]) ** 2, rel=0.05)
            assert abs(level.target[j]) <= 4 * margins.gain * delta**3 / m[j] ** 2
        q[j] = lower[j] + m[j]
        assert margins.level(q).matrix[j, j] == 0.0
    # a continuous joint has no end stops: never a row
    continuous = JointLimits((-np.pi, -1.0), (np.pi, 1.0), (1.0, 1.0), (True, False))
    level = JointMarginTask(continuous, [0.3, 0.3]).level([-np.pi + 1e-3, -1.0 + 1e-3])
    assert level.matrix[0, 0] == 0.0 and level.matrix[1, 1] > 0.9


VARIANTS = ("projector", "qp-weighted", "qp-strict")


def mid_range(arm: ArmModel, rng: np.random.Generator, margin: float = 0.3) -> FloatArray:
    span = arm.upper - arm.lower
    return rng.uniform(arm.lower + margin * span, arm.upper - margin * span)


@pytest.mark.parametrize("variant", VARIANTS)
def test_with_the_box_far_and_the_joints_mid_range_the_end_effector_moves_as_dls_makes_it(
    arm: ArmModel, variant: str
) -> None:
    rng = np.random.default_rng(1418)
    limits = JointLimits.from_arm(arm)
    compared = 0
    for _ in range(60):
        q = mid_range(arm, rng)
        target = arm.frame_position(q, "red") + rng.normal(size=3) * 0.05
        speed = rng.normal(size=3) * 0.1
        box = np.array([40.0, 0.0, 5.0])  # tens of metres beyond the activation distance
        reference = TargetTracker(arm).step(q, target, speed, DT)
        tracker = TargetTracker(arm, null_space=null_space_controller(variant, limits))
        command = tracker.step(q, target, speed, DT, obstacle=box)
        assert np.isfinite(command.q).all() and np.isfinite(command.dq).all()
        assert step_bounds(limits, q, DT).violation(command.dq) <= 1e-9
        assert tracker.last_clearance > 2.0
        jacobian = arm.frame_jacobian(q, "red")
        np.testing.assert_allclose(jacobian @ command.dq, jacobian @ reference.dq, atol=1e-7)
        assert tracker.solver_failures == 0
        compared += 1
    assert compared == 60


@pytest.mark.parametrize("variant", VARIANTS)
def test_on_random_states_commands_are_finite_within_limits_and_the_qps_hold_the_damper(
    arm: ArmModel, variant: str
) -> None:
    rng = np.random.default_rng(1419)
    limits = JointLimits.from_arm(arm)
    p = BoxClearanceParameters()
    tracker = TargetTracker(arm, null_space=null_space_controller(variant, limits))
    assert tracker.clearance is not None
    held = 0
    for _ in range(80):
        q = rng.uniform(arm.lower, arm.upper)
        target = rng.uniform([-5.0, -5.0, 0.0], [5.0, 5.0, 9.0])
        red = arm.frame_position(q, "red")
        box = red + rng.normal(size=3) * 1.5  # near the arm: the damper is in play
        tracker.reset()
        command = tracker.step(q, target, rng.normal(size=3), DT, obstacle=box)
        assert np.isfinite(command.q).all() and np.isfinite(command.dq).all()
        assert step_bounds(limits, q, DT).violation(command.dq) <= 1e-9
        assert ((command.q >= arm.lower - 1e-12) & (command.q <= arm.upper + 1e-12)).all()
        if variant == "projector":
            continue  # the projector takes the clearance as a task only
        rows = tracker.clearance.rows(q, box)
        predicted = rows.distances + DT * (rows.gradients @ command.dq)
        outside = rows.distances > p.safety_distance
        assert (predicted[outside] >= p.safety_distance).all(), (predicted, rows.distances)
        # within the influence distance, the damper ḋ ≥ −(d − d_s)/τ: one step keeps d above
        # d_s + (d − d_s)(1 − Δt/τ)
        damped = outside & (rows.distances < p.influence_distance)
        floor = p.safety_distance + (rows.distances - p.safety_distance) * (
            1 - DT / p.time_constant
        )
        assert (predicted[damped] >= floor[damped] - 1e-9).all(), (predicted, rows.distances)
        held += bool(damped.any())
    assert variant == "projector" or held > 20
