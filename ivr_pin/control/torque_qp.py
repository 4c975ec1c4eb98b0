r"""A torque-level task stack as QPs over the joint accelerations, strict or weighted.

The operational-space controller (:mod:`ivr_pin.control.operational_space`) nests its levels by
projectors and clips the torques afterwards; this controller takes the same levels, the same
gains and the same :class:`~ivr_pin.control.operational_space.TorqueCommand`, and solves them as
QPs with the effort limits, the joint limits and the box damper as hard constraints.

**The decision variable** is the joint acceleration :math:`\ddot q` (rad/s²). The torque is not
a variable: the equations of motion :math:`\tau = M(q)\ddot q + h(q, \dot q)` (N m; :math:`M`
kg m²; :math:`h` the Coriolis, centrifugal and gravity torques: both from Pinocchio's
``computeAllTerms``, :func:`~ivr_pin.control.operational_space.frame_dynamics`) are
equalities, and they are substituted: every torque below is the affine function
:math:`M\ddot q + h` of the variable. The end effector's acceleration is
:math:`\ddot x = J\ddot q + \dot J\dot q` (m/s²; :math:`J` the frame's ``LOCAL_WORLD_ALIGNED``
Jacobian's translation rows, m/rad, and :math:`\dot J\dot q` its drift,
``getFrameClassicalAcceleration`` at :math:`\ddot q = 0`), as in the operational-space
controller.

**The levels**, highest first, each an equality wished for:

- first, the end effector, :math:`J\ddot q = \ddot x_d - \dot J\dot q` with :math:`\ddot x_d =
  a_t + K_d(v_t - J\dot q) + K_p(x_t - x)` (m/s²; the gains of
  :class:`~ivr_pin.control.operational_space.OperationalSpaceGains`);
- then the lower levels, given as velocity-level
  :class:`~ivr_pin.control.task_level.TaskLevel` s (:math:`A_k\dot q = b_k`), as
  :math:`A_k\ddot q = k_v(b_k - A_k\dot q)` (:math:`k_v` the gains' ``level_gain``, 1/s; the
  levels' own velocity-level ``damping`` is not used);
- last, the self-motion's damping, :math:`\ddot q = -d\,\dot q` (:math:`d` the gains'
  ``joint_damping``, 1/s).

**Gauss's least constraint.** Every distance between accelerations is measured in the
:math:`M`-weighted norm :math:`\lVert\ddot q\rVert_M^2 = \ddot q^\top M\ddot q` (kg m²/s⁴ per
rad², an energy rate's scale): the minimum-:math:`M`-norm answer of :math:`J\ddot q = b` is
:math:`\bar J b = M^{-1}J^\top\Lambda b`, the torque :math:`J^\top\Lambda b + h` of the
operational-space controller, so the QP's unconstrained answer *is* the dynamically consistent
one. It is computed in the coordinates :math:`u = L^\top\ddot q` (:math:`M = LL^\top`, Cholesky),
where that norm is Euclidean: level :math:`k`'s rows become :math:`\tilde A_k = A_kL^{-\top}`
(:math:`\tilde J = JL^{-\top}`, whose smallest singular value the
:class:`~ivr_pin.control.damping.Damping` law of the gains' ``inertia_damping`` damps, as the
operational-space controller does), the last level's target :math:`u_d = -d\,L^\top\dot q`, and
:math:`\ddot q = L^{-\top}u`, :math:`\tau = Lu + h`.

**Hard constraints, at every stage** (rows of the QP, in :math:`u`):

- *torques*: :math:`-\bar\tau \le M\ddot q + h \le \bar\tau` (N m, the effort limits);
- *accelerations*, per joint, the intersection of: the velocity limit over the control step
  :math:`\Delta t` (``dt``), :math:`(-\bar v - \dot q)/\Delta t \le \ddot q \le (\bar v -
  \dot q)/\Delta t`; a braking bound from the position limits, so that the joint, braking at
  :math:`a_b` (``braking``, rad/s²), stops before its stop: the next velocity at most
  :math:`v_{stop}(r) = \sqrt{2a_br + (a_b\Delta t/2)^2} - a_b\Delta t/2` towards a stop
  :math:`r` rad away (the discrete stopping speed of
  :func:`~ivr_pin.control.limit_kernels.step_bounds_kernel`; :math:`r` floored at 0), i.e.
  :math:`\ddot q \le (v_{stop}(q_{hi} - q) - \dot q)/\Delta t` and :math:`\ddot q \ge
  (-v_{stop}(q - q_{lo}) - \dot q)/\Delta t`; and :math:`|\ddot q| \le a_{max}` where
  :attr:`JointLimits.acceleration <ivr_pin.control.limits.JointLimits.acceleration>` is set
  (where that excludes the rest, :math:`\pm a_{max}`, the end nearest: a drive's limit wins);
- *the velocity-level inequalities* :math:`C\dot q \le d` (the box damper,
  :class:`~ivr_pin.control.task_level.LinearInequalities`; :math:`d` m/s) as the acceleration
  that brings :math:`C\dot q` onto its bound in the time constant :math:`T` (``time_constant``,
  0.05 s): :math:`C\ddot q \le (d - C\dot q)/T` (m/s²). A row no acceleration within the bounds
  above meets alone is first raised to the least :math:`C_i\ddot q` they allow.

**Where the constraints contradict** (the first stage is infeasible: a braking or velocity
bound asking for more torque than the joints have, damper rows that do not hold together), they
are relaxed in tiers, the first stage solved again each time, and the step counted in
``relaxed_steps``. With :math:`\ddot q_0 = -M^{-1}h` the zero-torque acceleration and
:math:`r_j = \sum_i |(M^{-1})_{ji}|\,\bar\tau_i` the half-width of the accelerations joint
:math:`j` alone can get from the torques (:math:`\ddot q_{0,j} \pm r_j`, the torque box's
image): (1) the position and velocity bounds are relaxed to the torque-feasible range, each no
nearer than :math:`r_j/2` from :math:`\ddot q_{0,j}` (the joint brakes at half what its torques
could alone, leaving the other joints the rest); (2) they are dropped (the acceleration limits,
if set, stay); (3) every acceleration bound is dropped and each damper row raised to at least
:math:`C_i\ddot q_0`, so :math:`\ddot q_0` meets every constraint: tier 3 is always feasible.
The later stages keep the tier the first stage found. Every row handed to a solver is scaled to
unit norm (the torque rows are ~10 √kg, the damper's ~0.2), which daqp's active-set steps were
seen to need at a degenerate vertex.

**Strict** (``strict=True``): one QP per level, in order. The first,

.. math::  u_1 = \arg\min_u\; \lVert\tilde Ju - \tilde b_1\rVert^2 + \lambda^2\lVert u\rVert^2
           + \rho\,\lVert P_0 u\rVert^2 \quad\text{s.t. the constraints,}

(:math:`\tilde b_1 = \ddot x_d - \dot J\dot q`, :math:`\lambda^2` 1/kg from the damping law,
0 away from singularities; :math:`P_0` the projector onto the null space of :math:`\tilde J`,
from its SVD, :math:`\rho` = ``regularisation``, 1/kg). The regularisation acts in the null
space of the level only, so it leaves the level exact (:math:`J\ddot q = \ddot x_d - \dot J
\dot q` to rounding where no constraint is active and :math:`\lambda = 0`) and only picks the
least-:math:`M`-norm answer among the exact ones. Each later level is solved **in the null space
of the levels above**, :math:`u = u_{k-1} + Zz`, :math:`Z` an orthonormal basis of the null
space of :math:`\tilde J, \tilde A_2 \dots \tilde A_{k-1}` stacked
(:func:`~ivr_pin.control.stack_qp_kernels.null_basis`: each level's block scaled to unit size,
singular values below ``rank_tolerance`` × the largest count as zero):

.. math::  \min_z\; \lVert\tilde A_k(u_{k-1} + Zz) - \tilde b_k\rVert^2
           + \mu^2\lVert Zz - (u_d - u_{k-1})\rVert^2 + \rho\lVert z\rVert^2
           \quad\text{s.t. the constraints,}

(:math:`\mu` the gains' ``level_damping``, 1/√kg; 0 for the last level). Why the null space
rather than the levels above kept as equalities: the levels above are then kept by
construction, to rounding, not to a solver's tolerance, the stage has only inequalities and
:math:`z = 0` is feasible (the stage cannot be infeasible), and the degenerate vertices that
equalities together with active bounds make (on which daqp was seen to fail,
:mod:`ivr_pin.control.stack_qp`) do not arise. A level's damping pulls towards the self-motion's
damping :math:`u_d`, not towards no change: a level switching on (its rows scaled by an
activation :math:`w \to 0`) takes the last free direction from the damping level, and with a
pull towards no change that direction would coast undamped while :math:`w` is small. A level
with only zero rows or no freedom left is skipped. Without lower levels and with no constraint
active this is the operational-space controller's torque exactly (undamped).

**Weighted** (``strict=False``): one QP over every level, weights :math:`w_1 \gg w_2 \gg \dots`
(``weights``, positional: level :math:`k` takes :math:`w_k`, the damping level the next):

.. math::  \min_u\; \sum_k w_k\lVert\tilde A_ku - \tilde b_k\rVert^2 + w_1\lambda^2\lVert u
           \rVert^2 + \sum_{1 < k < L,\ A_k \ne 0} w_k\mu^2\lVert u - u_d\rVert^2
           \quad\text{s.t. the constraints (the first stage's tier),}

strictly convex through the damping level's :math:`w_L\lVert u - u_d\rVert^2`. Every level
costs the ones above it of order :math:`w_{k+1}/w_k`; as the ratios go to 0 the answer tends to
the strict one. The first stage is solved as well (for the tier, and for ``task``).

**What the command reports.** A QP has no separate first-level torque; :attr:`TorqueCommand.task
<ivr_pin.control.operational_space.TorqueCommand.task>` is :math:`M\ddot q_1 + h` from the first
stage's answer (the end effector's level alone under the same constraints),
``secondary`` :math:`= \tau - \text{task}` (the lower levels' share), ``secondary_acceleration``
:math:`= JM^{-1}\,\text{secondary}` (m/s²; zero to rounding for the strict QP, of order
:math:`w_2/w_1` for the weighted one), ``task_acceleration`` :math:`\ddot x_d`, ``damping``
:math:`\lambda^2` (1/kg), ``saturated`` whether a torque is at its effort limit (the bound
active, to 1e-7 of it, or the torque clipped). ``tau`` is clipped to the effort limits, which
the QP already keeps (to the solver's tolerance, 1e-9 relative).

**Failures never raise.** A first stage that does not solve even at tier 3, or a mass matrix
that is not positive definite, sends the *safe command*: the self-motion's damping with the
dynamics compensated, :math:`\tau = h - dM\dot q` (:math:`\ddot q = -d\dot q`, the last level
alone), clipped; ``task`` is then that torque, ``secondary`` zero; counted in
``solver_failures``. A later stage (or the weighted QP) that does not solve leaves the answer of
the levels above, counted in ``solver_failures`` and ``partial_steps``.

**Solvers** (:func:`~ivr_pin.control.stage_solvers.stage_solver`): ``"daqp"`` (default),
``"osqp"`` or any qpsolvers name, one persistent solver per stage and shape. A stage whose
unconstrained minimiser (a Cholesky solve of its :math:`P`) already meets every constraint is
answered by it without a solver: the cost being strictly convex, that is the QP's answer, and
most steps of a tracking run have no constraint active. A solver that fails on a feasible first
stage (OSQP's ADMM may stall) moves on to the next tier like an infeasible one.
"""

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.control.inputs import finite_array, float_array, time_step
from ivr_pin.control.kernel_support import (
    F8_1D,
    F8_1D_IN,
    F8_2D,
    F8_2D_IN,
    compiled,
    finite_1d,
)
from ivr_pin.control.limits import JointLimits, limits_array
from ivr_pin.control.operational_space import (
    OperationalSpaceGains,
    TorqueCommand,
    frame_dynamics,
)
from ivr_pin.control.operational_space_kernels import cholesky
from ivr_pin.control.projector_kernels import right_jacobi
from ivr_pin.control.stack_projector_kernels import I8_1D_IN
from ivr_pin.control.stack_qp_kernels import SKIP, has_nonzero, null_basis, step_along
from ivr_pin.control.stage_solvers import STAGE_SOLVERS, StageSolver, stage_solver
from ivr_pin.control.task_level import LinearInequalities, TaskLevel, check_stack
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

