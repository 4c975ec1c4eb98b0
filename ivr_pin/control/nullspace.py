r"""The null-space projector :math:`N = I - J^+ J` of a Jacobian.

For an ``(m, n)`` Jacobian :math:`J` (m/rad), :math:`N = I - J^+ J` with the *undamped*
pseudo-inverse is the orthogonal projector onto the null space of :math:`J`: :math:`J N = 0`,
:math:`N^2 = N = N^\top`, so a joint velocity :math:`N\dot q_0` leaves the task velocity
unchanged (:math:`J N \dot q_0 = 0`) wherever the arm is. Singular values below
``rank_tolerance`` × :math:`\sigma_{max}` count as zero: their directions belong to the null
space. Computed from one SVD of :math:`J` by one-sided Jacobi
(:mod:`ivr_pin.control.projector_kernels`, compiled), accurate in the relative sense.

The task stack's recursive projectors are :class:`~ivr_pin.control.stack_projector.StackProjector`.
"""

import numpy as np
import numpy.typing as npt

from ivr_pin.control.inputs import require_finite
from ivr_pin.control.projector_kernels import projector_matrix
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

DEFAULT_RANK_TOLERANCE = 1e-12
"""Singular values below this fraction of the largest count as zero in :math:`J^+`."""


def nullspace_projector(
    jacobian: npt.ArrayLike, rank_tolerance: float = DEFAULT_RANK_TOLERANCE
) -> FloatArray:
    r""":math:`N = I - J^+ J`, ``(n, n)``: the orthogonal projector onto the null space of the
    ``(m, n)`` ``jacobian`` (undamped pseudo-inverse; singular values below ``rank_tolerance`` ×
    :math:`\sigma_{max}` count as zero).

    Raises:
        InputError: ``jacobian`` is not a finite 2-D array.
    """
    j = np.asarray(jacobian, dtype=np.float64)
    if j.ndim != 2:
        raise InputError(f"jacobian must be an (m, n) array; got shape {j.shape}")
    require_finite(j, "jacobian")
    out = np.empty((j.shape[1], j.shape[1]))
    projector_matrix(j, _tolerance(rank_tolerance), out)
    return out


def _tolerance(rank_tolerance: float) -> float:
    if isinstance(rank_tolerance, bool) or not (
        isinstance(rank_tolerance, int | float) and 0.0 <= rank_tolerance < 1.0
    ):
        raise InputError(f"rank_tolerance must be a number in [0, 1); got {rank_tolerance!r}")
    return float(rank_tolerance)
