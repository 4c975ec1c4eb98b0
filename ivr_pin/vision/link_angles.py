r"""Joint angles in closed form from the vectors between the joint spheres' centres.

:func:`joint_angles_arctan2` is the 2020 report's geometric method (joint 1 taken as 0), kept
as the baseline that the model fit (:mod:`~ivr_pin.vision.joint_state`) is compared with;
:func:`pose_from_links` gives all four joints of the bundled arm's chain, the model fit's
restart when it has lost the pose. Positions are in the base frame, m; angles in radians.
"""

import math
from collections.abc import Mapping
from typing import Literal

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray


def joint_angles_arctan2(
    spheres: Mapping[str, npt.ArrayLike], *, joint4: Literal["report", "exact"] = "report"
) -> FloatArray:
    r"""The 2020 report's joint angles (section 2.1) from 3-D sphere centres, joint 1 taken as 0.

    With q₁ = 0 the chain gives the blue→green vector :math:`v` and green→red vector :math:`w`

    .. math::
        v &= 3.5\,[\sin q_3,\; -\sin q_2 \cos q_3,\; \cos q_2 \cos q_3], \\
        w &= R_x(q_2) R_y(q_3)\, 3\,[0,\; -\sin q_4,\; \cos q_4],

    so (a positive q₂ tilts the link towards −y, a positive q₃ towards +x, a positive q₄ turns
    red towards −y in the frame of link 3):

    .. math::
        q_2 = \operatorname{atan2}(-v_y, v_z), \qquad
        q_3 = \operatorname{atan2}(v'_x, v'_z) \text{ with } v' = R_x(-q_2)\,v, \qquad
        q_4 = \operatorname{atan2}(-w_y, w_z) - q_2 \quad (\text{the report}).

    The report's q₄ treats joints 2 and 4 as one plane rotation about x, which holds only for
    q₃ = 0: it returns :math:`\operatorname{atan2}(\sin q_4, \cos q_4 \cos q_3)`, off by
    0.06 rad at q₃ = 0.5, q₄ = 1 and by 0.24 rad at q₃ = 1, q₄ = 1 (whatever q₂). With
    ``joint4="exact"``, w is taken into the frame of link 3 first,
    :math:`w'' = R_y(-q_3) R_x(-q_2)\,w = 3\,[0, -\sin q_4, \cos q_4]`, and
    :math:`q_4 = \operatorname{atan2}(-w''_y, w''_z)`, exact for every q with q₁ = 0.

    Validity: q₂ and q₃ are exact for q₁ = 0 and :math:`|q_3| < \pi/2` (:math:`\cos q_3 > 0`).
    As :math:`|q_3| \to \pi/2` the blue→green link lies along ±x, :math:`v_y, v_z \to 0` and q₂
    is lost (pixel noise in q₂ grows as :math:`1/\cos q_3`). Any q₁ ≠ 0 is read as a mixture of
    q₂ and q₃ (the method cannot see joint 1).

    Args:
        spheres: the centres of at least ``"blue"``, ``"green"`` and ``"red"``, (3,) each, m, in
            the base frame (e.g. from :func:`~ivr_pin.vision.triangulation.orthographic_fusion`);
            ``"yellow"`` and other keys are ignored.
        joint4: ``"report"`` for the report's q₄, ``"exact"`` for the link-frame one.

    Returns:
        (4,) ``[0, q2, q3, q4]``, rad; q₄ wrapped into [−π, π).

    Raises:
        InputError: a sphere missing, a centre not a finite (3,) array, blue and green (or green
            and red) at the same point, or an unknown ``joint4``.
    """
    if joint4 not in ("report", "exact"):
        raise InputError(f"joint4 must be 'report' or 'exact'; got {joint4!r}")
    blue, green, red = (_centre(spheres, name) for name in ("blue", "green", "red"))
    v = green - blue
    w = red - green
    for name, vector in (("blue→green", v), ("green→red", w)):
        if not float(np.linalg.norm(vector)) > 1e-9:
            raise InputError(
                f"the {name} link has no direction: its spheres are at the same point "
                f"{vector.tolist()}"
            )
    q2, q3, q4 = _link_angles(v, w, exact=joint4 == "exact")
    return np.array([0.0, q2, q3, q4])


