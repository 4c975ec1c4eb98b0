r"""The whole arm's clearance from a box: signed distance between the box and the arm's geometry.

The arm is its URDF's ``<collision>`` geometry, read by Pinocchio into a ``GeometryModel``
(``pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION)``): for the bundled arm a
cylinder per link and for the base, and a sphere at each joint. At a configuration :math:`q`
every geometry :math:`A_i` is placed in the base frame and measured against the box :math:`B`
as coal measures it (``enable_signed_distance``):

.. math::

    d(q, B) = \min_i \, d_s(A_i(q), B), \qquad
    d_s(A, B) = \begin{cases}
        \min_{a \in A,\, b \in B} \lVert a - b \rVert & A \cap B = \emptyset \\
        -\min \{ \lVert t \rVert : (A + t) \cap \mathring B = \emptyset \} & \text{otherwise}
    \end{cases}

so the signed distance is the gap where they are apart and minus the penetration depth (the
shortest translation that separates them) where they overlap. The witness points
:math:`a^*` on the arm and :math:`b^*` on the box realise the distance,
:math:`\lVert b^* - a^* \rVert = |d|`, and the unit normal :math:`n` points from the arm to the
box, so that moving the box by :math:`\delta n` (:math:`\delta > 0`) moves it :math:`\delta`
further from that geometry.

**How** (issue 14; the figures in docs/performance.md). One compiled broad phase
(:mod:`ivr_pin.arm_clearance_kernels`, numba) places the geometries itself (the same
placements as ``pin.updateGeometryPlacements``), measures each **sphere** in closed form there,
computed as coal's own ``boxSphereDistance`` computes it (so with coal's answers, to 1e-14 m: this
replaces coal for the spheres, as four calls of it from Python cost more than the whole broad
phase), and gives every other shape a rigorous lower bound. **coal remains the narrow phase**
for the cylinders (``coal.ComputeDistance``: GJK, and the depth by EPA, to coal's tolerances,
:data:`GJK_TOLERANCE`, :data:`EPA_TOLERANCE`), and runs only on those whose bound is within
:data:`PRUNE_MARGIN` of the answer sought: in the world's run on none or one. The tests hold
every answer to ``pin.computeDistances`` over the same GeometryModel to 1e-9 m (touching, the
normal coal gives a cylinder is not determined, and is not compared).

Nothing here models contact: it is a measurement (the simulated world gives the arm no contacts,
on purpose, and the runs count the frames where the arm would be inside the box).
"""

import math
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from ivr_pin import arm_clearance_kernels as kernels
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
ROTATION_TOLERANCE = kernels.ROTATION_TOLERANCE
"""How far from orthonormal (max-abs of RᵀR − I) a box rotation may be, and det R from 1."""
PRUNE_MARGIN = kernels.PRUNE_MARGIN
"""m. A shape whose lower bound exceeds the distance sought by more than this is not measured
by coal: far more than coal's own error (GJK's 3e-8 m below the truth, EPA's 1e-7 m
tolerance), so the pruned shape could not have answered less."""

_FAILED = -1e100  # coal answers a failed EPA with minus the largest double
_TINY = np.full(3, 2.0**-1000)  # weights under which a finite vector's sum stays finite
_MAX = kernels.MAX_EXTENT
_IDENTITY = np.eye(3)
_IDENTITY.flags.writeable = False
_FLOAT64 = np.dtype(np.float64)
_REVOLUTE_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_PRISMATIC_AXES = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2}


@dataclass(frozen=True, eq=False)
class BoxClearance:
    """One geometry's clearance from a box at one configuration; positions in the base frame, m.

    Attributes:
        distance: the signed distance, m: the gap where the arm and the box are apart, minus the
            penetration depth where they overlap (negative: penetrating).
        geometry: the geometry's name in the ``GeometryModel`` (``"green_0"``: the first
            collision geometry of the link ``green``).
        link: the frame (URDF link) that geometry belongs to (``"green"``).
        arm_point: (3,) the witness point on that geometry's surface.
        box_point: (3,) the witness point on the box's surface.
        normal: (3,) unit vector from the arm towards the box: moving the box by δ·normal
            (δ > 0, small) adds δ to the distance, and so does moving the arm by −δ·normal.
        joint: the index in ``arm.model`` of the joint whose body carries the geometry (its
            ``parentJoint``; 0, the universe, for the fixed base). ``arm_point`` moves with
            that body: with :math:`J` = ``pin.getJointJacobian(model, data, joint,
            LOCAL_WORLD_ALIGNED)`` (6 × nv, at the joint's origin :math:`o_j`, base axes), the
            point's velocity is :math:`J_p \\dot q` with :math:`J_p = J_{1:3} - [a^* - o_j]_\\times
            J_{4:6}`, and the distance's gradient is :math:`\\nabla_q d = -J_p^\\top n`, m/rad
            (the box held still).
    """

    distance: float
    geometry: str
    link: str
    arm_point: FloatArray
    box_point: FloatArray
    normal: FloatArray
    joint: int

    @property
    def penetrating(self) -> bool:
        """Whether the arm is inside the box (``distance < 0``)."""
        return self.distance < 0.0


