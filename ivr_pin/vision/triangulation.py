r"""3-D points from calibrated views: linear DLT, Gauss–Newton refinement, the report's baseline.

Every camera is a pinhole :class:`~ivr_pin.camera.CameraModel`: a base-frame point :math:`X` (m)
is seen at the pixel

.. math::  \pi(X) = \frac{(h_1, h_2)}{h_3}, \qquad h = P\,[X; 1],\quad P = K [R \mid t],

with OpenCV's conventions (u right, v down, pixel centres at integers, depth :math:`h_3 > 0` in
front of the camera). :func:`triangulate` is what the pipeline calls: the linear DLT estimate
refined by Gauss–Newton on the reprojection error, which for Gaussian pixel noise is the
maximum-likelihood point. For two views the linear estimate is OpenCV's
(``cv2.triangulatePoints``); for more, :func:`triangulate_dlt`'s N-view DLT. Either way a point
behind a camera is refused (the cheirality check). :func:`orthographic_fusion` is the 2020
report's method, kept as the baseline that the model-based pipeline is compared with.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

REPORT_METRES_PER_PIXEL = 0.0368
"""The report's one image scale, m/px, measured on the 2.5 m yellow–blue link in its renders.

In this world a point on the base axis (18 m from both cameras, f = 476.7 px) is imaged at
18 / 476.7 = 0.0378 m/px, so the report's scale alone makes its positions 2.5 % short."""

# Gauss–Newton stops after a step that moved the point by less than this, relative to
# (1 m + |X|): 1 nm at the arm's reach, far below what 0.3 px of pixel noise can resolve.
_STEP_TOLERANCE = 1e-10
# The two smallest singular values of the DLT system this close together (relative to the
# largest) leave the point undetermined along a line: the rays (nearly) coincide.
_DEGENERATE_RATIO = 1e-10


@dataclass(frozen=True, eq=False)
class Triangulation:
    """A triangulated point and how well it explains its views.

    Attributes:
        point: (3,) base frame, m.
        reprojection_rms_px: :math:`\\sqrt{\\frac{1}{n}\\sum_i \\lVert \\pi_i(X) - x_i \\rVert^2}`
            over the n views, px: the RMS distance between each observed pixel and the
            reprojected point.
        views: how many views the point was triangulated from.
    """

    point: FloatArray
    reprojection_rms_px: float
    views: int


@dataclass(frozen=True, eq=False)
class _Views:
    """Validated views stacked for numpy: projections ``(n, 3, 4)`` and pixels ``(n, 2)``."""

    cameras: tuple[CameraModel, ...]
    projections: FloatArray
    pixels: FloatArray


def triangulate_dlt(cameras: Sequence[CameraModel], pixels: Sequence[npt.ArrayLike]) -> FloatArray:
    r"""The linear (DLT) triangulation of one point seen at ``pixels[i]`` by ``cameras[i]``.

    Each view gives two linear equations in the homogeneous point :math:`\tilde X = [X; 1]`:
    with the normalised image point :math:`(x, y, 1)^T = K^{-1} (u, v, 1)^T` and
    :math:`M = [R \mid t]` (rows :math:`m_1, m_2, m_3`),

    .. math::  (x\, m_3 - m_1)\,\tilde X = 0, \qquad (y\, m_3 - m_2)\,\tilde X = 0 .

    The stacked :math:`2n \times 4` system is solved in the least-squares sense by the right
    singular vector of its smallest singular value. For conditioning (Hartley's normalisation,
    done with the calibration): the pixel rows :math:`u P_3 - P_1`, :math:`v P_3 - P_2` are
    :math:`f_x` and :math:`f_y` times the rows above when K has no skew, so they are built from
    P and scaled to unit length, which makes every coefficient O(1) instead of O(f) ≈ 500; and
    the homogeneous coordinate is scaled by the mean camera distance (≈ 18 m). Exact for exact
    projections; with noise it minimises an algebraic error, which :func:`refine_point` turns
    into the reprojection error.

    Args:
        cameras: two or more calibrated cameras.
        pixels: the point's pixel (u, v) in each camera, px.

    Returns:
        (3,) the point in the base frame, m.

    Raises:
        InputError: fewer than two views, ``cameras`` and ``pixels`` of different lengths, a
            pixel that is not a finite (u, v), rays that (nearly) coincide or are parallel, or
            a point that comes out behind a camera.
    """
    return _dlt(_validate(cameras, pixels))


