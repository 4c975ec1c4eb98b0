"""Random task stacks for the stack controllers' property tests (a test helper).

A case is an ``n``-joint arm's limits, a configuration within them and a stack of 1–4
:class:`~ivr_pin.control.task_level.TaskLevel` of 1–3 random rows each (entries N(0, 1) times a
scale of 0.3–3, targets up to 10 per row, dampings drawn from 0, 0.01, 0.1 and 1), optionally
with random :class:`~ivr_pin.control.task_level.LinearInequalities` :math:`C\\dot q \\le d`,
:math:`d \\ge 0` (so that :math:`\\dot q = 0` meets them; some rows with :math:`d = 0`, active at
0). The step's interval is ``step_bounds`` at ``q`` for ``DT``: with velocity limits of 1–5
rad/s and targets this size, bounds are often active.
"""

from dataclasses import dataclass

import numpy as np

from ivr_pin.control import JointLimits, LinearInequalities, TaskLevel
from ivr_pin.joint_vectors import FloatArray

DT = 1.0 / 30.0
DAMPINGS = (0.0, 0.01, 0.1, 1.0)


@dataclass(frozen=True, eq=False)
class StackCase:
    limits: JointLimits
    q: FloatArray
    levels: list[TaskLevel]
    inequalities: LinearInequalities | None


def random_limits(n: int, rng: np.random.Generator) -> JointLimits:
    """Position limits of ±(1..3) rad and velocity limits of 1–5 rad/s, no continuous joint."""
    return JointLimits(
        lower=tuple(-rng.uniform(1.0, 3.0, n)),
        upper=tuple(rng.uniform(1.0, 3.0, n)),
        velocity=tuple(rng.uniform(1.0, 5.0, n)),
        continuous=(False,) * n,
    )


def unlimited(n: int) -> JointLimits:
    """Limits no step of these tests reaches."""
    return JointLimits((-1e9,) * n, (1e9,) * n, (1e9,) * n, (False,) * n)


def random_level(
    n: int, rng: np.random.Generator, rows: int | None = None, damping: float | None = None
) -> TaskLevel:
    m = int(rng.integers(1, 4)) if rows is None else rows
    matrix = rng.normal(size=(m, n)) * rng.choice([0.3, 1.0, 3.0])
    target = rng.normal(size=m) * rng.choice([0.1, 1.0, 10.0])
    mu = float(rng.choice(DAMPINGS)) if damping is None else damping
    return TaskLevel(matrix, target, mu)


def random_inequalities(n: int, rng: np.random.Generator, rows: int) -> LinearInequalities:
    """``rows`` rows ``C x <= d`` with ``d >= 0``: zero meets them all; a third of them at 0."""
    matrix = rng.normal(size=(rows, n))
    bound = rng.uniform(0.0, 1.0, rows) * rng.choice([0.1, 1.0, 3.0])
    bound[rng.uniform(size=rows) < 1 / 3] = 0.0
    return LinearInequalities(matrix, bound)


def random_case(
    rng: np.random.Generator,
    n: int | None = None,
    levels: int | None = None,
    inequalities: int = 0,
) -> StackCase:
    """A random case (``n`` of 4 or 7, 1–4 levels unless given; ``inequalities`` rows)."""
    joints = int(rng.choice([4, 7])) if n is None else n
    count = int(rng.integers(1, 5)) if levels is None else levels
    limits = random_limits(joints, rng)
    q = rng.uniform(limits.lower, limits.upper)
    # a joint in four at a position limit, where a side of its interval is 0
    at = rng.uniform(size=joints) < 0.25
    q[at] = np.where(rng.uniform(size=joints) < 0.5, limits.lower, limits.upper)[at]
    stack = [random_level(joints, rng) for _ in range(count)]
    ineq = random_inequalities(joints, rng, inequalities) if inequalities else None
    return StackCase(limits, q, stack, ineq)
