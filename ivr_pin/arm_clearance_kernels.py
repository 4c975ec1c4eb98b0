r"""The compiled broad phase of :class:`~ivr_pin.arm_clearance.ArmBoxClearance`: the geometry
placements, the spheres' exact signed distances and a lower bound on every other shape's.

One call of :func:`broad_phase` per evaluation does, in the base frame (m):

1. **Kinematics.** Each joint's placement :math:`{}^oM_j = {}^oM_{p(j)}\,M^{0}_j\,M_j(q_j)`
   (Pinocchio's ``forwardKinematics``: the parent's placement, the joint's fixed placement, its
   motion), for revolute and prismatic joints about or along any axis; then each geometry's
   :math:`{}^oM_g = {}^oM_{j(g)}\,M_g` (``updateGeometryPlacements``). Other joint types are
   placed by Pinocchio instead (the caller fills ``frames`` and passes ``kinematics=False``).
2. **Spheres, exactly.** A sphere (centre :math:`c`, radius :math:`r`) against the box
   (signed distance field :math:`\phi_B`) is :math:`\phi_B(c) - r`. It is computed as coal
   computes it (``boxSphereDistance`` in coal's ``narrowphase/details.h``, the closed form of
   Ericson's *Real-Time Collision Detection*), so that the distance, the witness points and the
   normal are coal's, with the same choice of face where the centre is inside the box (the
   nearest face, the first axis on a tie, the positive side at a coordinate of zero).
3. **Other shapes, a lower bound.** For convex :math:`A`, :math:`B` and any unit :math:`n`,

   .. math::  g(n) = -\bigl(h_A(n) + h_B(-n)\bigr) \le d_s(A, B)

   (:math:`h` the support function; the maximum over :math:`n` *is* the signed distance, apart
   or overlapping). Where the shape's axis segment is apart from the box, :math:`g` is taken at
   the direction between their closest points (found exactly: the squared distance along the
   segment is convex and piecewise quadratic, its slope piecewise linear between the at most
   six crossings of the box's slabs), where a capsule's :math:`g` is its distance and a
   cylinder's no less; where the segment meets the box, the largest :math:`g` over the
   separating-axis candidates of a segment and a box (the box's face normals, the shape's
   axis, their cross products, both signs) is the bound.
   Cylinders (:math:`h = n\cdot c + \ell |n\cdot u| + r\sqrt{1 - (n\cdot u)^2}`) and capsules
   (:math:`h = n\cdot c + \ell |n\cdot u| + r`), half length :math:`\ell` along the axis
   :math:`u`, are bounded so; any other shape by its bounding sphere (a subset's signed distance
   is never smaller).

The caller then runs coal only on the shapes whose bound is within reach of the answer it wants
(:data:`~ivr_pin.arm_clearance.PRUNE_MARGIN`); :func:`broad_phase` returns them, least bound
first.
"""

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

from ivr_pin.joint_vectors import FloatArray

ROOT, REVOLUTE, PRISMATIC = 0, 1, 2
"""Joint kinds (``joints[:, 0]``): the root (fixed at the identity), a revolute joint about
its axis, a prismatic one along it."""
SPHERE, CYLINDER, CAPSULE, BOUNDED = 1, 2, 3, 4
"""Geometry kinds (``geoms[:, 0]``): measured exactly (a sphere), bounded by its support
function (a cylinder, a capsule) or by its bounding sphere (any other shape)."""

