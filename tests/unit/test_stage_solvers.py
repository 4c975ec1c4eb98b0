r"""The stage solvers against an exact reference on a stress set, and their edge cases.

The stress set is 3000 random stages shaped like the task stack's (tests/unit/stage_cases.py,
seed 14, n = 4, m = 12 with padding), each solved by one persistent solver per name in turn and
compared with the exact optimum (tests/unit/qp_reference.py).

**Accuracy against conditioning.** The reference is the exact optimum of the float64 data; a
solver working in float64 is at best backward stable, which leaves an error of order
:math:`\kappa(P)\,u\,\lVert x\rVert` (:math:`u` = 2.2e-16), and the stack's costs reach
:math:`\kappa(P)` = 1e9–1e10 (regularisation 1e-9 against Jacobian entries of 1 m/rad). So
daqp is held to 1e-9 or :data:`BACKWARD_STABLE` :math:`\kappa u \max(1, \lVert x\rVert_\infty)`,
whichever is larger. Measured: its worst error 1.2e-7 rad/s, 74 stages of 3000 beyond 1e-9,
every one with :math:`\kappa(P) \ge 1.4\cdot 10^7`, the largest 43 :math:`\kappa u`
(quadprog's, the same way: 1.3e-7 and 130 :math:`\kappa u`).
"""

import numpy as np
import pytest
from qp_reference import Reference, reference
from stage_cases import StageCase, stage_cases

from ivr_pin.control.stage_solvers import STAGE_SOLVERS, StageAnswer, stage_solver
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray

STRESS = 3000
SEED = 14
BACKWARD_STABLE = 100.0
r"""The factor of :math:`\kappa(P) u \max(1, \lVert x\rVert_\infty)` daqp's error may reach."""

ROUNDING = float(np.finfo(np.float64).eps)


@pytest.fixture(scope="module")
def stress() -> list[tuple[StageCase, Reference]]:
    cases = stage_cases(STRESS, SEED)
    return [(case, reference(*case.arrays(), case.feasible)) for case in cases]


def _answers(name: str, stress: list[tuple[StageCase, Reference]]) -> list[StageAnswer]:
    solver = stage_solver(name, 4, 12)
    return [solver.solve(*case.arrays()) for case, _ in stress]


@pytest.fixture(scope="module")
def osqp_answers(stress: list[tuple[StageCase, Reference]]) -> list[StageAnswer]:
    return _answers("osqp", stress)


def _errors(answers: list[StageAnswer], stress: list[tuple[StageCase, Reference]]) -> np.ndarray:
    return np.array(
        [
            np.inf if ans.x is None else float(np.abs(ans.x - ref.x).max())
            for ans, (_, ref) in zip(answers, stress, strict=True)
        ]
    )


def test_the_reference_certifies_every_stress_stage(
    stress: list[tuple[StageCase, Reference]],
) -> None:
    assert len(stress) == STRESS
    # the set exercises what it should: active inequalities, equalities, ill-conditioning
    assert sum(ref.active > 0 for _, ref in stress) > STRESS // 2
    assert sum(case.equalities > 0 for case, _ in stress) > STRESS // 2
    assert sum(np.linalg.cond(case.p) > 1e8 for case, _ in stress) > STRESS // 5


def test_daqp_agrees_with_the_reference_to_rounding(
    stress: list[tuple[StageCase, Reference]],
) -> None:
    answers = _answers("daqp", stress)
    assert all(ans.solved for ans in answers), [a.status for a in answers if not a.solved]
    errors = _errors(answers, stress)
    bounds = np.array(
        [
            max(
                1e-9,
                BACKWARD_STABLE * np.linalg.cond(case.p) * ROUNDING * max(1.0, np.abs(ref.x).max()),
            )
            for case, ref in stress
        ]
    )
    assert (errors <= bounds).all(), np.flatnonzero(errors > bounds)
    assert errors.max() < 1e-6
    # where the cost is not ill-conditioned, 1e-9 outright
    conditions = np.array([np.linalg.cond(case.p) for case, _ in stress])
    assert errors[conditions < 1e6].max() <= 1e-9


def test_osqp_answers_agree_with_the_reference_to_1e_6(
    stress: list[tuple[StageCase, Reference]], osqp_answers: list[StageAnswer]
) -> None:
    """Every answer OSQP calls solved is the optimum to 1e-6 rad/s, but one (measured on the
    3000: one answer 1.8e-3 rad/s off, a stage with regularisation 1e-9..1e-8)."""
    errors = _errors(osqp_answers, stress)
    solved = np.isfinite(errors)
    assert (errors[solved] > 1e-6).sum() <= 1
    assert np.median(errors[solved]) < 1e-9


