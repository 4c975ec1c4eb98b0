r"""Circles fitted to outline points: Kåsa's algebraic fit and the trimmed fit of a cut outline.

Points are pixels in the OpenCV convention (``u`` to the right, ``v`` down, pixel centres at
integer coordinates), as (M, 2) float arrays; every centre and radius is in px.

:func:`fit_circle` is Kåsa's linear least-squares circle through all the points.
:func:`fit_arc` is the fit for the outline of a sphere that something in front of it may have
cut: it trims the points that lie inside the circle (an occluder only ever removes pixels, so
what it leaves lies inside the sphere's circle) and refits, then finishes with Gauss–Newton on
the geometric distances. It works on the points as complex numbers :math:`u + i v` and refits
each round from the sums of one small table product. :class:`Circle` says how much of its
circle an outline covers, which tells a sphere's arc from a polygon's corners.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray

BoolArray = npt.NDArray[np.bool_]
ComplexArray = npt.NDArray[np.complex128]


TRIM_PX = 0.6
"""Edge points more than this far inside the fitted circle are taken as cut, px: an uncut
digital edge scatters within ±0.5 px of the true circle, and a link's cut is at least 1 px deep."""
FINAL_ROUNDS = 6
"""Most rounds of :func:`fit_arc` at :data:`TRIM_PX` (it stops once the kept set is stable)."""
ARC_BINS = 36
"""Bins (of 10°) in which :class:`Circle` measures the angle an outline covers."""
MIN_ARC_POINTS = 8
"""Fewest edge points a circle is fitted to."""


@dataclass(frozen=True)
class Circle:
    """A circle fitted to an outline, px.

    Attributes:
        centre: (2,) ``(u, v)``.
        radius: px.
        cut_fraction: share of the edge points that lie more than :data:`TRIM_PX` inside the
            circle: the outline there is an occluder's (or the image border's), not the sphere's.
        rms: root-mean-square distance of the kept edge points from the circle, px.
        arc: angle covered by the kept edge points, as a fraction of the whole circle (0..1),
            in bins of 10°.
        longest_arc: the longest unbroken stretch of that angle, as a fraction of the circle:
            what tells an arc (a sphere, even cut) from a polygon's corners, which a circle
            meets only briefly.
    """

    centre: FloatArray
    radius: float
    cut_fraction: float
    rms: float
    arc: float
    longest_arc: float


def fit_circle(points: FloatArray) -> tuple[FloatArray, float]:
    r"""Kåsa's algebraic least-squares circle through ``points`` (M, 2): centre (2,), radius.

    With coordinates :math:`(u_i, v_i)` relative to the points' mean, minimise
    :math:`\sum (u_i^2 + v_i^2 - 2 a u_i - 2 b v_i - c)^2`, linear in a, b, c: the normal
    equations reduce to

    .. math::  \begin{pmatrix} S_{uu} & S_{uv} \\ S_{uv} & S_{vv} \end{pmatrix}
               \begin{pmatrix} a \\ b \end{pmatrix} = \tfrac12
               \begin{pmatrix} S_{uuu} + S_{uvv} \\ S_{vvv} + S_{uuv} \end{pmatrix},
               \qquad r^2 = a^2 + b^2 + (S_{uu} + S_{vv}) / M

    (:math:`S` the sums of the products named). The centre is the mean plus (a, b). On a whole
    circle it equals the geometric fit; on short arcs it is pulled towards smaller circles,
    which the refinement in :func:`fit_arc` removes.
    """
    n = len(points)
    if n < 3:
        return points.sum(axis=0) / max(n, 1), 0.0
    mean = points.sum(axis=0) / n
    local = points - mean
    squares = np.einsum("ij,ij->i", local, local)
    # the small solve in Python floats
    (suu, suv), (_, svv) = (local.T @ local).tolist()
    rhs_u, rhs_v = (0.5 * (squares @ local)).tolist()
    determinant = suu * svv - suv * suv
    if not determinant > 1e-12 * suu * svv:
        return mean, 0.0  # collinear points: no circle
    a = (rhs_u * svv - rhs_v * suv) / determinant
    b = (rhs_v * suu - rhs_u * suv) / determinant
    radius = math.sqrt(a * a + b * b + (suu + svv) / n)
    return mean + np.array([a, b]), radius


