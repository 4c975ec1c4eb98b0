r"""The 2020 report's hand-derived kinematics: its DH table, K(q) and J(q), written out by hand.

These are the independent reference that :class:`ivr_pin.ArmModel` (Pinocchio on the URDF) is
tested against. Positions are metres in the *base* frame (joint 1); angles are radians.

The report uses standard Denavit–Hartenberg parameters, one homogeneous transform per joint,

.. math::  T_i = R_z(\theta_i)\,T_z(d_i)\,T_x(r_i)\,R_x(\alpha_i),
           \qquad \theta_i = q_i + \theta^{\mathrm{offset}}_i,

and the end effector is the origin of :math:`T_1 T_2 T_3 T_4`, which the report writes out as
:math:`K(q)`. Its Jacobian :math:`J = \partial K / \partial q = [A\;B\;C\;D]` is written out column
by column. Every function takes one configuration ``(4,)`` or a batch ``(N, 4)``.
"""

from dataclasses import dataclass
from math import pi

import numpy as np
import numpy.typing as npt

from ivr_pin.joint_vectors import FloatArray, as_joint_batch

NQ = 4


@dataclass(frozen=True)
class DHRow:
    """One row of a standard DH table: :math:`R_z(q + \\theta_{offset}) T_z(d) T_x(r) R_x(\\alpha)`.

    Attributes:
        theta_offset: added to the joint angle, rad.
        alpha: twist about the new x axis, rad.
        r: length along the new x axis, m (often called *a*).
        d: offset along the old z axis, m.
    """

    theta_offset: float
    alpha: float
    r: float
    d: float


REPORT_DH_TABLE: tuple[DHRow, ...] = (
    DHRow(theta_offset=pi / 2, alpha=pi / 2, r=0.0, d=2.5),
    DHRow(theta_offset=pi / 2, alpha=pi / 2, r=0.0, d=0.0),
    DHRow(theta_offset=0.0, alpha=-pi / 2, r=3.5, d=0.0),
    DHRow(theta_offset=0.0, alpha=0.0, r=3.0, d=0.0),
)
"""The report's DH table (section 3.1): joints 1..4. Frame origins 1..4 are the blue, blue,
green and red sphere centres."""


def dh_forward(q: npt.ArrayLike, table: tuple[DHRow, ...] = REPORT_DH_TABLE) -> FloatArray:
    r"""Transforms of every frame of a DH chain: :math:`T_0 = I` and :math:`T_0 T_1 \cdots T_i`.

    Args:
        q: joint angles, ``(n,)`` or ``(N, n)``, rad, with ``n = len(table)``.
        table: the chain's DH rows, base to tip.

    Returns:
        ``(n + 1, 4, 4)`` homogeneous transforms (``(N, n + 1, 4, 4)`` for a batch), in the base
        frame; the translation of the last one is the tip position.
    """
    qs, single = as_joint_batch(q, len(table))
    frames = np.empty((qs.shape[0], len(table) + 1, 4, 4))
    frames[:, 0] = np.eye(4)
    for i, row in enumerate(table):
        frames[:, i + 1] = frames[:, i] @ _dh_transform(qs[:, i] + row.theta_offset, row)
    return frames[0] if single else frames


def _dh_transform(theta: FloatArray, row: DHRow) -> FloatArray:
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(row.alpha), np.sin(row.alpha)
    transform = np.zeros((theta.shape[0], 4, 4))
    transform[:, 0] = np.stack([ct, -st * ca, st * sa, row.r * ct], axis=-1)
    transform[:, 1] = np.stack([st, ct * ca, -ct * sa, row.r * st], axis=-1)
    transform[:, 2, 1:] = (sa, ca, row.d)
    transform[:, 3, 3] = 1.0
    return transform


def fk(q: npt.ArrayLike) -> FloatArray:
    r"""End-effector position :math:`K(q)`, as printed in the report (section 3.1), metres.

    With :math:`s_i = \sin q_i`, :math:`c_i = \cos q_i`:

    .. math::
        K(q) = \begin{bmatrix}
        3 s_1 s_2 c_3 c_4 + 3.5 s_1 s_2 c_3 + 3 s_1 s_4 c_2 + 3 s_3 c_1 c_4 + 3.5 s_3 c_1 \\
        3 s_1 s_3 c_4 + 3.5 s_1 s_3 - 3 s_2 c_1 c_3 c_4 - 3.5 s_2 c_1 c_3 - 3 s_4 c_1 c_2 \\
        -3 s_2 s_4 + 3 c_2 c_3 c_4 + 3.5 c_2 c_3 + 2.5
        \end{bmatrix}

    Args:
        q: joint angles ``(4,)`` or ``(N, 4)``, rad.

    Returns:
        ``(3,)`` or ``(N, 3)``.
    """
    qs, single = as_joint_batch(q, NQ)
    s1, s2, s3, s4 = np.sin(qs).T
    c1, c2, c3, c4 = np.cos(qs).T
    k = np.stack(
        [
            3 * s1 * s2 * c3 * c4
            + 3.5 * s1 * s2 * c3
            + 3 * s1 * s4 * c2
            + 3 * s3 * c1 * c4
            + 3.5 * s3 * c1,
            3 * s1 * s3 * c4
            + 3.5 * s1 * s3
            - 3 * s2 * c1 * c3 * c4
            - 3.5 * s2 * c1 * c3
            - 3 * s4 * c1 * c2,
            -3 * s2 * s4 + 3 * c2 * c3 * c4 + 3.5 * c2 * c3 + 2.5,
        ],
        axis=-1,
    )
    return k[0] if single else k


