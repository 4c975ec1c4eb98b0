r"""The compiled kernel of operational-space control (:mod:`ivr_pin.control.operational_space`).

:func:`osc_torque` turns Pinocchio's :math:`M`, :math:`h`, :math:`J`, :math:`\dot J\dot q` and
the frame's position into the torques, in machine code through numba
(:mod:`ivr_pin.control.kernel_support`): numpy's LAPACK calls cost more on these 3 × 3 and
4 × 4 matrices than the arithmetic. Every inverse is of a symmetric positive definite matrix
(:math:`M`, :math:`JM^{-1}J^T + \lambda^2 I`, :math:`A_kM^{-1}A_k^T + \mu^2 I`) and is taken by
Cholesky; the smallest singular value of :math:`JL^{-T}` by one-sided Jacobi
(:func:`~ivr_pin.control.projector_kernels.jacobi_svd`).

Layout of ``gains``: :math:`K_p`, :math:`K_d`, :math:`k_v`, :math:`\mu^2`, :math:`d`, the
inertia damping's threshold and its :math:`\lambda_{max}`. Layout of ``out``: the torque
``(n)``, the first level's torque ``(n)``, the projected secondary torque ``(n)``,
:math:`\ddot x_d` ``(3)``, :math:`JM^{-1}P\tau_0` ``(3)``, :math:`\lambda^2`, and 1.0 if a
torque was clipped (else 0.0).
"""

import numba
import numpy as np

from ivr_pin.control.kernel_support import F8_1D, F8_1D_IN, F8_2D, F8_2D_IN, compiled, finite_1d
from ivr_pin.control.projector_kernels import jacobi_svd, projector_matrix
from ivr_pin.joint_vectors import FloatArray

RANK_TOLERANCE = 1e-10
"""The kinematic projector's rank floor, relative to the largest singular value."""


def _cholesky_py(a: FloatArray, lower: FloatArray) -> bool:
    """``lower`` ← :math:`L` with :math:`LL^T = A` (``a`` symmetric, read from its lower
    triangle); False if ``a`` is not positive definite."""
    n = a.shape[0]
    for j in range(n):
        total = a[j, j]
        for k in range(j):
            total -= lower[j, k] * lower[j, k]
        if not total > 0.0:
            return False
        diagonal = np.sqrt(total)
        lower[j, j] = diagonal
        for i in range(j + 1, n):
            total = a[i, j]
            for k in range(j):
                total -= lower[i, k] * lower[j, k]
            lower[i, j] = total / diagonal
        for i in range(j):
            lower[i, j] = 0.0
    return True


cholesky = compiled(numba.boolean(F8_2D_IN, F8_2D), _cholesky_py)


def _spd_inverse_py(a: FloatArray, out: FloatArray) -> bool:
    """``out`` ← :math:`A^{-1}` of a symmetric positive definite ``a``, by Cholesky; False
    (``out`` NaN) if ``a`` is not positive definite."""
    n = a.shape[0]
    lower = np.empty((n, n))
    if not cholesky(a, lower):
        out[:, :] = np.nan
        return False
    # L^{-1} column by column (forward substitution), then A^{-1} = L^{-T} L^{-1}
    inverse = np.zeros((n, n))
    for c in range(n):
        for i in range(c, n):
            total = 1.0 if i == c else 0.0
            for k in range(c, i):
                total -= lower[i, k] * inverse[k, c]
            inverse[i, c] = total / lower[i, i]
    for r in range(n):
        for c in range(r, n):
            total = 0.0
            for k in range(c, n):
                total += inverse[k, r] * inverse[k, c]
            out[r, c] = total
            out[c, r] = total
    return True


spd_inverse = compiled(numba.boolean(F8_2D_IN, F8_2D), _spd_inverse_py)