def _geometric_refinement(
    points: ComplexArray,
    centre: complex,
    radius: float,
    steps: int,
    fixed_radius: bool = False,
    buffer: FloatArray | None = None,
) -> tuple[complex, float, bool]:
    r"""Gauss–Newton on :math:`\sum_i (\lvert p_i - c \rvert - r)^2` (over c alone if fixed).

    Points and centre are complex, :math:`u + i v` px: the offsets, their lengths and their
    directions are then one numpy call each on a 1-D array.

    With :math:`u_i` the unit vector from c to :math:`p_i` and :math:`e_i` the residual, the
    step :math:`(\delta c, \delta r)` solves
    :math:`\begin{pmatrix} \sum u_i u_i^T & \sum u_i \\ \sum u_i^T & M \end{pmatrix}
    \begin{pmatrix} \delta c \\ \delta r \end{pmatrix} =
    \begin{pmatrix} \sum u_i e_i \\ \sum e_i \end{pmatrix}` (the upper-left block alone
    when the radius is fixed). The 3 × 3 (2 × 2) system is solved by Cramer's rule in scalars.

    Returns:
        The centre, the radius, and whether the last step was shorter than 1e-3 px (so that
        another round would move the circle by far less than that: it has converged).
    """
    cu, cv = centre.real, centre.imag
    # columns: the unit vectors, 1, and the residuals; one product gives both the normal
    # matrix (the first three columns) and the right-hand side (the fourth). ``buffer``: room
    # for them, (at least len(points), 4) with the third column 1, reused between calls
    if buffer is None:
        buffer = np.empty((len(points), 4))
        buffer[:, 2] = 1.0
    design = buffer[: len(points)]
    unit = design[:, :2].view(np.complex128)[:, 0]  # the first two columns as u + i v
    for _ in range(steps):
        offset = points - complex(cu, cv)
        distance = np.abs(offset)
        np.maximum(distance, 1e-9, out=distance)
        np.divide(offset, distance, out=unit)
        np.subtract(distance, radius, out=design[:, 3])
        normal = (design.T @ design).tolist()
        right = normal[3]
        step: tuple[float, ...] | None = (
            _solve2(normal, right) if fixed_radius else _solve3(normal, right)
        )
        if step is None:
            break  # all points in one spot: nothing to refine
        cu, cv = cu + step[0], cv + step[1]
        if not fixed_radius:
            radius = float(radius + step[2])
        if sum(s * s for s in step) < 1e-6:
            return complex(cu, cv), radius, True
    return complex(cu, cv), radius, False


def _solve2(matrix: list[list[float]], right: list[float]) -> tuple[float, float] | None:
    """The solution of the upper-left 2 × 2 block of ``matrix`` against ``right[:2]``."""
    (a, b), (c, d) = matrix[0][:2], matrix[1][:2]
    determinant = a * d - b * c
    if determinant == 0 or not math.isfinite(determinant):
        return None
    return (right[0] * d - b * right[1]) / determinant, (a * right[1] - c * right[0]) / determinant


def _solve3(matrix: list[list[float]], right: list[float]) -> tuple[float, float, float] | None:
    """The solution of the upper-left 3 × 3 block of ``matrix`` against ``right[:3]`` by
    Cramer's rule (``None`` when singular)."""
    (a, b, c), (d, e, f), (g, h, i) = matrix[0][:3], matrix[1][:3], matrix[2][:3]
    x, y, z = right[:3]
    minor_a, minor_b, minor_c = e * i - f * h, d * i - f * g, d * h - e * g
    determinant = a * minor_a - b * minor_b + c * minor_c
    if determinant == 0 or not math.isfinite(determinant):
        return None
    return (
        (x * minor_a - b * (y * i - f * z) + c * (y * h - e * z)) / determinant,
        (a * (y * i - f * z) - x * minor_b + c * (d * z - y * g)) / determinant,
        (a * (e * z - y * h) - b * (d * z - y * g) + x * minor_c) / determinant,
    )