DEFAULT_WEIGHTS = (1.0, 1e-3, 1e-6, 1e-9)
"""The weighted QP's :math:`w_k`: the end effector, two lower levels, the damping level."""
DEFAULT_DT = 0.002
"""s, the control step the velocity limits are kept over (the physics step)."""
DEFAULT_BRAKING = 5.0
"""rad/s², the deceleration the position limits' braking bound assumes where the limits have
no acceleration limit: below what the bundled arm's heaviest joints can do at worst (~100 kg m²,
1000 N m less up to ~260 N m of gravity: ~7 rad/s²)."""
TIME_CONSTANT = 0.05
""":math:`T`, s: the damper's velocity bound becomes :math:`C\\ddot q \\le (d - C\\dot q)/T`."""
REGULARISATION = 1e-7
""":math:`\\rho`, 1/kg: the first stage's pull in the null space of the end effector, and every
later stage's towards the answer above (the last's excepted). Not the velocity-level stack's
1e-9: at 1e-9 OSQP's ADMM stalled on first stages (:math:`P`'s condition ~1e9)."""
RANK_TOLERANCE = 1e-10
"""Singular values below this fraction of the largest count as zero (the null spaces)."""
SATURATION = 1e-7
"""A torque within this fraction of its effort limit counts as saturated."""
TIERS = 4
"""The constraints' tiers (module docstring): as given; the position and velocity bounds
relaxed to the torque-feasible range; dropped; every acceleration bound dropped."""
_FEASIBLE_SHARE = 0.5
"""Tier 1 keeps a joint's position or velocity bound no nearer than this share of the joint's
torque-feasible range from the zero-torque acceleration."""

