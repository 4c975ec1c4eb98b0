r"""Compiled kernels of the joint limits (:mod:`ivr_pin.control.limits`): the step's velocity
interval, the integration of a step within the position limits, and a solver's output clipped
into the interval.

The maths are in :mod:`ivr_pin.control.limits`; ``limits`` is laid out as in
:mod:`ivr_pin.control.kernel_support`.
"""

import math

import numba

from ivr_pin.control.kernel_support import F8_1D, F8_1D_IN, F8_2D_IN, compiled
from ivr_pin.joint_vectors import FloatArray

_TAU = 2.0 * math.pi


def _step_bounds_py(
    limits: FloatArray, q: FloatArray, dt: float, lower: FloatArray, upper: FloatArray
) -> None:
    """``lower``, ``upper`` ← the joint-velocity interval of each joint for a step of ``dt``."""
    n = q.shape[0]
    windowed = limits.shape[0] > 5
    for j in range(n):
        speed = limits[2, j]
        if limits[3, j] != 0.0:
            lo = -speed
            hi = speed
        else:
            lo = max(-speed, (limits[0, j] - q[j]) / dt)
            hi = min(speed, (limits[1, j] - q[j]) / dt)
            if lo > hi:
                # q is beyond a limit by more than one step's speed: the position bound wins
                stop = limits[1, j] if q[j] > limits[1, j] else limits[0, j]
                lo = (stop - q[j]) / dt
                hi = lo
        if windowed and limits[4, j] > 0.0:
            acceleration = limits[4, j]
            if limits[3, j] == 0.0:
                # no faster towards a stop than braking at the drive's acceleration stops within
                # the room left (the discrete v_stop of ivr_pin.drive): a command the drive then
                # follows to the stop, not one it must brake for itself past the commands
                half = 0.5 * acceleration * dt
                room_up = max(0.0, limits[1, j] - q[j])
                room_down = max(0.0, q[j] - limits[0, j])
                hi = max(lo, min(hi, math.sqrt(2 * acceleration * room_up + half * half) - half))
                lo = min(hi, max(lo, half - math.sqrt(2 * acceleration * room_down + half * half)))
            # the velocities the drive reaches from the last one within the step, where they
            # meet the interval; the nearest end of the interval where they do not
            reach = acceleration * dt
            centre = limits[5, j]
            lo, hi = min(max(lo, centre - reach), hi), max(min(hi, centre + reach), lo)
            lo = min(lo, hi)
        lower[j] = lo
        upper[j] = hi


step_bounds_kernel = compiled(
    numba.void(F8_2D_IN, F8_1D_IN, numba.float64, F8_1D, F8_1D), _step_bounds_py
)


def _integrate_py(
    q: FloatArray, dq: FloatArray, limits: FloatArray, dt: float, out: FloatArray
) -> None:
    """``out`` ← :math:`q + \\dot q\\,\\Delta t` within the position limits (this only removes
    rounding at a limit: ``dq`` is within the step bounds), a continuous joint wrapped into its
    range."""
    n = q.shape[0]
    for j in range(n):
        lo = limits[0, j]
        hi = limits[1, j]
        value = q[j] + dq[j] * dt
        if limits[3, j] != 0.0:
            if not lo <= value < hi:
                centre = 0.5 * (lo + hi)
                offset = value - centre
                # math.remainder, which numba lacks: the offset into [-π, π]
                offset -= _TAU * math.floor(offset / _TAU + 0.5)
                value = centre + offset
        else:
            value = min(hi, max(lo, value))
        out[j] = value


integrate = compiled(numba.void(F8_1D_IN, F8_1D_IN, F8_2D_IN, numba.float64, F8_1D), _integrate_py)


def _finish_py(
    x: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    q: FloatArray,
    limits: FloatArray,
    dt: float,
    out: FloatArray,
) -> float:
    """``out`` ← ``[x clipped into [lower, upper], q + that dt within the limits]``; returns how
    far ``x`` was outside the bounds at worst (rad/s; 0 inside, NaN if ``x`` is not finite)."""
    n = x.shape[0]
    worst = 0.0
    for j in range(n):
        value = x[j]
        if not math.isfinite(value):
            return math.nan
        worst = max(worst, lower[j] - value, value - upper[j])
        out[j] = min(upper[j], max(lower[j], value))
    integrate(q, out[:n], limits, dt, out[n : 2 * n])
    return worst


finish = compiled(
    numba.float64(F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_2D_IN, numba.float64, F8_1D),
    _finish_py,
)
