"""The closed loop on a scenario file: cameras, vision, control, MuJoCo, scored against truth.

The arm starts upright (q = 0, a singular pose) and tracks the orange sphere of the scenario
(a TOML file; the format is in the docstring of ``ivr_pin/scenario.py``) from the two camera
images alone; the simulator's truth is read only to score the run. Prints the tracking error
after the approach and exits non-zero if the end effector did not reach the sphere. Write your
own scenario by copying ``sim/scenarios/within-reach.toml``; keep the sphere within the arm's
reach (4.61–6.5 m from joint 2) or the error cannot go to zero.

Run from the repository root (MUJOCO_GL=egl where there is no display):
    .venv/bin/python examples/closed_loop.py [SCENARIO.toml] [--duration S] [--variant V]
"""

import argparse

from ivr_pin.runs.track import run_tracking, tracking_metrics
from ivr_pin.scenario import load_scenario

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("scenario", nargs="?", default="sim/scenarios/within-reach.toml")
parser.add_argument("--duration", type=float, default=6.0, help="simulated seconds")
parser.add_argument("--settle", type=float, default=2.0, help="seconds left out of the score")
parser.add_argument(
    "--variant", default="none", help="null space: none, projector, qp-weighted or qp-strict"
)
parser.add_argument("--tolerance", type=float, default=0.05, help="m, the largest error allowed")
args = parser.parse_args()
if args.duration <= args.settle:
    parser.error(f"--duration ({args.duration} s) must be longer than --settle ({args.settle} s)")

log = run_tracking(args.duration, scenario=load_scenario(args.scenario), variant=args.variant)
metrics = tracking_metrics(log, settle_s=args.settle)

print(f"{args.scenario}: {metrics['frames']} frames at 30 Hz, null space {metrics['variant']}")
print(f"after the first {args.settle:g} s (the approach from upright):")
print(
    f"  tracking error RMS {metrics['tracking_rms_m']:.4f} m, max {metrics['tracking_max_m']:.4f} m"
)
print(
    f"  of which out of reach: RMS {metrics['reach_floor_rms_m']:.4f} m; above that: max "
    f"{metrics['tracking_excess_max_m']:.4f} m"
)
print(f"  green joint to box: min {metrics['green_box_min_m']:.3f} m")
print(
    f"  joint limit violations {metrics['joint_limit_violations']}, refused estimates "
    f"{metrics['refused_steps']}, solver failures {metrics['solver_failures']}"
)
excess = metrics["tracking_excess_max_m"]
assert isinstance(excess, float)
assert excess < args.tolerance, f"the end effector strayed {excess:.3f} m from the reachable sphere"
assert metrics["refused_steps"] == 0 and metrics["joint_limit_violations"] == 0
print("OK")