_READY, _NOT_FINITE, _NOT_DEFINITE = 0, 1, 2
_NEGLIGIBLE_ROW = 1e-12
"""A reduced stage's row (of a unit row of :math:`G` times :math:`Z`) this short is dropped."""
_FLOAT64 = np.dtype(np.float64)


# --- kernels ------------------------------------------------------------------------------------


def _unconstrained_py(
    p: FloatArray,
    f: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
    x: FloatArray,
) -> bool:
    r"""``x`` ← the unconstrained minimiser :math:`-P^{-1}f` (Cholesky); True if it meets
    ``a_lower <= a x <= a_upper``, and is then the stage's answer (the cost is strictly
    convex); False (``x`` meaningless) if it does not or :math:`P` is not positive definite."""
    n = p.shape[0]
    lower = np.empty((n, n))
    if not cholesky(p, lower):
        return False
    inner = np.empty(n)
    for i in range(n):
        total = -f[i]
        for j in range(i):
            total -= lower[i, j] * inner[j]
        inner[i] = total / lower[i, i]
    for i in range(n - 1, -1, -1):
        total = inner[i]
        for j in range(i + 1, n):
            total -= lower[j, i] * x[j]
        x[i] = total / lower[i, i]
    for i in range(a.shape[0]):
        value = 0.0
        for j in range(n):
            value += a[i, j] * x[j]
        if not a_lower[i] <= value <= a_upper[i]:
            return False
    return True


_unconstrained = compiled(
    numba.boolean(F8_2D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D), _unconstrained_py
)


def _joint_bounds_py(
    q: float, v: float, limits: FloatArray, braking: float, dt: float
) -> tuple[float, float]:
    """One joint's acceleration bounds from its velocity limit over ``dt`` and its position
    limits' braking bound (``limits`` its column of :func:`limits_array`); always low <= high."""
    speed = limits[2]
    low = (-speed - v) / dt
    high = (speed - v) / dt
    if limits[3] == 0.0:
        half = 0.5 * braking * dt
        up = math.sqrt(2.0 * braking * max(0.0, limits[1] - q) + half * half) - half
        down = math.sqrt(2.0 * braking * max(0.0, q - limits[0]) + half * half) - half
        high = min(high, (up - v) / dt)
        low = max(low, (-down - v) / dt)
    return low, high


_BOUNDS = numba.types.UniTuple(numba.float64, 2)  # type: ignore[no-untyped-call]

_joint_bounds = compiled(
    _BOUNDS(numba.float64, numba.float64, F8_1D_IN, numba.float64, numba.float64),
    _joint_bounds_py,
)


def _windowed_py(low: float, high: float, acceleration: float) -> tuple[float, float]:
    """``[low, high]`` within ``±acceleration`` (none if 0); where they do not meet, the end of
    ``±acceleration`` nearest: a drive's limit wins."""
    if acceleration <= 0.0:
        return low, high
    if high < -acceleration:
        return -acceleration, -acceleration
    if low > acceleration:
        return acceleration, acceleration
    return max(low, -acceleration), min(high, acceleration)


_windowed = compiled(
    _BOUNDS(numba.float64, numba.float64, numba.float64),
    _windowed_py,
)


