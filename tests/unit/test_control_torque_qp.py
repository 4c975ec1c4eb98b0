"""The torque QP: the levels it keeps, the bounds it holds, the solvers' agreement, a closed loop.

Every acceleration is checked through Pinocchio's forward dynamics (ABA) on the returned
torques, not through the controller's own algebra.
"""

from typing import Any

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

from ivr_pin.control.box_clearance_task import BoxClearanceTask
from ivr_pin.control.operational_space import OperationalSpaceController, OperationalSpaceGains
from ivr_pin.control.stage_solvers import STAGE_SOLVERS, StageAnswer
from ivr_pin.control.task_level import LinearInequalities, TaskLevel
from ivr_pin.control.torque_qp import TorqueQP
from ivr_pin.control.torque_tracker import TorqueTracker
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

ARM = ArmModel()
FRAME = ARM.frame_id("end_effector")
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
UNLIMITED = np.full(ARM.nq, 1e12)  # no torque bound is ever active
DT = 0.002


def _state(rng: np.random.Generator, model: ArmModel = ARM) -> tuple[FloatArray, FloatArray]:
    """A state well inside the limits and slow, where no acceleration bound is active."""
    middle = 0.5 * (model.lower + model.upper)
    half = 0.5 * (model.upper - model.lower)
    return rng.uniform(middle - 0.7 * half, middle + 0.7 * half), rng.uniform(-0.5, 0.5, model.nq)


def _accelerations(
    q: FloatArray, v: FloatArray, tau: FloatArray, model: ArmModel = ARM, frame: str = ""
) -> tuple[FloatArray, FloatArray]:
    """``(q̈, ẍ)`` under ``tau``: ABA, and the frame's classical acceleration."""
    data = model.model.createData()
    a = pin.aba(model.model, data, q, v, tau)
    pin.forwardKinematics(model.model, data, q, v, a)
    frame_id = model.frame_id(frame or "end_effector")
    return a, np.array(pin.getFrameClassicalAcceleration(model.model, data, frame_id, LWA).linear)


def _random_level(rng: np.random.Generator, rows: int, n: int = ARM.nq) -> TaskLevel:
    return TaskLevel(rng.normal(size=(rows, n)), rng.normal(size=rows), name="random")


def _in_reach(rng: np.random.Generator, q: FloatArray, spread: float = 0.05) -> FloatArray:
    return ARM.frame_position(q, "end_effector") + rng.normal(scale=spread, size=3)


def test_without_active_bounds_the_strict_first_level_is_exact() -> None:
    rng = np.random.default_rng(0)
    qp = TorqueQP(ARM, effort_limit=UNLIMITED)
    osc = OperationalSpaceController(ARM, effort_limit=UNLIMITED)
    checked = 0
    for _ in range(300):
        q, v = _state(rng)
        target = _in_reach(rng, q)
        feed = rng.normal(size=3), rng.normal(size=3)
        command = qp.step(q, v, target, *feed, [_random_level(rng, 1)])
        if command.damping > 0:
            continue
        checked += 1
        _, achieved = _accelerations(q, v, command.tau)
        scale = np.linalg.norm(command.task_acceleration) + 1.0
        assert np.linalg.norm(achieved - command.task_acceleration) <= 1e-9 * scale
        assert np.linalg.norm(command.secondary_acceleration) <= 1e-9 * scale
        # without lower levels and bounds, the QP is operational-space control exactly
        alone = qp.step(q, v, target, *feed)
        reference = osc.step(q, v, target, *feed)
        assert np.linalg.norm(alone.tau - reference.tau) <= 1e-9 * (
            np.linalg.norm(reference.tau) + 1.0
        )
    assert checked > 250
    assert qp.solver_failures == qp.relaxed_steps == 0