def jacobian(q: npt.ArrayLike) -> FloatArray:
    r"""The report's Jacobian :math:`J(q) = [A\;B\;C\;D]` of :math:`K(q)` (section 3.2), m/rad.

    .. math::
        A &= \begin{bmatrix}
        -3 s_1 s_3 c_4 - 3.5 s_1 s_3 + 3 s_2 c_1 c_3 c_4 + 3.5 s_2 c_1 c_3 + 3 s_4 c_1 c_2 \\
        3 s_1 s_2 c_3 c_4 + 3.5 s_1 s_2 c_3 + 3 s_1 s_4 c_2 + 3 s_3 c_1 c_4 + 3.5 s_3 c_1 \\
        0 \end{bmatrix} \\
        B &= \begin{bmatrix}
        -3 s_1 s_2 s_4 + 3 s_1 c_2 c_3 c_4 + 3.5 s_1 c_2 c_3 \\
        3 s_2 s_4 c_1 - 3 c_1 c_2 c_3 c_4 - 3.5 c_1 c_2 c_3 \\
        -3 s_2 c_3 c_4 - 3.5 s_2 c_3 - 3 s_4 c_2 \end{bmatrix} \\
        C &= \begin{bmatrix}
        -3 s_1 s_2 s_3 c_4 - 3.5 s_1 s_2 s_3 + 3 c_1 c_3 c_4 + 3.5 c_1 c_3 \\
        3 s_1 c_3 c_4 + 3.5 s_1 c_3 + 3 s_2 s_3 c_1 c_4 + 3.5 s_2 s_3 c_1 \\
        -3 s_3 c_2 c_4 - 3.5 s_3 c_2 \end{bmatrix} \\
        D &= \begin{bmatrix}
        -3 s_1 s_2 s_4 c_3 + 3 s_1 c_2 c_4 - 3 s_3 s_4 c_1 \\
        -3 s_1 s_3 s_4 + 3 s_2 s_4 c_1 c_3 - 3 c_1 c_2 c_4 \\
        -3 s_2 c_4 - 3 s_4 c_2 c_3 \end{bmatrix}

    Args:
        q: joint angles ``(4,)`` or ``(N, 4)``, rad.

    Returns:
        ``(3, 4)`` or ``(N, 3, 4)``; column i is :math:`\partial K / \partial q_i`.
    """
    qs, single = as_joint_batch(q, NQ)
    s1, s2, s3, s4 = np.sin(qs).T
    c1, c2, c3, c4 = np.cos(qs).T
    zero = np.zeros_like(s1)
    a = (
        -3 * s1 * s3 * c4
        - 3.5 * s1 * s3
        + 3 * s2 * c1 * c3 * c4
        + 3.5 * s2 * c1 * c3
        + 3 * s4 * c1 * c2,
        3 * s1 * s2 * c3 * c4
        + 3.5 * s1 * s2 * c3
        + 3 * s1 * s4 * c2
        + 3 * s3 * c1 * c4
        + 3.5 * s3 * c1,
        zero,
    )
    b = (
        -3 * s1 * s2 * s4 + 3 * s1 * c2 * c3 * c4 + 3.5 * s1 * c2 * c3,
        3 * s2 * s4 * c1 - 3 * c1 * c2 * c3 * c4 - 3.5 * c1 * c2 * c3,
        -3 * s2 * c3 * c4 - 3.5 * s2 * c3 - 3 * s4 * c2,
    )
    c = (
        -3 * s1 * s2 * s3 * c4 - 3.5 * s1 * s2 * s3 + 3 * c1 * c3 * c4 + 3.5 * c1 * c3,
        3 * s1 * c3 * c4 + 3.5 * s1 * c3 + 3 * s2 * s3 * c1 * c4 + 3.5 * s2 * s3 * c1,
        -3 * s3 * c2 * c4 - 3.5 * s3 * c2,
    )
    d = (
        -3 * s1 * s2 * s4 * c3 + 3 * s1 * c2 * c4 - 3 * s3 * s4 * c1,
        -3 * s1 * s3 * s4 + 3 * s2 * s4 * c1 * c3 - 3 * c1 * c2 * c4,
        -3 * s2 * c4 - 3 * s4 * c2 * c3,
    )
    # rows x, y, z; columns A, B, C, D
    j = np.stack([np.stack(column, axis=-1) for column in (a, b, c, d)], axis=-1)
    return j[0] if single else j