def _setup_py(
    mass: FloatArray,
    bias: FloatArray,
    jacobian: FloatArray,
    drift: FloatArray,
    position: FloatArray,
    motion: FloatArray,
    q: FloatArray,
    v: FloatArray,
    gains: FloatArray,
    limits: FloatArray,
    braking: FloatArray,
    effort: FloatArray,
    params: FloatArray,
    lower_rows: FloatArray,
    lower_targets: FloatArray,
    c: FloatArray,
    bound: FloatArray,
    chol: FloatArray,
    inverse_t: FloatArray,
    rows: FloatArray,
    targets: FloatArray,
    g: FloatArray,
    g_lower: FloatArray,
    g_upper: FloatArray,
    p: FloatArray,
    f: FloatArray,
    wanted: FloatArray,
    info: FloatArray,
    first: FloatArray,
) -> int:
    r"""Everything a step's stages read, in :math:`u = L^\top\ddot q` (module docstring).

    ``mass`` is read from its lower triangle. ``gains``: :math:`K_p, K_d, k_v, \mu^2, d`, the
    inertia damping's threshold and :math:`\lambda_{max}`; ``params``: :math:`\Delta t, T`, the
    rank tolerance, :math:`\rho`. Writes ``chol`` (:math:`L`), ``inverse_t``
    (:math:`L^{-\top}`), the packed levels ``rows``/``targets`` (:math:`\tilde J`, the lower
    levels, the identity), the constraint rows ``g`` (``2n + k``: :math:`L^{-\top}`, :math:`L`,
    :math:`CL^{-\top}`, each scaled to unit norm) with their bounds per tier
    ``g_lower``/``g_upper`` ``(TIERS, 2n + k)``, the
    first stage's cost ``p``, ``f``, :math:`\ddot x_d` into ``wanted``, its unconstrained
    minimiser into ``first`` and ``info`` ← (:math:`\lambda^2`, :math:`\sigma_{min}`, damper rows
    raised, 1.0 if ``first`` meets the tier-0 constraints). Returns :data:`_READY`,
    :data:`_NOT_FINITE` (``q``, ``v`` or ``motion`` is not finite: nothing written) or
    :data:`_NOT_DEFINITE` (:math:`M` is not positive definite: only ``wanted`` written)."""
    n = mass.shape[0]
    m = jacobian.shape[0]
    lower_count = lower_rows.shape[0]
    k = c.shape[0]
    kp, kd, kv, joint_damping = gains[0], gains[1], gains[2], gains[4]
    threshold, max_damping = gains[5], gains[6]
    dt, time_constant, rank_tolerance, rho = params[0], params[1], params[2], params[3]
    if not (finite_1d(q) and finite_1d(v) and finite_1d(motion)):
        return _NOT_FINITE
    for r in range(m):
        velocity = 0.0
        for j in range(n):
            velocity += jacobian[r, j] * v[j]
        wanted[r] = motion[6 + r] + kd * (motion[3 + r] - velocity) + kp * (motion[r] - position[r])
    if not cholesky(mass, chol):
        return _NOT_DEFINITE
    # L^{-T}: column `col` of L^{-1} by forward substitution, stored as row `col` of L^{-T}
    for col in range(n):
        for i in range(n):
            if i < col:
                inverse_t[col, i] = 0.0
                continue
            total = 1.0 if i == col else 0.0
            for j in range(col, i):
                total -= chol[i, j] * inverse_t[col, j]
            inverse_t[col, i] = total / chol[i, i]
    # the levels in u: J L^{-T}, A_k L^{-T}, the identity
    for r in range(m + lower_count):
        for col in range(n):
            total = 0.0
            for j in range(col + 1):  # L^{-T} is upper triangular
                value = jacobian[r, j] if r < m else lower_rows[r - m, j]
                total += value * inverse_t[j, col]
            rows[r, col] = total
    for r in range(m):
        targets[r] = wanted[r] - drift[r]
    for i in range(lower_count):
        velocity = 0.0
        for j in range(n):
            velocity += lower_rows[i, j] * v[j]
        targets[m + i] = kv * (lower_targets[i] - velocity)
    base = m + lower_count
    for i in range(n):
        for col in range(n):
            rows[base + i, col] = 1.0 if i == col else 0.0
        total = 0.0
        for j in range(i, n):  # (L^T v)_i
            total += chol[j, i] * v[j]
        targets[base + i] = -joint_damping * total
    # the end effector's singular values in u (the damping law) and its null space
    b = np.empty((m, n))
    vectors = np.empty((n, n))
    sigma = np.empty(n)
    right_jacobi(rows[:m], b, vectors, sigma)
    ordered = np.sort(sigma)
    largest = ordered[n - 1]
    sigma_min = ordered[n - m] if m <= n else 0.0
    lam2 = 0.0
    if sigma_min < threshold:
        ratio = sigma_min / threshold
        lam2 = max_damping * max_damping * (1.0 - ratio * ratio)
    floor = max(rank_tolerance * largest, 1e-300)
    for r in range(n):
        total = 0.0
        for i in range(m):
            total += rows[i, r] * targets[i]
        f[r] = -total
        for col in range(n):
            total = 0.0
            for i in range(m):
                total += rows[i, r] * rows[i, col]
            p[r, col] = total + (lam2 if r == col else 0.0)
    for i in range(n):
        if sigma[i] <= floor:
            for r in range(n):
                for col in range(n):
                    p[r, col] += rho * vectors[r, i] * vectors[col, i]
    # the constraint rows: the accelerations, the torques, the damper
    for j in range(n):
        for col in range(n):
            g[j, col] = inverse_t[j, col]
            g[n + j, col] = chol[j, col]
    for i in range(k):
        for col in range(n):
            total = 0.0
            for j in range(col + 1):
                total += c[i, j] * inverse_t[j, col]
            g[2 * n + i, col] = total
    # M^{-1} = L^{-T} (L^{-T})^T; zero torque's acceleration -M^{-1} h; each joint's
    # acceleration range under the torque limits alone, c_j ± r_j
    mass_inverse = np.empty((n, n))
    for r in range(n):
        for col in range(n):
            total = 0.0
            for j in range(max(r, col), n):
                total += inverse_t[r, j] * inverse_t[col, j]
            mass_inverse[r, col] = total
    free_fall = np.empty(n)
    for r in range(n):
        total = 0.0
        reach = 0.0
        for j in range(n):
            total += mass_inverse[r, j] * bias[j]
            reach += abs(mass_inverse[r, j]) * effort[j]
        free_fall[r] = -total
        # tier 1: a position or velocity bound no nearer than half the joint's range
        low, high = _joint_bounds(q[r], v[r], limits[:, r], braking[r], dt)
        low1 = min(low, free_fall[r] + _FEASIBLE_SHARE * reach)
        high1 = max(high, free_fall[r] - _FEASIBLE_SHARE * reach)
        acceleration = limits[4, r]
        g_lower[0, r], g_upper[0, r] = _windowed(low, high, acceleration)
        g_lower[1, r], g_upper[1, r] = _windowed(low1, high1, acceleration)
        g_lower[2, r], g_upper[2, r] = _windowed(-math.inf, math.inf, acceleration)
        g_lower[3, r], g_upper[3, r] = -math.inf, math.inf
        for tier in range(TIERS):
            g_lower[tier, n + r] = -effort[r] - bias[r]
            g_upper[tier, n + r] = effort[r] - bias[r]
    raised = 0
    for i in range(k):
        row = 2 * n + i
        rate = 0.0
        least = 0.0
        start = 0.0
        for j in range(n):
            rate += c[i, j] * v[j]
            least += min(c[i, j] * g_lower[0, j], c[i, j] * g_upper[0, j])
            start += c[i, j] * free_fall[j]
        limit = (bound[i] - rate) / time_constant if bound[i] < math.inf else math.inf
        if limit < least:
            limit = least
            raised += 1
        for tier in range(TIERS):
            g_lower[tier, row] = -math.inf
            g_upper[tier, row] = limit if tier < TIERS - 1 else max(limit, start)
    # each row scaled to unit norm, its bounds with it: the active-set steps are better
    # conditioned (the torque rows are ~10 √kg, the damper's ~0.2)
    for i in range(2 * n + k):
        total = 0.0
        for col in range(n):
            total += g[i, col] * g[i, col]
        if total > 0.0:
            scale = 1.0 / math.sqrt(total)
            for col in range(n):
                g[i, col] *= scale
            for tier in range(TIERS):
                g_lower[tier, i] *= scale
                g_upper[tier, i] *= scale
    info[0] = lam2
    info[1] = sigma_min
    info[2] = raised
    # the first stage's unconstrained minimiser, and whether it meets the tier-0 constraints
    info[3] = 1.0 if _unconstrained(p, f, g, g_lower[0], g_upper[0], first) else 0.0
    return _READY


_setup = compiled(
    numba.int64(
        F8_2D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN,
        F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_2D_IN,
        F8_1D_IN, F8_2D, F8_2D, F8_2D, F8_1D, F8_2D, F8_2D, F8_2D, F8_2D, F8_1D, F8_1D, F8_1D,
        F8_1D,
    ),
    _setup_py,
)  # fmt: skip


