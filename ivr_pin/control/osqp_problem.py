r"""One OSQP problem set up once and updated in place each control tick, warm-started.

OSQP solves :math:`\min_x \tfrac12 x^\top P x + q^\top x` subject to :math:`l \le A x \le u`
by ADMM. Instead of building the sparse matrices and the solver on every call, this problem
keeps one solver whose *sparsity pattern* is fixed at setup, and each solve replaces only the
numbers: ``P``'s and ``A``'s nonzeros (which refactors the KKT matrix), ``q``, ``l`` and ``u``.
The previous solve's primal and dual solution warm-start the next. Only osqp's public interface
is used: ``osqp.OSQP().setup``, ``update``, ``solve(raise_error=False)`` and ``warm_start``.

**Accuracy.** OSQP's defaults (``eps_abs = eps_rel = 1e-3``) bound the residuals loosely. Here
the tolerances are 1e-10 and termination is checked in the unscaled problem, so on ``solved``
every constraint holds to about 1e-10 (:math:`\lVert Ax - z\rVert_\infty` with
:math:`z \in [l, u]`). OSQP's own solution polishing is left off (``polishing=False``: osqp
1.1 prints a line on stdout from C whenever there is nothing to polish, whatever ``verbose``
says); the controllers polish the answer themselves with their active-set method
(:mod:`ivr_pin.control.hierarchical_qp`).

**Status.** Only ``solved`` counts as a solution: ``solved inaccurate``, ``maximum iterations
reached``, the infeasibility certificates and the rest are reported as failures, for the
controller to replace by its safe command.
"""

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import osqp  # type: ignore[import-untyped]
import scipy.sparse as sp  # type: ignore[import-untyped]

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


@dataclass(frozen=True)
class OSQPSettings:
    """The OSQP settings this package uses (see the module docstring for why).

    Attributes:
        eps_abs: absolute tolerance of the primal and dual residuals.
        eps_rel: relative tolerance.
        max_iter: ADMM iterations before giving up (the step is then a failure).
        check_termination: test the residuals every this many iterations (each test is cheap at
            this size; OSQP's default of 25 would make every solve at least 25 iterations).
        rho: ADMM step size, adapted from there.
        adaptive_rho_interval: iterations between adaptations of rho (0: OSQP's own timing
            rule, which makes solves depend on the machine's speed).
    """

    eps_abs: float = 1e-10
    eps_rel: float = 1e-10
    max_iter: int = 4000
    check_termination: int = 5
    rho: float = 0.1
    adaptive_rho_interval: int = 25

    def __post_init__(self) -> None:
        for name in ("eps_abs", "eps_rel", "rho"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int | float) and value >= 0):
                raise InputError(f"OSQPSettings.{name} must be a number >= 0; got {value!r}")
        for name in ("max_iter", "check_termination", "adaptive_rho_interval"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(f"OSQPSettings.{name} must be an integer >= 0; got {value!r}")
        if self.max_iter < 1:
            raise InputError(f"OSQPSettings.max_iter must be >= 1; got {self.max_iter!r}")

    def as_osqp(self) -> dict[str, Any]:
        """The keyword arguments of ``osqp.OSQP.setup``."""
        return {
            **asdict(self),
            "polishing": False,
            "warm_starting": True,
            "scaled_termination": False,
            "adaptive_rho": True,
            "verbose": False,
        }


@dataclass(frozen=True, eq=False)
class OSQPResult:
    """One solve.

    Attributes:
        x: the primal solution, ``(n,)`` (meaningful only when ``solved``).
        solved: OSQP's status is ``solved``.
        status: OSQP's status text (``"solved"``, ``"maximum iterations reached"``, ...).
        iterations: ADMM iterations taken.
    """

    x: FloatArray
    solved: bool
    status: str
    iterations: int


class PersistentOSQP:
    r"""An OSQP problem whose sparsity pattern is fixed at construction.

    Args:
        P: ``(n, n)`` cost matrix, upper triangular (:func:`dense_csc` with ``upper=True``); its
            pattern is kept (every entry that will ever be nonzero must be stored, even if it
            is zero now).
        q: ``(n,)`` linear cost.
        A: ``(k, n)`` constraint matrix; its pattern is kept likewise.
        l: ``(k,)`` lower bounds of :math:`A x`.
        u: ``(k,)`` upper bounds.
        settings: the solver's settings; ``None`` takes :class:`OSQPSettings`'s defaults.
    """

    def __init__(
        self,
        P: sp.csc_matrix,
        q: FloatArray,
        A: sp.csc_matrix,
        l: FloatArray,  # noqa: E741 (OSQP's own name)
        u: FloatArray,
        settings: OSQPSettings | None = None,
    ) -> None:
        self.settings = OSQPSettings() if settings is None else settings
        upper = sp.csc_matrix(P)
        A = sp.csc_matrix(A)
        if sp.tril(upper, -1).nnz or upper.shape[0] != upper.shape[1]:
            raise InputError("P must be a square upper-triangular CSC matrix")
        self.n = int(upper.shape[0])
        self.m = int(A.shape[0])
        self.P_nnz = int(upper.nnz)
        self.A_nnz = int(A.nnz)
        self.problem = osqp.OSQP()
        self.problem.setup(upper, q, A, l, u, **self.settings.as_osqp())
        self.last_x: FloatArray | None = None
        """The controller's last answer of this problem (its own to keep: the active-set
        method starts there the next tick); ``None`` before the first or after a failure."""

    def warm_start(self, x: FloatArray) -> None:
        """Start the next solve's ADMM from the primal point ``x`` (``(n,)``)."""
        self.problem.warm_start(x=x)

    def solve(
        self,
        q: FloatArray,
        l: FloatArray,  # noqa: E741 (OSQP's own name)
        u: FloatArray,
        Px: FloatArray | None = None,
        Ax: FloatArray | None = None,
    ) -> OSQPResult:
        """Replace the data given (``Px``/``Ax``: the nonzeros in the setup pattern's order,
        column by column) and solve from the previous solution."""
        data = {"q": q, "l": l, "u": u}
        if Px is not None:
            data["Px"] = Px
        if Ax is not None:
            data["Ax"] = Ax
        self.problem.update(**data)
        result = self.problem.solve(raise_error=False)
        info = result.info
        return OSQPResult(
            x=result.x,  # a fresh array each solve
            solved=info.status_val == _SOLVED,
            status=str(info.status),
            iterations=int(info.iter),
        )


def dense_csc(
    values: FloatArray, upper: bool = False, pattern: npt.NDArray[np.bool_] | None = None
) -> sp.csc_matrix:
    """``values`` (2-D) as a CSC matrix that stores every entry of ``pattern`` (all of them if
    ``None``; only the upper triangle's if ``upper``), zeros included: a fixed pattern whose
    numbers are replaced later, column by column, top to bottom."""
    rows, cols = values.shape
    keep = np.ones((rows, cols), dtype=bool) if pattern is None else np.asarray(pattern, bool)
    if upper:
        keep = np.triu(keep)
    indices: list[int] = []
    data: list[float] = []
    indptr = [0]
    for c in range(cols):
        column = [r for r in range(rows) if keep[r, c]]
        indices.extend(column)
        data.extend(float(values[r, c]) for r in column)
        indptr.append(len(indices))
    return sp.csc_matrix(
        (np.array(data), np.array(indices, dtype=np.int32), np.array(indptr, dtype=np.int32)),
        shape=(rows, cols),
    )
