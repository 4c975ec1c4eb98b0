"""Checking a controller's array and time-step arguments at its boundary, cheaply.

The usual inputs (float64 arrays of the right shape, a float time step) pass unconverted, after
a type, dtype and shape test; anything else is converted or refused with an
:class:`~ivr_pin.errors.InputError` naming the argument, what was given and what was expected.
Finiteness is checked separately (inside the compiled kernels where there is one).
"""

import math

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, real_array

_FLOAT64 = np.dtype(np.float64)


def float_array(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """``value`` as a float64 array of ``shape`` (not checked for finiteness)."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == shape:
        return value
    try:
        array = real_array(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a float array of shape {shape}; got {value!r}") from None
    if array.shape != shape:
        raise InputError(f"{name} must have shape {shape}; got an array of shape {array.shape}")
    return array


MAX_JACOBIAN_ENTRY = 1e150
"""m/rad: a Jacobian entry beyond this is refused; the controllers square the Jacobian, and
those squares would overflow (a lever arm of 1e150 m is no robot's)."""


def jacobian_array(value: npt.ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    """``value`` as a float64 Jacobian of ``shape`` whose entries' squares do not overflow
    (NaN and infinities pass, for the caller's finiteness check to name)."""
    array = float_array(value, shape, "jacobian")
    if (
        array.size
        and not (array.min() >= -MAX_JACOBIAN_ENTRY and array.max() <= MAX_JACOBIAN_ENTRY)
        and np.isfinite(array).all()
    ):
        raise InputError(
            f"jacobian entries must be at most {MAX_JACOBIAN_ENTRY:g} m/rad in magnitude "
            f"(their squares overflow); got {array!r}"
        )
    return array


def finite_array(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """``value`` as a finite float64 array of ``shape``."""
    array = float_array(value, shape, name)
    require_finite(array, name)
    return array


def require_finite(array: FloatArray, name: str) -> None:
    """Raise an :class:`InputError` naming ``name`` if ``array`` holds a NaN or an infinity."""
    finite = np.isfinite(array)
    if not finite.all():
        first = tuple(int(i) for i in np.argwhere(~finite)[0])
        raise InputError(f"{name} must be finite; got {array[first]} at index {first}: {array!r}")


def time_step(dt: object) -> float:
    """``dt`` as a float, s; an :class:`InputError` unless it is a finite number > 0."""
    if type(dt) is not float:
        if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating):
            raise InputError(f"dt must be a time step in seconds; got {dt!r}")
        dt = float(dt)
    if not 0.0 < dt < math.inf:
        raise InputError(f"dt must be a finite time step > 0 s; got {dt!r}")
    return dt