def _reduced_py(
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    level: int,
    mu2: float,
    rho: float,
    u: FloatArray,
    basis: FloatArray,
    g: FloatArray,
    g_lower: FloatArray,
    g_upper: FloatArray,
    p: FloatArray,
    f: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
    z: FloatArray,
) -> bool:
    r"""Level ``level``'s stage in :math:`z`, :math:`u = u_{k-1} + Zz` (``Z`` the first
    ``p.shape[0]`` columns of ``basis``): ``p``, ``f`` ← the cost :math:`\lVert\tilde A(u + Zz)
    - \tilde b\rVert^2 + \mu^2\lVert Zz - (u_d - u)\rVert^2 + \rho\lVert z\rVert^2` (:math:`u_d`
    the last level's targets), ``a`` ← :math:`GZ` with bounds shifted by :math:`Gu` (and
    widened to keep :math:`z = 0` feasible exactly; rows scaled to unit norm, those nearly
    orthogonal to :math:`Z` dropped); ``z`` ← the unconstrained minimiser, and True if it meets
    the rows."""
    n = rows.shape[1]
    free = p.shape[0]
    start = ends[level - 1]
    end = ends[level]
    count = end - start
    last = ends.shape[0] - 1
    damping_start = ends[last - 1]
    az = np.empty((count, free))
    residual = np.empty(count)
    for i in range(count):
        total = -targets[start + i]
        for j in range(n):
            total += rows[start + i, j] * u[j]
        residual[i] = total
        for col in range(free):
            value = 0.0
            for j in range(n):
                value += rows[start + i, j] * basis[j, col]
            az[i, col] = value
    for r in range(free):
        total = 0.0
        for i in range(count):
            total += az[i, r] * residual[i]
        pull = 0.0
        for j in range(n):
            pull += basis[j, r] * (targets[damping_start + j] - u[j])
        f[r] = total - mu2 * pull
        for col in range(free):
            total = 0.0
            for i in range(count):
                total += az[i, r] * az[i, col]
            p[r, col] = total + (mu2 + rho if r == col else 0.0)
    for i in range(g.shape[0]):
        gu = 0.0
        for j in range(n):
            gu += g[i, j] * u[j]
        total = 0.0
        for col in range(free):
            value = 0.0
            for j in range(n):
                value += g[i, j] * basis[j, col]
            a[i, col] = value
            total += value * value
        low = min(g_lower[i] - gu, 0.0)
        high = max(g_upper[i] - gu, 0.0)
        # the rows of G are of unit norm: one nearly orthogonal to the free directions is
        # dropped (zeroed: its bounds contain 0), the others scaled to unit norm again
        norm = math.sqrt(total)
        scale = 0.0 if norm <= _NEGLIGIBLE_ROW else 1.0 / norm
        for col in range(free):
            a[i, col] *= scale
        a_lower[i] = low * scale if scale > 0.0 else low
        a_upper[i] = high * scale if scale > 0.0 else high
    return _unconstrained(p, f, a, a_lower, a_upper, z)


_reduced = compiled(
    numba.boolean(
        F8_2D_IN, F8_1D_IN, I8_1D_IN, numba.int64, numba.float64, numba.float64, F8_1D_IN,
        F8_2D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_2D, F8_1D, F8_2D, F8_1D, F8_1D, F8_1D,
    ),
    _reduced_py,
)  # fmt: skip


def _null_bases_py(
    rows: FloatArray,
    ends: npt.NDArray[np.int64],
    rank_tolerance: float,
    bases: FloatArray,
    free: npt.NDArray[np.int64],
) -> None:
    """``bases[k]``, ``free[k]`` ← :func:`~ivr_pin.control.stack_qp_kernels.null_basis` of each
    level ``k > 0`` (``free[0]`` ← 0): the bases do not depend on the stages' answers, so one
    call makes them all."""
    free[0] = 0
    for level in range(1, ends.shape[0]):
        free[level] = null_basis(rows, ends, level, rank_tolerance, bases[level])


_null_bases = compiled(
    numba.void(F8_2D_IN, I8_1D_IN, numba.float64, numba.float64[:, :, :], numba.int64[:]),
    _null_bases_py,
)


def _weighted_py(
    rows: FloatArray,
    targets: FloatArray,
    ends: npt.NDArray[np.int64],
    weights: FloatArray,
    lam2: float,
    mu2: float,
    p: FloatArray,
    f: FloatArray,
) -> None:
    r"""``p``, ``f`` ← the weighted QP's cost (module docstring): :math:`\sum_k w_k\tilde
    A_k^\top\tilde A_k` plus the dampings on the diagonal, and the linear term."""
    n = rows.shape[1]
    levels = ends.shape[0]
    damping_start = ends[levels - 2]
    diagonal = weights[0] * lam2
    pull = 0.0
    for level in range(1, levels - 1):
        if has_nonzero(rows, ends[level - 1], ends[level]):
            diagonal += weights[level] * mu2
            pull += weights[level] * mu2
    for r in range(n):
        f[r] = -pull * targets[damping_start + r]
        for col in range(n):
            p[r, col] = diagonal if r == col else 0.0
    start = 0
    for level in range(levels):
        end = ends[level]
        w = weights[level]
        for i in range(start, end):
            for r in range(n):
                value = w * rows[i, r]
                if value != 0.0:
                    f[r] -= value * targets[i]
                    for col in range(n):
                        p[r, col] += value * rows[i, col]
        start = end


_weighted = compiled(
    numba.void(F8_2D_IN, F8_1D_IN, I8_1D_IN, F8_1D_IN, numba.float64, numba.float64, F8_2D, F8_1D),
    _weighted_py,
)


def _finish_py(
    chol: FloatArray,
    inverse_t: FloatArray,
    bias: FloatArray,
    jacobian: FloatArray,
    u: FloatArray,
    first: FloatArray,
    effort: FloatArray,
    wanted: FloatArray,
    lam2: float,
    out: FloatArray,
) -> None:
    r"""``out`` ``(3n + 8)`` ← the command of the answer ``u`` (the first stage's ``first``):
    :math:`\tau` clipped, task :math:`Lu_1 + h`, secondary, :math:`\ddot x_d`,
    :math:`JM^{-1}\,\text{secondary}`, :math:`\lambda^2`, saturated (1.0 or 0.0)."""
    n = chol.shape[0]
    m = jacobian.shape[0]
    saturated = False
    for r in range(n):
        raw = bias[r]
        task = bias[r]
        for j in range(r + 1):
            raw += chol[r, j] * u[j]
            task += chol[r, j] * first[j]
        limited = min(max(raw, -effort[r]), effort[r])
        saturated = saturated or abs(raw) >= effort[r] * (1.0 - SATURATION)
        out[r] = limited
        out[n + r] = task
        out[2 * n + r] = limited - task
    # M^{-1} s = L^{-T} (L^{-T})^T s
    inner = np.empty(n)
    for i in range(n):
        total = 0.0
        for j in range(i + 1):
            total += inverse_t[j, i] * out[2 * n + j]
        inner[i] = total
    accel = np.empty(n)
    for i in range(n):
        total = 0.0
        for j in range(i, n):
            total += inverse_t[i, j] * inner[j]
        accel[i] = total
    for r in range(m):
        out[3 * n + r] = wanted[r]
        total = 0.0
        for j in range(n):
            total += jacobian[r, j] * accel[j]
        out[3 * n + m + r] = total
    out[3 * n + 2 * m] = lam2
    out[3 * n + 2 * m + 1] = 1.0 if saturated else 0.0