def refine_point(
    cameras: Sequence[CameraModel],
    pixels: Sequence[npt.ArrayLike],
    initial: npt.ArrayLike,
    iterations: int = 10,
) -> FloatArray:
    r"""Gauss–Newton on the reprojection error of one point, from ``initial``.

    Minimises :math:`E(X) = \sum_i \lVert \pi_i(X) - x_i \rVert^2` (px²) with the analytic
    Jacobian of the pinhole projection,

    .. math::  \frac{\partial \pi}{\partial X} = \frac{1}{h_3}
               \left( P_{1:2,\,1:3} - \pi(X)\, P_{3,\,1:3} \right) \qquad (2 \times 3,\ px/m),

    solving the normal equations :math:`J^T J\,\delta = -J^T r` for each step. A step that
    would not lower :math:`E` is halved (up to 8 times) and otherwise refused, so the result
    never reprojects worse than ``initial``. Stops after ``iterations`` steps or once a step is
    shorter than 1e-12 (1 m + |X|).

    Args:
        cameras: two or more calibrated cameras.
        pixels: the point's pixel (u, v) in each camera, px.
        initial: (3,) starting point in the base frame, m (e.g. :func:`triangulate_dlt`'s).
        iterations: the most Gauss–Newton steps to take (2–3 reach float precision from DLT).

    Returns:
        (3,) the refined point, m.

    Raises:
        InputError: bad views (as :func:`triangulate_dlt`), a non-finite ``initial`` of the
            wrong shape, ``initial`` behind a camera, or a negative ``iterations``.
    """
    views = _validate(cameras, pixels)
    start = np.asarray(initial, dtype=np.float64)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise InputError(f"initial must be a finite point of shape (3,), m; got {initial!r}")
    if not isinstance(iterations, int) or iterations < 0:
        raise InputError(f"iterations must be an int ≥ 0; got {iterations!r}")
    return _refine(views, start, iterations)[0]


def triangulate(
    cameras: Sequence[CameraModel], pixels: Sequence[npt.ArrayLike], refine: bool = True
) -> Triangulation:
    """One point from two or more views: :func:`triangulate_dlt`, then :func:`refine_point`.

    Two views (the pipeline's case) take :func:`_two_views` (OpenCV's linear triangulation,
    then the same Gauss–Newton in Python floats), the same point to 1e-7 m; it hands anything
    unusual (input to check, degenerate rays) to the general path.

    Args:
        cameras: two or more calibrated cameras.
        pixels: the point's pixel (u, v) in each camera, px.
        refine: refine the DLT point on the reprojection error (the maximum-likelihood point
            for Gaussian pixel noise); False keeps the DLT point.

    Returns:
        The point (m), its RMS reprojection error (px) and the number of views.

    Raises:
        InputError: as :func:`triangulate_dlt`.
    """
    if refine and len(cameras) == 2 and len(pixels) == 2:
        fast = _two_views(cameras, pixels)
        if fast is not None:
            return fast
    views = _validate(cameras, pixels)
    point = _dlt(views)
    if refine:
        point, cost = _refine(views, point, 10)
    else:
        cost = _cost(views, point)
    count = len(views.cameras)
    return Triangulation(point, math.sqrt(cost / count), count)