class ArmBoxClearance:
    """Signed distance between a box and every collision geometry of an arm.

    Each evaluation runs one compiled broad phase (:mod:`ivr_pin.arm_clearance_kernels`): it
    places every geometry from the joint angles, measures each sphere against the box exactly
    (coal's closed form, computed there) and bounds every other shape's distance from below;
    coal (``coal.ComputeDistance``, GJK and EPA) then measures only the shapes whose bound
    leaves them in the running. One instance owns its buffers, coal objects and Pinocchio
    ``Data``: cheap to make, not safe to share between threads.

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
        self._shapes = [o.geometry for o in objects]
        self.geometry_names: tuple[str, ...] = tuple(o.name for o in objects)
        """The arm's collision geometries, in the ``GeometryModel``'s order."""
        model = arm.model
        self.links: tuple[str, ...] = tuple(
            model.frames[o.parentFrame].name
            if o.parentFrame < model.nframes
            else model.names[o.parentJoint]
            for o in objects
        )
        """The frame (URDF link) of each geometry; its joint's name for a geometry made
        without a parent frame."""
        self.joints: tuple[int, ...] = tuple(int(o.parentJoint) for o in objects)
        """The joint (index in ``arm.model``) whose body carries each geometry."""
        self._request = _request(EPA_TOLERANCE, EPA_ITERATIONS)
        self._fallback = _request(FALLBACK_EPA_TOLERANCE, 4 * EPA_ITERATIONS)
        self._result = coal.DistanceResult()
        self._q_shape = (arm.nq,)
        joints, self._kinematics = _joint_table(arm.model)
        geoms = _geometry_table(objects)
        self._model = kernels.model_table(joints, geoms)
        nj, ng = model.njoints, len(objects)
        self._work = np.zeros(kernels.work_size(nj, ng))
        frames_at, order_at, scratch_at = kernels.work_offsets(nj, ng)
        # views of the kernel's work space (never reallocated)
        self._out = self._work[:frames_at].reshape(ng, kernels.OUT_COLUMNS)
        self._frames = self._work[frames_at:order_at].reshape(nj, kernels.FRAME_COLUMNS)
        self._order = self._work[order_at:scratch_at]
        self._exact = tuple(int(row[0]) == kernels.SPHERE for row in geoms)
        # each geometry's placement as coal reads it, set from the broad phase's
        # (views of its buffer, which is never reallocated)
        self._rotations = [
            row[kernels.OUT_ROTATION : kernels.OUT_TRANSLATION].reshape(3, 3) for row in self._out
        ]
        self._translations = [
            row[kernels.OUT_TRANSLATION : kernels.OUT_COLUMNS] for row in self._out
        ]
        self._placements = [coal.Transform3s() for _ in objects]
        self._box_placement = coal.Transform3s()
        self._cached_box: _Box | None = None
        self._current = self._box(BOX_HALF_SIZES)  # the box being measured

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
            box_centre: (3,) the box's centre in the base frame, m, each coordinate within
                ±1e100 m (:data:`~ivr_pin.arm_clearance_kernels.MAX_EXTENT`).
            half_sizes: (3,) the box's half sizes along its own axes, m, each > 0 and at most
                1e100 m (default :data:`~ivr_pin.ground_truth.BOX_HALF_SIZES`, the world's
                box).
            rotation: (3, 3) the box's orientation in the base frame (its axes as columns);
                ``None``: axis-aligned.

        Returns:
            The signed distance of the closest geometry, which it is and the witness points; a
            tie goes to the first in :attr:`geometry_names`.

        Raises:
            InputError: an argument of the wrong shape, not finite, beyond 1e100 m, a half
                size ≤ 0 or a rotation that is not one; the message names the argument.
            IvrPinError: coal's EPA failed on a pair twice (not seen in testing).
        """
        count, best = self._broad_phase(q, box_centre, half_sizes, rotation, math.inf, True)
        out = self._out
        found = None if best < 0 else self._sphere(best)
        for index in map(int, self._order[:count].tolist()) if count else ():
            if found is not None and out[index, kernels.OUT_VALUE] > found.distance + PRUNE_MARGIN:
                break  # least bound first: no other can be closer
            measured = self._coal(index)
            if (
                found is None
                or measured.distance < found.distance
                or (measured.distance == found.distance and index < best)
            ):
                found, best = measured, index
        assert found is not None  # a GeometryModel with geometry, a finite bound on each
        return found

    def evaluate_all(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        half_sizes: npt.ArrayLike = BOX_HALF_SIZES,
        rotation: npt.ArrayLike | None = None,
    ) -> tuple[BoxClearance, ...]:
        """Each geometry's clearance from the box, in the order of :attr:`geometry_names`;
        arguments and errors as for :meth:`evaluate`."""
        self._broad_phase(q, box_centre, half_sizes, rotation, math.inf, False)
        return tuple(
            self._sphere(index) if exact else self._coal(index)
            for index, exact in enumerate(self._exact)
        )

    def evaluate_within(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        half_sizes: npt.ArrayLike = BOX_HALF_SIZES,
        rotation: npt.ArrayLike | None = None,
        *,
        within: float,
    ) -> tuple[BoxClearance, ...]:
        """The clearance of every geometry whose signed distance from the box is at most
        ``within`` (m, finite), in the order of :attr:`geometry_names`; empty if none is. The
        same answers as :meth:`evaluate_all`, filtered; coal measures only the shapes whose
        lower bound is within reach. Arguments and errors otherwise as for :meth:`evaluate`.

        Raises:
            InputError: also ``within`` not a finite number.
        """
        if isinstance(within, bool) or not (
            isinstance(within, int | float) and math.isfinite(within)
        ):
            raise InputError(f"within must be a finite number of metres; got {within!r}")
        limit = float(within)
        self._broad_phase(q, box_centre, half_sizes, rotation, limit, False)
        out, exact = self._out, self._exact
        found = []
        for index in range(len(exact)):
            if exact[index]:
                if out[index, kernels.OUT_VALUE] <= limit:
                    found.append(self._sphere(index))
            elif out[index, kernels.OUT_VALUE] <= limit + PRUNE_MARGIN:
                measured = self._coal(index)
                if measured.distance <= limit:
                    found.append(measured)
        return tuple(found)

    # -- the two phases ---------------------------------------------------------------------

    def _broad_phase(
        self,
        q: npt.ArrayLike,
        box_centre: npt.ArrayLike,
        half_sizes: npt.ArrayLike,
        rotation: npt.ArrayLike | None,
        limit: float,
        closest: bool,
    ) -> tuple[int, int]:
        """Check the inputs, run the compiled broad phase and set the box's placement for coal.

        Returns:
            (how many shapes coal is to measure, ``self._order[:count]``; the closest sphere's
            index or -1).
        """
        if not (type(q) is np.ndarray and q.dtype is _FLOAT64 and q.shape == self._q_shape):
            q = as_joint_vector(q, self.arm.nq)
        centre = box_centre
        if not (type(centre) is np.ndarray and centre.dtype is _FLOAT64 and centre.shape == (3,)):
            centre = _vector(box_centre, "box_centre")
        if rotation is None:
            matrix: FloatArray = _IDENTITY
        elif (
            type(rotation) is np.ndarray and rotation.dtype is _FLOAT64 and rotation.shape == (3, 3)
        ):
            matrix = rotation
        else:
            matrix = _matrix(rotation)
        box = self._box(half_sizes)
        self._current = box
        half = box.halves
        kinematics = self._kinematics
        if not kinematics:  # a joint type the kernel does not place: Pinocchio does
            self._place_by_pinocchio(as_joint_vector(q, self.arm.nq))
        status, best, count = kernels.broad_phase(
            q, centre, matrix, half, limit, closest, kinematics, self._model, self._work
        )
        if status != kernels.OK:
            _refuse(status, q, self.arm.nq, centre, matrix)
        if count:
            placement = self._box_placement
            placement.setRotation(matrix)
            placement.setTranslation(centre)
        return count, best

    def _sphere(self, index: int) -> BoxClearance:
        """The broad phase's exact answer for geometry ``index`` (a sphere)."""
        row = self._out[index]
        points = row[kernels.OUT_ARM : kernels.OUT_NORMAL + 3].copy()
        return BoxClearance(
            float(row[kernels.OUT_VALUE]), self.geometry_names[index], self.links[index],
            points[0:3], points[3:6], points[6:9], self.joints[index],
        )  # fmt: skip

    def _coal(self, index: int) -> BoxClearance:
        """Geometry ``index`` measured by coal, placed where the broad phase put it."""
        placement = self._placements[index]
        placement.setRotation(self._rotations[index])
        placement.setTranslation(self._translations[index])
        box = self._current
        functor = box.functors[index]
        if functor is None:
            functor = box.functors[index] = coal.ComputeDistance(self._shapes[index], box.shape)
        result = self._result
        # coal keeps the least distance a result has seen on its GJK paths (cylinder against
        # box) though not on the closed-form ones: without clear(), one overlap would be every
        # later call's answer
        result.clear()
        distance = functor(placement, self._box_placement, self._request, result)
        if not distance > _FAILED:  # or NaN
            distance = self._again(index, placement)
        return BoxClearance(
            float(distance), self.geometry_names[index], self.links[index],
            # getNearestPoint1/2 return new arrays; normal is a view of the result's
            result.getNearestPoint1(), result.getNearestPoint2(), np.array(result.normal),
            self.joints[index],
        )  # fmt: skip

    def _again(self, index: int, placement: coal.Transform3s) -> float:
        """Measure a pair whose EPA failed once more, at :data:`FALLBACK_EPA_TOLERANCE`."""
        result = self._result
        result.clear()
        box = self._current.shape
        shape = self._shapes[index]
        distance = coal.distance(shape, placement, box, self._box_placement, self._fallback, result)
        if not distance > _FAILED:
            raise IvrPinError(
                f"coal could not measure {self.geometry_names[index]!r} against the box "
                f"(EPA failed twice, answering {distance}); the box at "
                f"{self._box_placement.getTranslation()}"
            )
        return float(distance)

    def _place_by_pinocchio(self, q: FloatArray) -> None:
        """Every joint's placement into the broad phase's ``frames``, by Pinocchio."""
        pin.forwardKinematics(self.arm.model, self._data, q)
        for j, placement in enumerate(self._data.oMi):
            self._frames[j, :9] = placement.rotation.ravel()
            self._frames[j, 9:] = placement.translation

    def _box(self, half_sizes: npt.ArrayLike) -> "_Box":
        """The box of these half sizes, checked: the last one if they are its."""
        cached = self._cached_box
        if (
            cached is not None
            and isinstance(half_sizes, tuple)  # immutable: the same object is the same box
            and (half_sizes is cached.given or half_sizes == cached.key)
        ):
            return cached
        key = _half_sizes(half_sizes)
        if cached is None or key != cached.key:
            cached = _Box(key, half_sizes, len(self._shapes))
            self._cached_box = cached
        return cached


