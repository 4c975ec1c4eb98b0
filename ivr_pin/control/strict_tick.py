r"""The strict stack QP's stages with daqp, in one compiled call a tick.

:class:`~ivr_pin.control.stack_qp.StrictStackQP` with the ``"daqp"`` solver hands the packed
stack to :func:`strict_tick`, which builds each level's stage (the kernels of
:mod:`ivr_pin.control.stack_qp_kernels`) and has each stage solved by daqp's C solver
(``daqp_solve`` on a persistent workspace, :mod:`ivr_pin.control.daqp_native`), called from
the compiled tick: the first level, its inequalities relaxed jointly if it fails; each lower
level in the null space of those above, retried with a stronger pull if it fails, the levels
above sent if it fails again. The maths and the failure rules are
:mod:`ivr_pin.control.stack_qp`'s; the tick takes the same steps in the same order as the
stack's stage-by-stage path, so it gives the same answers.

**Slots.** One daqp workspace per stage shape, kept across ticks (daqp's warm start): slot 0
for the first level (``n`` variables, the ``k`` inequality rows), slot
:math:`1 + (\ell - 1)n + (r - 1)` for level :math:`\ell \ge 1` with :math:`r` free directions
(``r`` variables, ``n + k`` rows): :func:`slot_count` of them.
"""

import math

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.daqp_native import (
    BAD_INPUT,
    CONTRADICTION,
    SOLVED,
    slot_answer,
    solve_slot,
)
from ivr_pin.control.kernel_support import F8_1D, F8_1D_IN, F8_2D, F8_2D_IN, compiled
from ivr_pin.control.stack_projector_kernels import I8_1D_IN
from ivr_pin.control.stack_qp_kernels import (
    SKIP,
    clip_into,
    disturbance,
    first_stage,
    null_basis,
    reduced_stage,
    relax_jointly,
    step_along,
)
from ivr_pin.joint_vectors import FloatArray

DONE = 0
""":func:`strict_tick`: every stage solved (or skipped)."""
FIRST_FAILED = 1
"""The first level's stage did not solve (the caller sends the safe command)."""
PARTIAL = 2
"""A lower level's stage did not solve, twice: the answer is the levels above it."""
REFUSED = 3
"""A stage's data were refused (not finite, or bounds that contradict each other): nothing is
answered; the caller takes the stage-by-stage path, which names what is wrong."""


def slot_count(levels: int, n: int) -> int:
    """How many daqp slots a tick of ``levels`` levels on ``n`` joints may use."""
    return 1 + max(levels - 1, 0) * n