def orthographic_fusion(
    pixels1: npt.ArrayLike,
    pixels2: npt.ArrayLike,
    origin1: npt.ArrayLike,
    origin2: npt.ArrayLike,
    metres_per_pixel: float = REPORT_METRES_PER_PIXEL,
) -> FloatArray:
    r"""The 2020 report's fusion of the two views, as if both cameras were orthographic.

    camera1 (on the +x axis, looking along −x) is taken to see the y–z plane with u growing
    with +y; camera2 (on the −y axis, looking along +y) the x–z plane with u growing with +x;
    in both v grows downwards. With one scale s (m/px) for every point and the yellow blob (the
    base origin) as the reference in each view,

    .. math::
        x = s\,(u_2 - u_2^{yellow}), \qquad y = s\,(u_1 - u_1^{yellow}), \qquad
        z = -\tfrac{s}{2}\left[(v_1 - v_1^{yellow}) + (v_2 - v_2^{yellow})\right].

    Both cameras see z; their two values are averaged (rather than taking one camera's), which
    halves the variance of the pixel noise and, for a point off the base axis, partly cancels
    the perspective errors (the point is nearer one camera and further from the other).

    The approximation is exact only on the base axis with the right scale (there it is the
    camera distance over the focal length: 18 / 476.7 = 0.0378 m/px in this world, not the
    report's 0.0368). A point off the axis is nearer one camera, which magnifies it by
    18 / (18 − x) in camera1 (18 / (18 + y) in camera2): errors of tens of cm at the arm's
    reach (9 m).

    Args:
        pixels1: the point's pixel in camera1, (2,) or (N, 2) for N points, px.
        pixels2: the same point(s) in camera2, px.
        origin1: the yellow blob's pixel in camera1, (2,), px.
        origin2: the yellow blob's pixel in camera2, (2,), px.
        metres_per_pixel: the scale s, m/px (> 0).

    Returns:
        (3,) (or (N, 3)) the point(s) in the base frame, m.

    Raises:
        InputError: a pixel array of the wrong shape or not finite, or a scale that is not a
            finite positive number.
    """
    first = _pixel_array(pixels1, "pixels1", batch=True)
    second = _pixel_array(pixels2, "pixels2", batch=True)
    if first.shape != second.shape:
        raise InputError(
            f"pixels1 and pixels2 must have the same shape; got {first.shape} and {second.shape}"
        )
    o1 = _pixel_array(origin1, "origin1", batch=False)
    o2 = _pixel_array(origin2, "origin2", batch=False)
    scale = float(metres_per_pixel)
    if not (math.isfinite(scale) and scale > 0):
        raise InputError(f"metres_per_pixel must be a finite number > 0; got {metres_per_pixel!r}")
    d1 = first - o1
    d2 = second - o2
    point: FloatArray = scale * np.stack(
        [d2[..., 0], d1[..., 0], -0.5 * (d1[..., 1] + d2[..., 1])], axis=-1
    )
    return point


# -- internals ---------------------------------------------------------------------------------


