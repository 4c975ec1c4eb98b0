r"""Compiled kernels of null-space control: the SVD of a task Jacobian, the projector, the bounds.

The maths are in :mod:`ivr_pin.control.nullspace`, :mod:`ivr_pin.control.limits` and
:mod:`ivr_pin.control.hierarchical_qp`; this module only computes them, in machine code through
numba (compiled once at import from explicit signatures, cached on disk beside the module). In
numpy each of the few hundred floating-point operations of a step would be a call of about a
microsecond (``np.linalg.pinv`` alone takes 20 µs); compiled, the whole step takes well under one.

**SVD by one-sided Jacobi (Hestenes 1958).** For the ``(m, n)`` Jacobian :math:`J`, plane
rotations :math:`W` (``m × m``, orthogonal) are applied to the columns of :math:`B = J^\top`
(``n × m``) until they are mutually orthogonal: then :math:`B W = \tilde V \Sigma` with
:math:`\tilde V` orthonormal, so :math:`J = W \Sigma \tilde V^\top` is an SVD, with left singular
vectors the columns :math:`w_i` of :math:`W`, singular values :math:`\sigma_i = \lVert b_i\rVert`
and :math:`b_i = \sigma_i \tilde v_i` the rotated columns. Every quantity needed follows without
dividing by a small :math:`\sigma` more than once:

.. math::  J^\#_\lambda v = \sum_i \frac{w_i^\top v}{\sigma_i^2 + \lambda^2}\, b_i ,\qquad
           (I - J^+J)\,x = x - \sum_{\sigma_i > \tau} \frac{b_i^\top x}{\sigma_i^2}\, b_i .

Jacobi is accurate to rounding in the *relative* sense (Demmel and Veselić 1992), so the
projector removes :math:`J`'s row space to about 1e-16 of :math:`\lVert J\rVert` even near a
singularity, where forming :math:`J J^\top` first would square the condition number.

Layout of ``limits``: a ``(4, n)`` array whose rows are the lower and upper position limits
(rad), the velocity limits (rad/s) and 1.0 for a continuous joint (0.0 for one with end stops).
"""

import math

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.inputs import MAX_JACOBIAN_ENTRY
from ivr_pin.control.rate_kernels import damping_squared
from ivr_pin.joint_vectors import FloatArray

# Explicit signatures compile at import (from the on-disk cache after the first time), so no step
# of a run pays for a compilation. 'A'-layout read-only inputs accept any strides (a row slice of
# Pinocchio's 6 × n Jacobian) and read-only arrays alike.
_F8_2D_IN = numba.types.Array(numba.float64, 2, "A", readonly=True)
_F8_1D_IN = numba.types.Array(numba.float64, 1, "A", readonly=True)
_F8_2D = numba.float64[:, :]
_F8_1D = numba.float64[:]

_TAU = 2.0 * math.pi
# Jacobi stops rotating a pair whose cosine is below this: orthogonal to rounding.
_ORTHOGONAL = 1e-15
_MAX_SWEEPS = 60  # Jacobi converges quadratically: 3 columns take 4–7 sweeps

# Indices of the scalars after the four n-vectors in projector_step's output.
OUT_SIGMA_MIN = 0
OUT_LAMBDA2 = 1
OUT_ALPHA = 2
OUT_SCALARS = 3

# projector_step's outcomes
STEP_DONE = 0
STEP_PRIMARY_OUTSIDE = 1
STEP_NOT_FINITE = -1


def _finite_1d_py(x: FloatArray) -> bool:
    # a loop, not all(generator): numba compiles loops, not generator expressions
    for value in x:  # noqa: SIM110
        if not math.isfinite(value):
            return False
    return True


def _usable_2d_py(x: FloatArray) -> bool:
    # also refuses entries whose squares overflow (inputs.MAX_JACOBIAN_ENTRY): the caller's
    # checks then say which it was, and the hot path pays for one loop instead of three calls
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if not abs(x[i, j]) <= MAX_JACOBIAN_ENTRY:
                return False
    return True