JOINT_COLUMNS = 18
"""``joints`` (nj, 18): kind, parent, index in q, axis (3), the fixed placement R (9, row by
row) and t (3)."""
GEOM_COLUMNS = 16
"""``geoms`` (ng, 16): kind, parent joint, placement on it R (9) and t (3), radius (the
sphere's, cylinder's or capsule's; the bounding sphere's), half length (cylinders, capsules;
for a bounded shape, unused: its placement puts the bounding sphere's centre at t)."""
FRAME_COLUMNS = 12
"""``frames`` (nj, 12): each joint's placement in the base frame, R (9, row by row), t (3)."""
OUT_VALUE = 0
"""``out`` column: the exact signed distance (spheres) or a lower bound on it, m."""
OUT_EXACT = 1
"""``out`` column: 1.0 where the value is exact."""
OUT_ARM = 2
"""``out`` columns 2–4: the witness point on the sphere, m."""
OUT_BOX = 5
"""``out`` columns 5–7: the witness point on the box, m."""
OUT_NORMAL = 8
"""``out`` columns 8–10: the unit normal from the arm to the box."""
OUT_ROTATION = 11
"""``out`` columns 11–19: the geometry's placement in the base frame, R row by row."""
OUT_TRANSLATION = 20
"""``out`` columns 20–22: its t, m."""
OUT_COLUMNS = 23
SCRATCH_SIZE = 32
"""The floats of work space :func:`broad_phase` needs."""

PRUNE_MARGIN = 1e-5
"""m. A shape whose lower bound exceeds the distance sought by more than this is not measured
by coal: far more than coal's own error (GJK's 3e-8 m below the truth, EPA's 1e-7 m
tolerance), so the pruned shape could not have answered less."""
ROTATION_TOLERANCE = 1e-9
"""How far from orthonormal (max-abs of RᵀR − I) a box rotation may be, and det R from 1."""
MAX_EXTENT = 1e100
"""m: the largest box centre coordinate and half size measured. Coal's GJK squares
coordinates: beyond about 1e154 m it answers 0 (a box 1e200 m away "touching" the arm)."""

OK, BAD_Q, BAD_CENTRE, BAD_ROTATION = 0, 1, 2, 3
""":func:`broad_phase`'s status: done, or which input was not finite (or not a rotation)."""

_Function = TypeVar("_Function", bound=Callable[..., Any])


def _inline(function: _Function) -> _Function:
    """A helper, inlined into the kernel that calls it (numba's IR inlining: called as a
    function, each array argument's reference counting cost the broad phase about 1 µs of its
    2–3)."""
    return cast(_Function, numba.njit(inline="always", error_model="numpy")(function))


@_inline
def _place(parent: FloatArray, local: FloatArray, out: FloatArray) -> None:
    """``out`` (R 9, t 3) ← ``parent`` ∘ ``local`` (each R 9 row by row, t 3)."""
    for i in range(3):
        p0, p1, p2 = parent[3 * i], parent[3 * i + 1], parent[3 * i + 2]
        for j in range(3):
            out[3 * i + j] = p0 * local[j] + p1 * local[3 + j] + p2 * local[6 + j]
        out[9 + i] = p0 * local[9] + p1 * local[10] + p2 * local[11] + parent[9 + i]


@_inline
def _finite(values: FloatArray) -> bool:
    for value in values:  # noqa: SIM110 (numba compiles loops, not generators)
        if not math.isfinite(value):
            return False
    return True


@_inline
def _is_rotation(r: FloatArray, tolerance: float) -> bool:
    """Finite, orthonormal (max-abs of RᵀR − I ≤ tolerance) and det R within tolerance of 1."""
    for i in range(3):
        for j in range(3):
            if not math.isfinite(r[i, j]):
                return False
    for i in range(3):
        for j in range(3):
            dot = r[0, i] * r[0, j] + r[1, i] * r[1, j] + r[2, i] * r[2, j]
            if not abs(dot - (1.0 if i == j else 0.0)) <= tolerance:
                return False
    det = (
        r[0, 0] * (r[1, 1] * r[2, 2] - r[1, 2] * r[2, 1])
        - r[0, 1] * (r[1, 0] * r[2, 2] - r[1, 2] * r[2, 0])
        + r[0, 2] * (r[1, 0] * r[2, 1] - r[1, 1] * r[2, 0])
    )
    return bool(abs(det - 1.0) <= tolerance)


