"""One null-space control step, by the projector and by the strict QP, on the same inputs.

The primary task is an end-effector velocity v (m/s); the secondary is the clearance task
(``ivr_pin.control.Clearance``): a joint velocity q̇₀ that climbs the gradient of the green
joint's distance from the box. ``NullSpaceProjector`` computes q̇ = J#·v + α(I − J⁺J)·q̇₀,
``StrictQP`` solves the primary first and then the secondary without giving any of it up; both
keep the joint limits (``JointLimits.from_arm``). The script prints J·q̇ − v (the primary is
met) and how far one step moves the green joint from the box, against damped least squares
alone (``ResolvedRate``, no secondary). Exits non-zero if a check fails.

Run from the repository root:  .venv/bin/python examples/null_space_step.py
"""

import numpy as np

from ivr_pin import ArmModel
from ivr_pin.control import (
    Clearance,
    JointLimits,
    NullSpaceProjector,
    NullSpaceStep,
    QPStep,
    ResolvedRate,
    StrictQP,
)

arm = ArmModel()
limits = JointLimits.from_arm(arm)  # position and velocity limits from the URDF
dt = 1 / 30  # s, one camera frame
q = np.array([0.2, 0.4, -0.3, 0.9])  # rad, joint1..joint4
v = np.array([0.0, 0.5, 0.0])  # m/s, the end effector's wanted velocity (base frame)
box = np.array([1.0, -1.0, 6.5])  # m, the box's centre, 2 m from the green joint

J = arm.frame_jacobian(q, "end_effector")  # (3, 4) m/rad
clearance = Clearance(arm)  # frame "green", gain 3, active within 6 m
term = clearance.evaluate(q, box)
print(f"green joint to box: {term.distance:.3f} m, activation {term.activation:.2f}")
print(f"secondary q̇₀ = {np.round(term.velocity, 3)} rad/s")

alone = ResolvedRate(limits).step(J, v, q, dt)
away = {"primary alone": clearance.distance(alone.q, box) - term.distance}
projector = NullSpaceProjector(limits).step(J, v, term.velocity, q, dt)
strict = StrictQP(limits).step(J, v, term.velocity, q, dt)
steps: dict[str, NullSpaceStep | QPStep] = {"projector": projector, "strict QP": strict}
for name, step in steps.items():
    residual = float(np.abs(J @ step.dq - v).max())
    away[name] = clearance.distance(step.q, box) - term.distance
    print(f"{name:>10}: q̇ = {np.round(step.dq, 4)} rad/s, max |J q̇ - v| = {residual:.1e} m/s")
    assert residual < 1e-8, f"{name}: the primary task is not met"
    assert (step.q >= arm.lower).all() and (step.q <= arm.upper).all()

gap = float(np.abs(projector.dq - strict.dq).max())
free = projector.secondary_scale == 1.0 and not projector.fallback  # no bound held it back
print(f"projector against strict QP: max |Δq̇| = {gap:.1e} rad/s (secondary unscaled: {free})")
for name, metres in away.items():
    print(f"in one step of {dt * 1e3:.0f} ms the green joint moves {metres * 1e3:+.1f} mm ({name})")
assert free and gap < 1e-6, "with no bound active the strict QP's step is the projector's"
assert min(away["projector"], away["strict QP"]) > away["primary alone"] + 0.05
print("OK")
