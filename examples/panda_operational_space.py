"""The Panda's hand held by operational-space torques while a lower level moves its elbow.

example-robot-data's Panda (fingers locked, 7 joints) under ``OperationalSpaceController``, its
torques integrated by Pinocchio's forward dynamics (ABA, semi-implicit Euler at 2 ms, gravity
on; no MuJoCo). The hand (``panda_hand_tcp``) holds its position at the "ready" pose; a lower
level, one row of the elbow's (``panda_link4``) Jacobian, asks the elbow to move sideways at
5 cm/s, which the hand's dynamically consistent null space allows. Prints the hand's worst
error, how far the elbow moved, and the torques against the URDF's effort limits. Exits
non-zero if a check fails.

Run from the repository root:  .venv/bin/python examples/panda_operational_space.py
(needs the test extra: ``pip install -e .[test]`` brings example-robot-data)
"""

import example_robot_data
import numpy as np
import pinocchio as pin

from ivr_pin import ArmModel
from ivr_pin.control import TaskLevel
from ivr_pin.control.operational_space import OperationalSpaceController

full = example_robot_data.load("panda").model
fingers = [full.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
panda = ArmModel.from_pinocchio(pin.buildReducedModel(full, fingers, pin.neutral(full)))
hand, elbow = "panda_hand_tcp", "panda_link4"
controller = OperationalSpaceController(panda, hand)  # effort limits: the URDF's

q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # rad, the "ready" pose
v = np.zeros(panda.nq)
target, start_elbow = panda.frame_position(q, hand), panda.frame_position(q, elbow)
model, data = panda.model, panda.model.createData()
dt, worst, saturated, effort = 0.002, 0.0, 0, 0.0  # s, m, steps, fraction of the limit
for _ in range(1000):  # 2 s
    # the elbow's y velocity (out of the ready pose's plane) should be 5 cm/s
    sideways = TaskLevel(panda.frame_jacobian(q, elbow)[1:2], np.array([0.05]), name="elbow")
    command = controller.step(q, v, target, lower_levels=[sideways])
    saturated += command.saturated
    effort = max(effort, float((np.abs(command.tau) / controller.effort_limit).max()))
    v = v + dt * pin.aba(model, data, q, v, command.tau)
    q = q + dt * v
    worst = max(worst, float(np.linalg.norm(panda.frame_position(q, hand) - target)))

moved = float(np.linalg.norm(panda.frame_position(q, elbow) - start_elbow))
print(f"{panda.nq} joints, gravity on, ABA at {dt * 1e3:.0f} ms for 2 s")
print(f"hand held: worst error {worst * 1e3:.4f} mm")
print(f"elbow moved {moved * 100:.1f} cm (joint 1 turned {q[0]:+.3f} rad)")
print(f"peak torque {effort * 100:.0f} % of the effort limits; saturated steps: {saturated}")
assert worst < 2e-3, f"the hand strayed {worst:.2e} m"
assert moved > 0.05, f"the elbow moved only {moved:.3f} m"
assert saturated == 0 and bool(((q > panda.lower) & (q < panda.upper)).all())
print("OK")
