"""The closed loop with the target or a joint sphere hidden in one view (issue 14, point 1).

Six seconds of sim/scenarios/occlusion-camera1.toml from t = 24 s, the arm starting where it
tracks the sphere there (its true pose in a full run), so that no settling is needed: the box
passes over green in camera1's view while red sits inside the orange sphere, hidden in both
views, and green's one remaining view and the command carry the joints. Two seconds of
sim/scenarios/joint-limits.toml from t = 5 s, where the green sphere and its link pass in front
of the orange sphere in camera1's view.
"""

import numpy as np

from ivr_pin.control import TargetTracker
from ivr_pin.resources import data_dir
from ivr_pin.runs.loop import closed_loop
from ivr_pin.scenario import load_scenario
from ivr_pin.sim import World
from ivr_pin.vision.perception import Perception

START_T = 24.0
START_Q = np.array([0.918, 1.145, -0.269, -1.343])  # the true pose at 24 s of a full run
SECONDS = 6.0
JOINT_RMS_GOAL = 0.02  # rad
JOINT_WORST_GOAL = 0.1  # rad
TRACKING_RMS_GOAL = 0.02  # m


def test_the_joints_stay_right_while_the_box_hides_green_in_one_view() -> None:
    scenario = load_scenario(data_dir("sim") / "scenarios" / "occlusion-camera1.toml")
    errors, tracking, occluded_frames = [], [], 0
    with World(scenario=scenario) as world:
        world.reset(START_Q, t=START_T)
        perception = Perception(world.camera_models(), world.arm)
        perception.reset(START_Q)
        tracker = TargetTracker(world.arm)
        tracker.reset(START_Q)
        for frame in closed_loop(world, perception, tracker, round(SECONDS * 30)):
            estimate, truth = frame.estimate, frame.truth
            if frame.truth.t < START_T + 0.5:
                continue  # the targets' filters start from their first fixes
            errors.append(np.abs(estimate.q - truth.q))
            tracking.append(np.linalg.norm(truth.joint_spheres["red"] - truth.sphere))
            if ("camera1", "green") in estimate.occluded:
                occluded_frames += 1
                # left out of the fit, and said so
                assert ("camera1", "green") in estimate.hidden
    error = np.array(errors)
    assert occluded_frames >= 15  # the premise: the box hides green from camera1 for 0.5 s+
    assert np.sqrt(np.mean(error**2, axis=0)).max() <= JOINT_RMS_GOAL
    assert error.max() <= JOINT_WORST_GOAL
    assert np.sqrt(np.mean(np.square(tracking))) <= TRACKING_RMS_GOAL


def test_the_target_passing_behind_the_arm_in_one_view_is_held_by_the_other() -> None:
    # a 20 px sliver of the sphere showing beside green was taken for the sphere: the
    # estimate jumped 0.19 m, then 0.66 m as the arm followed it
    start_t, start_q = 5.0, np.array([1.2087, 0.0608, 0.5714, -1.5643])  # a full run's, at 5 s
    scenario = load_scenario(data_dir("sim") / "scenarios" / "joint-limits.toml")
    errors, occluded_frames = [], 0
    with World(scenario=scenario) as world:
        world.reset(start_q, t=start_t)
        perception = Perception(world.camera_models(), world.arm, drive=world.drive)
        perception.reset(start_q)
        tracker = TargetTracker(world.arm)
        tracker.reset(start_q)
        for frame in closed_loop(world, perception, tracker, 60):
            estimate, truth = frame.estimate, frame.truth
            occluded_frames += ("camera1", "sphere") in estimate.occluded
            if truth.t >= start_t + 0.5:
                errors.append(np.linalg.norm(estimate.sphere.position - truth.sphere))
    assert occluded_frames >= 10  # the premise: the arm hides most of it from camera1
    assert max(errors) < 0.08