class _Box:
    """A box of half sizes ``key`` (m) as the kernel takes it (``halves``), and as coal does:
    its shape and a distance functor per geometry, made the first time coal needs them."""

    __slots__ = ("_shape", "functors", "given", "halves", "key")

    def __init__(self, key: tuple[float, float, float], given: object, count: int) -> None:
        self.key = key
        self.given = given  # the argument it was made from
        self.halves: FloatArray = np.array(key)
        self.halves.flags.writeable = False
        self._shape: coal.Box | None = None
        self.functors: list[Any] = [None] * count

    @property
    def shape(self) -> coal.Box:
        """The coal box (which takes full sides, not half sizes)."""
        if self._shape is None:
            x, y, z = self.key
            self._shape = coal.Box(2.0 * x, 2.0 * y, 2.0 * z)
        return self._shape


def _request(epa_tolerance: float, epa_iterations: int) -> coal.DistanceRequest:
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = GJK_TOLERANCE
    request.epa_tolerance = epa_tolerance
    request.epa_max_iterations = epa_iterations
    return request


def _joint_table(model: pin.Model) -> tuple[FloatArray, bool]:
    """The kernel's table of joints (:data:`~ivr_pin.arm_clearance_kernels.JOINT_COLUMNS`), and
    whether it can place them all (revolute and prismatic joints of one coordinate)."""
    table = np.zeros((model.njoints, kernels.JOINT_COLUMNS))
    placeable = True
    for j in range(1, model.njoints):
        joint = model.joints[j]
        name = joint.shortname()
        axis = np.zeros(3)
        if name in _REVOLUTE_AXES or name in _PRISMATIC_AXES:
            axis[_REVOLUTE_AXES.get(name, _PRISMATIC_AXES.get(name, 0))] = 1.0
        elif name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
            axis = np.array(joint.extract().axis, dtype=np.float64)
        else:
            placeable = False
        revolute = name in _REVOLUTE_AXES or name == "JointModelRevoluteUnaligned"
        placement = model.jointPlacements[j]
        table[j, 0] = kernels.REVOLUTE if revolute else kernels.PRISMATIC
        table[j, 1] = model.parents[j]
        table[j, 2] = joint.idx_q
        table[j, 3:6] = axis
        table[j, 6:15] = placement.rotation.ravel()
        table[j, 15:18] = placement.translation
    table[0, 0] = kernels.ROOT
    table.flags.writeable = False
    return table, placeable


