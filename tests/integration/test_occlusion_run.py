"""The closed loop with the box hiding the green joint sphere from camera1 (issue 14, point 1).

Six seconds of sim/scenarios/occlusion-camera1.toml from t = 24 s, the arm starting where it
tracks the sphere there (its true pose in a full run), so that no settling is needed: the box
passes over green in camera1's view while red sits inside the orange sphere, hidden in both
views, and green's one remaining view and the command carry the joints.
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