_finish = compiled(
    numba.void(
        F8_2D_IN, F8_2D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN, F8_1D_IN,
        numba.float64, F8_1D,
    ),
    _finish_py,
)  # fmt: skip


def _safe_py(
    mass: FloatArray,
    bias: FloatArray,
    v: FloatArray,
    joint_damping: float,
    effort: FloatArray,
    wanted: FloatArray,
    lam2: float,
    out: FloatArray,
) -> None:
    r"""``out`` ← the safe command :math:`\tau = h - dM\dot q`, clipped (``mass`` read from its
    lower triangle), all of it as ``task``."""
    n = mass.shape[0]
    m = wanted.shape[0]
    saturated = False
    for r in range(n):
        raw = bias[r]
        for j in range(n):
            raw -= joint_damping * mass[max(r, j), min(r, j)] * v[j]
        limited = min(max(raw, -effort[r]), effort[r])
        saturated = saturated or abs(raw) >= effort[r] * (1.0 - SATURATION)
        out[r] = limited
        out[n + r] = limited
        out[2 * n + r] = 0.0
    for r in range(m):
        out[3 * n + r] = wanted[r]
        out[3 * n + m + r] = 0.0
    out[3 * n + 2 * m] = lam2
    out[3 * n + 2 * m + 1] = 1.0 if saturated else 0.0


_safe = compiled(
    numba.void(
        F8_2D_IN, F8_1D_IN, F8_1D_IN, numba.float64, F8_1D_IN, F8_1D_IN, numba.float64, F8_1D
    ),
    _safe_py,
)


# --- the controller -----------------------------------------------------------------------------


def _positive(value: object, name: str, unit: str) -> float:
    if isinstance(value, bool) or not (isinstance(value, int | float) and 0 < value < math.inf):
        raise InputError(f"{name} must be a finite number > 0 ({unit}); got {value!r}")
    return float(value)