def fit_arc(points: FloatArray, expected_radius: float | None = None) -> Circle | None:
    r"""The circle of a sphere's silhouette from the edge points (M, 2) px of its outline that
    are its own: the trimmed circle fit.

    An occluder in front of a sphere (a link, another sphere, the arm's base) or the image border
    only ever removes pixels, so the outline it leaves lies *inside* the sphere's circle, while
    the uncut outline lies on it. Starting from the least-squares circle through every point
    (:func:`fit_circle`), each round drops the points more than a trimming distance inside the
    current circle and refits to the rest; the trimming distance halves from half the radius
    down to :data:`TRIM_PX` and stays there (at most :data:`FINAL_ROUNDS` rounds) until the
    kept points no longer change, so the fit moves out onto the uncut arc and stays there.
    Points outside the circle are never dropped: nothing in front of a sphere can add to it.
    Two Gauss–Newton steps on the geometric distances of the kept points finish it (Kåsa's fit
    is biased on short arcs). With ``expected_radius`` (px) those last rounds fit the centre
    alone at that radius, which holds the fit on arcs much shorter than a semicircle.

    This works from the geometry alone, not from what colour borders the outline, because one
    occluder, the grey base under the yellow sphere, looks just like the background.

    The points are taken as complex numbers :math:`u + i v` (a view, no copy), so that
    distances and directions are one numpy call each on a 1-D array; every round's Kåsa fit
    comes from the sums of one product of a table of monomials (1, u, v, z = u² + v²) with
    itself over the kept points (:func:`_kasa`); the kept set is compared as bytes. An outline
    none of whose points is cut at the finest trim skips the rounds (each would keep every
    point), and a final round whose fixed-radius refinement has converged is not refined again.

    Returns:
        The circle, or ``None`` when there are too few points to fit (fewer than
        :data:`MIN_ARC_POINTS`) or they determine no circle.
    """
    m = len(points)
    if m < MIN_ARC_POINTS:
        return None
    fixed = expected_radius is not None and math.isfinite(expected_radius) and expected_radius > 0
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(m, 2)
    origin = complex(xy.view(np.complex128).sum() / m)
    local: ComplexArray = xy.view(np.complex128)[:, 0] - origin  # relative to the mean
    # monomials 1, u, v, z (z = u² + v²): their products' sums give Kåsa's fit
    table = np.empty((m, 4))
    table[:, 0] = 1.0
    table[:, 1:3] = local.view(np.float64).reshape(m, 2)
    table[:, 3] = (local * local.conjugate()).real
    fitted = _kasa((table.T @ table).tolist())
    if fitted is None:
        return None
    a, b, radius = fitted
    centre = complex(a, b)
    design = np.empty((m, 4))  # room for every refinement's columns (_geometric_refinement)
    design[:, 2] = 1.0
    keep: BoolArray | None = None  # None: every point
    kept, kept_bytes = m, b""
    settled = False  # whether the last fit was a converged fixed-radius refinement of `keep`
    coarse = []
    trim = radius / 2
    while trim > TRIM_PX:
        coarse.append(trim)
        trim /= 2
    rounds = [*coarse, *[TRIM_PX] * FINAL_ROUNDS]
    distance = np.abs(local - centre)
    if float(distance.min()) >= max(radius - TRIM_PX, 0.0):
        # no point is cut at the finest trim, so none is at any coarser one either: an uncut
        # outline, whose every round would keep every point (the usual case)
        rounds = []
    moved = False  # whether the circle changed since distance was computed
    for round_, trim in enumerate(rounds):
        final = round_ >= len(coarse)
        if moved:
            distance = np.abs(local - centre)
            moved = False
        candidate = distance >= max(radius - trim, 0.0)
        count = int(np.count_nonzero(candidate))
        if count < MIN_ARC_POINTS:
            break
        candidate_bytes = candidate.tobytes()
        if count == kept and (keep is None or candidate_bytes == kept_bytes):
            if final:
                break  # converged: the same points give the same circle
            continue
        keep, kept, kept_bytes = candidate, count, candidate_bytes
        moved = True
        if final and fixed:
            assert expected_radius is not None
            centre, radius, settled = _geometric_refinement(
                local[keep], centre, float(expected_radius), 2, True, design
            )
        else:
            settled = False
            kept_table = table[keep]
            fitted = _kasa((kept_table.T @ kept_table).tolist())
            if fitted is None:
                return None
            a, b, radius = fitted
            centre = complex(a, b)
    if fixed:
        assert expected_radius is not None
        radius = float(expected_radius)
    if not settled:
        centre, radius, _ = _geometric_refinement(
            local if keep is None else local[keep], centre, radius, 2, fixed, design
        )
    if not (math.isfinite(centre.real) and math.isfinite(centre.imag) and math.isfinite(radius)):
        return None
    if not radius > 0:
        return None
    offset = local - centre
    distance = np.abs(offset)
    keep = distance - radius >= -TRIM_PX
    kept = int(np.count_nonzero(keep))
    residual = distance[keep] - radius
    on_circle = offset[keep]
    angles = np.arctan2(on_circle.imag, on_circle.real)
    covered = np.zeros(ARC_BINS, dtype=bool)
    covered[((angles + np.pi) * (ARC_BINS / (2 * np.pi))).astype(int) % ARC_BINS] = True
    centre += origin
    image_centre = np.array([centre.real, centre.imag])
    image_centre.flags.writeable = False
    return Circle(
        centre=image_centre,
        radius=float(radius),
        cut_fraction=float(1.0 - kept / m),
        rms=math.sqrt(float(residual @ residual) / kept) if kept else math.nan,
        arc=float(np.count_nonzero(covered)) / ARC_BINS,
        longest_arc=float(_longest_run(covered.tobytes())) / ARC_BINS,
    )