def _task_projector_py(
    a: FloatArray,
    lam: FloatArray,
    mass_inverse: FloatArray,
    dynamic: bool,
    out: FloatArray,
) -> None:
    r"""``out`` ``(n, n)`` ← :math:`I - A^T\Lambda A M^{-1}` (dynamic) or :math:`I - A^+A`."""
    rows, n = a.shape
    if not dynamic:
        projector_matrix(a, RANK_TOLERANCE, out)
        return
    # lam A M^{-1}, (rows, n)
    lam_a = np.zeros((rows, n))
    for r in range(rows):
        for k in range(rows):
            if lam[r, k] != 0.0:
                for c in range(n):
                    lam_a[r, c] += lam[r, k] * a[k, c]
    bar = np.zeros((rows, n))
    for r in range(rows):
        for k in range(n):
            if lam_a[r, k] != 0.0:
                for c in range(n):
                    bar[r, c] += lam_a[r, k] * mass_inverse[k, c]
    for r in range(n):
        for c in range(n):
            total = 1.0 if r == c else 0.0
            for k in range(rows):
                total -= a[k, r] * bar[k, c]
            out[r, c] = total


task_projector = compiled(
    numba.void(F8_2D_IN, F8_2D_IN, F8_2D_IN, numba.boolean, F8_2D), _task_projector_py
)


def _weighted_gram_py(
    a: FloatArray, mass_inverse: FloatArray, shift: float, out: FloatArray
) -> None:
    """``out`` ← :math:`A M^{-1} A^T + \\text{shift}\\,I`."""
    rows, n = a.shape
    am = np.zeros((rows, n))
    for r in range(rows):
        for k in range(n):
            if a[r, k] != 0.0:
                for c in range(n):
                    am[r, c] += a[r, k] * mass_inverse[k, c]
    for r in range(rows):
        for c in range(r, rows):
            total = shift if r == c else 0.0
            for k in range(n):
                total += am[r, k] * a[c, k]
            out[r, c] = total
            out[c, r] = total


weighted_gram = compiled(numba.void(F8_2D_IN, F8_2D_IN, numba.float64, F8_2D), _weighted_gram_py)


