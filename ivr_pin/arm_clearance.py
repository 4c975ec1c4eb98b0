r"""The whole arm's clearance from a box: signed distance between the box and the arm's geometry.

The arm is its URDF's ``<collision>`` geometry, read by Pinocchio into a ``GeometryModel``
(``pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION)``): for the bundled arm a
cylinder per link and for the base, and a sphere at each joint. At a configuration :math:`q`
``pin.updateGeometryPlacements`` places every geometry :math:`A_i` in the base frame, and coal
measures each against the box :math:`B` (``coal.distance``, with ``enable_signed_distance``):

.. math::

    d(q, B) = \min_i \, d_s(A_i(q), B), \qquad
    d_s(A, B) = \begin{cases}
        \min_{a \in A,\, b \in B} \lVert a - b \rVert & A \cap B = \emptyset \\
        -\min \{ \lVert t \rVert : (A + t) \cap \mathring B = \emptyset \} & \text{otherwise}
    \end{cases}

so the signed distance is the gap where they are apart and minus the penetration depth (the
shortest translation that separates them) where they overlap. Sphere against box is solved in
closed form by coal; the other convex pairs (cylinder against box) by GJK, and the depth by EPA,
to coal's tolerances (:data:`GJK_TOLERANCE`, :data:`EPA_TOLERANCE`). The witness points
:math:`a^*` on the arm and :math:`b^*` on the box realise the distance,
:math:`\lVert b^* - a^* \rVert = |d|`, and the unit normal :math:`n` points from the arm to the
box, so that moving the box by :math:`\delta n` (:math:`\delta > 0`) moves it :math:`\delta`
further from that geometry.

Nothing here models contact: it is a measurement (the simulated world gives the arm no contacts,
on purpose, and the runs count the frames where the arm would be inside the box).
"""

import math
from dataclasses import dataclass

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ivr_pin.errors import InputError, IvrPinError, UrdfError
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray, as_joint_vector, real_array
from ivr_pin.model import ArmModel

GJK_TOLERANCE = 1e-9
"""coal's GJK tolerance: how far off an iterative (cylinder against box) distance may be, m."""
EPA_TOLERANCE = 1e-7
"""coal's EPA tolerance for a penetration depth, m. At 1e-9 EPA was seen to fail on about one
pair in 4000 (returning minus the largest double); at 1e-7, with :data:`EPA_ITERATIONS`, on
none of 24 000 random overlaps, the witness points within 3e-7 m of the surfaces."""
EPA_ITERATIONS = 128
"""coal's EPA iteration limit (its default is 64)."""
FALLBACK_EPA_TOLERANCE = 1e-6
"""Should EPA fail all the same, the pair is measured once more at this tolerance."""
ROTATION_TOLERANCE = 1e-9
"""How far from orthonormal (max-abs of RᵀR − I) a box rotation may be, and det R from 1."""

_FAILED = 1e100  # coal answers a failed EPA with minus the largest double
_TINY = np.full(3, 2.0**-1000)  # weights under which a finite vector's sum stays finite


@dataclass(frozen=True, eq=False)
class BoxClearance:
    """The arm's clearance from a box at one configuration; positions in the base frame, m.

    Attributes:
        distance: the signed distance, m: the gap where the arm and the box are apart, minus the
            penetration depth where they overlap (negative: penetrating).
        geometry: the closest geometry's name in the ``GeometryModel`` (``"green_0"``: the first
            collision geometry of the link ``green``).
        link: the frame (URDF link) that geometry belongs to (``"green"``).
        arm_point: (3,) the witness point on that geometry's surface.
        box_point: (3,) the witness point on the box's surface.
        normal: (3,) unit vector from the arm towards the box.
    """

    distance: float
    geometry: str
    link: str
    arm_point: FloatArray
    box_point: FloatArray
    normal: FloatArray

    @property
    def penetrating(self) -> bool:
        """Whether the arm is inside the box (``distance < 0``)."""
        return self.distance < 0.0


