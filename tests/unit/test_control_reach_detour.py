"""The stall detour: a pose that reaches the target, found within the limits, and the joint-space
way there, where task-space control stops on an end stop."""

import dataclasses
import math

import numpy as np
import pytest

from ivr_pin import ArmModel
from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.control import JointLimits, PinocchioEndEffector, TargetTracker
from ivr_pin.control.reach_detour import DetourParameters, ReachDetour
from ivr_pin.control.variants import VARIANTS, null_space_controller
from ivr_pin.errors import InputError
from ivr_pin.runs.loop import stack_limits

ACCELERATION = (5.49, 5.63, 5.69, 52.9)
"""rad/s², the World drive's."""
# seed 0's soak at 546 s (strict QP): joint 1 on its +π stop, joint 2 on the gimbal stop margin,
# the end effector 0.40 m short of the sphere and still
STALLED = np.array([3.141593, 1.551114, -0.871179, -1.253815])
SPHERE = np.array([3.291605, 2.72687, 5.031162])
BOX = np.array([1.724316, 5.134553, 5.387374])
NEVER = DetourParameters(stall_error=math.inf)
DT = 1 / 30


def replay(
    arm: ArmModel, variant: str, parameters: DetourParameters | None, steps: int = 150
) -> tuple[float, list[bool], list[np.ndarray]]:
    """The tracker from the stalled pose, its commands fed back as the joints (kinematic):
    ``(error at the end m, detour flags, commands)``."""
    limits = stack_limits(JointLimits.from_arm(arm), ACCELERATION)
    null_space = None if variant == "none" else null_space_controller(variant, limits)
    tracker = TargetTracker(arm, null_space=null_space, limits=limits, detour=parameters)
    tracker.reset(STALLED)
    q = STALLED
    flags, commands = [], []
    for _ in range(steps):
        command = tracker.step(q, SPHERE, np.zeros(3), DT, obstacle=BOX)
        q = command.q
        flags.append(command.detour)
        commands.append(q)
    return float(np.linalg.norm(arm.frame_position(q, "red") - SPHERE)), flags, commands


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_stall_on_joint_1_s_stop_is_left_by_a_detour_and_the_sphere_reached(
    arm: ArmModel, variant: str
) -> None:
    stuck, flags, _ = replay(arm, variant, NEVER)
    assert stuck > 0.3 and not any(flags)  # without a detour the arm stays 0.40 m short
    reached, flags, commands = replay(arm, variant, None)
    assert reached < 0.01
    assert any(flags) and not flags[-1]  # a detour ran, and ended
    limits = stack_limits(JointLimits.from_arm(arm), ACCELERATION)
    within = np.all(
        (np.array(commands) >= np.array(limits.lower) - 1e-12)
        & (np.array(commands) <= np.array(limits.upper) + 1e-12)
    )
    assert within


# seed 0's soak at 213.5 s (strict QP, a later build): joint 1 on its −π stop and the arm on
# the box damper's safety distance, the end effector 8 cm short and still
ON_THE_DAMPER = np.array([-3.141593, 0.640281, -0.165136, -0.58995])
SPHERE_PAST_THE_BOX = np.array([0.963941, 2.190879, 8.162326])
BOX_BESIDE = np.array([0.420734, 2.729243, 5.95954])


@pytest.mark.parametrize("variant", ["qp-weighted", "qp-strict"])
def test_a_stall_on_the_box_damper_is_left_for_a_pose_clear_of_the_box(
    arm: ArmModel, variant: str
) -> None:
    limits = stack_limits(JointLimits.from_arm(arm), ACCELERATION)
    clearance = ArmBoxClearance(arm)
    results = {}
    for parameters in (NEVER, None):
        tracker = TargetTracker(
            arm,
            null_space=null_space_controller(variant, limits),
            limits=limits,
            detour=parameters,
        )
        tracker.reset(ON_THE_DAMPER)
        q, nearest = ON_THE_DAMPER, math.inf
        for _ in range(150):
            q = tracker.step(q, SPHERE_PAST_THE_BOX, np.zeros(3), DT, obstacle=BOX_BESIDE).q
            nearest = min(nearest, clearance.evaluate(q, BOX_BESIDE).distance)
        error = float(np.linalg.norm(arm.frame_position(q, "red") - SPHERE_PAST_THE_BOX))
        results[parameters is None] = (error, nearest, tracker.detour.detours)
    assert results[False][0] > 0.05 and results[False][2] == 0  # held on the damper
    error, nearest, detours = results[True]
    assert error < 0.01 and detours >= 1
    # the damper held on the way (its safety distance 0.15 m, kinematic steps)
    assert nearest > 0.1


