r"""The trimmed circle fit of :func:`~ivr_pin.vision.circle_fit.fit_arc`, compiled.

The fit is a few rounds of sums over a sphere's hundred-odd edge points: Kåsa's fit, a trim,
a refit, two Gauss–Newton steps, the arc's angles in bins. In numpy each round was a dozen
calls on small arrays, about 0.2 ms a fit and eight fits a frame pair; in one compiled loop
per round the whole fit costs about 20 µs. The order of its steps is
:func:`~ivr_pin.vision.circle_fit.fit_arc`'s (its docstring has it); the sums are taken in the
points' order, and over 2957 random arcs, cut and whole, with and without a radius, the
results agreed with the numpy form's (before this module) to 1.5e-11 px, and they agree with
the plain least-squares form of tests/unit/test_blobs.py to 1e-3 px. Compiled by numba from an
explicit signature at import (from the on-disk cache beside this module after the first
time); :func:`_fit_arc_py` is the same function uncompiled.
"""

import math
from collections.abc import Callable

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray

BoolArray = npt.NDArray[np.bool_]

TRIM_PX = 0.6
"""Edge points more than this far inside the fitted circle are taken as cut, px: an uncut
digital edge scatters within ±0.5 px of the true circle, and a link's cut is at least 1 px deep."""
FINAL_ROUNDS = 6
"""Most rounds of the fit at :data:`TRIM_PX` (it stops once the kept set is stable)."""
ARC_BINS = 36
"""Bins (of 10°) in which the fit measures the angle an outline covers."""
MIN_ARC_POINTS = 8
"""Fewest edge points a circle is fitted to."""
FIT_SIZE = 7
"""The kernel's output: centre u, centre v, radius, cut fraction, rms, arc, longest arc."""


@numba.njit(cache=True, nogil=True, inline="always")
def _kasa(lu: FloatArray, lv: FloatArray, keep: BoolArray, out: FloatArray) -> bool:
    r"""Kåsa's circle (a, b, r) px of the kept points into ``out[:3]``; False for fewer than
    three or collinear points.

    The least-squares fit of :math:`z = A u + B v + C` (:math:`z = u^2 + v^2`, so
    :math:`(a, b) = (A, B)/2`, :math:`r^2 = C + a^2 + b^2`) has the normal equations
    :math:`\begin{pmatrix} c_{uu} & c_{uv} \\ c_{uv} & c_{vv} \end{pmatrix}
    \begin{pmatrix} A \\ B \end{pmatrix} = \begin{pmatrix} c_{zu} \\ c_{zv} \end{pmatrix}` in
    the central sums :math:`c_{xy} = S_{xy} - S_x S_y / n` and :math:`C = (S_z - A S_u - B S_v)/n`.
    """
    n = su = sv = sz = suu = suv = svv = szu = szv = 0.0
    for i in range(lu.shape[0]):
        if keep[i]:
            u, v = lu[i], lv[i]
            z = u * u + v * v
            n += 1.0
            su += u
            sv += v
            sz += z
            suu += u * u
            suv += u * v
            svv += v * v
            szu += z * u
            szv += z * v
    if n < 3:
        return False
    mu, mv = su / n, sv / n
    cuu, cuv, cvv = suu - su * mu, suv - su * mv, svv - sv * mv
    czu, czv = szu - sz * mu, szv - sz * mv
    determinant = cuu * cvv - cuv * cuv
    if not determinant > 1e-12 * cuu * cvv:
        return False
    big_a = (czu * cvv - czv * cuv) / determinant
    big_b = (czv * cuu - czu * cuv) / determinant
    a, b = 0.5 * big_a, 0.5 * big_b
    squared = (sz - big_a * su - big_b * sv) / n + a * a + b * b
    if not squared > 0:
        return False
    out[0], out[1], out[2] = a, b, math.sqrt(squared)
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _refine(
    lu: FloatArray, lv: FloatArray, keep: BoolArray, circle: FloatArray, fixed_radius: bool
) -> bool:
    r"""Two Gauss–Newton steps on :math:`\sum_i (\lvert p_i - c \rvert - r)^2` over the kept
    points, from ``circle`` (u, v, r px, changed in place; the centre alone if
    ``fixed_radius``); whether the last step was shorter than 1e-3 px (another would move the
    circle by far less: it has converged).

    With :math:`u_i` the unit vector from c to :math:`p_i` and :math:`e_i` the residual, the
    step :math:`(\delta c, \delta r)` solves
    :math:`\begin{pmatrix} \sum u_i u_i^T & \sum u_i \\ \sum u_i^T & M \end{pmatrix}
    \begin{pmatrix} \delta c \\ \delta r \end{pmatrix} =
    \begin{pmatrix} \sum u_i e_i \\ \sum e_i \end{pmatrix}` (the upper-left block alone
    when the radius is fixed), by Cramer's rule."""
    cu, cv, radius = circle[0], circle[1], circle[2]
    settled = False
    for _ in range(2):
        sxx = sxy = syy = sx = sy = sm = rx = ry = re = 0.0
        for i in range(lu.shape[0]):
            if keep[i]:
                du, dv = lu[i] - cu, lv[i] - cv
                distance = max(math.hypot(du, dv), 1e-9)
                ux, uy = du / distance, dv / distance
                e = distance - radius
                sxx += ux * ux
                sxy += ux * uy
                syy += uy * uy
                sx += ux
                sy += uy
                sm += 1.0
                rx += ux * e
                ry += uy * e
                re += e
        if fixed_radius:
            determinant = sxx * syy - sxy * sxy
            if determinant == 0 or not math.isfinite(determinant):
                break
            s0 = (rx * syy - sxy * ry) / determinant
            s1 = (sxx * ry - sxy * rx) / determinant
            s2 = 0.0
        else:
            minor_a = syy * sm - sy * sy
            minor_b = sxy * sm - sy * sx
            minor_c = sxy * sy - syy * sx
            determinant = sxx * minor_a - sxy * minor_b + sx * minor_c
            if determinant == 0 or not math.isfinite(determinant):
                break
            s0 = (
                rx * minor_a - sxy * (ry * sm - sy * re) + sx * (ry * sy - syy * re)
            ) / determinant
            s1 = (
                sxx * (ry * sm - sy * re) - rx * minor_b + sx * (sxy * re - ry * sx)
            ) / determinant
            s2 = (
                sxx * (syy * re - ry * sy) - sxy * (sxy * re - ry * sx) + rx * minor_c
            ) / determinant
        cu, cv = cu + s0, cv + s1
        if not fixed_radius:
            radius = radius + s2
        if s0 * s0 + s1 * s1 + s2 * s2 < 1e-6:
            settled = True
            break
    circle[0], circle[1], circle[2] = cu, cv, radius
    return settled