@_inline
def _sphere(
    centre: FloatArray,
    radius: float,
    box_centre: FloatArray,
    rotation: FloatArray,
    half: FloatArray,
    row: FloatArray,
    scratch: FloatArray,
) -> None:
    """The sphere's signed distance from the box, witness points and normal into ``row``
    (columns :data:`OUT_VALUE` to :data:`OUT_NORMAL`), as coal's ``boxSphereDistance``
    computes them, with the arm (the sphere) first; ``scratch``: 9 floats of work space."""
    local = scratch[0:3]  # the centre in the box's frame
    for i in range(3):
        local[i] = (
            rotation[0, i] * (centre[0] - box_centre[0])
            + rotation[1, i] * (centre[1] - box_centre[1])
            + rotation[2, i] * (centre[2] - box_centre[2])
        )
    on_box = scratch[3:6]  # the box's point nearest the centre, or the centre inside it
    for k in range(3):
        on_box[k] = box_centre[k]
    outside = False
    axis = -1
    least = math.inf
    for i in range(3):
        if local[i] < -half[i]:
            along = -half[i]
            outside = True
        elif local[i] > half[i]:
            along = half[i]
            outside = True
        else:
            along = local[i]
            face = half[i] - abs(local[i])
            if not outside and face < least:  # the nearest face, the first on a tie
                axis, least = i, face
        for k in range(3):
            on_box[k] += along * rotation[k, i]
    away = scratch[6:9]  # from the box to the sphere, unit
    if outside:
        a0 = on_box[0] - centre[0]
        a1 = on_box[1] - centre[1]
        a2 = on_box[2] - centre[2]
        gap = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        distance = gap - radius
        away[0], away[1], away[2] = a0 / -gap, a1 / -gap, a2 / -gap
    else:  # the centre inside: out through the nearest face
        sign = 1.0 if local[axis] >= 0.0 else -1.0
        for k in range(3):
            away[k] = sign * rotation[k, axis]
        distance = -least - radius
    row[OUT_VALUE] = distance
    row[OUT_EXACT] = 1.0
    for k in range(3):
        on_sphere = centre[k] - radius * away[k]
        row[OUT_ARM + k] = on_sphere
        if not outside or distance <= 0.0:  # overlapping: the box's deepest point
            on_box[k] = on_sphere - distance * away[k]
        row[OUT_BOX + k] = on_box[k]
        row[OUT_NORMAL + k] = -away[k]


@_inline
def _gap(
    n: FloatArray,
    offset: FloatArray,
    axis: FloatArray,
    half_length: float,
    radius: float,
    cylinder: bool,
    rotation: FloatArray,
    half: FloatArray,
) -> float:
    """max(g(n), g(-n)), g(n) = -(h_A(n) + h_B(-n)), for a cylinder or capsule A (centre
    ``offset`` from the box's, unit ``axis``) and the box B, at a unit vector n: only the
    centres' term n·offset changes sign with n."""
    along = n[0] * axis[0] + n[1] * axis[1] + n[2] * axis[2]
    value = abs(n[0] * offset[0] + n[1] * offset[1] + n[2] * offset[2])
    value -= half_length * abs(along)
    if cylinder:
        value -= radius * math.sqrt(max(1.0 - along * along, 0.0))
    else:
        value -= radius
    for k in range(3):
        value -= half[k] * abs(
            n[0] * rotation[0, k] + n[1] * rotation[1, k] + n[2] * rotation[2, k]
        )
    return float(value)


@_inline
def _slope(local: FloatArray, step: FloatArray, half: FloatArray, t: float) -> float:
    """Half the derivative in t of the squared distance of local + t·step from the box."""
    value = 0.0
    for k in range(3):
        p = local[k] + t * step[k]
        value += step[k] * (p - min(max(p, -half[k]), half[k]))
    return value


