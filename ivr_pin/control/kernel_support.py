"""What the compiled kernels of ``ivr_pin.control`` share: numba's types, the compile helper and
the input checks that run inside the kernels.

Every kernel is compiled by :func:`compiled` from an explicit signature, at import (from the
on-disk cache beside its module after the first time), so no step of a run pays for a
compilation. Inputs are typed as read-only ``'A'``-layout arrays, which accept any strides (a
row slice of Pinocchio's ``6 × n`` Jacobian) and read-only and writable arrays alike.

Layout of ``limits`` wherever a kernel takes it: a ``(6, n)`` array whose rows are the lower and
upper position limits (rad), the velocity limits (rad/s), 1.0 for a continuous joint (0.0 for
one with end stops), the acceleration limits (rad/s², 0.0: none) and the acceleration window's
centre (rad/s), as :func:`ivr_pin.control.limits.limits_array` makes it. Kernels that know
nothing of the window read the first four rows only.
"""

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

from ivr_pin.control.inputs import MAX_JACOBIAN_ENTRY
from ivr_pin.joint_vectors import FloatArray

F8_2D_IN = numba.types.Array(numba.float64, 2, "A", readonly=True)
"""A read-only 2-D float64 array of any strides."""
F8_1D_IN = numba.types.Array(numba.float64, 1, "A", readonly=True)
"""A read-only 1-D float64 array of any strides."""
F8_2D = numba.float64[:, :]
"""A writable 2-D float64 array."""
F8_1D = numba.float64[:]
"""A writable 1-D float64 array."""
B1_1D = numba.boolean[:]
"""A writable 1-D boolean array."""

_Function = TypeVar("_Function", bound=Callable[..., Any])


def compiled(signature: Any, function: _Function) -> _Function:
    """``function`` compiled for ``signature`` (cached on disk, no GIL, numpy's error model:
    a division by zero gives an infinity or a NaN, as in numpy), typed as the Python function
    it computes."""
    return cast(
        _Function, numba.njit(signature, cache=True, nogil=True, error_model="numpy")(function)
    )


def _finite_1d_py(x: FloatArray) -> bool:
    # a loop, not all(generator): numba compiles loops, not generator expressions
    for value in x:  # noqa: SIM110
        if not math.isfinite(value):
            return False
    return True


def _usable_2d_py(x: FloatArray) -> bool:
    # also refuses entries whose squares overflow (inputs.MAX_JACOBIAN_ENTRY): the caller's
    # checks then say which it was, in one loop here
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if not abs(x[i, j]) <= MAX_JACOBIAN_ENTRY:
                return False
    return True


finite_1d = compiled(numba.boolean(F8_1D_IN), _finite_1d_py)
"""``finite_1d(x)``: every entry of the 1-D ``x`` is finite."""
usable_2d = compiled(numba.boolean(F8_2D_IN), _usable_2d_py)
"""``usable_2d(x)``: every entry of the 2-D ``x`` is finite and at most
:data:`~ivr_pin.control.inputs.MAX_JACOBIAN_ENTRY` in magnitude (its square does not overflow)."""