_finite_1d = numba.njit(numba.boolean(_F8_1D_IN), cache=True, nogil=True, error_model="numpy")(
    _finite_1d_py
)
_usable_2d = numba.njit(numba.boolean(_F8_2D_IN), cache=True, nogil=True, error_model="numpy")(
    _usable_2d_py
)


def _jacobi_svd_py(jacobian: FloatArray, b: FloatArray, w: FloatArray, sigma: FloatArray) -> None:
    """One-sided Jacobi: ``b`` ``(n, m)`` ← JᵀW with orthogonal columns, ``w`` ``(m, m)`` ← W,
    ``sigma`` ``(m,)`` ← the columns' norms (the singular values, unsorted)."""
    m, n = jacobian.shape
    for i in range(m):
        for j in range(n):
            b[j, i] = jacobian[i, j]
        for k in range(m):
            w[i, k] = 1.0 if i == k else 0.0
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(m - 1):
            for k in range(i + 1, m):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for j in range(n):
                    alpha += b[j, i] * b[j, i]
                    beta += b[j, k] * b[j, k]
                    gamma += b[j, i] * b[j, k]
                if gamma == 0.0 or abs(gamma) <= _ORTHOGONAL * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for j in range(n):
                    bi = b[j, i]
                    bk = b[j, k]
                    b[j, i] = c * bi - s * bk
                    b[j, k] = s * bi + c * bk
                for j in range(m):
                    wi = w[j, i]
                    wk = w[j, k]
                    w[j, i] = c * wi - s * wk
                    w[j, k] = s * wi + c * wk
        if not rotated:
            break
    for i in range(m):
        total = 0.0
        for j in range(n):
            total += b[j, i] * b[j, i]
        sigma[i] = math.sqrt(total)


jacobi_svd = numba.njit(
    numba.void(_F8_2D_IN, _F8_2D, _F8_2D, _F8_1D), cache=True, nogil=True, error_model="numpy"
)(_jacobi_svd_py)


def _smallest(sigma: FloatArray) -> float:
    smallest: float = sigma[0]
    for value in sigma[1:]:
        smallest = min(smallest, value)
    return smallest


_smallest_jit = numba.njit(numba.float64(_F8_1D), cache=True, nogil=True, error_model="numpy")(
    _smallest
)


def _rank_floor(sigma: FloatArray, rank_tolerance: float) -> float:
    largest = 0.0
    for value in sigma:
        largest = max(largest, value)
    # an all-zero Jacobian has no row space: every σ is below any positive floor
    return max(rank_tolerance * largest, 1e-300)


_rank_floor_jit = numba.njit(
    numba.float64(_F8_1D, numba.float64), cache=True, nogil=True, error_model="numpy"
)(_rank_floor)


def _step_bounds_py(
    limits: FloatArray, q: FloatArray, dt: float, lower: FloatArray, upper: FloatArray
) -> None:
    """``lower``, ``upper`` ← the joint-velocity interval of each joint for a step of ``dt``."""
    n = q.shape[0]
    for j in range(n):
        speed = limits[2, j]
        if limits[3, j] != 0.0:
            lower[j] = -speed
            upper[j] = speed
            continue
        lo = max(-speed, (limits[0, j] - q[j]) / dt)
        hi = min(speed, (limits[1, j] - q[j]) / dt)
        if lo > hi:
            # q is beyond a limit by more than one step's speed: the position bound wins
            back = (limits[1, j] - q[j]) / dt if q[j] > limits[1, j] else (limits[0, j] - q[j]) / dt
            lo = back
            hi = back
        lower[j] = lo
        upper[j] = hi


step_bounds_kernel = numba.njit(
    numba.void(_F8_2D_IN, _F8_1D_IN, numba.float64, _F8_1D, _F8_1D),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_step_bounds_py)