class ArmBoxClearance:
    """Signed distance between a box and every collision geometry of an arm.

    One instance owns its Pinocchio ``Data``, ``GeometryData`` and coal request: cheap to make,
    not safe to share between threads.

    Args:
        arm: the arm; its URDF's ``<collision>`` geometry is read unless ``geometry`` is given.
        geometry: the arm's ``pinocchio.GeometryModel``, built for ``arm.model``; needed for an
            arm wrapped by :meth:`ArmModel.from_pinocchio`, which has no URDF to read it from.

    Raises:
        UrdfError: no ``geometry`` and ``arm`` has no URDF file.
        InputError: ``geometry`` is not a ``GeometryModel``, has no geometry, or names a joint
            ``arm.model`` does not have.
    """

    def __init__(self, arm: ArmModel, geometry: pin.GeometryModel | None = None) -> None:
        if geometry is None:
            try:
                path = arm.urdf_path
            except UrdfError as error:
                raise UrdfError(
                    f"{error}: it has no collision geometry to read; pass the arm's "
                    "pinocchio.GeometryModel as geometry="
                ) from None
            geometry = pin.buildGeomFromUrdf(arm.model, str(path), pin.GeometryType.COLLISION)
        if not isinstance(geometry, pin.GeometryModel):
            raise InputError(
                f"geometry must be a pinocchio.GeometryModel; got {type(geometry).__name__}"
            )
        objects = list(geometry.geometryObjects)
        if not objects:
            raise InputError("geometry has no collision geometry: nothing to measure")
        foreign = [o.name for o in objects if o.parentJoint >= arm.model.njoints]
        if foreign:
            raise InputError(
                f"geometry {foreign} hang on joints that {arm.model.name!r} does not have: "
                "the GeometryModel was built for another model"
            )
        self.arm = arm
        self.geometry_model: pin.GeometryModel = geometry
        self._data: pin.Data = arm.model.createData()
        self._geometry_data: pin.GeometryData = geometry.createData()
        self._shapes = [o.geometry for o in objects]
        self.geometry_names: tuple[str, ...] = tuple(o.name for o in objects)
        """The arm's collision geometries, in the ``GeometryModel``'s order."""
        self.links: tuple[str, ...] = tuple(arm.model.frames[o.parentFrame].name for o in objects)
        """The frame (URDF link) of each geometry."""
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._request.gjk_tolerance = GJK_TOLERANCE
        self._request.epa_tolerance = EPA_TOLERANCE
        self._request.epa_max_iterations = EPA_ITERATIONS
        self._fallback = coal.DistanceRequest()
        self._fallback.enable_signed_distance = True
        self._fallback.gjk_tolerance = GJK_TOLERANCE
        self._fallback.epa_tolerance = FALLBACK_EPA_TOLERANCE
        self._fallback.epa_max_iterations = 4 * EPA_ITERATIONS
        self._result = coal.DistanceResult()
        self._cached_box: tuple[tuple[float, float, float], coal.Box] | None = None

    def __repr__(self) -> str:
        return f"ArmBoxClearance({list(self.geometry_names)})"

    def evaluate(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        half_sizes: npt.ArrayLike = BOX_HALF_SIZES,
        rotation: npt.ArrayLike | None = None,
    ) -> BoxClearance:
        """The arm's clearance from the box: the closest of its geometries.

        Args:
            q: (nq,) joint angles, rad.
            box_centre: (3,) the box's centre in the base frame, m.
            half_sizes: (3,) the box's half sizes along its own axes, m, each > 0 (default
                :data:`~ivr_pin.ground_truth.BOX_HALF_SIZES`, the world's box).
            rotation: (3, 3) the box's orientation in the base frame (its axes as columns);
                ``None``: axis-aligned.

        Returns:
            The signed distance of the closest geometry, which it is and the witness points; a
            tie goes to the first in :attr:`geometry_names`.

        Raises:
            InputError: an argument of the wrong shape, not finite, a half size ≤ 0 or a
                rotation that is not one; the message names the argument.
            IvrPinError: coal's EPA failed on a pair twice (not seen in testing).
        """
        found = self._measure(q, box_centre, half_sizes, rotation, every=False)
        return found[0]

    def evaluate_all(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        half_sizes: npt.ArrayLike = BOX_HALF_SIZES,
        rotation: npt.ArrayLike | None = None,
    ) -> tuple[BoxClearance, ...]:
        """Each geometry's clearance from the box, in the order of :attr:`geometry_names`;
        arguments and errors as for :meth:`evaluate`."""
        return self._measure(q, box_centre, half_sizes, rotation, every=True)

    def _measure(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        half_sizes: npt.ArrayLike,
        rotation: npt.ArrayLike | None,
        every: bool,
    ) -> tuple[BoxClearance, ...]:
        """Every geometry's clearance (``every``), or the closest one's alone."""
        q = as_joint_vector(q, self.arm.nq)
        placement = _box_placement(box_centre, rotation)
        box = self._box_shape(half_sizes)
        model, geometry_model = self.arm.model, self.geometry_model
        pin.updateGeometryPlacements(model, self._data, geometry_model, self._geometry_data, q)
        placements = self._geometry_data.oMg
        request, result = self._request, self._result
        found: list[BoxClearance] = []
        for index, shape in enumerate(self._shapes):
            # coal keeps the least distance a result has seen on its GJK paths (cylinder
            # against box) though not on the closed-form ones: without clear(), one overlap
            # would be every later call's answer
            result.clear()
            distance = coal.distance(shape, placements[index], box, placement, request, result)
            if not abs(distance) < _FAILED:
                distance = self._again(index, shape, box, placement)
            if every or not found or distance < found[0].distance:
                clearance = BoxClearance(
                    distance=float(distance),
                    geometry=self.geometry_names[index],
                    link=self.links[index],
                    arm_point=np.array(result.getNearestPoint1()),
                    box_point=np.array(result.getNearestPoint2()),
                    normal=np.array(result.normal),
                )
                found[:] = [*found, clearance] if every else [clearance]
        return tuple(found)

    def _again(
        self, index: int, shape: coal.CollisionGeometry, box: coal.Box, placement: coal.Transform3s
    ) -> float:
        """Measure a pair whose EPA failed once more, at :data:`FALLBACK_EPA_TOLERANCE`."""
        result = self._result
        result.clear()
        placed = self._geometry_data.oMg[index]
        distance = coal.distance(shape, placed, box, placement, self._fallback, result)
        if not abs(distance) < _FAILED:
            raise IvrPinError(
                f"coal could not measure {self.geometry_names[index]!r} against the box "
                f"(EPA failed twice, answering {distance}); the box at {placement.getTranslation()}"
            )
        return float(distance)

    def _box_shape(self, half_sizes: npt.ArrayLike) -> coal.Box:
        cached = self._cached_box
        if cached is not None and isinstance(half_sizes, tuple) and half_sizes == cached[0]:
            return cached[1]  # the same box as last time
        halves = _vector(half_sizes, "half_sizes")
        if not (halves > 0).all():
            raise InputError(f"half_sizes must each be > 0 m; got {halves}")
        key = (float(halves[0]), float(halves[1]), float(halves[2]))
        if cached is None or key != cached[0]:
            cached = (key, coal.Box(*(2.0 * h for h in key)))  # coal's Box takes full sides
            self._cached_box = cached
        return cached[1]


