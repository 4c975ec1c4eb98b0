r"""The arm's visible geometry as spheres and capsules, read from the URDF through Pinocchio.

The silhouette fit (:mod:`~ivr_pin.vision.silhouette_fit`) needs what the cameras see of the
arm at any q: the URDF's visual spheres and cylinders, placed by Pinocchio's forward kinematics.
A cylinder is taken as the capsule on its axis segment (its end caps swapped for hemispheres):
on this arm every cylinder ends inside a sphere at least as wide (link radii 0.35, 0.2, 0.1 m
end in spheres of 0.5 and 0.3 m), so the two have the same outline.

Positions are in the base frame (joint 1, Pinocchio's world), metres; Jacobians are m/rad.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ivr_pin.errors import InputError, UrdfError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import ArmModel

DARK_LEVEL = 0.2
"""The brightest RGB component (0–1) of a URDF material that counts as dark: the part of the
arm that the dark-silhouette fit looks for."""


@dataclass(frozen=True)
class ShapePart:
    """One visual primitive: a sphere (``start == end``) or a capsule from ``start`` to ``end``.

    Attributes:
        name: the URDF visual's name (Pinocchio's geometry object).
        joint: the Pinocchio joint it moves with (0: the universe).
        start: (3,) the sphere's centre or the capsule axis's first end, m, in the joint's frame.
        end: (3,) the capsule axis's other end (the centre again for a sphere), m.
        radius: m.
        dark: its material is dark (every RGB component at most :data:`DARK_LEVEL`).
    """

    name: str
    joint: int
    start: FloatArray
    end: FloatArray
    radius: float
    dark: bool

    @property
    def is_sphere(self) -> bool:
        """Whether it is a sphere (a capsule of zero length)."""
        return bool(np.array_equal(self.start, self.end))


@dataclass(frozen=True, eq=False)
class PlacedShape:
    """The parts placed at one q (see :meth:`ArmShape.place`), in :attr:`ArmShape.parts` order.

    Attributes:
        starts: (P, 3) each part's start, m, base frame.
        ends: (P, 3) each part's end, m.
        radii: (P,) m.
        start_jacobians: (P, 3, nq) ∂start/∂q, m/rad.
        end_jacobians: (P, 3, nq) ∂end/∂q, m/rad.
    """

    starts: FloatArray
    ends: FloatArray
    radii: FloatArray
    start_jacobians: FloatArray
    end_jacobians: FloatArray


class ArmShape:
    """The arm's visual spheres and cylinders, from the model's URDF (see the module).

    Args:
        arm: the robot model; its URDF's visuals are read (``arm.urdf_path``).
        dark_only: keep the dark parts only (:data:`DARK_LEVEL`): what a dark silhouette shows.

    Attributes:
        parts: the primitives, in the URDF's order.
        moving: per part, whether any joint moves its image (a part on joint 1's axis, or on
            the universe, never moves: the base, link 1 and the yellow and blue spheres).

    Raises:
        InputError: a visual that is neither a sphere nor a cylinder.
        UrdfError: the model has no URDF file.
    """

    def __init__(self, arm: ArmModel, *, dark_only: bool = True) -> None:
        self.arm = arm
        geometry = pin.buildGeomFromUrdf(arm.model, str(arm.urdf_path), pin.GeometryType.VISUAL)
        parts = []
        for item in geometry.geometryObjects:
            shape = item.geometry
            placement = item.placement
            if isinstance(shape, pin.hppfcl.Sphere):
                start = end = placement.translation.copy()
            elif isinstance(shape, pin.hppfcl.Cylinder):
                axis = placement.rotation[:, 2] * shape.halfLength
                start, end = placement.translation - axis, placement.translation + axis
            else:
                raise InputError(
                    f"visual {item.name!r} is a {type(shape).__name__}; the arm's shape is "
                    "made of spheres and cylinders only"
                )
            dark = bool(np.max(item.meshColor[:3]) <= DARK_LEVEL)
            if dark or not dark_only:
                parts.append(
                    ShapePart(
                        item.name, int(item.parentJoint), start, end, float(shape.radius), dark
                    )
                )
        self.parts: tuple[ShapePart, ...] = tuple(parts)
        self._data = arm.model.createData()
        self._joints = np.array([p.joint for p in self.parts])
        self._local = np.stack([np.stack([p.start, p.end]) for p in self.parts])  # (P, 2, 3)
        self._radii = np.array([p.radius for p in self.parts])
        # the joints the parts hang on, and each part's row among them (the universe's
        # Jacobian is zero: Pinocchio gives it as such)
        self._used = sorted(set(self._joints.tolist()))
        self._used_index = np.array([self._used.index(j) for j in self._joints.tolist()])
        self._last: tuple[FloatArray, PlacedShape] | None = None
        probes = np.random.default_rng(0).uniform(arm.lower, arm.upper, size=(3, arm.nq))
        placed = [self.place(q) for q in probes]
        self.moving: tuple[bool, ...] = tuple(
            bool(
                any(
                    np.abs(p.starts[i] - placed[0].starts[i]).max() > 1e-9
                    or np.abs(p.ends[i] - placed[0].ends[i]).max() > 1e-9
                    for p in placed
                )
            )
            for i in range(len(self.parts))
        )

    def place(self, q: FloatArray) -> PlacedShape:
        """The parts at joint angles ``q`` (rad) and their Jacobians.

        A point p fixed to joint j moves at :math:`v_j + \\omega_j \\times (p - o_j)`, so its
        Jacobian is :math:`J_{v,j} - [p - o_j]_\\times J_{\\omega,j}` with Pinocchio's
        LOCAL_WORLD_ALIGNED joint Jacobian.

        Raises:
            InputError: ``q`` not a finite (nq,) array.
        """
        q = as_joint_vector(q, self.arm.nq, "q")
        cached = self._last
        if cached is not None and np.array_equal(cached[0], q):
            return cached[1]  # the same q again (a frame's outline search, then its fit)
        model, data = self.arm.model, self._data
        pin.computeJointJacobians(model, data, q)
        joints = self._joints
        # every joint's placement and Jacobian at once, then every point in one pass
        rotations = np.array([data.oMi[j].rotation for j in range(model.njoints)])[joints]
        origins = np.array([data.oMi[j].translation for j in range(model.njoints)])[joints]
        world = np.einsum("kij,kpj->kpi", rotations, self._local) + origins[:, None]
        frames = np.array(
            [pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED) for j in self._used]
        )[self._used_index]  # (P, 6, nq); zero for the universe
        linear, angular = frames[:, None, :3], frames[:, None, 3:]  # (P, 1, 3, nq)
        r = (world - origins[:, None])[..., None]  # (P, 2, 3, 1)
        # ω × r for every point and joint column, written out
        wx, wy, wz = angular[:, :, 0], angular[:, :, 1], angular[:, :, 2]
        rx, ry, rz = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        cross = np.stack([wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx], axis=2)
        jacobians = linear + cross  # (P, 2, 3, nq)
        placed = PlacedShape(
            starts=world[:, 0],
            ends=world[:, 1],
            radii=self._radii,
            start_jacobians=jacobians[:, 0],
            end_jacobians=jacobians[:, 1],
        )
        self._last = (q.copy(), placed)
        return placed


def arm_is_dark(arm: ArmModel) -> bool:
    """Whether every visual sphere of the arm's URDF is dark (:data:`DARK_LEVEL`): the
    black-joint robot, whose joints no colour tells apart. False for a model without a URDF
    file or without visual spheres."""
    try:
        parts = ArmShape(arm, dark_only=False).parts
    except UrdfError:
        return False
    spheres = [part for part in parts if part.is_sphere]
    return bool(spheres) and all(part.dark for part in spheres)