def _vector(value: npt.ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` as a float64 array of ``(size,)`` (taken as it is when it already is one);
    finiteness is left to the setup kernel."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (size,):
        return value
    return float_array(value, (size,), name)


class _Buffers:
    """A step's arrays for one stack shape (lower levels' rows, damper rows)."""

    def __init__(self, n: int, m: int, lower_shape: tuple[int, ...], k: int) -> None:
        lower = sum(lower_shape)
        self.lower_rows = np.empty((lower, n))
        self.lower_targets = np.empty(lower)
        total = m + lower + n
        self.rows = np.empty((total, n))
        self.targets = np.empty(total)
        self.ends = np.cumsum((m, *lower_shape, n)).astype(np.int64)
        self.bases = np.empty((len(self.ends), n, n))
        self.free = np.empty(len(self.ends), dtype=np.int64)
        self.first = np.empty(n)
        self.g = np.empty((2 * n + k, n))
        self.g_lower = np.empty((TIERS, 2 * n + k))
        self.g_upper = np.empty((TIERS, 2 * n + k))


class TorqueQP:
    r"""The end effector, lower levels and the self-motion's damping as QPs over :math:`\ddot q`
    (strict or weighted), within the effort limits, the joint limits and the given
    inequalities; the maths are in this module's docstring. :meth:`step` takes what
    :meth:`OperationalSpaceController.step
    <ivr_pin.control.operational_space.OperationalSpaceController.step>` takes, and the
    velocity-level inequalities.

    Args:
        arm: the robot's model.
        frame: the controlled frame (its origin's position).
        gains: ``None`` takes :class:`OperationalSpaceGains`' defaults (its ``level_damping`` is
            the lower levels' :math:`\mu`, its ``joint_damping`` the last level's :math:`d`).
        strict: one QP per level (True) or one weighted QP.
        solver: a name in :data:`~ivr_pin.control.stage_solvers.STAGE_SOLVERS`.
        weights: the weighted QP's :math:`w_k` (dimensionless), > 0, at least one per level,
            the damping level included.
        effort_limit: ``(n,)`` N m; ``None`` takes the URDF's.
        limits: the joints' limits; ``None`` takes the arm's.
        dt: s, the control step the velocity limits are kept over.
        braking: rad/s², the position limits' braking deceleration, one number or one per
            joint; ``None``: the limits' acceleration limits if set, else
            :data:`DEFAULT_BRAKING`.
        time_constant: :math:`T`, s, of the inequalities (module docstring).
        regularisation: :math:`\rho`, 1/kg.
        rank_tolerance: relative size below which a singular value counts as zero.
        settings: the solver's settings (``stage_solver``'s ``settings``).

    Raises:
        InputError: an unknown solver, bad weights, limits or numbers.
        UnknownFrameError: ``frame`` is not a frame of the model.
    """

    def __init__(
        self,
        arm: ArmModel,
        frame: str = "end_effector",
        gains: OperationalSpaceGains | None = None,
        *,
        strict: bool = True,
        solver: str = "daqp",
        weights: Sequence[float] = DEFAULT_WEIGHTS,
        effort_limit: npt.ArrayLike | None = None,
        limits: JointLimits | None = None,
        dt: float = DEFAULT_DT,
        braking: float | Sequence[float] | None = None,
        time_constant: float = TIME_CONSTANT,
        regularisation: float = REGULARISATION,
        rank_tolerance: float = RANK_TOLERANCE,
        settings: Mapping[str, Any] | None = None,
    ) -> None:
        if solver not in STAGE_SOLVERS:
            raise InputError(
                f"unknown QP solver {solver!r}; the available ones are {list(STAGE_SOLVERS)}"
            )
        if gains is not None and not isinstance(gains, OperationalSpaceGains):
            raise InputError(f"gains must be OperationalSpaceGains; got {type(gains).__name__}")
        if limits is not None and not isinstance(limits, JointLimits):
            raise InputError(f"limits must be JointLimits; got {type(limits).__name__}")
        n = arm.nq
        self.arm = arm
        self.frame = frame
        self._frame_id = arm.frame_id(frame)
        self.gains = OperationalSpaceGains() if gains is None else gains
        self.strict = bool(strict)
        self.solver = solver
        self.settings = dict(settings or {})
        values = tuple(weights)
        if not values or any(
            isinstance(w, bool) or not (isinstance(w, int | float) and 0 < w < math.inf)
            for w in values
        ):
            raise InputError(f"weights must be finite numbers > 0, one per level; got {weights!r}")
        self.weights = tuple(float(w) for w in values)
        self._weights = np.array(self.weights)
        limit = np.array(arm.effort_limit if effort_limit is None else effort_limit, dtype=float)
        if limit.shape != (n,) or not (np.isfinite(limit).all() and (limit > 0).all()):
            raise InputError(f"effort_limit must be {n} finite numbers > 0 (N m); got {limit!r}")
        self.effort_limit: FloatArray = limit
        self.limits = JointLimits.from_arm(arm) if limits is None else limits
        if len(self.limits.lower) != n:
            raise InputError(f"limits must be for {n} joints; got {len(self.limits.lower)}")
        self.dt = time_step(dt)
        self.time_constant = _positive(time_constant, "time_constant", "s")
        if isinstance(regularisation, bool) or not (
            isinstance(regularisation, int | float) and 0 < regularisation < math.inf
        ):
            raise InputError(f"regularisation must be a finite number > 0; got {regularisation!r}")
        self.regularisation = float(regularisation)
        if isinstance(rank_tolerance, bool) or not (
            isinstance(rank_tolerance, int | float) and 0 <= rank_tolerance < 1
        ):
            raise InputError(f"rank_tolerance must be a number in [0, 1); got {rank_tolerance!r}")
        self.rank_tolerance = float(rank_tolerance)
        if braking is None:
            accel = self.limits.acceleration
            brakes = np.array(accel if accel is not None else (DEFAULT_BRAKING,) * n, dtype=float)
        elif isinstance(braking, int | float) and not isinstance(braking, bool):
            brakes = np.full(n, _positive(braking, "braking", "rad/s²"))
        else:
            try:
                brakes = np.array(braking, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"braking must be numbers (rad/s²); got {braking!r}") from None
        if brakes.shape != (n,) or not (np.isfinite(brakes).all() and (brakes > 0).all()):
            raise InputError(
                f"braking must be one or {n} finite numbers > 0 (rad/s²); got {braking!r}"
            )
        self.braking: FloatArray = brakes
        g = self.gains
        self._gains = g.packed()
        self._mu2 = g.level_damping * g.level_damping
        self._params = np.array(
            [self.dt, self.time_constant, self.rank_tolerance, self.regularisation]
        )
        self._limits = limits_array(self.limits)
        self.solver_failures = 0
        """Steps whose first stage did not solve (the safe command was sent), or a later stage
        (the levels above were)."""
        self.partial_steps = 0
        """Steps whose later stage (or weighted QP) did not solve: the levels above were sent."""
        self.relaxed_steps = 0
        """Steps whose constraints were relaxed to a tier above 0 (module docstring)."""
        self.relaxed_rows = 0
        """Damper rows raised to what the acceleration bounds allow, over all steps."""
        self.last_tier = 0
        """The constraints' tier of the last step."""
        self.last_status = ""
        """The last step's status: ``"solved"``, or which stage failed and why."""
        # pinocchio's own workspace, and the step's buffers
        self._data = arm.model.createData()
        self._zero3 = np.zeros(3)
        self._motion = np.empty(9)
        self._chol = np.empty((n, n))
        self._inverse_t = np.empty((n, n))
        self._p = np.empty((n, n))
        self._f = np.empty(n)
        self._wanted = np.empty(3)
        self._info = np.empty(4)
        self._no_rows = np.zeros((0, n))
        self._no_target = np.zeros(0)
        self._buffers: dict[tuple[tuple[int, ...], int], _Buffers] = {}
        self._reduced_buffers: dict[tuple[int, int], tuple[FloatArray, ...]] = {}
        self._solvers: dict[tuple[int, int, int], StageSolver] = {}
        self._unbounded = (np.full(n, -np.inf), np.full(n, np.inf))

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
        lower_levels: Sequence[TaskLevel] = (),
        inequalities: LinearInequalities | None = None,
    ) -> TorqueCommand:
        """The torques for the state ``q`` (rad), ``v`` (rad/s) and the target.

        Args:
            q, v: ``(n,)`` the joints' angles and velocities.
            target: ``(3,)`` m, the frame's wanted position (root frame).
            target_velocity, target_acceleration: ``(3,)`` m/s and m/s², the target's motion
                (feedforward); ``None``: zero.
            lower_levels: velocity-level tasks below the end effector, highest first.
            inequalities: :math:`C\\dot q \\le d` (velocity level), hard at every stage;
                ``None``: none.

        Raises:
            InputError: a wrong shape or a non-finite entry; a level or inequalities with the
                wrong number of columns; a weighted stack longer than ``weights``. (A solver
                failure does not raise: see the module docstring.)
        """
        n = self.arm.nq
        qs = _vector(q, n, "q")
        vs = _vector(v, n, "v")
        motion = self._motion
        motion[:3] = _vector(target, 3, "target")
        motion[3:6] = (
            self._zero3
            if target_velocity is None
            else _vector(target_velocity, 3, "target_velocity")
        )
        motion[6:] = (
            self._zero3
            if target_acceleration is None
            else _vector(target_acceleration, 3, "target_acceleration")
        )
        if lower_levels:
            check_stack(lower_levels, n)
            shape = tuple(level.matrix.shape[0] for level in lower_levels)
        else:
            shape = ()
        if inequalities is None:
            c, bound = self._no_rows, self._no_target
        else:
            if not isinstance(inequalities, LinearInequalities):
                raise InputError(
                    f"inequalities must be LinearInequalities; got {type(inequalities).__name__}"
                )
            if inequalities.matrix.shape[1] != n:
                raise InputError(
                    f"inequalities have {inequalities.matrix.shape[1]} columns; the controller "
                    f"has {n} joints"
                )
            c, bound = inequalities.matrix, inequalities.bound
        levels = len(shape) + 2
        if not self.strict and levels > len(self.weights):
            raise InputError(
                f"a stack of {levels} levels (the end effector, {len(shape)} lower, the "
                f"damping) needs as many weights; got {self.weights}"
            )
        k = c.shape[0]
        buffers = self._buffers.get((shape, k))
        if buffers is None:
            buffers = _Buffers(n, 3, shape, k)
            self._buffers[(shape, k)] = buffers
        lower_rows, lower_targets = buffers.lower_rows, buffers.lower_targets
        start = 0
        for level in lower_levels:
            end = start + level.matrix.shape[0]
            lower_rows[start:end] = level.matrix
            lower_targets[start:end] = level.target
            start = end
        mass, bias, position, jacobian, drift = frame_dynamics(
            self.arm.model, self._data, self._frame_id, qs, vs
        )
        info = self._info
        rows, targets, ends, g = buffers.rows, buffers.targets, buffers.ends, buffers.g
        code = _setup(
            mass, bias, jacobian, drift, position, motion, qs, vs, self._gains, self._limits,
            self.braking, self.effort_limit, self._params, lower_rows, lower_targets, c, bound,
            self._chol, self._inverse_t, rows, targets, g, buffers.g_lower, buffers.g_upper,
            self._p, self._f, self._wanted, info, buffers.first,
        )  # fmt: skip
        if code == _NOT_FINITE:
            self._refuse(q, v, target, target_velocity, target_acceleration)
        if code == _NOT_DEFINITE:
            return self._safe(mass, bias, vs, 0.0, "the mass matrix is not positive definite")
        lam2 = float(info[0])
        self.relaxed_rows += int(info[2])
        lower_free, upper_free = self._unbounded
        first: FloatArray | None = buffers.first if info[3] > 0.0 else None
        status = "solved"
        tier = 0
        while first is None and tier < TIERS:
            answer = self._solver(0, n, g.shape[0]).solve(
                self._p, self._f, lower_free, upper_free, g, buffers.g_lower[tier],
                buffers.g_upper[tier],
            )  # fmt: skip
            first, status = answer.x, answer.status
            tier += first is None
        self.last_tier = tier
        if first is None:
            return self._safe(mass, bias, vs, lam2, f"level 1: {status}")
        self.relaxed_steps += tier > 0
        g_lower, g_upper = buffers.g_lower[tier], buffers.g_upper[tier]
        self.last_status = "solved"
        if self.strict:
            u = self._strict(first, buffers, g_lower, g_upper)
        else:
            u = self._weighted_answer(first, rows, targets, ends, g, g_lower, g_upper, lam2)
        out = np.empty(3 * n + 8)
        _finish(
            self._chol, self._inverse_t, bias, jacobian, u, first, self.effort_limit,
            self._wanted, lam2, out,
        )  # fmt: skip
        return self._command(out)

    def _solve(
        self,
        stage: int,
        p: FloatArray,
        f: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        a: FloatArray,
        a_lower: FloatArray,
        a_upper: FloatArray,
    ) -> tuple[FloatArray | None, str]:
        """One stage: its unconstrained minimiser where that meets the constraints, the
        solver's answer otherwise (``None`` and the status where it fails)."""
        x = np.empty(p.shape[0])
        if _unconstrained(p, f, a, a_lower, a_upper, x):
            return x, "solved"
        answer = self._solver(stage, p.shape[0], a.shape[0]).solve(
            p, f, lower, upper, a, a_lower, a_upper
        )
        return answer.x, answer.status

    def _strict(
        self, first: FloatArray, buffers: _Buffers, g_lower: FloatArray, g_upper: FloatArray
    ) -> FloatArray:
        """The lower stages, each in the null space of the levels above it."""
        u = first.copy()
        rows, targets, ends, g = buffers.rows, buffers.targets, buffers.ends, buffers.g
        bases, frees = buffers.bases, buffers.free
        _null_bases(rows, ends, self.rank_tolerance, bases, frees)
        count = ends.shape[0]
        m = g.shape[0]
        for level in range(1, count):
            free = int(frees[level])
            if free == SKIP:
                continue
            basis = bases[level]
            p, f, a, a_lower, a_upper, lower_free, upper_free, z = self._reduced(free, m)
            # the last level (the identity) needs neither damping nor regularisation
            last = level == count - 1
            mu2, rho = (0.0, 0.0) if last else (self._mu2, self.regularisation)
            if not _reduced(
                rows, targets, ends, level, mu2, rho, u, basis, g, g_lower, g_upper, p, f, a,
                a_lower, a_upper, z,
            ):  # fmt: skip
                answer = self._solver(level, free, m).solve(
                    p, f, lower_free, upper_free, a, a_lower, a_upper
                )
                if answer.x is None:
                    # the levels above stand: a lower level's failure costs it and those below
                    self.solver_failures += 1
                    self.partial_steps += 1
                    self.last_status = f"level {level + 1}: {answer.status}"
                    return u
                z = answer.x
            step_along(basis, z, u)
        return u

    def _weighted_answer(
        self,
        first: FloatArray,
        rows: FloatArray,
        targets: FloatArray,
        ends: npt.NDArray[np.int64],
        g: FloatArray,
        g_lower: FloatArray,
        g_upper: FloatArray,
        lam2: float,
    ) -> FloatArray:
        """The weighted QP's answer on the first stage's tier (the first stage's if it fails)."""
        p, f = self._p, self._f  # the first stage's cost is spent
        _weighted(rows, targets, ends, self._weights, lam2, self._mu2, p, f)
        lower_free, upper_free = self._unbounded
        u, status = self._solve(1, p, f, lower_free, upper_free, g, g_lower, g_upper)
        if u is None:
            self.solver_failures += 1
            self.partial_steps += 1
            self.last_status = f"weighted: {status}"
            return first
        return u

    def _refuse(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None,
        target_acceleration: npt.ArrayLike | None,
    ) -> None:
        """Raise the InputError that names the non-finite input."""
        n = self.arm.nq
        finite_array(q, (n,), "q")
        finite_array(v, (n,), "v")
        finite_array(target, (3,), "target")
        for value, name in (
            (target_velocity, "target_velocity"),
            (target_acceleration, "target_acceleration"),
        ):
            if value is not None:
                finite_array(value, (3,), name)
        raise InputError("the state or the target is not finite")  # pragma: no cover

    def _safe(
        self, mass: FloatArray, bias: FloatArray, v: FloatArray, lam2: float, status: str
    ) -> TorqueCommand:
        self.solver_failures += 1
        self.last_status = status
        out = np.empty(3 * self.arm.nq + 8)
        _safe(mass, bias, v, self.gains.joint_damping, self.effort_limit, self._wanted, lam2, out)
        return self._command(out)

    def _command(self, out: FloatArray) -> TorqueCommand:
        n = self.arm.nq
        return TorqueCommand(
            tau=out[:n],
            task=out[n : 2 * n],
            secondary=out[2 * n : 3 * n],
            task_acceleration=out[3 * n : 3 * n + 3],
            secondary_acceleration=out[3 * n + 3 : 3 * n + 6],
            saturated=bool(out[3 * n + 7] > 0.0),
            damping=float(out[3 * n + 6]),
        )

    def _solver(self, stage: int, n: int, m: int) -> StageSolver:
        key = (stage, n, m)
        found = self._solvers.get(key)
        if found is None:
            found = stage_solver(self.solver, n, m, settings=self.settings)
            self._solvers[key] = found
        return found

    def _reduced(self, free: int, m: int) -> tuple[FloatArray, ...]:
        """A reduced stage's buffers: ``P``, ``f``, ``A``, its bounds, the variables' bounds,
        the unconstrained minimiser."""
        key = (free, m)
        found = self._reduced_buffers.get(key)
        if found is None:
            found = (
                np.empty((free, free)), np.empty(free), np.empty((m, free)), np.empty(m),
                np.empty(m), np.full(free, -np.inf), np.full(free, np.inf), np.empty(free),
            )  # fmt: skip
            self._reduced_buffers[key] = found
        return found