def _vector(value: npt.ArrayLike, name: str) -> FloatArray:
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.shape == (3,)
        and math.isfinite(value.dot(_TINY))
    ):
        return value
    try:
        array = real_array(value)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be 3 numbers, m; got {value!r} ({error})") from None
    if array.shape != (3,):
        raise InputError(f"{name} must have shape (3,), m; got an array of shape {array.shape}")
    if not np.isfinite(array).all():
        raise InputError(f"{name} must be finite; got {array}")
    return array


def _box_placement(centre: npt.ArrayLike, rotation: npt.ArrayLike | None) -> coal.Transform3s:
    position = _vector(centre, "box_centre")
    if rotation is None:
        return coal.Transform3s(position)  # a translation
    try:
        matrix = real_array(rotation)
    except (TypeError, ValueError) as error:
        raise InputError(f"rotation must be a 3 × 3 matrix; got {rotation!r} ({error})") from None
    if matrix.shape != (3, 3):
        raise InputError(f"rotation must have shape (3, 3); got an array of shape {matrix.shape}")
    if not np.isfinite(matrix).all():
        raise InputError(f"rotation must be finite; got {matrix.tolist()}")
    off = float(np.abs(matrix.T @ matrix - np.eye(3)).max())
    det = float(np.linalg.det(matrix))
    if off > ROTATION_TOLERANCE or not math.isclose(det, 1.0, abs_tol=ROTATION_TOLERANCE):
        raise InputError(
            f"rotation must be a rotation matrix (RᵀR = I, det R = 1); got one with "
            f"max|RᵀR − I| = {off:.3g} and det R = {det:.6g}"
        )
    return coal.Transform3s(matrix, position)
