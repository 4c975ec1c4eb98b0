r"""The whole arm's clearance from the box, as a task level and as a hard velocity damper.

For each collision geometry :math:`i` of the arm (:class:`~ivr_pin.arm_clearance.ArmBoxClearance`:
the URDF's collision shapes, measured against the box by coal) at the joints :math:`q`, the signed
distance :math:`d_i` (m), the witness point :math:`p_i` on the geometry and the unit normal
:math:`n_i` from the arm towards the box give the distance's rate

.. math::  \dot d_i = \nabla d_i\,\dot q + n_i^\top v_{box}, \qquad
           \nabla d_i = -n_i^\top J_{p_i}(q), \qquad
           J_{p_i} = J_v - [p_i - o]_\times J_\omega ,

with :math:`J_v, J_\omega` the linear and angular Jacobians of the geometry's joint at its
origin :math:`o` (Pinocchio's ``LOCAL_WORLD_ALIGNED``), :math:`v_{box}` the box's velocity (m/s,
its filter's estimate) and :math:`\nabla d_i` in m/rad. The witness point is held fixed to the
geometry over the step: exact for a sphere, the usual first-order model for the others.

**The task** (a :class:`~ivr_pin.control.task_level.TaskLevel`, one row per geometry): within
the activation distance :math:`d_a` each geometry should move away at a rate proportional to how
far inside it is,

.. math::  w_i\,\nabla d_i\,\dot q = w_i\bigl(k\,(d_a - d_i) - n_i^\top v_{box}\bigr),\qquad
           w_i = w(d_i/d_a) ,

:math:`w` the :math:`C^1` activation of :func:`~ivr_pin.control.clearance.activation` (1 at the
box, 0 from :math:`d_a` on), :math:`k` a gain (1/s). Rows out of reach are zero: they ask for
nothing. With the level's damping :math:`\mu > 0` the answer moves continuously as a row
switches on (:mod:`ivr_pin.control.task_level`).

**The damper** (a :class:`~ivr_pin.control.task_level.LinearInequalities`, hard in the QPs;
the velocity damper of Faverjon and Tournassoud, as collision-avoidance limits do in mink):
within the influence distance :math:`d_i^{inf}` a geometry may approach the box no faster than
the remaining margin over a time constant :math:`\tau` allows,

.. math::  \dot d_i \ge -\frac{d_i - d_s}{\tau}
           \iff -\nabla d_i\,\dot q \le \frac{d_i - d_s}{\tau} + n_i^\top v_{box} ,

so the distance decays at most exponentially towards the safety distance :math:`d_s` and, with
exact estimates and a perfect servo, never crosses it. A geometry beyond :math:`d^{inf}`
(and every geometry that cannot move: the base) gives a free row (``+inf``).
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.control.clearance_kernels import activation
from ivr_pin.control.inputs import finite_array
from ivr_pin.control.task_level import LinearInequalities, TaskLevel
from ivr_pin.errors import InputError
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import ArmModel

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class BoxClearanceParameters:
    """The clearance task's and damper's numbers.

    Attributes:
        activation_distance: :math:`d_a`, m: the task acts on geometries closer than this.
        gain: :math:`k`, 1/s: the task's wanted rate of moving away per m inside :math:`d_a`.
        damping: :math:`\\mu`, m/rad: the task level's damping.
        influence_distance: m: the damper constrains geometries closer than this. Far beyond
            what one step can cover matters little (the allowed approach (d − d_s)/τ is then
            fast), but a geometry outside it may travel that far in one step unchecked: a joint
            at 5 rad/s moves a point 6 m out by 1 m in a 33 ms step.
        safety_distance: :math:`d_s`, m: the damper keeps each geometry at least this far.
        time_constant: :math:`\\tau`, s: the damper's decay time towards :math:`d_s`.
    """

    activation_distance: float = 1.0
    gain: float = 1.0
    damping: float = 0.05
    influence_distance: float = 2.0
    safety_distance: float = 0.15
    time_constant: float = 0.25

    def __post_init__(self) -> None:
        for name in (
            "activation_distance",
            "gain",
            "damping",
            "influence_distance",
            "safety_distance",
            "time_constant",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value > 0
            ):
                raise InputError(
                    f"BoxClearanceParameters.{name} must be a finite number > 0; got {value!r}"
                )
        if self.safety_distance >= self.influence_distance:
            raise InputError(
                "BoxClearanceParameters.safety_distance must be below influence_distance; got "
                f"{self.safety_distance!r} and {self.influence_distance!r}"
            )


@dataclass(frozen=True, eq=False)
class BoxClearanceRows:
    """The clearance task and damper at one configuration.

    Attributes:
        level: the task level, one row per geometry.
        damper: the damper's inequalities, one row per geometry.
        distances: ``(g,)`` m, each geometry's signed distance from the box; ``inf`` for one
            beyond the reach of the task and the damper (not measured).
        gradients: ``(g, n)`` m/rad, each :math:`\\nabla d_i` (zero beyond that reach).
        closest: the index of the closest geometry (0 when none is within reach).
    """

    level: TaskLevel
    damper: LinearInequalities
    distances: FloatArray
    gradients: FloatArray
    closest: int

    @property
    def distance(self) -> float:
        """The arm's clearance, m: the least signed distance (``inf`` when no geometry is
        within the reach of the task and the damper)."""
        return float(self.distances[self.closest])


class BoxClearanceTask:
    """The arm's clearance from a box: task rows and damper rows (maths in the module docstring).

    Args:
        arm: the arm; its URDF's collision geometry is measured (see
            :class:`~ivr_pin.arm_clearance.ArmBoxClearance`).
        parameters: the numbers; ``None`` takes the defaults.
        clearance: the distance measurement, if one is already made for ``arm``.
        half_sizes: the box's half sizes, m (default the world's box).
    """

    def __init__(
        self,
        arm: ArmModel,
        parameters: BoxClearanceParameters | None = None,
        *,
        clearance: ArmBoxClearance | None = None,
        half_sizes: tuple[float, float, float] = BOX_HALF_SIZES,
    ) -> None:
        self.arm = arm
        self.parameters = BoxClearanceParameters() if parameters is None else parameters
        self.clearance = ArmBoxClearance(arm) if clearance is None else clearance
        self.half_sizes = tuple(float(h) for h in half_sizes)
        self.nq = arm.nq
        self._model = arm.model
        self._data = arm.model.createData()
        self._index = {name: i for i, name in enumerate(self.clearance.geometry_names)}
        self._reach = max(self.parameters.activation_distance, self.parameters.influence_distance)

    @property
    def geometries(self) -> int:
        """How many rows the task and the damper have: one per collision geometry."""
        return len(self.clearance.geometry_names)

    def rows(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        box_velocity: npt.ArrayLike | None = None,
    ) -> BoxClearanceRows:
        """The task and damper at ``q`` (``(n,)`` rad) for the box at ``box_centre`` (``(3,)``
        m, base frame) moving at ``box_velocity`` (``(3,)`` m/s; ``None``: at rest).

        Raises:
            InputError: a wrong shape, a NaN or an infinity.
        """
        qs = as_joint_vector(q, self.nq)
        centre = finite_array(box_centre, (3,), "box_centre")
        velocity = (
            np.zeros(3)
            if box_velocity is None
            else finite_array(box_velocity, (3,), "box_velocity")
        )
        p = self.parameters
        # only the geometries within reach of the task or the damper are measured (coal runs on
        # the few a cheap bound cannot rule out); the others' rows are zero or free
        found = self.clearance.evaluate_within(qs, centre, self.half_sizes, within=self._reach)
        count = self.geometries
        gradients = np.zeros((count, self.nq))
        distances = np.full(count, np.inf)
        matrix = np.zeros((count, self.nq))
        target = np.zeros(count)
        damper = np.zeros((count, self.nq))
        bound = np.full(count, np.inf)
        if found:
            model, data = self._model, self._data
            pin.computeJointJacobians(model, data, qs)
        for measured in found:
            i = self._index[measured.geometry]
            distances[i] = measured.distance
            joint = measured.joint
            if joint == 0:
                continue  # the base: nothing moves it
            jacobian = pin.getJointJacobian(model, data, joint, _LOCAL_WORLD_ALIGNED)
            lever = measured.arm_point - data.oMi[joint].translation
            point = jacobian[:3] - _cross_matrix(lever) @ jacobian[3:]
            gradient = -measured.normal @ point
            gradients[i] = gradient
            approach = float(measured.normal @ velocity)
            weight = float(activation(measured.distance, p.activation_distance))
            if weight > 0.0:
                matrix[i] = weight * gradient
                target[i] = weight * (
                    p.gain * (p.activation_distance - measured.distance) - approach
                )
            if measured.distance < p.influence_distance:
                damper[i] = -gradient
                bound[i] = (measured.distance - p.safety_distance) / p.time_constant + approach
        return BoxClearanceRows(
            level=TaskLevel(matrix, target, p.damping, "box clearance"),
            damper=LinearInequalities(damper, bound, "box damper"),
            distances=distances,
            gradients=gradients,
            closest=int(np.argmin(distances)),
        )


def _cross_matrix(v: FloatArray) -> FloatArray:
    """:math:`[v]_\\times`, so that :math:`[v]_\\times w = v \\times w`."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
