"""Another robot: the Franka Panda (7 joints) moves its hand on a circle and its elbow aside.

Any fixed-base Pinocchio model works through ``ArmModel.from_pinocchio``: here
example-robot-data's Panda with its two finger joints locked (``pinocchio.buildReducedModel``).
The hand (frame ``panda_hand_tcp``) follows a 2 cm circle by resolved rates with position
feedback, the first level of a two-level task stack; the second pushes the elbow
(``panda_link4``) away from a point 0.2 m beside it: one row, the gradient of its distance from
the point (``Clearance``), wanting it to grow. ``StackProjector`` solves the stack, the second
level in what the first leaves. Prints how far the hand strayed from the circle and how far the
elbow moved. Exits non-zero if a check fails.

Run from the repository root:  .venv/bin/python examples/panda.py
(needs the test extra: ``pip install -e .[test]`` brings example-robot-data)
"""

import example_robot_data
import numpy as np
import pinocchio as pin

from ivr_pin import ArmModel
from ivr_pin.control import (
    Clearance,
    ClearanceParameters,
    Damping,
    JointLimits,
    StackProjector,
    TaskLevel,
)

full = example_robot_data.load("panda").model
fingers = [full.getJointId(name) for name in ("panda_finger_joint1", "panda_finger_joint2")]
panda = ArmModel.from_pinocchio(pin.buildReducedModel(full, fingers, pin.neutral(full)))
limits = JointLimits.from_arm(panda)
# the Panda's links are tenths of a metre long, and so are its Jacobian's singular values
projector = StackProjector(limits, Damping(threshold=0.05, max_damping=0.05))
hand, elbow = "panda_hand_tcp", "panda_link4"
clearance = Clearance(panda, ClearanceParameters(gain=1.0, activation_distance=0.6), frame=elbow)

q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])  # rad, the "ready" pose
start_hand, start_elbow = panda.frame_position(q, hand), panda.frame_position(q, elbow)
obstacle = start_elbow + np.array([0.0, 0.2, 0.0])  # m, beside the elbow
dt, worst, radius, omega = 0.01, 0.0, 0.02, np.pi  # s, m, m, rad/s (one turn in 2 s)
for k in range(200):
    phase = omega * k * dt
    target = start_hand + radius * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0])
    speed = radius * omega * np.array([-np.sin(phase), np.cos(phase), 0.0])
    p = panda.frame_position(q, hand)
    worst = max(worst, float(np.linalg.norm(target - p)))
    term = clearance.evaluate(q, obstacle)  # the elbow's distance, gradient and activation
    hand_level = TaskLevel(panda.frame_jacobian(q, hand), speed + 5.0 * (target - p))
    # the elbow should move away at 0.5 m/s × activation, a row that fades out smoothly
    elbow_level = TaskLevel(
        term.activation * term.gradient[None, :], np.array([0.5 * term.activation]), damping=0.01
    )
    q = projector.step([hand_level, elbow_level], q, dt).q

moved = float(np.linalg.norm(panda.frame_position(q, elbow) - start_elbow))
print(f"{panda.nq} joints: {', '.join(panda.joint_names)}")
print(
    f"hand on a {radius * 100:.0f} cm circle for {200 * dt:.0f} s: worst error {worst * 1e3:.2f} mm"
)
print(
    f"elbow moved {moved * 100:.1f} cm; now {clearance.distance(q, obstacle):.3f} m from the point"
)
print(f"projector fallbacks: {projector.fallbacks}")
assert worst < 2e-3, f"the hand strayed {worst:.2e} m from its circle"
assert moved > 0.03, f"the elbow moved only {moved:.3f} m"
assert clearance.distance(q, obstacle) > 0.2 + 0.03 and projector.fallbacks == 0
print("OK")