def _link_angles(v: FloatArray, w: FloatArray, exact: bool) -> tuple[float, float, float]:
    """(q2, q3, q4) from the blue→green and green→red vectors in the frame after joint 1."""
    q2 = math.atan2(-v[1], v[2])
    c2, s2 = math.cos(q2), math.sin(q2)
    q3 = math.atan2(v[0], -s2 * v[1] + c2 * v[2])  # (R_x(−q2) v)_z = −s2 v_y + c2 v_z
    if exact:
        c3, s3 = math.cos(q3), math.sin(q3)
        wy = c2 * w[1] + s2 * w[2]  # R_x(−q2) w
        wz = -s2 * w[1] + c2 * w[2]
        q4 = math.atan2(-wy, s3 * w[0] + c3 * wz)  # then R_y(−q3): z'' = s3 x' + c3 z'
    else:
        q4 = math.atan2(-w[1], w[2]) - q2
    return q2, q3, (q4 + math.pi) % (2 * math.pi) - math.pi


def pose_from_links(v: FloatArray, w: FloatArray, q1_hint: float) -> FloatArray | None:
    r"""All four joints from the blue→green (v) and green→red (w) vectors, base frame.

    The frame after joint 3, :math:`R_3 = R_z(q_1) R_x(q_2) R_y(q_3)`, has z along v, and
    :math:`w \propto -\sin q_4\, R_3 e_y + \cos q_4\, R_3 e_z`: so :math:`R_3 e_y = \pm n`,
    n the unit part of w normal to v, and since :math:`R_3 e_y = R_z(q_1)[0, \cos q_2,
    \sin q_2]`, :math:`q_1 = \operatorname{atan2}(-n_x, n_y)` or that + π (the mirror
    twin); the one nearer ``q1_hint`` is taken, reading a pose at joint 1's seam (±π) on the
    hint's side. With w along v (q₄ = 0) q₁ is free and
    ``q1_hint`` is kept. The rest is :func:`joint_angles_arctan2`'s exact method after undoing
    joint 1. None if either vector is zero.
    """
    length_v = float(np.linalg.norm(v))
    length_w = float(np.linalg.norm(w))
    if not (length_v > 1e-9 and length_w > 1e-9):
        return None
    d = v / length_v
    normal = w / length_w - float(d @ w / length_w) * d
    q1 = q1_hint
    if float(np.linalg.norm(normal)) > 1e-6:
        q1 = _nearest_joint1(math.atan2(-normal[0], normal[1]), q1_hint)
    c1, s1 = math.cos(q1), math.sin(q1)
    undo = np.array([[c1, s1, 0.0], [-s1, c1, 0.0], [0.0, 0.0, 1.0]])  # R_z(−q1)
    q2, q3, q4 = _link_angles(undo @ v, undo @ w, exact=True)
    return np.array([q1, q2, q3, q4])


SEAM_TOLERANCE = 0.1
"""rad: how far past ±π a reading of joint 1 may lie and still be the seam's other side (the
same pose as just inside it; the end stop keeps the joint within the limits to much less)."""


def _nearest_joint1(q1: float, hint: float) -> float:
    """The reading of joint 1 nearest ``hint``: ``q1`` or its mirror twin ``q1 ± π``, taken
    round the seam at ±π when that lies within :data:`SEAM_TOLERANCE` of the limits.

    Joint 1 stops at ±π and cannot pass from one side to the other, but a pose at the seam
    reads as either (atan2 gives −π + ε for an arm at π − ε's neighbour π + ε): which side it is
    on is the track's (the hint's), not atan2's.
    """
    candidates = [
        reading + turn
        for reading in (q1, q1 - math.copysign(math.pi, q1))
        for turn in (-2 * math.pi, 0.0, 2 * math.pi)
        if abs(reading + turn) <= math.pi + SEAM_TOLERANCE
    ]
    return min(candidates, key=lambda reading: abs(reading - hint))


def _centre(spheres: Mapping[str, npt.ArrayLike], name: str) -> FloatArray:
    if name not in spheres:
        raise InputError(
            f"spheres must hold the centre of {name!r} (blue, green and red are needed); "
            f"got {sorted(spheres)}"
        )
    try:
        centre = np.asarray(spheres[name], dtype=np.float64)
    except (TypeError, ValueError):
        centre = np.empty(0)
    if centre.shape != (3,) or not np.all(np.isfinite(centre)):
        raise InputError(f"spheres[{name!r}] must be a finite (3,) point, m; got {spheres[name]!r}")
    return centre
