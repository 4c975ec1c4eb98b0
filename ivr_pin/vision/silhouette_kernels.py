r"""The compiled inner loop of the silhouette fit: every outline ray against every moving part.

:func:`outline_residuals` computes, for each ray, the signed pixel distance to the nearest part
and its Jacobian (:mod:`~ivr_pin.vision.silhouette_fit` has the maths), in one pass over rays
and parts: numpy's version made some twenty passes over (rays × parts) arrays, and a frame's
fit calls it a few times per view. It is compiled by numba from an explicit signature at import
(from the on-disk cache beside this module after the first time); ``_outline_residuals_py`` is
the same function uncompiled, the tests' reference.
"""

import math

import numba
import numpy as np

from ivr_pin.joint_vectors import FloatArray

_F8_1D_IN = numba.types.Array(numba.float64, 1, "A", readonly=True)
_F8_2D_IN = numba.types.Array(numba.float64, 2, "A", readonly=True)
_F8_3D_IN = numba.types.Array(numba.float64, 3, "A", readonly=True)


def _outline_residuals_py(
    starts: FloatArray,
    ends: FloatArray,
    radii: FloatArray,
    start_jacobians: FloatArray,
    end_jacobians: FloatArray,
    origin: FloatArray,
    rays: FloatArray,
    focal: float,
    inset: float,
    residuals: FloatArray,
    jacobians: FloatArray,
) -> None:
    parts = starts.shape[0]
    nq = start_jacobians.shape[2]
    for i in range(rays.shape[0]):
        dx, dy, dz = rays[i, 0], rays[i, 1], rays[i, 2]
        best, best_k, best_s, best_t = math.inf, -1, 0.0, 0.0
        for k in range(parts):
            wx = starts[k, 0] - origin[0]
            wy = starts[k, 1] - origin[1]
            wz = starts[k, 2] - origin[2]
            ex = ends[k, 0] - starts[k, 0]
            ey = ends[k, 1] - starts[k, 1]
            ez = ends[k, 2] - starts[k, 2]
            b = dx * ex + dy * ey + dz * ez
            dd = dx * wx + dy * wy + dz * wz
            ee = ex * wx + ey * wy + ez * wz
            c = ex * ex + ey * ey + ez * ez
            ww = wx * wx + wy * wy + wz * wz
            denominator = c - b * b
            s = 0.0
            if denominator > 1e-12 * max(c, 1e-12):
                s = min(max((b * dd - ee) / denominator, 0.0), 1.0)
            t = dd + s * b
            distance = math.sqrt(max(ww + 2.0 * s * ee + s * s * c - t * t, 0.0))
            phi = (distance - radii[k]) * focal / max(t, 1e-6)
            if phi < best:
                best, best_k, best_s, best_t = phi, k, s, t
        k = best_k
        # the unit vector from the ray's closest point to the part's, and ∂φ/∂P = (f n̂ − φ d)/t
        nx = starts[k, 0] + best_s * (ends[k, 0] - starts[k, 0]) - (origin[0] + best_t * dx)
        ny = starts[k, 1] + best_s * (ends[k, 1] - starts[k, 1]) - (origin[1] + best_t * dy)
        nz = starts[k, 2] + best_s * (ends[k, 2] - starts[k, 2]) - (origin[2] + best_t * dz)
        length = max(math.sqrt(nx * nx + ny * ny + nz * nz), 1e-12)
        scale = 1.0 / max(best_t, 1e-6)
        gx = (focal * nx / length - best * dx) * scale
        gy = (focal * ny / length - best * dy) * scale
        gz = (focal * nz / length - best * dz) * scale
        for j in range(nq):
            jacobians[i, j] = (1.0 - best_s) * (
                gx * start_jacobians[k, 0, j]
                + gy * start_jacobians[k, 1, j]
                + gz * start_jacobians[k, 2, j]
            ) + best_s * (
                gx * end_jacobians[k, 0, j]
                + gy * end_jacobians[k, 1, j]
                + gz * end_jacobians[k, 2, j]
            )
        residuals[i] = best + inset


_outline_residuals = numba.njit(
    numba.void(
        _F8_2D_IN,
        _F8_2D_IN,
        _F8_1D_IN,
        _F8_3D_IN,
        _F8_3D_IN,
        _F8_1D_IN,
        _F8_2D_IN,
        numba.float64,
        numba.float64,
        numba.float64[:],
        numba.float64[:, :],
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_outline_residuals_py)


def outline_residuals(
    starts: FloatArray,
    ends: FloatArray,
    radii: FloatArray,
    start_jacobians: FloatArray,
    end_jacobians: FloatArray,
    origin: FloatArray,
    rays: FloatArray,
    focal: float,
    inset: float,
) -> tuple[FloatArray, FloatArray]:
    """φ + ``inset`` (N,) px and ∂φ/∂q (N, nq) px/rad of each ray (N, 3) against the nearest
    of the parts (starts, ends (K, 3) m, radii (K,) m, their Jacobians (K, 3, nq) m/rad), seen
    from ``origin`` (3,) m with focal length ``focal`` px. K ≥ 1."""
    count, nq = rays.shape[0], start_jacobians.shape[2]
    residuals = np.empty(count)
    jacobians = np.empty((count, nq))
    _outline_residuals(
        starts, ends, radii, start_jacobians, end_jacobians, origin, rays, focal, inset,
        residuals, jacobians,
    )  # fmt: skip
    return residuals, jacobians