def test_the_pose_search_reaches_random_reachable_targets_within_the_margined_limits(
    arm: ArmModel,
) -> None:
    limits = JointLimits.from_arm(arm)
    detour = ReachDetour(PinocchioEndEffector(arm), limits)
    rng = np.random.default_rng(7)
    for _ in range(25):
        # a target some pose inside the margined limits reaches, searched from another pose
        pose = rng.uniform(detour.lower, detour.upper)
        target = arm.frame_position(pose, "red")
        start = rng.uniform(limits.lower, limits.upper)
        goal = detour.search(start, target.tolist())
        assert goal is not None
        assert np.linalg.norm(arm.frame_position(goal, "red") - target) <= 1e-3
        assert np.all(goal >= detour.lower - 1e-12) and np.all(goal <= detour.upper + 1e-12)
        # the nearest found: no farther from the start than the pose the target came from,
        # give or take the seeds' coverage of the redundancy
        assert np.linalg.norm(goal - start) <= np.linalg.norm(pose - start) + 1.0


def test_a_target_out_of_reach_starts_no_detour(arm: ArmModel) -> None:
    limits = JointLimits.from_arm(arm)
    detour = ReachDetour(PinocchioEndEffector(arm), limits)
    far = [0.0, 12.0, 2.5]  # 12 m from the shoulder; the arm reaches 6.5
    assert detour.search(np.zeros(4), far) is None
    tracker = TargetTracker(arm, limits=limits)
    q = np.zeros(4)
    tracker.reset(q)
    for _ in range(90):
        command = tracker.step(q, far, np.zeros(3), DT)
        assert not command.detour
        q = command.q
    assert tracker.detour.detours == 0
    assert tracker.detour.searches == 1  # it looked once, and not again for the same target


def test_a_moving_target_tracked_starts_no_detour(arm: ArmModel) -> None:
    tracker = TargetTracker(arm)
    q = np.array([0.3, 0.4, -0.3, 0.6])
    tracker.reset(q)
    for k in range(300):
        t = k * DT
        target = np.array([3.0 * math.cos(0.5 * t), 3.0 * math.sin(0.5 * t), 6.0])
        speed = np.array([-1.5 * math.sin(0.5 * t), 1.5 * math.cos(0.5 * t), 0.0])
        command = tracker.step(q, target, speed, DT)
        assert not command.detour
        q = command.q
    assert tracker.detour.searches == 0


def test_the_detour_runs_a_straight_line_within_each_joint_s_speed_and_acceleration(
    arm: ArmModel,
) -> None:
    parameters = DetourParameters()
    limits = stack_limits(JointLimits.from_arm(arm), ACCELERATION)
    detour = ReachDetour(PinocchioEndEffector(arm), limits)
    kinematics = PinocchioEndEffector(arm)
    q = STALLED.copy()
    velocities, seen_goal = [np.zeros(4)], None
    for _ in range(150):
        position, _ = kinematics(q)
        velocity = detour.velocity(q, position, SPHERE.tolist(), True, DT)
        if velocity is None:
            if seen_goal is not None:
                break
            continue
        goal = detour.goal
        assert goal is not None
        seen_goal = goal if seen_goal is None else seen_goal
        way = goal - q
        # along the line to the goal
        assert np.allclose(velocity * np.linalg.norm(way), way * np.linalg.norm(velocity))
        velocities.append(velocity)
        q = q + velocity * DT
    assert seen_goal is not None and len(velocities) > 10
    speeds = np.abs(np.array(velocities))
    top = parameters.speed_fraction * np.array(limits.velocity)
    assert np.all(speeds <= top + 1e-12)
    ramp = parameters.acceleration_fraction * np.array(ACCELERATION) * DT
    assert np.all(np.abs(np.diff(np.array(velocities), axis=0)) <= ramp + 1e-12)
    # some joint's acceleration is what bounds the ramp: it is used, not left idle
    assert np.any(np.abs(np.diff(np.array(velocities), axis=0)) >= 0.99 * ramp)
    assert np.max(np.abs(q - seen_goal)) <= parameters.done_joint + 1e-9


@pytest.mark.parametrize(
    "change",
    [
        {"window": 0.0},
        {"stall_error": -1.0},
        {"stall_motion": math.nan},
        {"acceleration": True},
        {"speed_fraction": 1.5},
        {"acceleration_fraction": 0.0},
        {"margin": -0.1},
        {"seeds": 2.5},
        {"timeout": "5"},
    ],
)
def test_bad_parameters_are_refused(change: dict[str, object]) -> None:
    with pytest.raises(InputError):
        dataclasses.replace(DetourParameters(), **change)  # type: ignore[arg-type]


def test_a_margin_that_leaves_no_room_is_refused(arm: ArmModel) -> None:
    with pytest.raises(InputError, match="no room"):
        ReachDetour(
            PinocchioEndEffector(arm), JointLimits.from_arm(arm), DetourParameters(margin=2.0)
        )