def _projector_matrix_py(jacobian: FloatArray, rank_tolerance: float, out: FloatArray) -> None:
    """``out`` ``(n, n)`` ← :math:`I - J^+J`, the undamped pseudo-inverse's null-space projector."""
    m, n = jacobian.shape
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    floor = _rank_floor_jit(sigma, rank_tolerance)
    for r in range(n):
        for c in range(n):
            out[r, c] = 1.0 if r == c else 0.0
    for i in range(m):
        if sigma[i] > floor:
            inverse = 1.0 / (sigma[i] * sigma[i])
            for r in range(n):
                for c in range(n):
                    out[r, c] -= b[r, i] * b[c, i] * inverse


projector_matrix = numba.njit(
    numba.void(_F8_2D_IN, numba.float64, _F8_2D), cache=True, nogil=True, error_model="numpy"
)(_projector_matrix_py)


def _dls_sigma_py(jacobian: FloatArray, threshold: float, max_damping: float) -> FloatArray:
    """``(σ_min, λ²)`` of the damping law at ``jacobian``, as a 2-array."""
    m, n = jacobian.shape
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    sigma_min = _smallest_jit(sigma) if n >= m else 0.0
    out = np.empty(2)
    out[0] = sigma_min
    out[1] = damping_squared(sigma_min, threshold, max_damping)
    return out


dls_sigma = numba.njit(
    numba.float64[:](_F8_2D_IN, numba.float64, numba.float64),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_dls_sigma_py)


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


integrate = numba.njit(
    numba.void(_F8_1D_IN, _F8_1D_IN, _F8_2D_IN, numba.float64, _F8_1D),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_integrate_py)


def _projector_step_py(
    jacobian: FloatArray,
    v: FloatArray,
    dq0: FloatArray,
    q: FloatArray,
    limits: FloatArray,
    dt: float,
    threshold: float,
    max_damping: float,
    rank_tolerance: float,
    out: FloatArray,
) -> int:
    r"""The projector step into ``out`` = ``[dq, q + dq dt, J#v, αN q̇₀ (n each), σ_min, λ², α]``.

    Returns :data:`STEP_DONE`; :data:`STEP_PRIMARY_OUTSIDE` when the primary :math:`J^\#v`
    alone leaves the step bounds (``dq`` is then left unset: the caller falls back to the limited
    primary); :data:`STEP_NOT_FINITE` when an input holds a NaN or an infinity.
    """
    m, n = jacobian.shape
    if not (_usable_2d(jacobian) and _finite_1d(v) and _finite_1d(dq0) and _finite_1d(q)):
        return STEP_NOT_FINITE
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    # fewer joints than task rows: some task direction has σ = 0
    sigma_min = _smallest_jit(sigma) if n >= m else 0.0
    lam2 = damping_squared(sigma_min, threshold, max_damping)
    floor = _rank_floor_jit(sigma, rank_tolerance)

    primary = out[2 * n : 3 * n]
    secondary = out[3 * n : 4 * n]
    for j in range(n):
        primary[j] = 0.0
        secondary[j] = dq0[j]
    for i in range(m):
        s2 = sigma[i] * sigma[i]
        denominator = s2 + lam2
        wv = 0.0
        for k in range(m):
            wv += w[k, i] * v[k]
        if denominator > 0.0:
            gain = wv / denominator
            for j in range(n):
                primary[j] += gain * b[j, i]
        if sigma[i] > floor:
            bx = 0.0
            for j in range(n):
                bx += b[j, i] * dq0[j]
            ratio = bx / s2
            for j in range(n):
                secondary[j] -= ratio * b[j, i]
    out[4 * n + OUT_SIGMA_MIN] = sigma_min
    out[4 * n + OUT_LAMBDA2] = lam2

    lower = np.empty(n)
    upper = np.empty(n)
    step_bounds_kernel(limits, q, dt, lower, upper)
    for j in range(n):
        if not lower[j] <= primary[j] <= upper[j]:
            out[4 * n + OUT_ALPHA] = 0.0
            return STEP_PRIMARY_OUTSIDE
    # the largest α in [0, 1] that keeps primary + α·secondary in every interval
    alpha = 1.0
    for j in range(n):
        s = secondary[j]
        if s > 0.0:
            room = upper[j] - primary[j]
            if s * alpha > room:
                alpha = room / s
        elif s < 0.0:
            room = lower[j] - primary[j]
            if s * alpha < room:
                alpha = room / s
    alpha = max(alpha, 0.0)
    for j in range(n):
        secondary[j] *= alpha
        # the clamp only removes the rounding of the limiting joint's sum
        out[j] = min(upper[j], max(lower[j], primary[j] + secondary[j]))
    integrate(q, out[:n], limits, dt, out[n : 2 * n])
    out[4 * n + OUT_ALPHA] = alpha
    return STEP_DONE