@pytest.mark.xfail(
    strict=True,
    reason="OSQP does not solve 44 of the 3000 stress stages (40 'maximum iterations reached' "
    "at 20000, 4 'solved inaccurate'), all with kappa(P) >= 9e5: by decade of kappa 0/597 below "
    "1e4, 2/83 at 1e5, 5/428 at 1e6, 7/773 at 1e7, 14/737 at 1e8, 16/382 at 1e9; 20 of the 44 "
    "have a nearly degenerate optimum (an active multiplier below 1e-6; 20 of the 171 such); "
    "see docs/performance.md, Stage solvers",
)
def test_osqp_solves_every_stress_stage(osqp_answers: list[StageAnswer]) -> None:
    assert all(ans.solved for ans in osqp_answers)


# --- edge cases ---------------------------------------------------------------------------------


def _simple(n: int = 4) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    return np.eye(n), -np.arange(1.0, n + 1.0), np.full(n, -2.0), np.full(n, 2.0)


@pytest.mark.parametrize("name", STAGE_SOLVERS)
def test_no_rows(name: str) -> None:
    p, q, lower, upper = _simple()
    answer = stage_solver(name, 4, 0).solve(
        p, q, lower, upper, np.zeros((0, 4)), np.zeros(0), np.zeros(0)
    )
    assert answer.solved and answer.x is not None
    np.testing.assert_allclose(answer.x, [1.0, 2.0, 2.0, 2.0], atol=1e-9)


@pytest.mark.parametrize("name", STAGE_SOLVERS)
def test_zero_and_inactive_rows_constrain_nothing(name: str) -> None:
    p, q, lower, upper = _simple()
    a = np.zeros((4, 4))
    a[1] = [1.0, 1.0, 0.0, 0.0]  # x0 + x1 = 2: an equality among the padding
    a_lower = np.array([0.0, 2.0, -np.inf, 0.0])
    a_upper = np.array([0.0, 2.0, 1e20, 0.0])
    solver = stage_solver(name, 4, 4)
    for _ in range(2):  # the persistent solvers' second solve too
        answer = solver.solve(p, q, lower, upper, a, a_lower, a_upper)
        assert answer.solved and answer.x is not None
        np.testing.assert_allclose(answer.x, [0.5, 1.5, 2.0, 2.0], atol=1e-9)


@pytest.mark.parametrize("name", STAGE_SOLVERS)
def test_contradictory_bounds_are_an_unsolved_answer(name: str) -> None:
    p, q, lower, upper = _simple()
    solver = stage_solver(name, 4, 1)
    row = np.ones((1, 4))
    lower_above = lower.copy()
    lower_above[2] = 3.0
    one = np.ones(1)
    for args in (
        (lower_above, upper, row, -one, one),  # a lower bound above its upper
        (lower, upper, np.zeros((1, 4)), one, one),  # a zero row whose bounds exclude 0
        (lower, upper, row, 20 * one, 20 * one),  # the row beyond the box's reach
    ):
        answer = solver.solve(p, q, *args)
        assert not answer.solved and answer.x is None, answer
    # and the solver still solves afterwards
    answer = solver.solve(p, q, lower, upper, row, -np.inf * one, np.inf * one)
    assert answer.solved


@pytest.mark.parametrize("name", STAGE_SOLVERS)
def test_wrong_shapes_and_nan_raise(name: str) -> None:
    p, q, lower, upper = _simple()
    solver = stage_solver(name, 4, 1)
    row, low, high = np.ones((1, 4)), np.array([-1.0]), np.array([1.0])
    with pytest.raises(InputError, match="shape"):
        solver.solve(p[:3], q, lower, upper, row, low, high)
    with pytest.raises(InputError, match="shape"):
        solver.solve(p, q, lower, upper, np.ones((2, 4)), low, high)
    with pytest.raises(InputError, match="NaN"):
        solver.solve(p, q, lower, upper, row, np.array([np.nan]), high)
    with pytest.raises(InputError, match="finite"):
        solver.solve(p, np.full(4, np.nan), lower, upper, row, low, high)
    with pytest.raises(InputError, match="symmetric"):
        solver.solve(p + np.triu(np.ones((4, 4)), 1), q, lower, upper, row, low, high)


def test_unknown_names_and_bad_shapes_raise() -> None:
    with pytest.raises(InputError, match="daqp"):
        stage_solver("gurobi", 4, 0)
    for n, m in ((0, 0), (4, -1), (True, 0)):
        with pytest.raises(InputError):
            stage_solver("daqp", n, m)
    assert STAGE_SOLVERS[:2] == ("daqp", "osqp")


def test_osqp_prints_nothing(capfd: pytest.CaptureFixture[str]) -> None:
    """With no active constraint OSQP would skip polishing and print so from C."""
    p, q, _, _ = _simple()
    answer = stage_solver("osqp", 4, 0).solve(
        p, q, np.full(4, -9.0), np.full(4, 9.0), np.zeros((0, 4)), np.zeros(0), np.zeros(0)
    )
    assert answer.solved and answer.x is not None
    np.testing.assert_allclose(answer.x, -q, atol=1e-9)
    assert capfd.readouterr().out == ""