def _panda() -> ArmModel:
    full = example_robot_data.load("panda").model
    fingers = [full.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
    return ArmModel.from_pinocchio(pin.buildReducedModel(full, fingers, pin.neutral(full)))


def test_a_lower_level_never_changes_the_levels_above() -> None:
    rng = np.random.default_rng(1)
    # the bundled arm with its effort limits (often active for a far target): the end effector
    qp = TorqueQP(ARM)
    for index in range(200):
        q, v = _state(rng)
        target = _in_reach(rng, q, 0.05 if index % 2 else 3.0)
        above = qp.step(q, v, target)
        below = qp.step(q, v, target, lower_levels=[_random_level(rng, 1)])
        _, x_above = _accelerations(q, v, above.tau)
        _, x_below = _accelerations(q, v, below.tau)
        assert np.linalg.norm(x_below - x_above) <= 1e-9 * (np.linalg.norm(x_above) + 1.0)
    assert qp.solver_failures == 0
    # a 7-joint arm: two lower levels, each kept by the one below it, torques bounded
    panda = _panda()
    hand = "panda_hand_tcp"
    qp7 = TorqueQP(panda, hand)
    checked = 0
    for _ in range(60):
        q, v = _state(rng, panda)
        target = panda.frame_position(q, hand) + rng.normal(scale=0.1, size=3)
        two = [_random_level(rng, 2, 7)]
        three = [*two, _random_level(rng, 1, 7)]
        cut = qp7.step(q, v, target, lower_levels=two)
        full = qp7.step(q, v, target, lower_levels=three)
        a_cut, x_cut = _accelerations(q, v, cut.tau, panda, hand)
        a_full, x_full = _accelerations(q, v, full.tau, panda, hand)
        assert np.linalg.norm(x_full - x_cut) <= 1e-9 * (np.linalg.norm(x_cut) + 1.0)
        level = two[0].matrix
        assert np.linalg.norm(level @ (a_full - a_cut)) <= 1e-9 * (
            np.linalg.norm(level @ a_cut) + 1.0
        )
        assert (np.abs(full.tau) <= panda.effort_limit * (1 + 1e-9)).all()
        # the third level did act (where the torque bounds, the Panda's often active at these
        # states, left it any freedom)
        checked += bool(np.linalg.norm(a_full - a_cut) > 1e-6)
    assert checked > 15
    assert qp7.solver_failures == 0


def test_the_weighted_qp_tends_to_the_strict_one_as_the_weight_ratio_shrinks() -> None:
    rng = np.random.default_rng(2)
    strict = TorqueQP(ARM)
    ratios = (1e-2, 1e-3, 1e-4, 1e-5)
    weighted = [TorqueQP(ARM, strict=False, weights=(1.0, r, r * r)) for r in ratios]
    for index in range(60):
        q, v = _state(rng)
        target = _in_reach(rng, q, 0.05 if index % 2 else 3.0)
        levels = [_random_level(rng, 1)]
        reference = strict.step(q, v, target, lower_levels=levels).tau
        gaps = [
            np.linalg.norm(qp.step(q, v, target, lower_levels=levels).tau - reference)
            / (np.linalg.norm(reference) + 1.0)
            for qp in weighted
        ]
        # the gap shrinks with the ratio (of order the ratio, once the active set is the strict
        # one's): three decades down, at least twentyfold, and within 2e-3 at 1e-5
        assert gaps[-1] <= 2e-3
        assert gaps[-1] <= 0.05 * gaps[0] + 1e-7
    assert all(qp.solver_failures == 0 for qp in weighted)


def test_the_torques_stay_within_the_effort_limits_when_a_far_target_saturates_them() -> None:
    rng = np.random.default_rng(3)
    qp = TorqueQP(ARM, braking=1e6)  # no braking bound: the torques are the only active bound
    osc = OperationalSpaceController(ARM)
    saturated = 0
    for _ in range(200):
        q, v = _state(rng)
        target = ARM.frame_position(q, "end_effector") + rng.normal(size=3) * 5.0
        command = qp.step(q, v, target, lower_levels=[_random_level(rng, 1)])
        assert (np.abs(command.tau) <= ARM.effort_limit).all()
        saturated += command.saturated
        if not command.saturated or command.damping > 0:
            continue
        # among torques within the limits, the QP's gets the end effector nearest its wish:
        # nearer than operational-space control's, clipped
        _, reached = _accelerations(q, v, command.tau)
        clipped = osc.step(q, v, target)
        accel, reached_osc = _accelerations(q, v, clipped.tau)
        if np.abs(accel).max() >= (5.0 - 0.5) / DT:
            continue  # the clipped torque breaks a velocity bound the QP keeps
        wanted = command.task_acceleration
        assert np.linalg.norm(reached - wanted) <= np.linalg.norm(reached_osc - wanted) + 1e-6
    assert saturated > 150
    assert qp.solver_failures == 0


def test_the_velocity_damper_holds_as_an_acceleration_bound_when_active() -> None:
    rng = np.random.default_rng(4)
    qp = TorqueQP(ARM, effort_limit=UNLIMITED)
    time_constant = qp.time_constant
    active = 0
    for _ in range(200):
        q, v = _state(rng)
        target = _in_reach(rng, q, 0.3)
        free = qp.step(q, v, target)
        a_free, _ = _accelerations(q, v, free.tau)
        c = rng.normal(size=(2, ARM.nq))
        # the first row's bound below what the free answer does, the second's far above it
        wanted_rate = c @ a_free - np.array([rng.uniform(1.0, 50.0), -1e3])
        bound = c @ v + time_constant * wanted_rate
        damper = LinearInequalities(c, bound, "damper")
        command = qp.step(q, v, target, inequalities=damper)
        a, _ = _accelerations(q, v, command.tau)
        limit = (bound - c @ v) / time_constant
        assert (c @ a <= limit + 1e-6 * np.maximum(1.0, np.abs(limit))).all()
        active += bool(abs(c[0] @ a - limit[0]) <= 1e-6 * max(1.0, abs(limit[0])))
    # the first row binds (not always: the stages below the one it stops may move off it)
    assert active >= 190
    assert qp.solver_failures == qp.relaxed_steps == 0


def test_the_stage_solvers_agree() -> None:
    rng = np.random.default_rng(5)
    names = ["daqp", "osqp"] + [name for name in ("quadprog", "proxqp") if name in STAGE_SOLVERS]
    clearance = BoxClearanceTask(ARM)
    for strict in (True, False):
        qps = [TorqueQP(ARM, strict=strict, solver=name) for name in names[:3]]
        for index in range(12):
            q, v = _state(rng)
            target = _in_reach(rng, q, 0.05 if index % 2 else 3.0)
            # a box near the arm but clear of the damper's safety distance: every stage is
            # feasible as given (at the degenerate vertices of the relaxed tiers OSQP can stall)
            rows = clearance.rows(q, ARM.frame_position(q, "green") + np.array([0.0, 0.0, 1.2]))
            for _ in range(100):
                box = ARM.frame_position(q, "green") + rng.normal(scale=0.5, size=3)
                rows = clearance.rows(q, box)
                if 0.3 < rows.distance < 1.0:
                    break
            levels = [rows.level, _random_level(rng, 1)]
            taus = [qp.step(q, v, target, None, None, levels, rows.damper).tau for qp in qps]
            scale = np.linalg.norm(taus[0]) + 1.0
            for tau in taus[1:]:
                assert np.linalg.norm(tau - taus[0]) <= 1e-6 * scale
        assert all(qp.solver_failures == 0 for qp in qps)
        # none needed relaxing (OSQP's ADMM may stall on a first try, and take the next tier's
        # solve, here the same constraints, as a retry)
        assert all(qp.relaxed_steps == 0 for qp in qps if qp.solver != "osqp")


@pytest.mark.parametrize("strict", [True, False])
def test_a_closed_loop_holds_a_static_target_within_reach(strict: bool) -> None:
    rng = np.random.default_rng(6)
    qp = TorqueQP(ARM, strict=strict)
    model, data = ARM.model, ARM.model.createData()
    q = np.array([0.3, 0.4, -0.5, 0.6])
    target = ARM.frame_position(q + rng.uniform(-0.3, 0.3, 4), "end_effector")
    v = np.zeros(4)
    for _ in range(1500):  # 3 s at 2 ms, semi-implicit Euler
        tau = qp.step(q, v, target).tau
        assert (np.abs(tau) <= ARM.effort_limit).all()
        v = v + pin.aba(model, data, q, v, tau) * DT
        q = pin.integrate(model, q, v * DT)
    assert np.linalg.norm(ARM.frame_position(q, "end_effector") - target) < 1e-3
    assert np.linalg.norm(v) < 1e-2
    assert qp.solver_failures == 0


def test_constraints_that_contradict_are_relaxed_not_failed() -> None:
    qp = TorqueQP(ARM)
    # joint 2 at its upper stop and moving on at 3 rad/s: stopping within the step would take
    # 1500 rad/s², far beyond the torques
    q = np.array([0.2, ARM.upper[1], -0.3, 0.5])
    v = np.array([0.0, 3.0, 0.0, 0.0])
    command = qp.step(q, v, ARM.frame_position(q, "end_effector"))
    assert qp.relaxed_steps == 1 and qp.last_tier >= 1
    assert qp.solver_failures == 0
    assert (np.abs(command.tau) <= ARM.effort_limit).all()
    a, _ = _accelerations(q, v, command.tau)
    assert a[1] < 0  # it still brakes the joint


class _Failing:
    """A stage solver that never solves."""

    def solve(self, *args: Any) -> StageAnswer:
        return StageAnswer(None, False, "refused", 0)


def test_a_failed_solve_falls_back_and_is_counted() -> None:
    q, v = np.array([0.2, 0.4, -0.3, 0.5]), np.array([0.3, -0.2, 0.1, 0.4])
    far = ARM.frame_position(q, "end_effector") + np.array([5.0, 0.0, 5.0])  # torques bind
    qp = TorqueQP(ARM)
    n, m = ARM.nq, 2 * ARM.nq
    qp._solvers[(0, n, m)] = _Failing()  # type: ignore[assignment]
    safe = qp.step(q, v, far)
    assert qp.solver_failures == 1
    mass, bias = ARM.mass_matrix(q), ARM.nonlinear_effects(q, v)
    expected = np.clip(bias - qp.gains.joint_damping * mass @ v, -1000, 1000)
    assert np.allclose(safe.tau, expected, rtol=1e-12, atol=1e-9)
    assert np.allclose(safe.task, safe.tau) and not safe.secondary.any()
    # a lower stage that fails leaves the levels above it
    partial = TorqueQP(ARM)
    reference = partial.step(q, v, far)
    partial._solvers[(1, 1, m)] = _Failing()  # type: ignore[assignment]
    command = partial.step(q, v, far)
    assert partial.solver_failures == partial.partial_steps == 1
    assert np.allclose(command.task, reference.task, rtol=1e-12)
    assert np.allclose(command.tau, command.task, rtol=1e-12)


def test_the_tracker_drives_the_qp_with_the_box_damper() -> None:
    q, v = np.array([0.3, 0.5, -0.4, 0.8]), np.array([0.1, -0.2, 0.3, 0.1])
    for name in ("torque-qp-strict", "torque-qp-weighted"):
        tracker = TorqueTracker(ARM, name)
        assert isinstance(tracker.controller, TorqueQP)
        box = ARM.frame_position(q, "green") + np.array([0.0, 0.0, 1.2])
        target = ARM.frame_position(q, "end_effector")
        command = tracker.step(q, v, target, obstacle=box)
        assert tracker.last_clearance < 1.0
        damper = BoxClearanceTask(ARM).rows(q, box).damper
        a, _ = _accelerations(q, v, command.tau)
        limit = (damper.bound - damper.matrix @ v) / tracker.controller.time_constant
        assert (damper.matrix @ a <= limit + 1e-6 * np.maximum(1.0, np.abs(limit))).all()
        assert (np.abs(command.tau) <= tracker.effort_limit).all()
        assert tracker.solver_failures == 0


def test_bad_inputs_are_refused() -> None:
    q, v, target = np.zeros(4), np.zeros(4), np.array([0.5, 0.5, 8.0])
    for kwargs, match in (
        ({"solver": "cvxopt-nope"}, "solver"),
        ({"weights": ()}, "weights"),
        ({"weights": (1.0, -1.0)}, "weights"),
        ({"effort_limit": [1.0, 2.0]}, "effort_limit"),
        ({"effort_limit": [1.0, 0.0, 1.0, 1.0]}, "effort_limit"),
        ({"dt": 0.0}, "dt"),
        ({"braking": -1.0}, "braking"),
        ({"braking": [1.0, 2.0]}, "braking"),
        ({"time_constant": float("nan")}, "time_constant"),
        ({"regularisation": 0.0}, "regularisation"),
        ({"rank_tolerance": 1.0}, "rank_tolerance"),
        ({"gains": "stiff"}, "gains"),
    ):
        with pytest.raises(InputError, match=match):
            TorqueQP(ARM, **kwargs)
    qp = TorqueQP(ARM)
    for args, match in (
        ((np.zeros(3), v, target), "q"),
        ((q, [0.0, np.nan, 0.0, 0.0], target), "v"),
        ((q, v, [np.inf, 0.0, 0.0]), "target"),
        ((q, v, target, [0.0, np.nan, 0.0]), "target_velocity"),
        ((q, v, target, None, "fast"), "target_acceleration"),
        ((q, v, target, None, None, [_random_level(np.random.default_rng(0), 1, 3)]), "columns"),
        ((q, v, target, None, None, ["level"]), "TaskLevel"),
    ):
        with pytest.raises(InputError, match=match):
            qp.step(*args)
    with pytest.raises(InputError, match="columns"):
        qp.step(q, v, target, inequalities=LinearInequalities(np.zeros((1, 3)), np.zeros(1)))
    with pytest.raises(InputError, match="LinearInequalities"):
        qp.step(q, v, target, inequalities=np.zeros((1, 4)))  # type: ignore[arg-type]
    short = TorqueQP(ARM, strict=False, weights=(1.0, 1e-3))
    with pytest.raises(InputError, match="weights"):
        short.step(q, v, target, lower_levels=[_random_level(np.random.default_rng(0), 1)])
    assert qp.solver_failures == 0
    # after the refusals the controller still works
    assert np.isfinite(qp.step(q, v, target).tau).all()


def test_the_gains_are_the_operational_space_controllers() -> None:
    gains = OperationalSpaceGains(stiffness=100.0, damping_ratio=0.7)
    qp = TorqueQP(ARM, gains=gains, effort_limit=UNLIMITED)
    q, v = np.array([0.2, 0.4, -0.3, 0.5]), np.array([0.1, 0.0, -0.1, 0.2])
    here = ARM.frame_position(q, "end_effector")
    command = qp.step(q, v, here + np.array([0.01, 0.0, 0.0]))
    velocity = ARM.frame_jacobian(q, "end_effector")[:3] @ v
    expected = gains.derivative * (-velocity) + 100.0 * np.array([0.01, 0.0, 0.0])
    assert np.allclose(command.task_acceleration, expected, rtol=1e-12, atol=1e-12)