def _two_views(
    cameras: Sequence[CameraModel], pixels: Sequence[npt.ArrayLike]
) -> Triangulation | None:
    r""":func:`triangulate` of two views, or ``None`` to leave it to the general path (anything
    unusual: input to check, rays nearly parallel or coincident, a point behind a camera, no
    convergence).

    The start is OpenCV's linear (DLT) triangulation, ``cv2.triangulatePoints``: the
    homogeneous point of least algebraic error in the four rows :math:`(u P_3 - P_1) [X; 1] =
    0`, :math:`(v P_3 - P_2) [X; 1] = 0` (for exact views the point :func:`triangulate_dlt`
    finds). Then Gauss–Newton on the reprojection error in Python floats, exactly as
    :func:`refine_point` (same steps, the same halving and stopping rules), so both reach the
    same minimum, within 1e-7 m (where each stops on the flat bottom). Normal equations
    :math:`J^T J` at the start whose determinant is at most ``_DEGENERATE_RATIO`` times their
    trace cubed (the rays nearly parallel or coincident) are left to the general path, which
    says why.
    """
    first, second = cameras
    if not (isinstance(first, CameraModel) and isinstance(second, CameraModel)):
        return None
    observed = []
    for pixel in pixels:
        if isinstance(pixel, np.ndarray) and pixel.shape == (2,) and pixel.dtype.kind == "f":
            u, v = pixel.tolist()
        elif isinstance(pixel, tuple | list) and len(pixel) == 2:
            try:
                u, v = float(pixel[0]), float(pixel[1])
            except (TypeError, ValueError):
                return None
        else:
            return None
        if not (math.isfinite(u) and math.isfinite(v)):
            return None
        observed.append((u, v))
    (u1, v1), (u2, v2) = observed
    # each pixel as a (2, 1) array: OpenCV would take a (2,) one for a row of two points
    homogeneous = cv2.triangulatePoints(
        first.P, second.P, np.array(((u1,), (v1,))), np.array(((u2,), (v2,)))
    )
    hx, hy, hz, hw = homogeneous.ravel().tolist()
    if hw == 0 or not math.isfinite(hw):
        return None  # a point at infinity: parallel rays, which the general path names
    point = (hx / hw, hy / hw, hz / hw)
    projections = [first.P.tolist(), second.P.tolist()]
    cost = _cost2(projections, observed, point)
    if not math.isfinite(cost):
        return None  # behind a camera: the general path says which
    for iteration in range(10):
        x, y, z = point
        j11 = j12 = j13 = j22 = j23 = j33 = g1 = g2 = g3 = 0.0
        for (u, v), (p1, p2, p3) in zip(observed, projections, strict=True):
            hz = p3[0] * x + p3[1] * y + p3[2] * z + p3[3]
            for observed_coordinate, p in ((u, p1), (v, p2)):
                image = (p[0] * x + p[1] * y + p[2] * z + p[3]) / hz
                r = image - observed_coordinate
                # a row of ∂π/∂X = (P[:2, :3] − π P[2, :3]) / h₃
                x1 = (p[0] - image * p3[0]) / hz
                x2 = (p[1] - image * p3[1]) / hz
                x3 = (p[2] - image * p3[2]) / hz
                j11 += x1 * x1
                j12 += x1 * x2
                j13 += x1 * x3
                j22 += x2 * x2
                j23 += x2 * x3
                j33 += x3 * x3
                g1 -= x1 * r
                g2 -= x2 * r
                g3 -= x3 * r
        jtj = (j11, j12, j13, j22, j23, j33)
        determinant = _det_symmetric(jtj)
        # at the start, nearly singular: the rays nearly parallel or coincident, which the
        # general path names; later steps only need a solution
        least = _DEGENERATE_RATIO * (j11 + j22 + j33) ** 3 if iteration == 0 else 0.0
        if not determinant > least:
            return None
        s1, s2, s3 = _solve_symmetric(jtj, determinant, g1, g2, g3)
        small = math.sqrt(s1 * s1 + s2 * s2 + s3 * s3) <= _STEP_TOLERANCE * (
            1.0 + math.sqrt(x * x + y * y + z * z)
        )
        trial = (x + s1, y + s2, z + s3)
        trial_cost = _cost2(projections, observed, trial)
        if trial_cost > cost:
            if small:
                break
            for _ in range(4):
                s1, s2, s3 = 0.5 * s1, 0.5 * s2, 0.5 * s3
                trial = (x + s1, y + s2, z + s3)
                trial_cost = _cost2(projections, observed, trial)
                if trial_cost <= cost:
                    break
            else:
                break
        point, cost = trial, trial_cost
        if small:
            break
    else:
        return None  # not converged in 10 steps: the general path takes as many
    result = np.array(point)
    return Triangulation(result, math.sqrt(cost / 2), 2)