def _geometry_table(objects: list[pin.GeometryObject]) -> FloatArray:
    """The kernel's table of geometries (:data:`~ivr_pin.arm_clearance_kernels.GEOM_COLUMNS`)."""
    table = np.zeros((len(objects), kernels.GEOM_COLUMNS))
    for row, geometry_object in zip(table, objects, strict=True):
        shape = geometry_object.geometry
        placement = geometry_object.placement
        swept = float(shape.getSweptSphereRadius())
        if isinstance(shape, coal.Sphere) and swept == 0.0:
            row[0], row[14] = kernels.SPHERE, shape.radius
        elif isinstance(shape, coal.Cylinder | coal.Capsule) and swept == 0.0:
            row[0] = kernels.CYLINDER if isinstance(shape, coal.Cylinder) else kernels.CAPSULE
            row[14], row[15] = shape.radius, shape.halfLength
        else:  # any other shape: its bounding sphere, about its local box's centre
            shape.computeLocalAABB()
            row[0], row[14] = kernels.BOUNDED, float(shape.aabb_radius) + swept
            placement = placement * pin.SE3(np.eye(3), np.array(shape.aabb_center))
        row[1] = geometry_object.parentJoint
        row[2:11] = placement.rotation.ravel()
        row[11:14] = placement.translation
    table.flags.writeable = False
    return table


