"""Checking joint vectors at the package boundary: shape, dtype and finiteness.

The fast path (an already-good float64 array) costs well under a microsecond, so it can sit in
front of every kinematics call; everything else goes through one slow path that converts or says
exactly what was wrong.
"""

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError

FloatArray = npt.NDArray[np.float64]

_FLOAT64 = np.dtype(np.float64)


def as_joint_vector(q: npt.ArrayLike, nq: int, name: str = "q") -> FloatArray:
    """``q`` as a finite float64 array of shape ``(nq,)``, or an :class:`InputError` saying why."""
    if (
        type(q) is np.ndarray
        and q.dtype is _FLOAT64
        and q.shape == (nq,)
        # (a weighted sum would be cheaper, but +inf meeting -inf in it warns)
        and bool(np.isfinite(q).all())
    ):
        return q
    return _checked(q, (nq,), name)


def as_joint_batch(q: npt.ArrayLike, nq: int, name: str = "q") -> tuple[FloatArray, bool]:
    """``q`` as a finite float64 array of shape ``(N, nq)`` and whether it was one vector ``(nq,)``.

    A single vector is returned as a batch of one, so vectorised code has one shape to handle.
    """
    array = _to_float_array(q, name)
    if array.ndim not in (1, 2) or array.shape[-1] != nq:
        raise InputError(
            f"{name} must have shape ({nq},) or (N, {nq}); got an array of shape {array.shape}"
        )
    _require_finite(array, name)
    return (array[np.newaxis], True) if array.ndim == 1 else (array, False)


def real_array(value: npt.ArrayLike) -> FloatArray:
    """``np.asarray(value, dtype=np.float64)``, but a :class:`TypeError` for complex numbers,
    whose imaginary parts numpy would drop with only a ``ComplexWarning``."""
    if np.iscomplexobj(value):
        raise TypeError("complex numbers are not real")
    return np.asarray(value, dtype=np.float64, order="C")


def _to_float_array(q: npt.ArrayLike, name: str) -> FloatArray:
    try:
        return real_array(q)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be an array of joint angles; got {q!r} ({error})") from None


def _checked(q: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    array = _to_float_array(q, name)
    if array.shape != shape:
        raise InputError(
            f"{name} must have shape {shape} (one value per joint); "
            f"got an array of shape {array.shape}: {array!r}"
        )
    _require_finite(array, name)
    return array


def _require_finite(array: FloatArray, name: str) -> None:
    finite = np.isfinite(array)
    if not finite.all():
        where = np.argwhere(~finite)
        first = tuple(int(i) for i in where[0])
        index = first[0] if len(first) == 1 else first
        count = f"{len(where)} non-finite entr{'y' if len(where) == 1 else 'ies'}"
        raise InputError(f"{name} must be finite; got {array[first]} at index {index} ({count})")