@_inline
def _closest_on_segment(
    local: FloatArray, step: FloatArray, half: FloatArray, crossings: FloatArray
) -> float:
    """The t in [-1, 1] where local + t·step is closest to the box [-half, half] (its own
    frame): the zero of the slope, which is nondecreasing and linear between the crossings of
    the slabs |p_k| = half_k (``crossings``: 7 floats of work space)."""
    start = _slope(local, step, half, -1.0)
    if start >= 0.0:
        return -1.0
    count = 0
    for k in range(3):
        if step[k] != 0.0:
            for side in (-half[k], half[k]):
                crossing = (side - local[k]) / step[k]
                if -1.0 < crossing < 1.0:
                    crossings[count] = crossing
                    count += 1
    crossings[count] = 1.0
    count += 1
    for k in range(1, count):  # insertion sort: at most 7
        value = crossings[k]
        i = k
        while i > 0 and crossings[i - 1] > value:
            crossings[i] = crossings[i - 1]
            i -= 1
        crossings[i] = value
    previous = -1.0
    for k in range(count):
        t = crossings[k]
        value = _slope(local, step, half, t)
        if value >= 0.0:
            return float(previous + (t - previous) * start / (start - value))
        previous, start = t, value
    return 1.0


@_inline
def _axis_bound(
    centre: FloatArray,
    axis: FloatArray,
    half_length: float,
    radius: float,
    cylinder: bool,
    box_centre: FloatArray,
    rotation: FloatArray,
    half: FloatArray,
    scratch: FloatArray,
) -> float:
    """A lower bound on the signed distance of a cylinder or capsule and the box: g(n) at the
    direction between the closest points of its axis segment and the box where they are apart,
    else the largest g(n) over the separating-axis candidates (every vector in the base frame);
    ``scratch``: 19 floats of work space."""
    offset = scratch[0:3]
    local = scratch[3:6]  # the segment's centre in the box's frame
    step = scratch[6:9]  # its half extent ℓu in the box's frame
    n = scratch[9:12]
    for k in range(3):
        offset[k] = box_centre[k] - centre[k]
    for k in range(3):
        local[k] = -(rotation[0, k] * offset[0] + rotation[1, k] * offset[1]
                     + rotation[2, k] * offset[2])  # fmt: skip
        step[k] = half_length * (
            rotation[0, k] * axis[0] + rotation[1, k] * axis[1] + rotation[2, k] * axis[2]
        )
    # apart: the direction from the segment's closest point towards the box's, at which the
    # capsule's g is its distance and the cylinder's no less
    t = _closest_on_segment(local, step, half, scratch[12:19])
    for i in range(3):
        n[i] = 0.0
    for k in range(3):
        p = local[k] + t * step[k]
        excess = p - min(max(p, -half[k]), half[k])  # from the box to the segment, box frame
        for i in range(3):
            n[i] -= rotation[i, k] * excess
    norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if norm > 1e-12:
        for i in range(3):
            n[i] /= norm
        return _gap(n, offset, axis, half_length, radius, cylinder, rotation, half)
    # the segment meets the box: the separating-axis candidates of a segment and a box
    best = -math.inf
    for k in range(4):  # the box's face normals and the axis
        for i in range(3):
            n[i] = axis[i] if k == 3 else rotation[i, k]
        best = max(best, _gap(n, offset, axis, half_length, radius, cylinder, rotation, half))
    for k in range(3):  # the axis crossed with each edge of the box
        n[0] = axis[1] * rotation[2, k] - axis[2] * rotation[1, k]
        n[1] = axis[2] * rotation[0, k] - axis[0] * rotation[2, k]
        n[2] = axis[0] * rotation[1, k] - axis[1] * rotation[0, k]
        norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        if norm > 1e-9:
            for i in range(3):
                n[i] /= norm
            best = max(best, _gap(n, offset, axis, half_length, radius, cylinder, rotation, half))
    return float(best)


@_inline
def _offsets(nj: int, ng: int) -> tuple[int, int, int]:
    """See :func:`work_offsets`."""
    frames_at = ng * OUT_COLUMNS
    order_at = frames_at + nj * FRAME_COLUMNS
    return frames_at, order_at, order_at + ng


