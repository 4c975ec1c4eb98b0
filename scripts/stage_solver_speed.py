"""Median time of one stage solve per stage solver (n = 4, m = 4, 8, 12): `.venv/bin/python
scripts/stage_solver_speed.py [--stages 600]`.

Two workloads per shape: *random* stages (tests/unit/stage_cases.py, unrelated one to the next:
the warm start is of no help) and *ticks* (one stage whose linear cost drifts by 0.1 % a tick, as
consecutive control ticks do). Each solver is persistent across the stages of a workload (the
qpsolvers names rebuild the problem every call anyway). Prints a markdown table.
"""

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "unit"))

from stage_cases import StageCase, stage_cases

from ivr_pin.control.stage_solvers import QpsolversStage, StageSolver, stage_solver
from ivr_pin.joint_vectors import FloatArray

QPSOLVERS_NAMES = ("daqp", "osqp", "proxqp", "quadprog")


def _median_us(solve: Callable[..., object], stages: list[tuple[FloatArray, ...]]) -> float:
    times = []
    for arrays in stages:
        start = time.perf_counter()
        solve(*arrays)
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e6)


def _ticks(case: StageCase, count: int) -> list[tuple[FloatArray, ...]]:
    p, q, *rest = case.arrays()
    return [(p, q * (1.0 + 1e-3 * k), *rest) for k in range(count)]


def _solver(kind: str, name: str, m: int) -> StageSolver:
    if kind == "persistent":
        return stage_solver(name, 4, m)
    return QpsolversStage(name, 4, m, {})  # qpsolvers' daqp and osqp, not the persistent ones


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--stages", type=int, default=600)
    args = parser.parse_args()
    rows = []
    for m in (4, 8, 12):
        cases = stage_cases(args.stages, seed=m, m=m)
        random: list[tuple[FloatArray, ...]] = [case.arrays() for case in cases]
        ticks = _ticks(cases[0], args.stages)
        for kind, name in [("persistent", "daqp"), ("persistent", "osqp")] + [
            ("qpsolvers", name) for name in QPSOLVERS_NAMES
        ]:
            rows.append(
                (
                    m,
                    f"{name} ({kind})",
                    _median_us(_solver(kind, name, m).solve, random),
                    _median_us(_solver(kind, name, m).solve, ticks),
                )
            )
    print("| m | solver | random stages, µs | ticks, µs |")
    print("|---|---|---|---|")
    for m, label, random_us, ticks_us in rows:
        print(f"| {m} | {label} | {random_us:.0f} | {ticks_us:.0f} |")


if __name__ == "__main__":
    main()
