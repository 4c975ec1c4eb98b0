r"""daqp's C solver called from compiled code: persistent daqp workspaces that a kernel sets up,
updates and solves without returning to Python.

The ``daqp`` wheel is a Cython module whose shared library exports daqp's C API
(``setup_daqp``, ``daqp_update_ldp``, ``daqp_solve``, ``free_daqp_workspace``,
``free_daqp_ldp``, ``daqp_default_settings``). This module makes the library's symbols known to
numba's JIT linker (``llvmlite.binding.load_library_permanently``) and declares each function
as a numba intrinsic that calls it by name, so compiled kernels call daqp directly and stay
cacheable (the cached code names the symbol; nothing machine-specific is baked in).

**Slots.** :class:`DaqpSlots` holds ``count`` daqp workspaces ("slots"), each for QPs of at
most ``n`` variables and ``m`` rows, in three numpy arrays (``handles``: the C structs and each
slot's state, ``int64``; ``data``: the QP's numbers, ``float64``; ``senses``: the constraint
senses, ``int32``). The structs live inside those arrays, and daqp keeps pointers into them, so
they never move; the slots' C memory is freed when the :class:`DaqpSlots` is collected.

**One stage** (:func:`solve_slot`) is what :class:`~ivr_pin.control.stage_solvers.DaqpStage`
documents: the stage checked and handed over as daqp's ``(H, f, A, bupper, blower, sense)``
(the checks of :func:`~ivr_pin.control.stage_kernels.daqp_stage`), the workspace set up at a
slot's first solve (``setup_daqp``, with daqp's default settings, then the slot's own) and
updated in place after (``daqp_update_ldp``), warm-started from the previous solve's working set
unless the pattern of equalities and zero rows changed; a failed warm solve repeated from the
equalities alone, then once more at ``primal_tol`` = the feasibility tolerance; the answer
checked against every bound. These are the steps ``daqp.Model``'s ``setup``, ``update`` and
``solve`` take, in the same order, so the answers are the Model's.

**The C structs** are daqp 0.11's (``DAQPProblem``, ``DAQPResult``, ``DAQPSettings`` and the
settings pointer of ``DAQPWorkspace``); their layout is checked at import against the library
(its default settings, the pointer ``allocate_daqp_settings`` sets, a small QP solved), and a
library whose layout differs raises ``ImportError`` rather than corrupting memory.
"""

import ctypes
import weakref
from collections.abc import Callable, Mapping
from typing import Any, cast

import daqp  # type: ignore[import-not-found]
import llvmlite.binding as llvm  # type: ignore[import-untyped]
import numba
import numpy as np
import numpy.typing as npt
from llvmlite import ir
from numba.core import cgutils
from numba.extending import intrinsic

from ivr_pin.control.kernel_support import F8_1D_IN, F8_2D_IN, compiled
from ivr_pin.control.stage_kernels import STAGE_OK, daqp_stage, stage_excess
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

llvm.load_library_permanently(daqp.__file__)

# --- the C functions, as numba intrinsics (pointers passed as int64 addresses) -----------------

_POINTER = ir.IntType(8).as_pointer()
_INT = ir.IntType(32)


def _function(builder: Any, name: str, returns: Any, arguments: list[Any]) -> Any:
    signature = ir.FunctionType(returns, arguments)
    return cgutils.get_or_insert_function(builder.module, signature, name)  # type: ignore[no-untyped-call]


def _setup_typer(typingctx: Any, qp: Any, work: Any) -> Any:
    """``setup_daqp(qp, work, NULL)``: the int exit flag (< 0: failed, the workspace freed)."""
    signature = numba.int32(numba.int64, numba.int64)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        call = _function(builder, "setup_daqp", _INT, [_POINTER] * 3)
        return builder.call(
            call,
            [builder.inttoptr(args[0], _POINTER), builder.inttoptr(args[1], _POINTER),
             ir.Constant(_POINTER, None)],
        )  # fmt: skip

    return signature, codegen


def _update_typer(typingctx: Any, mask: Any, work: Any, qp: Any) -> Any:
    """``daqp_update_ldp(mask, work, qp)``: refresh the workspace from ``qp`` (an exit flag)."""
    signature = numba.int32(numba.int32, numba.int64, numba.int64)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        call = _function(builder, "daqp_update_ldp", _INT, [_INT, _POINTER, _POINTER])
        return builder.call(
            call,
            [args[0], builder.inttoptr(args[1], _POINTER), builder.inttoptr(args[2], _POINTER)],
        )

    return signature, codegen


