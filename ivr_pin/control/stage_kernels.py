"""Compiled checks of a stage QP (:mod:`ivr_pin.control.stage_solvers`) for its daqp path.

The same checks as :func:`~ivr_pin.control.stage_solvers.checked_stage`,
:func:`~ivr_pin.control.stage_solvers.contradiction` and
:func:`~ivr_pin.control.stage_solvers.excess`, in one loop each instead of a dozen numpy calls
on arrays of a few entries (which cost ten times the solve). A stage the kernel flags is checked
again by those functions, which name what is wrong.
"""

import math

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.kernel_support import F8_1D, F8_1D_IN, F8_2D, F8_2D_IN, compiled
from ivr_pin.joint_vectors import FloatArray

STAGE_OK = 0
"""The stage passed every check."""
STAGE_BAD_INPUT = 1
"""A non-finite entry of P, q or A, a NaN bound, or P not symmetric (the caller raises)."""
STAGE_CONTRADICTION = 2
"""Bounds that cannot all hold (the caller answers "infeasible bounds")."""

_ACTIVE, _IMMUTABLE = 1, 4
_EQUALITY = _ACTIVE | _IMMUTABLE
_I4_1D = numba.int32[:]


def _daqp_stage_py(
    p: FloatArray,
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
    tolerance: float,
    h: FloatArray,
    blower: FloatArray,
    bupper: FloatArray,
    sense: npt.NDArray[np.int32],
) -> int:
    """Check the stage and fill daqp's data: ``h`` ← P symmetrised, ``blower``/``bupper`` ←
    the box then the rows' bounds (a zero row's made ±inf), ``sense`` ← equalities
    (``ACTIVE | IMMUTABLE``) and zero rows (``IMMUTABLE``)."""
    n = p.shape[0]
    m = a.shape[0]
    largest = 0.0
    for i in range(n):
        if not math.isfinite(q[i]):
            return STAGE_BAD_INPUT
        for j in range(n):
            if not math.isfinite(p[i, j]):
                return STAGE_BAD_INPUT
            largest = max(largest, abs(p[i, j]))
    for i in range(n):
        for j in range(n):
            if abs(p[i, j] - p[j, i]) > 1e-10 * largest:
                return STAGE_BAD_INPUT
            h[i, j] = 0.5 * (p[i, j] + p[j, i])
    for i in range(n):
        low = lower[i]
        high = upper[i]
        if math.isnan(low) or math.isnan(high):
            return STAGE_BAD_INPUT
        if low > high or low == math.inf or high == -math.inf:
            return STAGE_CONTRADICTION
        blower[i] = low
        bupper[i] = high
        sense[i] = _EQUALITY if low == high else 0
    for r in range(m):
        zero = True
        for j in range(n):
            value = a[r, j]
            if not math.isfinite(value):
                return STAGE_BAD_INPUT
            if value != 0.0:
                zero = False
        low = a_lower[r]
        high = a_upper[r]
        if math.isnan(low) or math.isnan(high):
            return STAGE_BAD_INPUT
        if low > high or low == math.inf or high == -math.inf:
            return STAGE_CONTRADICTION
        k = n + r
        if zero:
            if low > tolerance * max(1.0, abs(low)) or high < -tolerance * max(1.0, abs(high)):
                return STAGE_CONTRADICTION
            blower[k] = -math.inf
            bupper[k] = math.inf
            sense[k] = _IMMUTABLE
        else:
            blower[k] = low
            bupper[k] = high
            sense[k] = _EQUALITY if low == high else 0
    return STAGE_OK


daqp_stage = compiled(
    numba.int64(
        F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, numba.float64,
        F8_2D, F8_1D, F8_1D, _I4_1D,
    ),
    _daqp_stage_py,
)  # fmt: skip


def _stage_excess_py(
    x: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
) -> float:
    """How far ``x`` exceeds a bound at worst, each relative to ``max(1, |bound|)`` (0 within
    every bound; NaN if ``x`` is not finite)."""
    n = x.shape[0]
    worst = 0.0
    for i in range(n):
        value = x[i]
        if not math.isfinite(value):
            return math.nan
        worst = max(worst, _beyond(value, lower[i], upper[i]))
    for r in range(a.shape[0]):
        value = 0.0
        for j in range(n):
            value += a[r, j] * x[j]
        worst = max(worst, _beyond(value, a_lower[r], a_upper[r]))
    return worst


def _beyond_py(value: float, low: float, high: float) -> float:
    excess = 0.0
    if value < low:
        excess = (low - value) / max(1.0, abs(low))
    elif value > high:
        excess = (value - high) / max(1.0, abs(high))
    return excess


_beyond = compiled(numba.float64(numba.float64, numba.float64, numba.float64), _beyond_py)
stage_excess = compiled(
    numba.float64(F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN),
    _stage_excess_py,
)