def _cost2(
    projections: list[list[list[float]]],
    observed: list[tuple[float, float]],
    point: tuple[float, float, float],
) -> float:
    """:func:`_cost` in floats: the sum of squared reprojection errors, px² (inf if behind)."""
    x, y, z = point
    total = 0.0
    for (u, v), (p1, p2, p3) in zip(observed, projections, strict=True):
        hz = p3[0] * x + p3[1] * y + p3[2] * z + p3[3]
        if not hz > 0:
            return math.inf
        du = (p1[0] * x + p1[1] * y + p1[2] * z + p1[3]) / hz - u
        dv = (p2[0] * x + p2[1] * y + p2[2] * z + p2[3]) / hz - v
        total += du * du + dv * dv
    return total


def _det_symmetric(m: tuple[float, float, float, float, float, float]) -> float:
    """The determinant of the symmetric 3 × 3 matrix with upper triangle (a, b, c, d, e, f)."""
    a, b, c, d, e, f = m
    return a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c)


def _solve_symmetric(
    m: tuple[float, float, float, float, float, float],
    determinant: float,
    r1: float,
    r2: float,
    r3: float,
) -> tuple[float, float, float]:
    """Cramer's rule for the symmetric 3 × 3 system ``m x = r`` (upper triangle of m given,
    its non-zero determinant too): the adjugate's rows times r."""
    a, b, c, d, e, f = m
    i11, i12, i13 = d * f - e * e, c * e - b * f, b * e - c * d
    i22, i23, i33 = a * f - c * c, b * c - a * e, a * d - b * b
    return (
        (i11 * r1 + i12 * r2 + i13 * r3) / determinant,
        (i12 * r1 + i22 * r2 + i23 * r3) / determinant,
        (i13 * r1 + i23 * r2 + i33 * r3) / determinant,
    )


def _pixel_array(value: npt.ArrayLike, name: str, batch: bool) -> FloatArray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be a pixel (u, v); got {value!r} ({error})") from None
    if array.shape[-1:] != (2,) or array.ndim > (2 if batch else 1):
        shapes = "(2,) or (N, 2)" if batch else "(2,)"
        raise InputError(f"{name} must have shape {shapes}, px; got {value!r}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} must be finite, px; got {value!r}")
    return array


def _validate(cameras: Sequence[CameraModel], pixels: Sequence[npt.ArrayLike]) -> _Views:
    cameras = tuple(cameras)
    pixels = tuple(pixels)
    if len(cameras) != len(pixels):
        raise InputError(
            f"cameras and pixels must pair up one to one; got {len(cameras)} cameras and "
            f"{len(pixels)} pixels"
        )
    if len(cameras) < 2:
        raise InputError(f"triangulation needs at least 2 views; got {len(cameras)}")
    for index, camera in enumerate(cameras):
        if not isinstance(camera, CameraModel):
            raise InputError(f"cameras[{index}] must be a CameraModel; got {camera!r}")
    try:
        uv = np.asarray(pixels, dtype=np.float64)
    except (TypeError, ValueError):
        uv = np.empty(0)  # ragged or not numbers: the slow path below says which one
    if uv.shape != (len(pixels), 2) or not np.isfinite(uv).all():
        uv = np.stack([_pixel_array(p, f"pixels[{i}]", batch=False) for i, p in enumerate(pixels)])
    return _Views(cameras, np.stack([camera.P for camera in cameras]), uv)