def _broad_phase_py(
    q: FloatArray,
    box_centre: FloatArray,
    rotation: FloatArray,
    half: FloatArray,
    limit: float,
    closest: bool,
    kinematics: bool,
    model: FloatArray,
    work: FloatArray,
) -> tuple[int, int, int]:
    """Place every geometry, measure the spheres and bound the other shapes (see the module
    docstring).

    Args:
        q: (nq,) joint angles, rad (not read unless ``kinematics``).
        box_centre: (3,) the box's centre, m, each coordinate within :data:`MAX_EXTENT`;
            rotation: (3, 3) its axes as columns; half: (3,) its half sizes, m, > 0 (not
            checked here).
        limit: m. The shapes to measure by coal are those whose bound is at most ``limit``
            and, if ``closest``, at most the least sphere distance, plus :data:`PRUNE_MARGIN`.
        kinematics: place the joints from ``q``; if not, the frames in ``work`` hold them.
        model: the arm, as :func:`model_table` lays it out.
        work: :func:`work_size` floats, laid out as :func:`work_offsets` says: ``out``, the
            joints' ``frames``, ``order`` and scratch space (the kernel allocates nothing).

    Returns:
        (status, the closest sphere's index or -1, how many shapes to measure); their indices
        are ``order[:count]``, least bound first. Unless status is :data:`OK` nothing else is
        written.
    """
    nj, ng = int(model[0, 0]), int(model[0, 1])
    joints = model[1 : 1 + nj]
    geoms = model[1 + nj : 1 + nj + ng]
    frames_at, order_at, scratch_at = _offsets(nj, ng)
    out = work[:frames_at].reshape((ng, OUT_COLUMNS))
    frames = work[frames_at:order_at].reshape((nj, FRAME_COLUMNS))
    order = work[order_at:scratch_at]
    scratch = work[scratch_at : scratch_at + SCRATCH_SIZE]
    if kinematics and not _finite(q):
        return BAD_Q, -1, 0
    for k in range(3):
        if not abs(box_centre[k]) <= MAX_EXTENT:  # also NaN
            return BAD_CENTRE, -1, 0
    if not _is_rotation(rotation, ROTATION_TOLERANCE):
        return BAD_ROTATION, -1, 0
    if kinematics:
        fixed = scratch[0:FRAME_COLUMNS]
        motion = scratch[FRAME_COLUMNS : 2 * FRAME_COLUMNS]
        for j in range(joints.shape[0]):
            kind = int(joints[j, 0])
            frame = frames[j]
            if kind == ROOT:
                for k in range(FRAME_COLUMNS):
                    frame[k] = 0.0
                frame[0] = frame[4] = frame[8] = 1.0
                continue
            value = q[int(joints[j, 2])]
            a0, a1, a2 = joints[j, 3], joints[j, 4], joints[j, 5]
            if kind == REVOLUTE:  # Rodrigues: c I + s [a]x + (1 - c) a aᵀ, no translation
                c, s = math.cos(value), math.sin(value)
                v = 1.0 - c
                motion[0], motion[1], motion[2] = (
                    c + v * a0 * a0,
                    v * a0 * a1 - s * a2,
                    v * a0 * a2 + s * a1,
                )
                motion[3], motion[4], motion[5] = (
                    v * a0 * a1 + s * a2,
                    c + v * a1 * a1,
                    v * a1 * a2 - s * a0,
                )
                motion[6], motion[7], motion[8] = (
                    v * a0 * a2 - s * a1,
                    v * a1 * a2 + s * a0,
                    c + v * a2 * a2,
                )
                motion[9] = motion[10] = motion[11] = 0.0
            else:  # PRISMATIC: no rotation
                for k in range(9):
                    motion[k] = 0.0
                motion[0] = motion[4] = motion[8] = 1.0
                motion[9], motion[10], motion[11] = value * a0, value * a1, value * a2
            _place(frames[int(joints[j, 1])], joints[j, 6:18], fixed)  # the fixed placement
            _place(fixed, motion, frame)  # then the joint's motion
    best = -1
    best_value = math.inf
    axis = scratch[0:3]
    work = scratch[3:SCRATCH_SIZE]
    for g in range(geoms.shape[0]):
        row = out[g]
        _place(frames[int(geoms[g, 1])], geoms[g, 2:14], row[OUT_ROTATION:OUT_COLUMNS])
        centre = row[OUT_TRANSLATION:OUT_COLUMNS]
        kind = int(geoms[g, 0])
        radius = geoms[g, 14]
        if kind in (SPHERE, BOUNDED):
            _sphere(centre, radius, box_centre, rotation, half, row, work)
            if kind == SPHERE:
                if row[OUT_VALUE] < best_value:
                    best, best_value = g, row[OUT_VALUE]
                continue
        else:
            for k in range(3):
                axis[k] = row[OUT_ROTATION + 3 * k + 2]  # the shape's z axis
            row[OUT_VALUE] = _axis_bound(
                centre, axis, geoms[g, 15], radius, kind == CYLINDER, box_centre, rotation, half,
                work,
            )  # fmt: skip
        row[OUT_EXACT] = 0.0
    cut = (min(limit, best_value) if closest else limit) + PRUNE_MARGIN
    count = 0
    for g in range(geoms.shape[0]):
        if out[g, OUT_EXACT] == 0.0 and out[g, OUT_VALUE] <= cut:
            k = count  # insertion: a handful of shapes, least bound first
            while k > 0 and out[int(order[k - 1]), OUT_VALUE] > out[g, OUT_VALUE]:
                order[k] = order[k - 1]
                k -= 1
            order[k] = g
            count += 1
    return OK, best, count


