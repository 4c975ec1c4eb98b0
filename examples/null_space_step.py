"""One step of the shipped task stack by the three formulations, on the same inputs.

The stack the tracker builds: (1) the end effector at a velocity v (m/s); (2) the whole arm's
clearance from the box (``BoxClearanceTask``: a row per collision geometry, and for the QPs a hard
velocity damper); (3) the joints' margins from their end stops (``JointMarginTask``). It is solved
by recursive projectors (``StackProjector``), one weighted QP (``WeightedStackQP``) and one QP
per level (``StrictStackQP``, daqp), all within ``JointLimits.from_arm``. The script prints
J·q̇ − v (the first level is met), how much the lower levels disturbed each level above, and how
far one step moves the arm from the box against damped least squares alone (``ResolvedRate``).
Exits non-zero if a check fails.

Run from the repository root:  .venv/bin/python examples/null_space_step.py
"""

import numpy as np

from ivr_pin import ArmModel
from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.control import (
    BoxClearanceTask,
    JointLimits,
    JointMarginTask,
    ResolvedRate,
    StackProjector,
    StrictStackQP,
    TaskLevel,
    WeightedStackQP,
)
from ivr_pin.control.variants import NullSpaceResult

arm = ArmModel()
limits = JointLimits.from_arm(arm)  # position and velocity limits from the URDF
dt = 1 / 30  # s, one camera frame
q = np.array([0.2, 0.4, -0.3, 0.9])  # rad, joint1..joint4
v = np.array([0.0, 0.5, 0.0])  # m/s, the end effector's wanted velocity (base frame)
box = np.array([0.4, -1.2, 5.8])  # m, the box's centre, beside the elbow (the green joint)

clearance = BoxClearanceTask(arm)
rows = clearance.rows(q, box)
J = arm.frame_jacobian(q, "end_effector")  # (3, 4) m/rad
stack = [TaskLevel(J, v, name="end effector"), rows.level, JointMarginTask(limits).level(q)]
print(f"arm to box: {rows.distance:.3f} m ({clearance.clearance.geometry_names[rows.closest]})")

measure = ArmBoxClearance(arm)
alone = ResolvedRate(limits).step(J, v, q, dt)
away = {"end effector alone": measure.evaluate(alone.q, box).distance - rows.distance}
weighted = WeightedStackQP(limits, measure_disturbance=True)
steps: dict[str, NullSpaceResult] = {
    "projector": StackProjector(limits).step(stack, q, dt),
    "weighted QP": weighted.step(stack, q, dt, rows.damper),
    "strict QP": StrictStackQP(limits).step(stack, q, dt, rows.damper),
}
for name, step in steps.items():
    residual = float(np.abs(J @ step.dq - v).max())
    away[name] = measure.evaluate(step.q, box).distance - rows.distance
    print(
        f"{name:>11}: q̇ = {np.round(step.dq, 4)} rad/s, max |J q̇ - v| = {residual:.1e} m/s, "
        f"disturbance per level {np.array2string(step.disturbance, precision=1)}"
    )
    assert (step.q >= arm.lower).all() and (step.q <= arm.upper).all()
    assert rows.damper.violation(step.dq) < 1e-9 or name == "projector"
for name in ("projector", "strict QP"):
    assert np.abs(J @ steps[name].dq - v).max() < 1e-8, f"{name}: the first level is not met"
gap = float(np.abs(steps["projector"].dq - steps["strict QP"].dq).max())
print(f"projector against strict QP: max |Δq̇| = {gap:.1e} rad/s")
for name, metres in away.items():
    print(f"in one {dt * 1e3:.0f} ms step the arm moves {metres * 1e3:+.1f} mm away ({name})")
assert min(away["projector"], away["strict QP"]) > away["end effector alone"] + 0.01
print("OK")