def _void_intrinsic(name: str, count: int) -> Any:
    """A numba intrinsic calling the void C function ``name`` of ``count`` pointers."""

    def typer(typingctx: Any, *args: Any) -> Any:
        signature = numba.void(*([numba.int64] * count))

        def codegen(context: Any, builder: Any, sig: Any, values: Any) -> Any:
            call = _function(builder, name, ir.VoidType(), [_POINTER] * count)
            builder.call(call, [builder.inttoptr(value, _POINTER) for value in values])
            return context.get_dummy_value()

        return signature, codegen

    return typer


def _solve_typer(typingctx: Any, res: Any, work: Any) -> Any:
    return _void_intrinsic("daqp_solve", 2)(typingctx, res, work)


def _free_workspace_typer(typingctx: Any, work: Any) -> Any:
    return _void_intrinsic("free_daqp_workspace", 1)(typingctx, work)


def _free_ldp_typer(typingctx: Any, work: Any) -> Any:
    return _void_intrinsic("free_daqp_ldp", 1)(typingctx, work)


_setup_daqp = cast(Callable[[int, int], int], intrinsic(_setup_typer))
_update_ldp = cast(Callable[[Any, int, int], int], intrinsic(_update_typer))
_daqp_solve = cast(Callable[[int, int], None], intrinsic(_solve_typer))
_free_workspace = cast(Callable[[int], None], intrinsic(_free_workspace_typer))
_free_ldp = cast(Callable[[int], None], intrinsic(_free_ldp_typer))

# --- the layout of the structs, in 8-byte words of a slot's handles row ------------------------

_WORK = 0
"""The ``DAQPWorkspace`` (328 bytes in daqp 0.11; 1024 reserved), zeroed as ``calloc`` would."""
_WORK_WORDS = 128
_WORK_SETTINGS = 0xE0 // 8
"""The workspace's ``DAQPSettings *settings``."""
_QP = 128
"""The ``DAQPProblem`` (80 bytes; 128 reserved): ints ``n, m, ms``, then pointers ``H, f, A,
bupper, blower, sense, break_points`` (words 2–8), then ints ``nh, problem_type``."""
_RES = 144
"""The ``DAQPResult`` (64 bytes; 128 reserved): pointers ``x, lam``, doubles ``fval,
soft_slack``, ints ``exitflag, iter`` (int32 words 8 and 9), ..."""
_RES_EXITFLAG = 8
_RES_ITER = 9
_SETTINGS = 160
"""The ``DAQPSettings`` the workspace points to (136 bytes, 17 words)."""
_SETTINGS_WORDS = 17
_TEMPLATE = _SETTINGS + _SETTINGS_WORDS
"""The slot's own settings, copied in after setup."""
_DEFAULTS = _TEMPLATE + _SETTINGS_WORDS
"""daqp's default settings, in force during setup (as in ``daqp.Model.setup``)."""
_READY = _DEFAULTS + _SETTINGS_WORDS
"""1 once the workspace is set up."""
_HAS_LAST = _READY + 1
"""1 if the senses of the last update are kept (a warm start is possible)."""
_SHAPE = _HAS_LAST + 1
"""The set-up QP's ``n`` and ``m`` (rows of A), then the slots' largest ``n`` and ``m``."""
HANDLE_WORDS = _SHAPE + 4

_UPDATE_RINV, _UPDATE_M, _UPDATE_V, _UPDATE_D, _UPDATE_SENSE = 1, 2, 4, 8, 16
"""daqp_update_ldp's mask bits: H, A, f, the bounds, the senses."""

_SETTING_FIELDS: dict[str, tuple[int, bool]] = {
    "primal_tol": (0x00, False),
    "dual_tol": (0x08, False),
    "zero_tol": (0x10, False),
    "pivot_tol": (0x18, False),
    "progress_tol": (0x20, False),
    "cycle_tol": (0x28, True),
    "iter_limit": (0x2C, True),
    "fval_bound": (0x30, False),
    "eps_prox": (0x38, False),
    "eta_prox": (0x40, False),
    "rho_soft": (0x48, False),
    "sing_tol": (0x60, False),
    "refactor_tol": (0x68, False),
    "time_limit": (0x70, False),
}
"""daqp's settings this module can set: each one's byte offset in ``DAQPSettings`` and whether
it is an ``int`` (else a double)."""
SETTINGS: tuple[str, ...] = tuple(_SETTING_FIELDS)
"""The names of the daqp settings a slot takes."""

