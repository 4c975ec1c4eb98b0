r"""Compiled kernels of the clearance task (:mod:`ivr_pin.control.clearance`): the activation
:math:`w(d/d_a)` and the task's distance, gradient and secondary velocity.

The maths are in :mod:`ivr_pin.control.clearance`; the kernels are compiled as described in
:mod:`ivr_pin.control.kernel_support`.
"""

import math

import numba

from ivr_pin.control.kernel_support import F8_1D, F8_1D_IN, F8_2D_IN, compiled, finite_1d
from ivr_pin.joint_vectors import FloatArray


def _activation_py(distance: float, activation_distance: float) -> float:
    s = distance / activation_distance
    if s >= 1.0:
        return 0.0
    s = max(s, 0.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


activation = compiled(numba.float64(numba.float64, numba.float64), _activation_py)


def _clearance_py(
    position: FloatArray,
    jacobian: FloatArray,
    obstacle: FloatArray,
    gain: float,
    activation_distance: float,
    at_obstacle: float,
    out: FloatArray,
) -> tuple[bool, float, float]:
    r"""The clearance task (:mod:`ivr_pin.control.clearance`) from the frame's ``position``
    (``(3,)`` m) and the first three rows of ``jacobian`` (``(≥3, n)`` m/rad).

    ``out`` ← ``[∇d (n), q̇₀ = k w ∇d (n), p (3)]``. Returns ``(True, d, w)``, or
    ``(False, NaN, NaN)`` (nothing written) if an input is not finite.
    """
    n = jacobian.shape[1]
    if not (finite_1d(position) and finite_1d(obstacle)):
        return False, math.nan, math.nan
    for k in range(3):
        for j in range(n):
            if not math.isfinite(jacobian[k, j]):
                return False, math.nan, math.nan
    d0 = position[0] - obstacle[0]
    d1 = position[1] - obstacle[1]
    d2 = position[2] - obstacle[2]
    distance = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    weight = activation(distance, activation_distance)
    scale = gain * weight
    # at the obstacle point, zero is a subgradient of the distance (see clearance's docstring)
    inverse = 0.0 if distance < at_obstacle else 1.0 / distance
    u0, u1, u2 = d0 * inverse, d1 * inverse, d2 * inverse
    for j in range(n):
        g = jacobian[0, j] * u0 + jacobian[1, j] * u1 + jacobian[2, j] * u2
        out[j] = g
        out[n + j] = scale * g
    for k in range(3):
        out[2 * n + k] = position[k]
    return True, distance, weight


_CLEARANCE_RESULT = numba.types.Tuple((numba.boolean, numba.float64, numba.float64))  # type: ignore[no-untyped-call]
clearance_kernel = compiled(
    _CLEARANCE_RESULT(
        F8_1D_IN, F8_2D_IN, F8_1D_IN, numba.float64, numba.float64, numba.float64, F8_1D
    ),
    _clearance_py,
)
