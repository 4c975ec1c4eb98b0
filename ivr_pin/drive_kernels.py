r"""The compiled step of :class:`~ivr_pin.drive.JointReference` (the servos' reference moved one
physics step, joint by joint), and the World's servo controls of each step.

The World's servos advance their reference every 2 ms physics step (16 or 17 times a camera
frame), and the joint estimate's replica of the drive once a frame per call; numpy's twenty
operations on four-element arrays took 35 µs a step, six times MuJoCo's own step. The maths is
:meth:`~ivr_pin.drive.JointReference.advance`'s, written per joint in the same order, so the
results are the same to the bit. Compiled by numba from an explicit signature at import (from
the on-disk cache beside this module after the first time); each ``_..._py`` is the same
function uncompiled, the tests' reference. :func:`servo_controls` and :func:`exceeds` are the
World's per-step glue between MuJoCo's calls (the set points, the feedforward torques, the speed
check), elementwise in numpy's order.
"""

import math
from collections.abc import Callable

import numba
import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray

_F8_1D_IN = numba.types.Array(numba.float64, 1, "A", readonly=True)


def _advance_py(
    position: FloatArray,
    velocity: FloatArray,
    target: FloatArray,
    target_velocity: FloatArray,
    dt: float,
    velocity_limit: FloatArray,
    acceleration_limit: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    bounded: bool,
    new_position: FloatArray,
    new_velocity: FloatArray,
    new_acceleration: FloatArray,
) -> None:
    for i in range(position.shape[0]):
        # the error to where the target was at the step's start, not where it is at its end:
        # a reference that closed on the end rode a whole step ahead of a moving target
        error = (target[i] - target_velocity[i] * dt) - position[i]
        distance = abs(error)
        step = acceleration_limit[i] * dt
        half = step / 2
        braking = math.sqrt(2 * acceleration_limit[i] * distance + half**2) - half
        sign = 1.0 if error > 0 else -1.0 if error < 0 else 0.0
        wanted = target_velocity[i] + sign * min(braking, distance / dt)
        wanted = min(max(wanted, -velocity_limit[i]), velocity_limit[i])
        if bounded:
            accelerate = 2 * acceleration_limit[i]
            up = max(upper[i] - position[i], 0.0)
            down = max(position[i] - lower[i], 0.0)
            low = -(math.sqrt(accelerate * down + half**2) - half)
            high = math.sqrt(accelerate * up + half**2) - half
            wanted = min(max(wanted, low), high)
        change = min(max(wanted - velocity[i], -step), step)
        new_velocity[i] = velocity[i] + change
        new_acceleration[i] = change / dt
        moved = position[i] + new_velocity[i] * dt
        if bounded:
            # braking in whole steps of a·dt can pass v_stop's continuous stop by up to a·dt²
            moved = min(max(moved, lower[i]), upper[i])
        new_position[i] = moved


advance: Callable[..., None] = numba.njit(
    numba.void(
        _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, numba.float64, _F8_1D_IN, _F8_1D_IN,
        _F8_1D_IN, _F8_1D_IN, numba.boolean, numba.float64[:], numba.float64[:],
        numba.float64[:],
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_advance_py)  # fmt: skip
"""``advance(position, velocity, target, target_velocity, dt, velocity_limit,
acceleration_limit, lower, upper, bounded, new_position, new_velocity, new_acceleration)``: one
step of :meth:`~ivr_pin.drive.JointReference.advance` into the three ``new_`` arrays (the
position limits apply where ``bounded``)."""


def _advance_along_py(
    start: FloatArray,
    span: FloatArray,
    fraction: float,
    target_velocity: FloatArray,
    dt: float,
    velocity_limit: FloatArray,
    acceleration_limit: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    bounded: bool,
    target: FloatArray,
    position: FloatArray,
    velocity: FloatArray,
    acceleration: FloatArray,
) -> None:
    for i in range(start.shape[0]):
        target[i] = start[i] + span[i] * fraction
    # each joint reads its own position and velocity before it writes them: in place is safe
    advance(
        position, velocity, target, target_velocity, dt, velocity_limit, acceleration_limit,
        lower, upper, bounded, position, velocity, acceleration,
    )  # fmt: skip


def _servo_controls_py(
    position: FloatArray,
    velocity: FloatArray,
    lead: FloatArray,
    inertia_times_acceleration: FloatArray,
    bias: FloatArray,
    gravity_compensation: FloatArray,
    dofs: npt.NDArray[np.int64],
    servos: npt.NDArray[np.int64],
    feedforward: npt.NDArray[np.int64],
    controls: FloatArray,
) -> None:
    for i in range(position.shape[0]):
        controls[servos[i]] = position[i] + lead[i] * velocity[i]
        dof = dofs[i]
        controls[feedforward[i]] = (
            inertia_times_acceleration[dof] + bias[dof]
        ) - gravity_compensation[dof]


def _exceeds_py(velocity: FloatArray, dofs: npt.NDArray[np.int64], bound: FloatArray) -> bool:
    # a loop, not any(generator): numba compiles loops, not generator expressions
    for i in range(dofs.shape[0]):  # noqa: SIM110
        if abs(velocity[dofs[i]]) > bound[i]:
            return True
    return False


advance_along: Callable[..., None] = numba.njit(
    numba.void(
        _F8_1D_IN, _F8_1D_IN, numba.float64, _F8_1D_IN, numba.float64, _F8_1D_IN, _F8_1D_IN,
        _F8_1D_IN, _F8_1D_IN, numba.boolean, numba.float64[:], numba.float64[:],
        numba.float64[:], numba.float64[:],
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_advance_along_py)  # fmt: skip
"""``advance_along(start, span, fraction, target_velocity, dt, velocity_limit,
acceleration_limit, lower, upper, bounded, target, position, velocity, acceleration)``: the
target ``start + span · fraction`` written into ``target``, then :func:`advance`'s step of
``position``, ``velocity`` and ``acceleration`` in place."""
_I8_1D_IN = numba.types.Array(numba.int64, 1, "A", readonly=True)
servo_controls: Callable[..., None] = numba.njit(
    numba.void(
        _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _F8_1D_IN, _I8_1D_IN, _I8_1D_IN,
        _I8_1D_IN, numba.float64[:],
    ),
    cache=True,
    nogil=True,
    error_model="numpy",
)(_servo_controls_py)  # fmt: skip
"""``servo_controls(position, velocity, lead, inertia_times_acceleration, bias,
gravity_compensation, dofs, servos, feedforward, controls)``: each joint's servo set point
(its reference position plus ``lead`` times its reference velocity) and its feedforward torque
(:math:`M a_{ref} + c - g_{comp}` at its dof) written into MuJoCo's ``controls``."""
exceeds: Callable[..., bool] = numba.njit(
    numba.boolean(_F8_1D_IN, _I8_1D_IN, _F8_1D_IN), cache=True, nogil=True
)(_exceeds_py)
"""``exceeds(velocity, dofs, bound)``: whether some joint's speed (``velocity[dofs[i]]``) is
beyond its ``bound``."""
