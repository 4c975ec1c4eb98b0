r"""Clearance of one frame from an obstacle point: its distance, gradient and a velocity away.

A frame of the arm (the green joint sphere, joint 4, by default) and an obstacle point
:math:`p_o`, both in the base frame (m). (The tracker's own clearance is the whole arm's, from
its collision geometry: :mod:`ivr_pin.control.box_clearance_task`; this one point's is a task
to build a :class:`~ivr_pin.control.task_level.TaskLevel` from, as ``examples/panda.py`` does.)
With :math:`p(q)` the frame's position and :math:`J(q) = \partial p/\partial q` its ``(3, n)``
linear Jacobian (m/rad, Pinocchio's ``LOCAL_WORLD_ALIGNED``):

.. math::  d(q) = \lVert p(q) - p_o\rVert \quad (\mathrm m), \qquad
           \nabla d(q) = J(q)^\top \frac{p(q) - p_o}{d(q)} \quad (\mathrm{m/rad}),

analytic (no finite differences): :math:`\partial d/\partial q_j` is the component along the unit
vector from the obstacle of how fast joint *j* moves the frame.

The secondary joint velocity climbs that gradient while the frame is closer than the activation
distance :math:`d_a`:

.. math::  \dot q_0 = k\,w(d/d_a)\,\nabla d, \qquad
           w(s) = \begin{cases} 1 - 3s^2 + 2s^3 & 0 \le s < 1 \\ 0 & s \ge 1 \end{cases}

with gain :math:`k` (rad²/(m·s): 1/s for a gradient in m/rad, so that :math:`\dot q_0` is in
rad/s). The activation :math:`w` is the complement of the cubic smoothstep: 1 at the obstacle,
falling monotonically to 0 at :math:`d_a`, with :math:`w(1) = w'(1) = 0`. So :math:`\dot q_0`
*and its derivative* are continuous where the task switches on: the command does not chatter
as the frame crosses :math:`d_a` (a hard switch, or a :math:`1 - s` ramp, would jump in value
or in slope there), and beyond :math:`d_a` the secondary is exactly zero. Near the obstacle
:math:`\dot q_0 \to k\,\nabla d` (the flat start, :math:`w'(0) = 0`, keeps the push bounded).

**At d = 0** (the frame at the obstacle point, to within 1e-12 m) the direction away is
undefined. The gradient is then taken as zero, which is a subgradient of the distance (a norm)
at its kink, so :math:`\dot q_0 = 0`: the secondary waits for the primary or the next step to
move the frame off the point rather than pick an arbitrary direction.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ivr_pin.control.clearance_kernels import activation as _activation
from ivr_pin.control.clearance_kernels import clearance_kernel
from ivr_pin.control.inputs import finite_array, float_array, require_finite
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import ArmModel

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
AT_OBSTACLE = 1e-12
"""m: closer than this to the obstacle point, the gradient is taken as zero."""


@dataclass(frozen=True)
class ClearanceParameters:
    """The secondary task's gain and reach.

    Attributes:
        gain: :math:`k`, rad²/(m·s) (1/s per m/rad of gradient), > 0: the joint velocity per
            unit of gradient next to the obstacle.
        activation_distance: :math:`d_a`, m, > 0: beyond this the secondary velocity is zero.
    """

    # the activation distance covers the green joint's distances from the box on the original
    # orbits, so the task is active all along them
    gain: float = 3.0
    activation_distance: float = 6.0

    def __post_init__(self) -> None:
        for name, unit in (("gain", "rad²/(m·s)"), ("activation_distance", "m")):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise InputError(
                    f"ClearanceParameters.{name} must be a finite number > 0 ({unit}); "
                    f"got {value!r}"
                )


def activation(distance: float, activation_distance: float) -> float:
    r""":math:`w(d/d_a)`: 1 at the obstacle, 0 from :math:`d_a` on, :math:`C^1` everywhere
    (compiled: :func:`ivr_pin.control.clearance_kernels.activation`, which the step uses)."""
    return float(_activation(float(distance), float(activation_distance)))


@dataclass(frozen=True, eq=False)
class ClearanceTerm:
    r"""The clearance task at one configuration.

    Attributes:
        distance: :math:`d`, m.
        gradient: :math:`\nabla d`, ``(n,)`` m/rad (zero at :math:`d = 0`).
        activation: :math:`w(d/d_a) \in [0, 1]`.
        velocity: :math:`\dot q_0 = k\,w\,\nabla d`, ``(n,)`` rad/s.
        position: the frame's position :math:`p(q)`, ``(3,)`` m, base frame.
    """

    distance: float
    gradient: FloatArray
    activation: float
    velocity: FloatArray
    position: FloatArray


class Clearance:
    """Distance of a frame from an obstacle point, its gradient and the secondary velocity.

    The maths are in this module's docstring.

    Args:
        arm: the robot model (any :class:`ArmModel`, e.g. one from
            :meth:`ArmModel.from_pinocchio`); its ``Data`` workspace is used.
        parameters: gain and activation distance; ``None`` takes the defaults.
        frame: the frame kept clear of the obstacle.

    Raises:
        UnknownFrameError: ``arm`` has no frame ``frame``.
    """

    def __init__(
        self,
        arm: ArmModel,
        parameters: ClearanceParameters | None = None,
        *,
        frame: str = "green",
    ) -> None:
        self.arm = arm
        self.parameters = ClearanceParameters() if parameters is None else parameters
        self.frame = frame
        self.frame_id = arm.frame_id(frame)  # raises UnknownFrameError for a wrong name
        self.nq = arm.nq
        self._model = arm.model
        self._data = arm.data
        # the Data owns the frame's placement and never reallocates it: read through a view
        self._translation = arm.data.oMf[self.frame_id].translation
        self._gain = float(self.parameters.gain)
        self._reach = float(self.parameters.activation_distance)
        self._q_shape = (arm.nq,)
        self._out_size = 2 * arm.nq + 3

    def evaluate(self, q: npt.ArrayLike, obstacle: npt.ArrayLike) -> ClearanceTerm:
        """The task at ``q`` (``(n,)`` rad) for the ``obstacle`` point (``(3,)`` m, base frame).

        One Pinocchio call and one compiled kernel, which checks the inputs are finite; a bad
        input is then named by the Python checks.

        Raises:
            InputError: a wrong shape, a NaN or an infinity.
        """
        qs = float_array(q, self._q_shape, "q")
        p_o = float_array(obstacle, (3,), "obstacle")
        # a non-finite q only gives a non-finite Jacobian, refused below with q's name
        jacobian = pin.computeFrameJacobian(
            self._model, self._data, qs, self.frame_id, _LOCAL_WORLD_ALIGNED
        )
        # computeFrameJacobian has placed the frame: its translation (a view kept) is p(q)
        out = np.empty(self._out_size)
        finite, distance, weight = clearance_kernel(
            self._translation, jacobian, p_o, self._gain, self._reach, AT_OBSTACLE, out
        )
        if not finite:
            as_joint_vector(qs, self.nq)
            finite_array(p_o, (3,), "obstacle")
        return self._term(out, distance, weight)

    def from_kinematics(
        self, position: npt.ArrayLike, jacobian: npt.ArrayLike, obstacle: npt.ArrayLike
    ) -> ClearanceTerm:
        """The task from the frame's ``position`` (``(3,)`` m) and ``jacobian`` (``(3, n)``
        m/rad), for a controller that has already run the kinematics.

        Raises:
            InputError: a wrong shape, a NaN or an infinity.
        """
        p = float_array(position, (3,), "position")
        j = float_array(jacobian, (3, self.nq), "jacobian")
        p_o = float_array(obstacle, (3,), "obstacle")
        out = np.empty(self._out_size)
        finite, distance, weight = clearance_kernel(
            p, j, p_o, self._gain, self._reach, AT_OBSTACLE, out
        )
        if not finite:
            for value, name in ((p, "position"), (j, "jacobian"), (p_o, "obstacle")):
                require_finite(value, name)
        return self._term(out, distance, weight)

    def _term(self, out: FloatArray, distance: float, weight: float) -> ClearanceTerm:
        """The ClearanceTerm whose arrays are views of the kernel's ``out``."""
        n = self.nq
        # the fields in their order, positionally: the hot path's cheapest call of __init__
        return ClearanceTerm(
            distance,
            out[:n],  # gradient
            weight,  # activation
            out[n : 2 * n],  # velocity
            out[2 * n : 2 * n + 3],  # position
        )

    def distance(self, q: npt.ArrayLike, obstacle: npt.ArrayLike) -> float:
        """:math:`d(q)`, m: the frame's distance from the ``obstacle`` point."""
        position = self.arm.frame_position(q, self.frame)
        p_o = finite_array(obstacle, (3,), "obstacle")
        return float(np.linalg.norm(position - p_o))