def _fit_arc_py(points: FloatArray, expected_radius: float, out: FloatArray) -> bool:
    """The trimmed fit of ``points`` (M, 2) px into ``out`` (:data:`FIT_SIZE`): centre u, v,
    radius, cut fraction, rms, arc, longest arc (see :class:`~ivr_pin.vision.circle_fit.Circle`);
    ``expected_radius`` NaN (or ≤ 0) for none. False: no circle (too few points, collinear,
    not finite)."""
    m = points.shape[0]
    if m < MIN_ARC_POINTS:
        return False
    fixed = math.isfinite(expected_radius) and expected_radius > 0
    ou = ov = 0.0
    for i in range(m):
        ou += points[i, 0]
        ov += points[i, 1]
    ou, ov = ou / m, ov / m
    lu = np.empty(m)
    lv = np.empty(m)
    for i in range(m):
        lu[i] = points[i, 0] - ou
        lv[i] = points[i, 1] - ov
    keep = np.ones(m, dtype=np.bool_)
    candidate = np.empty(m, dtype=np.bool_)
    distance = np.empty(m)
    circle = np.empty(3)
    if not _kasa(lu, lv, keep, circle):
        return False
    kept = m
    settled = False
    coarse = 0
    trim = circle[2] / 2
    while trim > TRIM_PX:
        coarse += 1
        trim /= 2
    rounds = coarse + FINAL_ROUNDS
    nearest = math.inf
    for i in range(m):
        distance[i] = math.hypot(lu[i] - circle[0], lv[i] - circle[1])
        nearest = min(nearest, distance[i])
    if nearest >= max(circle[2] - TRIM_PX, 0.0):
        rounds = 0  # an uncut outline: every round would keep every point
    moved = False
    trim = circle[2] / 2
    for round_ in range(rounds):
        final = round_ >= coarse
        if final:
            trim = TRIM_PX
        elif round_ > 0:
            trim /= 2
        if moved:
            for i in range(m):
                distance[i] = math.hypot(lu[i] - circle[0], lv[i] - circle[1])
            moved = False
        bound = max(circle[2] - trim, 0.0)
        count = 0
        same = True
        for i in range(m):
            candidate[i] = distance[i] >= bound
            if candidate[i]:
                count += 1
            if candidate[i] != keep[i]:
                same = False
        if count < MIN_ARC_POINTS:
            break
        if same:
            if final:
                break
            continue
        keep[:] = candidate
        kept = count
        moved = True
        if final and fixed:
            circle[2] = expected_radius
            settled = _refine(lu, lv, keep, circle, True)
        else:
            settled = False
            if not _kasa(lu, lv, keep, circle):
                return False
    if fixed:
        circle[2] = expected_radius
    if not settled:
        _refine(lu, lv, keep, circle, fixed)
    cu, cv, radius = circle[0], circle[1], circle[2]
    if not (math.isfinite(cu) and math.isfinite(cv) and math.isfinite(radius)):
        return False
    if not radius > 0:
        return False
    covered = np.zeros(ARC_BINS, dtype=np.bool_)
    kept = 0
    squares = 0.0
    for i in range(m):
        du, dv = lu[i] - cu, lv[i] - cv
        residual = math.hypot(du, dv) - radius
        if residual >= -TRIM_PX:
            kept += 1
            squares += residual * residual
            angle = math.atan2(dv, du)
            covered[int((angle + math.pi) * (ARC_BINS / (2 * math.pi))) % ARC_BINS] = True
    bins = 0
    longest = 0
    run = 0
    for k in range(2 * ARC_BINS):
        if covered[k % ARC_BINS]:
            run += 1
            longest = max(longest, run)
            if k < ARC_BINS:
                bins += 1
        else:
            run = 0
    out[0], out[1], out[2] = cu + ou, cv + ov, radius
    out[3] = 1.0 - kept / m
    out[4] = math.sqrt(squares / kept) if kept else math.nan
    out[5] = bins / ARC_BINS
    out[6] = min(longest, ARC_BINS) / ARC_BINS
    return True


_F8_2D_IN = numba.types.Array(numba.float64, 2, "C", readonly=True)
fit_arc_kernel: Callable[[FloatArray, float, FloatArray], bool] = numba.njit(
    numba.boolean(_F8_2D_IN, numba.float64, numba.float64[:]),
    cache=True,
    nogil=True,
)(_fit_arc_py)
"""``fit_arc_kernel(points, expected_radius, out)``: :func:`_fit_arc_py` compiled."""
