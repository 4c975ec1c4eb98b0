r"""One level of a task stack, and the hard inequalities every level must keep.

A stack of :class:`TaskLevel` is an ordered list of wishes on the joint velocities
:math:`\dot q` (rad/s): level :math:`k` wants :math:`A_k\dot q = b_k`, and a level may use only
the freedom the levels above it leave. The three formulations that solve a stack
(:class:`~ivr_pin.control.stack_projector.StackProjector`,
:class:`~ivr_pin.control.stack_qp.WeightedStackQP`,
:class:`~ivr_pin.control.stack_qp.StrictStackQP`) all take the same levels.

A row may be zero: it asks for nothing. A task that switches on and off (the clearance task,
the joint margins) scales its rows and targets by an activation :math:`w \in [0, 1]`; with the
level's ``damping`` :math:`\mu > 0` the answer then moves continuously as :math:`w` passes 0,
since a damped least-squares step along a row of norm :math:`w\lVert a\rVert` is of order
:math:`w^2/\mu^2` there (undamped, it would jump from nothing to the full step).

:class:`LinearInequalities` are constraints :math:`C\dot q \le d`, hard in the QPs at every
level (like the joint limits): the arm's velocity damper against the box is one.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.control.inputs import float_array, require_finite
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, real_array

_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True, eq=False)
class TaskLevel:
    r"""One level of a task stack: :math:`A\dot q = b`, as well as the levels above allow.

    Attributes:
        matrix: :math:`A`, ``(m, n)``, the task's Jacobian (units of the task per rad: m/rad for
            a point, 1 for a joint).
        target: :math:`b`, ``(m,)``, the task velocity wanted (m/s for a point, rad/s for a
            joint).
        damping: :math:`\mu \ge 0`, in the units of :math:`A`: the level's damped least squares,
            :math:`\lVert A\dot q - b\rVert^2 + \mu^2\lVert\dot q - \dot q_{above}\rVert^2`. The
            first level's damping comes from the controller's
            :class:`~ivr_pin.control.damping.Damping` law instead, and this field is ignored there.
        name: what the level is, for logs and errors.
    """

    matrix: FloatArray
    target: FloatArray
    damping: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        matrix, target, damping = self.matrix, self.target, self.damping
        # the usual inputs (float64 arrays, a float damping) pass after type, shape and
        # finiteness tests (a sum would be cheaper, but infinities of both signs make it warn)
        if not (
            type(matrix) is np.ndarray
            and matrix.dtype is _FLOAT64
            and matrix.ndim == 2
            and type(target) is np.ndarray
            and target.dtype is _FLOAT64
            and target.shape == (matrix.shape[0],)
            and matrix.shape[0] >= 1
            and matrix.shape[1] >= 1
            and type(damping) is float
            and 0.0 <= damping < math.inf
            and bool(np.isfinite(matrix).all())
            and bool(np.isfinite(target).all())
        ):
            self._convert()

    def _convert(self) -> None:
        """Check and convert what the fast path of ``__post_init__`` did not take."""
        label = f"TaskLevel {self.name!r}" if self.name else "TaskLevel"
        try:
            matrix = np.asarray(real_array(self.matrix), dtype=np.float64)
            target = np.asarray(real_array(self.target), dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(
                f"{label}: matrix and target must be arrays of numbers; got {self.matrix!r} and "
                f"{self.target!r}"
            ) from None
        if matrix.ndim != 2 or matrix.shape[0] < 1 or matrix.shape[1] < 1:
            raise InputError(f"{label}: matrix must be an (m, n) array; got shape {matrix.shape}")
        if target.shape != (matrix.shape[0],):
            raise InputError(
                f"{label}: target must have shape ({matrix.shape[0]},) for a matrix of shape "
                f"{matrix.shape}; got {target.shape}"
            )
        require_finite(matrix, f"{label} matrix")
        require_finite(target, f"{label} target")
        damping = self.damping
        if isinstance(damping, bool) or not (
            isinstance(damping, int | float) and math.isfinite(damping) and damping >= 0
        ):
            raise InputError(f"{label}: damping must be a finite number >= 0; got {damping!r}")
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "damping", float(damping))

    @property
    def rows(self) -> int:
        """:math:`m`, the task's dimension."""
        return int(self.matrix.shape[0])

    def residual(self, dq: npt.ArrayLike) -> FloatArray:
        r""":math:`A\dot q - b`, ``(m,)``: how far ``dq`` (``(n,)`` rad/s) misses the task."""
        return self.matrix @ float_array(dq, (self.matrix.shape[1],), "dq") - self.target


@dataclass(frozen=True, eq=False)
class LinearInequalities:
    r""":math:`C\dot q \le d`, hard constraints on the joint velocities.

    Attributes:
        matrix: :math:`C`, ``(k, n)``; ``k`` may be 0.
        bound: :math:`d`, ``(k,)``; ``+inf`` leaves a row free.
        name: what they are, for logs and errors.
    """

    matrix: FloatArray
    bound: FloatArray
    name: str = ""

    def __post_init__(self) -> None:
        matrix = np.asarray(real_array(self.matrix), dtype=np.float64)
        bound = np.asarray(real_array(self.bound), dtype=np.float64)
        label = f"LinearInequalities {self.name!r}" if self.name else "LinearInequalities"
        if matrix.ndim != 2 or bound.shape != (matrix.shape[0],):
            raise InputError(
                f"{label}: matrix must be (k, n) and bound (k,); got {matrix.shape} and "
                f"{bound.shape}"
            )
        require_finite(matrix, f"{label} matrix")
        if np.isnan(bound).any() or (bound == -np.inf).any():
            raise InputError(f"{label}: bound must be finite or +inf; got {bound!r}")
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "bound", bound)

    @property
    def rows(self) -> int:
        """:math:`k`."""
        return int(self.matrix.shape[0])

    def violation(self, dq: npt.ArrayLike) -> float:
        r""":math:`\max(0, \max_i (C\dot q - d)_i)`: how far ``dq`` breaks them at worst."""
        if self.rows == 0:
            return 0.0
        excess = self.matrix @ float_array(dq, (self.matrix.shape[1],), "dq") - self.bound
        return max(0.0, float(excess.max()))


def check_stack(levels: Sequence[TaskLevel], n: int) -> None:
    """Raise :class:`InputError` unless ``levels`` is a non-empty sequence of TaskLevels with
    ``n`` columns each."""
    if not levels:
        raise InputError("a task stack needs at least one level")
    for index, level in enumerate(levels):
        if not isinstance(level, TaskLevel):
            raise InputError(f"level {index} must be a TaskLevel; got {type(level).__name__}")
        if level.matrix.shape[1] != n:
            raise InputError(
                f"level {index} ({level.name or 'unnamed'}) has {level.matrix.shape[1]} columns; "
                f"the controller has {n} joints"
            )
