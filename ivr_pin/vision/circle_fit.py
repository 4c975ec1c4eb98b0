r"""Circles fitted to outline points: Kåsa's algebraic fit and the trimmed fit of a cut outline.

Points are pixels in the OpenCV convention (``u`` to the right, ``v`` down, pixel centres at
integer coordinates), as (M, 2) float arrays; every centre and radius is in px.

:func:`fit_circle` is Kåsa's linear least-squares circle through all the points.
:func:`fit_arc` is the fit for the outline of a sphere that something in front of it may have
cut: it trims the points that lie inside the circle (an occluder only ever removes pixels, so
what it leaves lies inside the sphere's circle) and refits, then finishes with Gauss–Newton on
the geometric distances; its rounds run compiled (:mod:`~ivr_pin.vision.circle_fit_kernels`).
:class:`Circle` says how much of its circle an outline covers, which tells a sphere's arc from
a polygon's corners.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.circle_fit_kernels import (
    ARC_BINS,
    FINAL_ROUNDS,
    FIT_SIZE,
    MIN_ARC_POINTS,
    TRIM_PX,
    fit_arc_kernel,
)

__all__ = [
    "ARC_BINS",
    "FINAL_ROUNDS",
    "MIN_ARC_POINTS",
    "TRIM_PX",
    "Circle",
    "fit_arc",
    "fit_circle",
]

BoolArray = npt.NDArray[np.bool_]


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

    Every round's Kåsa fit comes from the central sums of the monomials (1, u, v, z = u² + v²)
    over the kept points. An outline none of whose points is cut at the finest
    trim skips the rounds (each would keep every point), and a final round whose fixed-radius
    refinement has converged is not refined again. The rounds run compiled
    (:func:`~ivr_pin.vision.circle_fit_kernels.fit_arc_kernel`, about a tenth of numpy's time).

    Returns:
        The circle, or ``None`` when there are too few points to fit (fewer than
        :data:`MIN_ARC_POINTS`) or they determine no circle.
    """
    m = len(points)
    if m < MIN_ARC_POINTS:
        return None
    radius = math.nan if expected_radius is None else float(expected_radius)  # NaN: free
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(m, 2)
    out = np.empty(FIT_SIZE)
    if not fit_arc_kernel(xy, radius, out):
        return None
    centre = out[:2].copy()
    centre.flags.writeable = False
    return Circle(
        centre=centre,
        radius=float(out[2]),
        cut_fraction=float(out[3]),
        rms=float(out[4]),
        arc=float(out[5]),
        longest_arc=float(out[6]),
    )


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