_F8_1D_IN = numba.types.Array(numba.float64, 1, "A", readonly=True)
_F8_2D_IN = numba.types.Array(numba.float64, 2, "A", readonly=True)
_F8_2D_C_IN = numba.types.Array(numba.float64, 2, "C", readonly=True)
_STATUS = numba.types.UniTuple(numba.int64, 3)  # type: ignore[no-untyped-call]
broad_phase = cast(
    Callable[..., tuple[int, int, int]],
    numba.njit(
        _STATUS(
            _F8_1D_IN, _F8_1D_IN, _F8_2D_IN, _F8_1D_IN, numba.float64, numba.boolean,
            numba.boolean, _F8_2D_C_IN, numba.float64[::1],
        ),
        cache=True, nogil=True, error_model="numpy",
    )(_broad_phase_py),
)  # fmt: skip
"""The compiled :func:`_broad_phase_py`, for read-only or writable inputs of any strides, a
C-contiguous ``model`` and ``work``. Nine arguments, not fifteen: each array costs the call
about 0.1 µs to unpack."""


def work_offsets(nj: int, ng: int) -> tuple[int, int, int]:
    """Where in ``work`` (:func:`broad_phase`) the joints' frames (nj × :data:`FRAME_COLUMNS`),
    ``order`` (ng indices, as floats) and the scratch space (:data:`SCRATCH_SIZE`) start; ``out``
    (ng × :data:`OUT_COLUMNS`) starts at 0."""
    return _offsets(nj, ng)


def work_size(nj: int, ng: int) -> int:
    """How many floats ``work`` holds for nj joints and ng geometries."""
    return _offsets(nj, ng)[2] + SCRATCH_SIZE


def model_table(joints: FloatArray, geoms: FloatArray) -> FloatArray:
    """The kernel's read-only view of the arm, (1 + nj + ng, :data:`JOINT_COLUMNS`): a first row
    [nj, ng, 0, ...], the ``joints`` table, then the ``geoms`` table (its rows padded)."""
    nj, ng = joints.shape[0], geoms.shape[0]
    table = np.zeros((1 + nj + ng, JOINT_COLUMNS))
    table[0, 0], table[0, 1] = nj, ng
    table[1 : 1 + nj] = joints
    table[1 + nj :, :GEOM_COLUMNS] = geoms
    table.flags.writeable = False
    return table