projector_step = numba.njit(
    numba.int64(
        _F8_2D_IN,
        _F8_1D_IN,
        _F8_1D_IN,
        _F8_1D_IN,
        _F8_2D_IN,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        _F8_1D,
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_projector_step_py)


def _primary_qp_py(
    jacobian: FloatArray,
    v: FloatArray,
    dq0: FloatArray,
    q: FloatArray,
    limits: FloatArray,
    dt: float,
    w1: float,
    w2: float,
    regularisation: float,
    threshold: float,
    max_damping: float,
    out: FloatArray,
) -> bool:
    r"""The data of :math:`\min w_1(\lVert J x - v\rVert^2 + \lambda^2\lVert x\rVert^2)
    + w_2\lVert x - \dot q_0\rVert^2 + \rho\lVert x\rVert^2` within the step bounds, halved
    for OSQP's :math:`\tfrac12 x^\top P x + q^\top x`:
    :math:`P = w_1 (J^\top J + \lambda^2 I) + (w_2 + \rho) I`,
    :math:`q = -(w_1 J^\top v + w_2 \dot q_0)`.

    ``out`` ← ``[P's upper triangle column by column (n(n+1)/2), q (n), lower (n), upper (n),
    σ_min, λ²]``. Returns False (and writes nothing) if an input is not finite.
    """
    m, n = jacobian.shape
    if not (_usable_2d(jacobian) and _finite_1d(v) and _finite_1d(dq0) and _finite_1d(q)):
        return False
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(jacobian, b, w, sigma)
    sigma_min = _smallest_jit(sigma) if n >= m else 0.0
    lam2 = damping_squared(sigma_min, threshold, max_damping)
    index = 0
    for c in range(n):
        for r in range(c + 1):
            total = 0.0
            for k in range(m):
                total += jacobian[k, r] * jacobian[k, c]
            value = w1 * total
            if r == c:
                value += w1 * lam2 + w2 + regularisation
            out[index] = value
            index += 1
    for c in range(n):
        total = 0.0
        for k in range(m):
            total += jacobian[k, c] * v[k]
        out[index + c] = -(w1 * total + w2 * dq0[c])
    index += n
    step_bounds_kernel(limits, q, dt, out[index : index + n], out[index + n : index + 2 * n])
    index += 2 * n
    out[index] = sigma_min
    out[index + 1] = lam2
    return True


primary_qp = numba.njit(
    numba.boolean(
        _F8_2D_IN,
        _F8_1D_IN,
        _F8_1D_IN,
        _F8_1D_IN,
        _F8_2D_IN,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        _F8_1D,
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_primary_qp_py)


def _hierarchy_qp_py(
    jacobian: FloatArray,
    x1: FloatArray,
    dq0: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    out: FloatArray,
) -> None:
    r"""The data of the strict hierarchy's second stage, :math:`\min \lVert x - \dot q_0\rVert^2`
    within the step bounds subject to :math:`J x = J x_1`: :math:`P = I`, :math:`q = -\dot q_0`,
    :math:`A = [I; J]` column by column, :math:`l = [lower; J x_1]`, :math:`u = [upper; J x_1]`.

    ``out`` ← ``[A's entries (n(m+1)), l (n+m), u (n+m), q (n)]``.
    """
    m, n = jacobian.shape
    index = 0
    for c in range(n):
        out[index] = 1.0
        for k in range(m):
            out[index + 1 + k] = jacobian[k, c]
        index += m + 1
    rows = n + m
    for j in range(n):
        out[index + j] = lower[j]
        out[index + rows + j] = upper[j]
    for k in range(m):
        total = 0.0
        for c in range(n):
            total += jacobian[k, c] * x1[c]
        out[index + n + k] = total
        out[index + rows + n + k] = total
    index += 2 * rows
    for j in range(n):
        out[index + j] = -dq0[j]


hierarchy_qp = numba.njit(
    numba.void(_F8_2D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_hierarchy_qp_py)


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


finish = numba.njit(
    numba.float64(_F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_2D_IN, numba.float64, _F8_1D),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_finish_py)


def _free_optimum(
    jacobian: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    state: npt.NDArray[np.int64],
    x: FloatArray,
    rank_tolerance: float,
    out: FloatArray,
    nu: FloatArray,
    left_null: FloatArray,
) -> int:
    """``out`` ← ``x`` with the free joints (``state == 0``) at the subproblem's optimum, the
    held ones as in ``x``; ``nu`` ← the equality's multipliers of least norm (used when
    ``mu == 0``), ``left_null[:, :k]`` ← an orthonormal basis of the left null space of the
    free joints' columns :math:`J_F` (``mu == 0``; any multiple of it may be added to ``nu``).
    Returns ``k``."""
    m, n = jacobian.shape
    nf = 0
    for j in range(n):
        if state[j] == 0:
            nf += 1
    r = np.empty(m)
    for k in range(m):
        r[k] = v[k]
        nu[k] = 0.0
    columns = np.empty((m, max(nf, 1)))
    index = 0
    for j in range(n):
        if state[j] == 0:
            out[j] = c[j]
            for k in range(m):
                columns[k, index] = jacobian[k, j]
                r[k] -= jacobian[k, j] * c[j]
            index += 1
        else:
            out[j] = x[j]
            for k in range(m):
                r[k] -= jacobian[k, j] * x[j]
    if nf == 0:
        # no free joint: every multiplier is free
        for k in range(m):
            for i in range(m):
                left_null[k, i] = 1.0 if k == i else 0.0
        return int(m)
    b = np.empty((nf, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(columns[:, :nf], b, w, sigma)
    floor = _rank_floor_jit(sigma, rank_tolerance)
    null = 0
    for i in range(m):
        s2 = sigma[i] * sigma[i]
        if mu > 0.0:
            denominator = s2 + mu
        elif sigma[i] > floor:
            denominator = s2
        else:
            for k in range(m):
                left_null[k, null] = w[k, i]
            null += 1
            continue
        wr = 0.0
        for k in range(m):
            wr += w[k, i] * r[k]
        gain = wr / denominator
        index = 0
        for j in range(n):
            if state[j] == 0:
                out[j] += gain * b[index, i]
                index += 1
        if mu == 0.0:
            # free joints: (x_F - c_F) + J_Fᵀν = 0, so ν = -(J_Fᵀ)⁺(x_F - c_F) = -Σ w_i gain
            for k in range(m):
                nu[k] -= w[k, i] * gain
    return null


_free_optimum_jit = numba.njit(
    numba.int64(
        _F8_2D_IN,
        _F8_1D_IN,
        numba.float64,
        _F8_1D_IN,
        numba.int64[:],
        _F8_1D_IN,
        numba.float64,
        _F8_1D,
        _F8_1D,
        _F8_2D,
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_free_optimum)


def _shift_multipliers_py(
    jacobian: FloatArray, state: npt.NDArray[np.int64], left_null: FloatArray, g: FloatArray
) -> None:
    r"""With fewer independent free columns than task rows (stage 2 with joints held), the
    multipliers are :math:`\nu + t\,w_0` for any :math:`t` (:math:`w_0` = ``left_null[:, 0]``,
    :math:`J_F^\top w_0 = 0`, so the free joints stay stationary), and the held joints'
    :math:`g_j + t\,(J^\top w_0)_j`. ``g`` ← those at the :math:`t` nearest 0 that gives every
    held joint its right sign (≥ 0 at a lower bound, ≤ 0 at an upper), if there is one: then the
    KKT conditions hold; otherwise ``g`` is left as it was (the least-norm multipliers)."""
    m, n = jacobian.shape
    lowest, highest = -math.inf, math.inf
    for j in range(n):
        if state[j] == 0:
            continue
        sign = 1.0 if state[j] < 0 else -1.0
        a = 0.0
        for k in range(m):
            a += jacobian[k, j] * left_null[k, 0]
        # sign·(g_j + t a) ≥ 0
        slope, value = sign * a, sign * g[j]
        if abs(slope) <= 1e-12:
            if value < -1e-12:
                return
        elif slope > 0.0:
            lowest = max(lowest, -value / slope)
        else:
            highest = min(highest, -value / slope)
    if lowest > highest:
        return
    t = min(highest, max(lowest, 0.0))
    for j in range(n):
        if state[j] != 0:
            a = 0.0
            for k in range(m):
                a += jacobian[k, j] * left_null[k, 0]
            g[j] += t * a


_shift_multipliers = numba.njit(
    numba.void(_F8_2D_IN, numba.int64[:], _F8_2D, _F8_1D),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_shift_multipliers_py)


def _polish_py(
    jacobian: FloatArray,
    v: FloatArray,
    mu: float,
    c: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    start: FloatArray,
    rank_tolerance: float,
    out: FloatArray,
) -> bool:
    r"""The exact solution of a box-constrained least-squares QP by a primal active-set method.

    With :math:`\mu > 0`: :math:`\min \lVert Jx - v\rVert^2 + \mu\lVert x - c\rVert^2` within
    ``[lower, upper]``. With :math:`\mu = 0`: :math:`\min \lVert x - c\rVert^2` within the bounds
    subject to :math:`Jx = Jx_s`, ``v`` being :math:`J x_s` for the feasible ``start``
    :math:`x_s`. For a set of joints held at their bounds the free ones are in closed form from
    the SVD of their columns :math:`J_F` (``r`` what the held ones leave of ``v``):
    :math:`x_F = c_F + J_F^\top(J_F J_F^\top + \mu I)^{-1}(r - J_F c_F)`, the pseudo-inverse for
    :math:`\mu = 0`. From ``start`` clipped into the bounds (its joints at a bound held), each
    round moves towards that optimum as far as the bounds allow (Nocedal and Wright, 16.3): a
    joint that blocks the move is held; at the optimum, a held joint whose multiplier has the
    wrong sign is freed; until the KKT conditions hold (``out`` ← the solution, True) or 8n
    rounds have passed (False). The KKT conditions are sufficient for this convex QP, so True
    means ``out`` is the optimum whatever ``start`` was (any point: it only decides how many
    rounds are needed).
    """
    m, n = jacobian.shape
    state = np.zeros(n, dtype=np.int64)  # -1 held at the lower bound, +1 at the upper, 0 free
    x = np.empty(n)
    for j in range(n):
        value = start[j] if math.isfinite(start[j]) else 0.0
        # a solver's start near a bound is taken as on it; an exactly feasible one as it is
        near = 1e-7 * (1.0 + abs(value)) if mu > 0.0 else 0.0
        if value <= lower[j] + near:
            state[j] = -1
            x[j] = lower[j]
        elif value >= upper[j] - near:
            state[j] = 1
            x[j] = upper[j]
        else:
            x[j] = value
    if mu == 0.0:
        # the start must meet the equality: it is the start's own image
        for k in range(m):
            total = 0.0
            for j in range(n):
                total += jacobian[k, j] * x[j]
            if abs(total - v[k]) > 1e-12 * (1.0 + abs(v[k])):
                return False
    target = np.empty(n)
    nu = np.empty(m)
    g = np.empty(n)
    residual = np.empty(m)
    left_null = np.empty((m, m))
    for _ in range(8 * n + 1):
        null = _free_optimum_jit(
            jacobian, v, mu, c, state, x, rank_tolerance, target, nu, left_null
        )
        # the longest step towards the target within the bounds
        alpha, blocking = 1.0, -1
        for j in range(n):
            if state[j] == 0:
                step = target[j] - x[j]
                if step > 0.0 and x[j] + step > upper[j]:
                    reach = (upper[j] - x[j]) / step
                    if reach < alpha:
                        alpha, blocking = reach, j
                elif step < 0.0 and x[j] + step < lower[j]:
                    reach = (lower[j] - x[j]) / step
                    if reach < alpha:
                        alpha, blocking = reach, j
        if blocking >= 0:
            for j in range(n):
                if state[j] == 0:
                    x[j] += alpha * (target[j] - x[j])
            x[blocking] = upper[blocking] if target[blocking] > x[blocking] else lower[blocking]
            if target[blocking] > upper[blocking]:
                x[blocking], state[blocking] = upper[blocking], 1
            else:
                x[blocking], state[blocking] = lower[blocking], -1
            continue
        for j in range(n):
            x[j] = target[j]
        # multipliers of the held joints: g = ∂cost/∂x/2, ≥ 0 at a lower bound, ≤ 0 at an upper
        if mu == 0.0:
            for j in range(n):
                total = x[j] - c[j]
                for k in range(m):
                    total += jacobian[k, j] * nu[k]
                g[j] = total
            if null == 1:
                _shift_multipliers(jacobian, state, left_null, g)
        else:
            for k in range(m):
                total = -v[k]
                for j in range(n):
                    total += jacobian[k, j] * x[j]
                residual[k] = total
            for j in range(n):
                total = mu * (x[j] - c[j])
                for k in range(m):
                    total += jacobian[k, j] * residual[k]
                g[j] = total
        worst, which = 1e-12, -1
        for j in range(n):
            wrong = -g[j] if state[j] < 0 else (g[j] if state[j] > 0 else 0.0)
            if wrong > worst:
                worst, which = wrong, j
        if which < 0:
            for j in range(n):
                out[j] = min(upper[j], max(lower[j], x[j]))
            return True
        state[which] = 0
    return False


polish = numba.njit(
    numba.boolean(
        _F8_2D_IN,
        _F8_1D_IN,
        numba.float64,
        _F8_1D_IN,
        _F8_1D_IN,
        _F8_1D_IN,
        _F8_1D_IN,
        numba.float64,
        _F8_1D,
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_polish_py)


def _activation_py(distance: float, activation_distance: float) -> float:
    s = distance / activation_distance
    if s >= 1.0:
        return 0.0
    s = max(s, 0.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


activation = numba.njit(
    numba.float64(numba.float64, numba.float64), cache=True, nogil=True, error_model="numpy"
)(_activation_py)

# Indices of the scalars after the three vectors (gradient, velocity: n; position: 3) in
# clearance_kernel's output.
CLEARANCE_DISTANCE = 0
CLEARANCE_ACTIVATION = 1


def _clearance_py(
    position: FloatArray,
    jacobian: FloatArray,
    obstacle: FloatArray,
    gain: float,
    activation_distance: float,
    at_obstacle: float,
    out: FloatArray,
) -> bool:
    r"""The clearance task (:mod:`ivr_pin.control.clearance`) from the frame's ``position``
    (``(3,)`` m) and the first three rows of ``jacobian`` (``(≥3, n)`` m/rad).

    ``out`` ← ``[∇d (n), q̇₀ = k w ∇d (n), p (3), d, w]``. Returns False (``out`` partly
    written) if an input is not finite.
    """
    n = jacobian.shape[1]
    if not (_finite_1d(position) and _finite_1d(obstacle)):
        return False
    for k in range(3):
        for j in range(n):
            if not math.isfinite(jacobian[k, j]):
                return False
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
    out[2 * n + 3 + CLEARANCE_DISTANCE] = distance
    out[2 * n + 3 + CLEARANCE_ACTIVATION] = weight
    return True


clearance_kernel = numba.njit(
    numba.boolean(
        _F8_1D_IN, _F8_2D_IN, _F8_1D_IN, numba.float64, numba.float64, numba.float64, _F8_1D
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_clearance_py)