def _refuse(status: int, q: FloatArray, nq: int, centre: FloatArray, rotation: FloatArray) -> None:
    """Raise the InputError naming the argument the broad phase refused."""
    if status == kernels.BAD_Q:
        as_joint_vector(q, nq)  # raises, saying which
    if status == kernels.BAD_CENTRE:
        if not np.isfinite(centre).all():
            raise InputError(f"box_centre must be finite; got {centre}")
        raise InputError(
            f"box_centre must be within {kernels.MAX_EXTENT:g} m of the base in each "
            f"coordinate (coal cannot measure farther); got {centre}"
        )
    if not np.isfinite(rotation).all():
        raise InputError(f"rotation must be finite; got {rotation.tolist()}")
    off = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    det = float(np.linalg.det(rotation))
    raise InputError(
        f"rotation must be a rotation matrix (RᵀR = I, det R = 1); got one with "
        f"max|RᵀR − I| = {off:.3g} and det R = {det:.6g}"
    )


def _half_sizes(value: npt.ArrayLike) -> tuple[float, float, float]:
    """``half_sizes`` as three floats, m, each finite and > 0 (a tuple or list of three
    floats without numpy's conversions)."""
    if isinstance(value, tuple | list) and len(value) == 3:
        x, y, z = value
        if (
            type(x) is float
            and type(y) is float
            and type(z) is float
            and 0.0 < x <= _MAX
            and 0.0 < y <= _MAX
            and 0.0 < z <= _MAX
        ):
            return x, y, z
    halves = _vector(value, "half_sizes")
    if not (halves > 0).all():
        raise InputError(f"half_sizes must each be > 0 m; got {halves}")
    if not (halves <= _MAX).all():
        raise InputError(f"half_sizes must each be at most {_MAX:g} m; got {halves}")
    return float(halves[0]), float(halves[1]), float(halves[2])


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


def _matrix(rotation: npt.ArrayLike) -> FloatArray:
    """``rotation`` as a float64 (3, 3) array (the broad phase checks that it is a rotation)."""
    try:
        matrix = real_array(rotation)
    except (TypeError, ValueError) as error:
        raise InputError(f"rotation must be a 3 × 3 matrix; got {rotation!r} ({error})") from None
    if matrix.shape != (3, 3):
        raise InputError(f"rotation must have shape (3, 3); got an array of shape {matrix.shape}")
    return matrix
