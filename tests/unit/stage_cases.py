r"""Random stage QPs shaped like the task stack's, each with a known feasible point (a test helper).

One case is one stage of a tick for an ``n``-joint arm (rad/s throughout):

- **Box**: the step interval :math:`\max(-\bar v, (q_{lo} - q)/\Delta t) \le x \le
  \min(\bar v, (q_{hi} - q)/\Delta t)`, :math:`\Delta t = 1/30` s, velocity limits
  :math:`\bar v` of 1–3 rad/s, and about one joint in four at (or within 1e-3 rad of) a position
  limit, so that a side of its interval is 0 or tiny.
- **Cost**: a task :math:`\min \tfrac12\lVert J x - v\rVert^2 + \tfrac12 \epsilon\lVert x\rVert^2`
  (so :math:`P = J^\top J + \epsilon I`, :math:`q = -J^\top v`) with ``k`` of 1–3 rows (m/rad)
  whose singular values run from 0.3–3 down to :math:`\sigma_{min}` log-uniform in 1e-4..1e-2,
  :math:`\epsilon` log-uniform in 1e-9..1e-6, and :math:`v` (m/s) up to 1 m/s, or one case in
  five a posture task (:math:`J = I`, :math:`v` a joint velocity of up to 3 rad/s).
- **Rows** (``m`` in all, padded): 0–4 equalities from the levels above, orthonormal rows
  :math:`E` with :math:`d = E x_f` at a feasible point :math:`x_f`; 0–8 arm–box velocity dampers
  :math:`-a^\top x \le b` (:math:`\lVert a\rVert` of 0.5–3 m/rad) through or near :math:`x_f`,
  half of them active there; then padding: zero rows ``0 <= 0·x <= 0`` and inactive rows
  ``0·x <= 1e20``; the rows in a random order.

:math:`x_f` is drawn inside the box (some entries on its sides) and every constraint holds
there, so every case is feasible.
"""

from dataclasses import dataclass

import numpy as np

from ivr_pin.joint_vectors import FloatArray

DT = 1 / 30
"""s: the tick."""


@dataclass(frozen=True, eq=False)
class StageCase:
    """A stage's data (as :meth:`StageSolver.solve` takes it) and a feasible point."""

    p: FloatArray
    q: FloatArray
    lower: FloatArray
    upper: FloatArray
    a: FloatArray
    a_lower: FloatArray
    a_upper: FloatArray
    feasible: FloatArray
    equalities: int
    dampers: int
    sigma_min: float
    regularisation: float

    def arrays(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(p, q, lower, upper, a, a_lower, a_upper)``."""
        return (self.p, self.q, self.lower, self.upper, self.a, self.a_lower, self.a_upper)


def _orthonormal(rng: np.random.Generator, rows: int, n: int) -> FloatArray:
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return np.asarray(basis[:, :rows].T)


def stage_case(rng: np.random.Generator, n: int = 4, m: int = 12) -> StageCase:
    """One random stage with ``n`` joints and ``m`` rows of :math:`A` (see the module; fewer than
    12 rows cap the equalities and dampers drawn)."""
    # the box: joint limits and velocity limits over one tick
    q_lo = -rng.uniform(1.0, 3.0, n)
    q_hi = rng.uniform(1.0, 3.0, n)
    q = rng.uniform(q_lo, q_hi)
    at_limit = rng.random(n) < 0.25
    side = rng.random(n) < 0.5
    offset = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 1e-3, n))
    q = np.where(at_limit & side, q_lo + offset, q)
    q = np.where(at_limit & ~side, q_hi - offset, q)
    v_bar = rng.uniform(1.0, 3.0, n)
    lower = np.maximum(-v_bar, (q_lo - q) / DT)
    upper = np.minimum(v_bar, (q_hi - q) / DT)

    # the rows' counts; at most n constraints are tight at the feasible point (below)
    equalities = int(rng.integers(0, min(4, n, m) + 1))
    dampers = int(rng.integers(0, min(8, m - equalities) + 1))
    room = n - equalities

    # a feasible point, some entries on the box's sides
    x_f = rng.uniform(lower, upper)
    on_side = (rng.random(n) < 0.2) & (np.cumsum(np.ones(n)) <= room)
    x_f = np.where(on_side, np.where(rng.random(n) < 0.5, lower, upper), x_f)
    room -= int(on_side.sum())

    # the cost
    regularisation = float(10 ** rng.uniform(-9, -6))
    if rng.random() < 0.2:
        jacobian = np.eye(n)
        target = rng.uniform(-3.0, 3.0, n)
        sigma_min = 1.0
    else:
        k = int(rng.integers(1, min(3, n) + 1))
        sigma_min = float(10 ** rng.uniform(-4, -2))
        top = rng.uniform(0.3, 3.0)
        middle = np.sort(rng.uniform(sigma_min, top, max(k - 2, 0)))[::-1]
        sigmas = np.concatenate(([top], middle, [sigma_min]))[:k]
        u = _orthonormal(rng, k, k).T
        jacobian = u @ np.diag(sigmas) @ _orthonormal(rng, k, n)
        target = rng.uniform(-1.0, 1.0, k)
    p = jacobian.T @ jacobian + regularisation * np.eye(n)
    p = 0.5 * (p + p.T)
    cost_q = -jacobian.T @ target

    # the rows: equalities from the levels above, dampers, padding
    e = _orthonormal(rng, equalities, n)
    d = e @ x_f
    directions = rng.standard_normal((dampers, n))
    directions *= (rng.uniform(0.5, 3.0, dampers) / np.linalg.norm(directions, axis=1))[:, None]
    tight = (rng.random(dampers) < 0.5) & (np.cumsum(np.ones(dampers)) <= room)
    slack = np.where(tight, 0.0, rng.exponential(0.3, dampers))
    b = -directions @ x_f + slack  # -a·x <= b holds at x_f, with equality where slack = 0
    padding = m - equalities - dampers
    zero = int(rng.integers(0, padding + 1))
    rows = np.vstack((e, -directions, np.zeros((padding, n))))
    low = np.concatenate(
        (d, np.full(dampers, -np.inf), np.zeros(zero), np.full(padding - zero, -np.inf))
    )
    high = np.concatenate((d, b, np.zeros(zero), np.full(padding - zero, 1e20)))
    order = rng.permutation(m)
    return StageCase(
        p=p,
        q=cost_q,
        lower=lower,
        upper=upper,
        a=rows[order],
        a_lower=low[order],
        a_upper=high[order],
        feasible=x_f,
        equalities=equalities,
        dampers=dampers,
        sigma_min=sigma_min,
        regularisation=regularisation,
    )


def stage_cases(count: int, seed: int, n: int = 4, m: int = 12) -> list[StageCase]:
    """``count`` cases from one seed."""
    rng = np.random.default_rng(seed)
    return [stage_case(rng, n, m) for _ in range(count)]
