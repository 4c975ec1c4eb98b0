"""Pinocchio's kinematics of the arm against the report's hand-written K(q) and J(q).

Draws random joint configurations across the whole joint range and compares, at each one,
``ArmModel``'s end-effector position and Jacobian (Pinocchio on ``urdf/ivr_arm.urdf``) with
``ivr_pin.analytic.fk`` and ``ivr_pin.analytic.jacobian`` (the 2020 report's formulas), and the
Jacobian with central finite differences of the position. Exits non-zero if any differs.

Run from the repository root:  .venv/bin/python examples/kinematics.py [--samples N]
"""

import argparse

import numpy as np
import numpy.typing as npt

from ivr_pin import ArmModel, analytic

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--samples", type=int, default=1000, help="random configurations")
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()

arm = ArmModel()  # the bundled urdf/ivr_arm.urdf
rng = np.random.default_rng(args.seed)
qs = rng.uniform(arm.lower, arm.upper, size=(args.samples, arm.nq))  # rad


def tip(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The end effector's position at ``q``, m, base frame (joint 1)."""
    return arm.frame_position(q, "end_effector")


h = 1e-6  # rad, the finite-difference step
fk_error = jacobian_error = difference_error = 0.0
for q in qs:
    J = arm.frame_jacobian(q, "end_effector")  # (3, 4) m/rad, LOCAL_WORLD_ALIGNED
    fk_error = max(fk_error, float(np.abs(tip(q) - analytic.fk(q)).max()))
    jacobian_error = max(jacobian_error, float(np.abs(J - analytic.jacobian(q)).max()))
    central = np.stack([(tip(q + h * e) - tip(q - h * e)) / (2 * h) for e in np.eye(4)], axis=1)
    difference_error = max(difference_error, float(np.abs(J - central).max()))

# K(q) also takes a whole batch (N, 4) at once
batch_error = float(np.abs(analytic.fk(qs) - [arm.frame_position(q, "red") for q in qs]).max())

print(f"{args.samples} random configurations of {arm.joint_names}")
print(f"max |FK_pinocchio - K(q)|              = {fk_error:.1e} m")
print(f"max |J_pinocchio - J(q)|               = {jacobian_error:.1e} m/rad")
print(f"max |J_pinocchio - central difference| = {difference_error:.1e} m/rad (h = {h:g} rad)")
print(f"max |K(batch) - FK_pinocchio(red)|     = {batch_error:.1e} m")
assert fk_error < 1e-9 and batch_error < 1e-9, "forward kinematics disagree"
assert jacobian_error < 1e-9, "Jacobians disagree"
assert difference_error < 1e-6, "the Jacobian is not the derivative of the position"
print("OK")