SOLVED = 0
""":func:`solve_slot`: daqp solved the stage and the answer meets every bound."""
BAD_INPUT = 1
"""The stage's data are not finite, a bound is NaN or ``p`` is not symmetric (nothing solved)."""
CONTRADICTION = 2
"""The stage's bounds cannot all hold (nothing solved)."""
FAILED = 3
"""daqp's exit flag says it did not solve (the flag is returned)."""
NOT_FINITE = 4
"""daqp said solved, but its answer is not finite."""
OUTSIDE = 5
"""daqp said solved, but its answer exceeds a bound by more than the tolerance."""
SETUP_FAILED = 6
"""``setup_daqp`` refused the stage (its flag is returned); the slot will set up again."""


def _library_function(name: str, restype: Any, count: int) -> Any:
    function = getattr(ctypes.CDLL(daqp.__file__), name)
    function.restype = restype
    function.argtypes = [ctypes.c_void_p] * count
    return function


def _default_settings() -> npt.NDArray[np.int64]:
    """daqp's default settings as the 17 words of a ``DAQPSettings``."""
    words = np.zeros(_SETTINGS_WORDS, dtype=np.int64)
    _library_function("daqp_default_settings", None, 1)(words.ctypes.data)
    return words


_DEFAULT_SETTINGS = _default_settings()