def _strict_tick_py(
    handles: npt.NDArray[np.int64],
    data: FloatArray,
    senses: npt.NDArray[np.int32],
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    dampings: FloatArray,
    c: FloatArray,
    d: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    band_lower: FloatArray,
    band_upper: FloatArray,
    first_weight: float,
    regularisation: float,
    rank_tolerance: float,
    tolerance: float,
    answers: FloatArray,
    spread: FloatArray,
) -> tuple[int, int, int, int, int, int, int, float]:
    r"""One tick of the strict QP on the packed stack (``rows``, ``targets``, ``ends``,
    ``dampings``), within the step interval ``[lower, upper]`` (rad/s) and ``c x <= d``
    (``d`` already relaxed to what the interval allows; rows relaxed jointly are raised in
    place), the lower levels within ``[band_lower, band_upper]``; ``first_weight`` =
    :math:`\lambda^2 + \rho`; ``tolerance`` the stages' feasibility tolerance.

    Writes ``answers[k]`` ← level ``k``'s answer :math:`\dot q_k` (the last row is the step's
    answer, unless the first level failed) and ``spread`` ← the disturbance of each level.
    Returns ``(outcome, level, code, flag, iterations, relaxed, retried, excess)``:
    ``outcome`` one of :data:`DONE`, :data:`FIRST_FAILED`, :data:`PARTIAL`, :data:`REFUSED`;
    ``level`` the stage that failed or was refused; ``code``, ``flag`` and ``excess`` the last
    solve's :func:`~ivr_pin.control.daqp_native.solve_slot` answer (``flag`` 0 when nothing
    was solved); the iterations over every solve; the rows relaxed jointly; the lower stages
    solved on their second try."""
    n = rows.shape[1]
    k = c.shape[0]
    count = ends.shape[0]
    p = np.empty((n, n))
    f = np.empty(n)
    a = np.empty((n + k, n))
    a_lower = np.empty(n + k)
    a_upper = np.empty(n + k)
    basis = np.empty((n, n))
    x = answers[0]
    for j in range(n):
        x[j] = 0.0
    iterations = 0
    relaxed = 0
    retried = 0
    code = SOLVED
    flag = 0
    worst = 0.0
    for level in range(count):
        if level == 0:
            if not first_stage(rows, targets, ends, first_weight, c, d, p, f, a, a_lower, a_upper):
                continue  # answers[0] is 0
            code, flag, used, worst = solve_slot(
                handles, data, senses, 0, p, f, lower, upper, a[:k], a_lower[:k], a_upper[:k],
                tolerance,
            )  # fmt: skip
            iterations += used
            if code in (BAD_INPUT, CONTRADICTION):
                return REFUSED, 0, code, flag, iterations, relaxed, retried, worst
            if code != SOLVED and k > 0:
                # the inequalities may not hold together: each relaxed to "no closer"
                relaxed += relax_jointly(c, lower, upper, d, a_upper[:k])
                code, flag, used, worst = solve_slot(
                    handles, data, senses, 0, p, f, lower, upper, a[:k], a_lower[:k],
                    a_upper[:k], tolerance,
                )  # fmt: skip
                iterations += used
                if code in (BAD_INPUT, CONTRADICTION):
                    return REFUSED, 0, code, flag, iterations, relaxed, retried, worst
            if code != SOLVED:
                return FIRST_FAILED, 0, code, flag, iterations, relaxed, retried, worst
            clip_into(slot_answer(handles, data, 0, n), lower, upper, x)
            continue
        free = null_basis(rows, ends, level, rank_tolerance, basis)
        if free == SKIP:
            answers[level] = x
            x = answers[level]
            continue
        mu2 = dampings[level] ** 2
        weight = mu2 + regularisation
        pz = np.empty((free, free))
        fz = np.empty(free)
        az = np.empty((n + k, free))
        az_lower = np.empty(n + k)
        az_upper = np.empty(n + k)
        unbounded_lower = np.full(free, -math.inf)
        unbounded_upper = np.full(free, math.inf)
        slot = 1 + (level - 1) * n + free - 1
        reduced_stage(
            rows, targets, ends, level, weight, x, c, d, lower, upper, band_lower, band_upper,
            basis, pz, fz, az, az_lower, az_upper,
        )  # fmt: skip
        code, flag, used, worst = solve_slot(
            handles, data, senses, slot, pz, fz, unbounded_lower, unbounded_upper, az,
            az_lower, az_upper, tolerance,
        )  # fmt: skip
        iterations += used
        if code in (BAD_INPUT, CONTRADICTION):
            return REFUSED, level, code, flag, iterations, relaxed, retried, worst
        if code != SOLVED:
            # an ill-conditioned cost: once more with the pull towards x raised to 1e-6 of
            # the level's size
            size = 0.0
            for i in range(ends[level - 1], ends[level]):
                for j in range(n):
                    size += rows[i, j] * rows[i, j]
            weight = mu2 + max(regularisation, 1e-6 * size)
            reduced_stage(
                rows, targets, ends, level, weight, x, c, d, lower, upper, band_lower,
                band_upper, basis, pz, fz, az, az_lower, az_upper,
            )  # fmt: skip
            code, flag, used, worst = solve_slot(
                handles, data, senses, slot, pz, fz, unbounded_lower, unbounded_upper, az,
                az_lower, az_upper, tolerance,
            )  # fmt: skip
            iterations += used
            if code in (BAD_INPUT, CONTRADICTION):
                return REFUSED, level, code, flag, iterations, relaxed, retried, worst
            retried += code == SOLVED
        answers[level] = x
        if code != SOLVED:
            # the levels above stand: a lower level's failure costs only that level
            for rest in range(level + 1, count):
                answers[rest] = x
            disturbance(rows, ends, answers, x, spread)
            return PARTIAL, level, code, flag, iterations, relaxed, retried, worst
        x = answers[level]
        step_along(basis, slot_answer(handles, data, slot, free), x)
        clip_into(x.copy(), lower, upper, x)
    disturbance(rows, ends, answers, x, spread)
    return DONE, count - 1, code, flag, iterations, relaxed, retried, worst


_I8_2D = numba.int64[:, ::1]
strict_tick = compiled(
    numba.types.Tuple(  # type: ignore[no-untyped-call]
        (numba.int64,) * 7 + (numba.float64,)
    )(
        _I8_2D, numba.float64[:, ::1], numba.int32[:, ::1], F8_2D_IN, F8_1D_IN, I8_1D_IN,
        F8_1D_IN, F8_2D_IN, F8_1D, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, numba.float64,
        numba.float64, numba.float64, numba.float64, F8_2D, F8_1D,
    ),
    _strict_tick_py,
)  # fmt: skip