def _dlt(views: _Views) -> FloatArray:
    projections = views.projections
    # Rows u P₃ − P₁ and v P₃ − P₂. For K = [[f_x, 0, c_x], [0, f_y, c_y], [0, 0, 1]] they are
    # f_x (x m₃ − m₁) and f_y (y m₃ − m₂) with (x, y) = K⁻¹(u, v) and [R | t] = [m₁; m₂; m₃]:
    # scaling each row to unit length is Hartley's normalisation of the pixels (a skew only
    # mixes the two rows of a view, which leaves the solution of exact views unchanged).
    rows = (views.pixels[:, :, None] * projections[:, 2:3, :] - projections[:, :2, :]).reshape(
        -1, 4
    )
    # Scaling the homogeneous coordinate by the cameras' distance (the depth of the base origin,
    # ≈ 18 m) balances the translation column against the rotation ones.
    distance = max(1.0, float(np.abs(projections[:, 2, 3]).mean()))
    rows[:, 3] /= distance
    rows /= np.sqrt(np.einsum("ij,ij->i", rows, rows))[:, None]
    _, singular, vt = np.linalg.svd(rows)
    if singular[-2] <= _DEGENERATE_RATIO * singular[0]:
        raise InputError(
            f"the {len(views.cameras)} views do not determine a point: their rays (nearly) "
            f"coincide (singular values {singular.tolist()}); the cameras need distinct centres"
        )
    solution = vt[-1]
    if abs(solution[3]) <= 1e-12 * float(np.linalg.norm(solution[:3])):
        raise InputError(
            f"the rays through pixels {views.pixels.tolist()} are parallel: the point is at "
            "infinity"
        )
    point: FloatArray = (distance / solution[3]) * solution[:3]
    _require_in_front(views, point, "the triangulated point")
    return point


def _require_in_front(views: _Views, point: FloatArray, what: str) -> None:
    depth = views.projections[:, 2, :3] @ point + views.projections[:, 2, 3]
    if (depth > 0).all():
        return
    behind = np.flatnonzero(depth <= 0)
    names = [views.cameras[i].name for i in behind]
    raise InputError(
        f"{what} {point.tolist()} is behind camera(s) {names} (depth {depth[behind].tolist()} m):"
        f" pixels {views.pixels.tolist()} are not views of one point in front of them"
    )


def _cost(views: _Views, point: FloatArray) -> float:
    """The sum of squared reprojection errors of ``point``, px² (inf if behind a camera)."""
    return _projected_cost(views, point)[0]


def _projected_cost(views: _Views, point: FloatArray) -> tuple[float, FloatArray]:
    """:func:`_cost` and the homogeneous images ``h`` (V, 3) it came from, so that an accepted
    step's images serve the next Gauss–Newton iteration instead of being projected again."""
    h = views.projections[:, :, :3] @ point + views.projections[:, :, 3]
    if (h[:, 2] <= 0).any():
        return math.inf, h
    residual = (h[:, :2] / h[:, 2:] - views.pixels).ravel()
    return float(residual @ residual), h


def _refine(views: _Views, start: FloatArray, iterations: int) -> tuple[FloatArray, float]:
    """Gauss–Newton from ``start``: the refined point and its cost (sum of squares, px²)."""
    _require_in_front(views, start, "initial")
    point = start.astype(np.float64, copy=True)
    projections = views.projections
    rotation, third = projections[:, :, :3], projections[:, 2:3, :3]
    cost, h = _projected_cost(views, point)
    for _ in range(iterations):
        image = h[:, :2] / h[:, 2:]
        residual = (image - views.pixels).ravel()
        # ∂π/∂X = (P[:2, :3] − π P[2, :3]) / h₃, one (2, 3) block per view
        jacobian = ((rotation[:, :2] - image[:, :, None] * third) / h[:, 2, None, None]).reshape(
            -1, 3
        )
        try:
            step = np.linalg.solve(jacobian.T @ jacobian, -(jacobian.T @ residual))
        except np.linalg.LinAlgError:
            break  # singular normal equations: no direction to improve along
        small = math.sqrt(float(step @ step)) <= _STEP_TOLERANCE * (
            1.0 + math.sqrt(float(point @ point))
        )
        trial_cost, trial_h = _projected_cost(views, point + step)
        if trial_cost > cost:
            if small:
                break  # at the minimum the cost only changes by rounding: keep the point
            for _ in range(4):
                step *= 0.5
                trial_cost, trial_h = _projected_cost(views, point + step)
                if trial_cost <= cost:
                    break
            else:
                break  # no step lowers the error: already at the (numerical) minimum
        point += step
        cost, h = trial_cost, trial_h
        if small:
            break
    return point, cost