def _check_layout() -> None:
    """Raise ImportError unless the library's structs are laid out as this module assumes."""
    words = _DEFAULT_SETTINGS
    model = daqp.Model().settings
    for name, (offset, is_int) in _SETTING_FIELDS.items():
        value = (
            int(words.view(np.int32)[offset // 4])
            if is_int
            else float(words.view(np.float64)[offset // 8])
        )
        if name in model and value != model[name]:
            raise ImportError(
                f"daqp {getattr(daqp, '__version__', '')} lays out DAQPSettings otherwise than "
                f"ivr_pin.control.daqp_native assumes (daqp 0.11's): {name} is {value}, daqp.Model "
                f"says {model[name]}"
            )
    work = np.zeros(_WORK_WORDS, dtype=np.int64)
    _library_function("allocate_daqp_settings", None, 1)(work.ctypes.data)
    settings = int(work[_WORK_SETTINGS])
    if settings == 0 or np.count_nonzero(work) != 1:
        raise ImportError(
            "daqp's DAQPWorkspace keeps its settings pointer elsewhere than "
            "ivr_pin.control.daqp_native assumes (daqp 0.11's)"
        )
    ctypes.CDLL(None).free(ctypes.c_void_p(settings))


_check_layout()


class DaqpSlots:
    """``count`` persistent daqp workspaces for QPs of at most ``n`` variables and ``m`` rows of
    :math:`A` (see the module docstring); not safe to share between threads.

    Args:
        count: how many slots (>= 1).
        n: the most variables a slot's QP has (>= 1).
        m: the most rows of :math:`A` (>= 0).
        settings: daqp settings for every slot (names in :data:`SETTINGS`), over daqp's
            defaults.

    Raises:
        InputError: a setting this module cannot set, or a value that is not a number.
    """

    def __init__(self, count: int, n: int, m: int, settings: Mapping[str, Any]) -> None:
        unknown = sorted(set(settings) - set(_SETTING_FIELDS))
        if unknown:
            raise InputError(
                f"daqp settings {unknown} are not supported; the supported ones are {SETTINGS}"
            )
        self.count, self.n, self.m = count, n, m
        template = _DEFAULT_SETTINGS.copy()
        for name, value in settings.items():
            offset, is_int = _SETTING_FIELDS[name]
            if isinstance(value, bool) or not isinstance(value, int | float | np.number):
                raise InputError(f"daqp setting {name} must be a number; got {value!r}")
            if is_int:
                template.view(np.int32)[offset // 4] = int(value)
            else:
                template.view(np.float64)[offset // 8] = float(value)
        self.handles = np.zeros((count, HANDLE_WORDS), dtype=np.int64)
        self.handles[:, _TEMPLATE : _TEMPLATE + _SETTINGS_WORDS] = template
        self.handles[:, _DEFAULTS : _DEFAULTS + _SETTINGS_WORDS] = _DEFAULT_SETTINGS
        self.handles[:, _SHAPE + 2] = n
        self.handles[:, _SHAPE + 3] = m
        self.data = np.zeros((count, _data_words(n, m)))
        self.senses = np.zeros((count, 2 * (n + m)), dtype=np.int32)
        self._finalizer = weakref.finalize(self, release_all, self.handles)

    def x(self, slot: int, n: int) -> FloatArray:
        """Slot ``slot``'s answer buffer, its first ``n`` entries (a view: copy to keep)."""
        start = _data_words(self.n, self.m) - self.n
        return self.data[slot, start : start + n]

    def release(self) -> None:
        """Free every slot's C memory now (the slots set up again at their next solve)."""
        release_all(self.handles)


def _data_words(n: int, m: int) -> int:
    """The ``float64`` words of a slot's data: H, f, A, blower, bupper, x."""
    return n * n + n + m * n + 2 * (n + m) + n


def _release_py(handles: npt.NDArray[np.int64], slot: int) -> None:
    """Free slot ``slot``'s C memory (if set up) and mark it for a fresh setup."""
    row = handles[slot]
    if row[_READY] == 1:
        work = row.ctypes.data + 8 * _WORK
        row[_WORK_SETTINGS] = 0  # the settings are the slot's own, not daqp's to free
        _free_workspace(work)
        _free_ldp(work)
    for i in range(_WORK_WORDS + 2 * 16):
        row[i] = 0
    row[_READY] = 0
    row[_HAS_LAST] = 0


_I8_2D = numba.int64[:, ::1]
_release = compiled(numba.void(_I8_2D, numba.int64), _release_py)


def release_all(handles: npt.NDArray[np.int64]) -> None:
    """Free the C memory of every slot of ``handles``."""
    for slot in range(handles.shape[0]):
        if handles[slot, _READY]:
            _release(handles, slot)


def _solve_slot_py(
    handles: npt.NDArray[np.int64],
    data: FloatArray,
    senses: npt.NDArray[np.int32],
    slot: int,
    p: FloatArray,
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    a: FloatArray,
    a_lower: FloatArray,
    a_upper: FloatArray,
    tolerance: float,
) -> tuple[int, int, int, float]:
    r"""Solve :math:`\min \tfrac12 x^\top P x + q^\top x` s.t. ``lower <= x <= upper``,
    ``a_lower <= A x <= a_upper`` in slot ``slot`` by daqp (the module docstring's steps);
    ``tolerance`` is the feasibility tolerance (relative to ``max(1, |bound|)``).

    Returns ``(code, exit flag, iterations, excess)``: ``code`` one of :data:`SOLVED` ...
    :data:`SETUP_FAILED`; the answer, where solved, is :meth:`DaqpSlots.x` of the slot."""
    n = p.shape[0]
    m = a.shape[0]
    row = handles[slot]
    big_n = row[_SHAPE + 2]
    big_m = row[_SHAPE + 3]
    values = data[slot]
    total = n + m
    f_at = big_n * big_n
    a_at = f_at + big_n
    lower_at = a_at + big_m * big_n
    upper_at = lower_at + big_n + big_m
    x_at = upper_at + big_n + big_m
    sense = senses[slot, :total]
    last = senses[slot, big_n + big_m : big_n + big_m + total]
    found = daqp_stage(
        p, q, lower, upper, a, a_lower, a_upper, tolerance, values[: n * n].reshape((n, n)),
        values[lower_at : lower_at + total], values[upper_at : upper_at + total], sense,
    )  # fmt: skip
    if found != STAGE_OK:
        return found, 0, 0, 0.0
    for i in range(n):
        values[f_at + i] = q[i]
    for i in range(m):
        for j in range(n):
            values[a_at + i * n + j] = a[i, j]
    base = row.ctypes.data
    work = base + 8 * _WORK
    qp = base + 8 * _QP
    res = base + 8 * _RES
    mask = _UPDATE_RINV | _UPDATE_V | _UPDATE_D | (_UPDATE_M if m else 0)
    if row[_READY] == 1 and (row[_SHAPE] != n or row[_SHAPE + 1] != m):
        _release(handles, slot)
    if row[_READY] == 0:
        ints = row[_QP : _QP + 2].view(np.int32)
        ints[0] = n
        ints[1] = total
        ints[2] = n
        origin = values.ctypes.data
        row[_QP + 2] = origin
        row[_QP + 3] = origin + 8 * f_at
        row[_QP + 4] = origin + 8 * a_at if m else 0
        row[_QP + 5] = origin + 8 * upper_at
        row[_QP + 6] = origin + 8 * lower_at
        row[_QP + 7] = sense.ctypes.data
        row[_RES] = origin + 8 * x_at
        row[_RES + 1] = 0  # no multipliers wanted
        for i in range(_SETTINGS_WORDS):
            row[_SETTINGS + i] = row[_DEFAULTS + i]
        row[_WORK_SETTINGS] = base + 8 * _SETTINGS
        flag = _setup_daqp(qp, work)
        if flag < 0:
            # setup_daqp has freed what it allocated and forgotten the settings
            for i in range(_WORK_WORDS):
                row[i] = 0
            row[_HAS_LAST] = 0
            return SETUP_FAILED, flag, 0, 0.0
        for i in range(_SETTINGS_WORDS):
            row[_SETTINGS + i] = row[_TEMPLATE + i]
        row[_READY] = 1
        row[_SHAPE] = n
        row[_SHAPE + 1] = m
        warm = False
    else:
        same = row[_HAS_LAST] == 1
        if same:
            for i in range(total):
                if sense[i] != last[i]:
                    same = False
                    break
        if same:
            _update_ldp(np.int32(mask), work, qp)
            warm = True
        else:
            _update_ldp(np.int32(mask | _UPDATE_SENSE), work, qp)
            warm = False
    for i in range(total):
        last[i] = sense[i]
    row[_HAS_LAST] = 1
    result = row[_RES : _RES + 8].view(np.int32)
    _daqp_solve(res, work)
    flag = result[_RES_EXITFLAG]
    iterations = result[_RES_ITER]
    if flag < 0 and warm:
        # once more from the equalities alone
        _update_ldp(np.int32(_UPDATE_SENSE), work, qp)
        _daqp_solve(res, work)
        flag = result[_RES_EXITFLAG]
        iterations += result[_RES_ITER]
    if flag < 0:
        # at a degenerate vertex a primal tolerance of 1e-12 can call a feasible stage
        # infeasible: once more at the feasibility the answer is checked to anyway
        settings = row[_SETTINGS : _SETTINGS + 1].view(np.float64)
        settings[0] = tolerance
        _update_ldp(np.int32(_UPDATE_SENSE), work, qp)
        _daqp_solve(res, work)
        flag = result[_RES_EXITFLAG]
        iterations += result[_RES_ITER]
        row[_SETTINGS] = row[_TEMPLATE]
        row[_HAS_LAST] = 0
    if flag <= 0:
        return FAILED, flag, iterations, 0.0
    worst = stage_excess(values[x_at : x_at + n], lower, upper, a, a_lower, a_upper)
    if worst != worst:
        return NOT_FINITE, flag, iterations, worst
    if worst > tolerance:
        return OUTSIDE, flag, iterations, worst
    return SOLVED, flag, iterations, worst


_SLOT_RESULT = numba.types.Tuple(  # type: ignore[no-untyped-call]
    (numba.int64, numba.int64, numba.int64, numba.float64)
)
solve_slot = compiled(
    _SLOT_RESULT(
        _I8_2D, numba.float64[:, ::1], numba.int32[:, ::1], numba.int64, F8_2D_IN, F8_1D_IN,
        F8_1D_IN, F8_1D_IN, F8_2D_IN, F8_1D_IN, F8_1D_IN, numba.float64,
    ),
    _solve_slot_py,
)  # fmt: skip


def _slot_answer_py(
    handles: npt.NDArray[np.int64], data: FloatArray, slot: int, n: int
) -> FloatArray:
    """Slot ``slot``'s answer buffer, its first ``n`` entries (a view)."""
    big_n = handles[slot, _SHAPE + 2]
    start = data.shape[1] - big_n
    return data[slot, start : start + n]


slot_answer = compiled(
    numba.float64[::1](_I8_2D, numba.float64[:, ::1], numba.int64, numba.int64),
    _slot_answer_py,
)


def exit_status(flag: int) -> str:
    """daqp's exit flag as text (``"optimal"``, ``"infeasible"``, ...)."""
    return _DAQP_EXIT.get(int(flag), f"exit flag {flag}")


_DAQP_EXIT = {
    2: "soft optimal",
    1: "optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
    -7: "time limit",
}


def status_text(code: int, flag: int, worst: float) -> str:
    """The status of a stage :func:`solve_slot` answered with ``(code, flag, _, worst)``, as
    :class:`~ivr_pin.control.stage_solvers.StageAnswer` words it (not for the codes that
    raise or name a contradiction)."""
    if code == SETUP_FAILED:
        return f"setup failed ({exit_status(flag)})"
    status = exit_status(flag)
    if code == NOT_FINITE:
        return f"{status}, but not a finite answer"
    if code == OUTSIDE:
        return f"{status}, but outside the bounds by {worst:.3g}"
    return status
