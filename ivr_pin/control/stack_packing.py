"""A task stack packed into the arrays the compiled kernels read, in buffers kept per shape.

The kernels (:mod:`ivr_pin.control.stack_projector_kernels`,
:mod:`ivr_pin.control.stack_qp_kernels`) take the levels stacked: ``rows`` ``(M, n)``,
``targets`` ``(M,)``, ``ends`` (``int64``, the row after each level's last) and ``dampings``
(each level's :math:`\\mu`). A controller meets the same stack shape tick after tick, so the
buffers are made once per shape and refilled.
"""

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ivr_pin.control.task_level import TaskLevel
from ivr_pin.joint_vectors import FloatArray

IntArray = npt.NDArray[np.int64]
PackedStack = tuple[FloatArray, FloatArray, IntArray, FloatArray]
"""``(rows, targets, ends, dampings)``."""


class StackPacking:
    """Packs stacks of ``n``-column levels; not safe to share between threads.

    The arrays it returns are its buffers: valid until the next :meth:`pack` of the same shape.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self._buffers: dict[tuple[int, ...], PackedStack] = {}

    def pack(self, levels: Sequence[TaskLevel]) -> PackedStack:
        """The levels' rows, targets, row ends and dampings (levels already checked)."""
        shape = tuple(level.matrix.shape[0] for level in levels)
        buffers = self._buffers.get(shape)
        if buffers is None:
            total = sum(shape)
            ends = np.cumsum(shape).astype(np.int64)
            buffers = (np.empty((total, self.n)), np.empty(total), ends, np.empty(len(shape)))
            self._buffers[shape] = buffers
        rows, targets, ends, dampings = buffers
        start = 0
        for k, level in enumerate(levels):
            end = int(ends[k])
            rows[start:end] = level.matrix
            targets[start:end] = level.target
            dampings[k] = level.damping
            start = end
        return buffers