def _kasa(sums: list[list[float]]) -> tuple[float, float, float] | None:
    r"""Kåsa's circle from the sums of products of the monomials (1, u, v, z) over some points
    (the 4 × 4 ``tableᵀ table`` of :func:`fit_arc`): (a, b, r) px.

    The least-squares fit of :math:`z = A u + B v + C` (:math:`z = u^2 + v^2`, so
    :math:`(a, b) = (A, B)/2`, :math:`r^2 = C + a^2 + b^2`) has the normal equations
    :math:`\begin{pmatrix} c_{uu} & c_{uv} \\ c_{uv} & c_{vv} \end{pmatrix}
    \begin{pmatrix} A \\ B \end{pmatrix} = \begin{pmatrix} c_{zu} \\ c_{zv} \end{pmatrix}` in
    the central sums :math:`c_{xy} = S_{xy} - S_x S_y / n` and :math:`C = (S_z - A S_u - B S_v)/n`:
    :func:`fit_circle`'s fit, from sums that one product gives for any subset of the points.
    ``None`` for fewer than three or collinear points.
    """
    n, su, sv, sz = sums[0]
    _, suu, suv, szu = sums[1]
    svv, szv = sums[2][2], sums[2][3]
    if n < 3:
        return None
    mu, mv = su / n, sv / n
    cuu, cuv, cvv = suu - su * mu, suv - su * mv, svv - sv * mv
    czu, czv = szu - sz * mu, szv - sz * mv
    determinant = cuu * cvv - cuv * cuv
    if not determinant > 1e-12 * cuu * cvv:
        return None
    big_a = (czu * cvv - czv * cuv) / determinant
    big_b = (czv * cuu - czu * cuv) / determinant
    a, b = 0.5 * big_a, 0.5 * big_b
    squared = (sz - big_a * su - big_b * sv) / n + a * a + b * b
    return (a, b, math.sqrt(squared)) if squared > 0 else None


def _longest_run(covered: bytes) -> int:
    """:func:`longest_runs` of one row given as bytes 0/1 (``ndarray.tobytes`` of a boolean
    row): the longest piece between zeros, twice round, by ``bytes.split``."""
    return min(max(map(len, (covered + covered).split(b"\x00"))), len(covered))


def longest_runs(covered: BoolArray) -> npt.NDArray[np.int_]:
    """The longest circular run of True in each row of a (C, B) boolean array, (C,).

    Twice round each row (so a run across the end counts whole), the run ending at column j is
    j minus the index of the last False at or before j.
    """
    length = covered.shape[1]
    doubled = np.concatenate([covered, covered], axis=1)
    index = np.arange(2 * length)
    last_gap = np.maximum.accumulate(np.where(doubled, -1, index), axis=1)
    longest: npt.NDArray[np.int_] = np.minimum((index - last_gap).max(axis=1), length)
    return longest