def _osc_torque_py(
    mass: FloatArray,
    bias: FloatArray,
    jacobian: FloatArray,
    drift: FloatArray,
    position: FloatArray,
    motion: FloatArray,
    v: FloatArray,
    gains: FloatArray,
    level_matrix: FloatArray,
    level_target: FloatArray,
    level_rows: FloatArray,
    dynamic: bool,
    effort: FloatArray,
    out: FloatArray,
) -> None:
    r"""The operational-space torque into ``out`` (layouts in the module docstring).

    ``mass`` is read from its lower triangle. A ``v`` or ``motion`` that is not finite gives
    NaN everywhere in ``out`` (the caller names which).

    ``motion`` is the target's position, velocity and acceleration, ``(9,)``; the lower levels
    are the rows of ``level_matrix`` ``(R, n)`` and ``level_target`` ``(R,)``, level by level,
    ``level_rows[k]`` rows each (as floats)."""
    n = mass.shape[0]
    m = jacobian.shape[0]
    if not (finite_1d(v) and finite_1d(motion)):
        out[:] = np.nan
        return
    kp, kd, level_gain, mu2, joint_damping, threshold, max_damping = (
        gains[0],
        gains[1],
        gains[2],
        gains[3],
        gains[4],
        gains[5],
        gains[6],
    )
    mass_inverse = np.empty((n, n))
    lower = np.empty((n, n))
    if not (cholesky(mass, lower) and spd_inverse(mass, mass_inverse)):
        out[:] = np.nan
        return
    # J L^{-T}: rows w_r with L w_r^T = J_r^T (forward substitution)
    weighted = np.empty((m, n))
    for r in range(m):
        for i in range(n):
            total = jacobian[r, i]
            for k in range(i):
                total -= lower[i, k] * weighted[r, k]
            weighted[r, i] = total / lower[i, i]
    b = np.empty((n, m))
    w = np.empty((m, m))
    sigma = np.empty(m)
    jacobi_svd(weighted, b, w, sigma)
    sigma_min = sigma[0]
    for value in sigma:
        sigma_min = min(sigma_min, value)
    damping = 0.0
    if sigma_min < threshold:
        ratio = sigma_min / threshold
        damping = max_damping * max_damping * (1.0 - ratio * ratio)
    gram = np.empty((m, m))
    weighted_gram(jacobian, mass_inverse, damping, gram)
    lam = np.empty((m, m))
    if not spd_inverse(gram, lam):
        out[:] = np.nan
        return
    wanted = np.empty(m)
    for r in range(m):
        velocity = 0.0
        for c in range(n):
            velocity += jacobian[r, c] * v[c]
        wanted[r] = motion[6 + r] + kd * (motion[3 + r] - velocity) + kp * (motion[r] - position[r])
    force = np.zeros(m)
    for r in range(m):
        for k in range(m):
            force[r] += lam[r, k] * (wanted[k] - drift[k])
    task = out[n : 2 * n]
    for c in range(n):
        total = bias[c]
        for r in range(m):
            total += jacobian[r, c] * force[r]
        task[c] = total
    # the lower levels, last first: tau0 = A^T Lam a + P tau0, from the self-motion's damping
    torque = np.zeros(n)
    for r in range(n):
        for c in range(n):
            # the lower triangle alone: Pinocchio's crba fills only one in some versions
            torque[r] -= joint_damping * mass[max(r, c), min(r, c)] * v[c]
    projector = np.empty((n, n))
    nested = np.empty(n)
    end = level_matrix.shape[0]
    for level in range(level_rows.shape[0] - 1, -1, -1):
        rows = int(level_rows[level])
        start = end - rows
        a = level_matrix[start:end]
        end = start
        level_gram = np.empty((rows, rows))
        weighted_gram(a, mass_inverse, mu2, level_gram)
        level_lam = np.empty((rows, rows))
        spd_inverse(level_gram, level_lam)
        task_projector(a, level_lam, mass_inverse, dynamic, projector)
        level_force = np.zeros(rows)
        for r in range(rows):
            velocity = 0.0
            for c in range(n):
                velocity += a[r, c] * v[c]
            wish = level_gain * (level_target[start + r] - velocity)
            for k in range(rows):
                level_force[k] += level_lam[k, r] * wish
        for r in range(n):
            total = 0.0
            for c in range(n):
                total += projector[r, c] * torque[c]
            for k in range(rows):
                total += a[k, r] * level_force[k]
            nested[r] = total
        for r in range(n):
            torque[r] = nested[r]
    task_projector(jacobian, lam, mass_inverse, dynamic, projector)
    secondary = out[2 * n : 3 * n]
    clipped = False
    for r in range(n):
        total = 0.0
        for c in range(n):
            total += projector[r, c] * torque[c]
        secondary[r] = total
        raw = task[r] + total
        limited = min(max(raw, -effort[r]), effort[r])
        clipped = clipped or limited != raw
        out[r] = limited
    for r in range(m):
        out[3 * n + r] = wanted[r]
        total = 0.0
        for k in range(n):
            inner = 0.0
            for c in range(n):
                inner += mass_inverse[k, c] * secondary[c]
            total += jacobian[r, k] * inner
        out[3 * n + m + r] = total
    out[3 * n + 2 * m] = damping
    out[3 * n + 2 * m + 1] = 1.0 if clipped else 0.0


osc_torque = compiled(
    numba.void(
        F8_2D_IN,
        F8_1D_IN,
        F8_2D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_1D_IN,
        F8_2D_IN,
        F8_1D_IN,
        F8_1D_IN,
        numba.boolean,
        F8_1D_IN,
        F8_1D,
    ),
    _osc_torque_py,
)
"""``osc_torque(mass, bias, jacobian, drift, position, motion, v, gains, level_matrix,
level_target, level_rows, dynamic, effort, out)``: see :func:`_osc_torque_py`."""
