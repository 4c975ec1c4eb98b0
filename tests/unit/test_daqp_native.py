"""daqp's C solver called from compiled code (ivr_pin.control.daqp_native) against daqp's own
Python interface, on the stress set of random stages (tests/unit/stage_cases.py: active bounds
and inequalities, equalities, zero rows, costs of condition numbers up to 1e10)."""

import daqp  # type: ignore[import-not-found]
import numpy as np
import pytest
from stage_cases import StageCase, stage_cases

from ivr_pin.control.daqp_native import BAD_INPUT, SOLVED, DaqpSlots, solve_slot
from ivr_pin.control.stage_kernels import STAGE_OK, daqp_stage
from ivr_pin.control.stage_solvers import DAQP_SETTINGS, FEASIBILITY_TOLERANCE
from ivr_pin.errors import InputError

CASES = 1000
SEED = 15


@pytest.fixture(scope="module")
def cases() -> list[StageCase]:
    return stage_cases(CASES, SEED)


def _handover(case: StageCase) -> tuple[np.ndarray, ...]:
    """The stage as daqp takes it (what the native path hands over)."""
    p, q, lower, upper, a, a_lower, a_upper = case.arrays()
    n, m = p.shape[0], a.shape[0]
    h = np.empty((n, n))
    blower, bupper = np.empty(n + m), np.empty(n + m)
    sense = np.empty(n + m, dtype=np.int32)
    found = daqp_stage(
        p, q, lower, upper, a, a_lower, a_upper, FEASIBILITY_TOLERANCE, h, blower, bupper, sense
    )
    assert found == STAGE_OK
    return h, q, a, bupper, blower, sense


def _native(slots: DaqpSlots, case: StageCase) -> tuple[int, int, int, np.ndarray]:
    code, flag, iterations, _ = solve_slot(
        slots.handles, slots.data, slots.senses, 0, *case.arrays(), FEASIBILITY_TOLERANCE
    )
    return code, flag, iterations, slots.x(0, case.p.shape[0]).copy()


def test_a_cold_native_solve_is_daqp_solves_answer(cases: list[StageCase]) -> None:
    """Each stage in a fresh slot against ``daqp.solve`` (daqp_quadprog) with the same
    settings: the same exit flag, and the same answer to 1e-9."""
    compared = 0
    for case in cases:
        code, flag, _, x = _native(DaqpSlots(1, 4, case.a.shape[0], DAQP_SETTINGS), case)
        h, q, a, bupper, blower, sense = _handover(case)
        x_ref, _, flag_ref, _ = daqp.solve(h, q, a, bupper, blower, sense, **DAQP_SETTINGS)
        if flag_ref < 0:
            # the native path retries at the feasibility tolerance; daqp.solve does not
            assert code == SOLVED or flag < 0
            continue
        assert flag == flag_ref
        np.testing.assert_allclose(x, x_ref, rtol=0.0, atol=1e-9)
        compared += 1
    assert compared > 0.95 * CASES


def test_a_persistent_slot_is_daqps_model_to_the_last_bit(cases: list[StageCase]) -> None:
    """One slot solving the cases in turn (set up once, updated, warm-started) against one
    ``daqp.Model`` updated the same way: the same flags, iterations and answers, bit for bit."""
    slots = DaqpSlots(1, 4, cases[0].a.shape[0], DAQP_SETTINGS)
    model = None
    last_sense = None
    for case in cases:
        code, flag, iterations, x = _native(slots, case)
        h, q, a, bupper, blower, sense = _handover(case)
        if model is None:
            model = daqp.Model()
            model.settings = DAQP_SETTINGS
            model.setup(h, q, a, bupper, blower, sense)
            warm = False
        elif last_sense is not None and np.array_equal(sense, last_sense):
            model.update(H=h, f=q, A=a, bupper=bupper, blower=blower)
            warm = True
        else:
            model.update(H=h, f=q, A=a, bupper=bupper, blower=blower, sense=sense)
            warm = False
        last_sense = sense
        x_ref, _, flag_ref, info = model.solve()
        used = info["iterations"]
        if flag_ref < 0 and warm:
            model.update(sense=sense)
            x_ref, _, flag_ref, info = model.solve()
            used += info["iterations"]
        if flag_ref < 0:
            model.settings = {"primal_tol": FEASIBILITY_TOLERANCE}
            model.update(sense=sense)
            x_ref, _, flag_ref, info = model.solve()
            used += info["iterations"]
            model.settings = DAQP_SETTINGS
            last_sense = None
        assert (flag, iterations) == (flag_ref, used)
        if flag_ref > 0:
            assert code == SOLVED or code > 3  # solved, or refused by the bound check
            assert np.array_equal(x, x_ref)


def test_settings_it_cannot_set_are_refused() -> None:
    with pytest.raises(InputError, match="not supported"):
        DaqpSlots(1, 4, 0, {"w_soft": 1.0})
    with pytest.raises(InputError, match="number"):
        DaqpSlots(1, 4, 0, {"primal_tol": "tight"})


def test_nan_never_reaches_daqp(cases: list[StageCase]) -> None:
    slots = DaqpSlots(1, 4, cases[0].a.shape[0], DAQP_SETTINGS)
    p, q, lower, upper, a, a_lower, a_upper = cases[0].arrays()
    bad = q.copy()
    bad[1] = np.nan
    code, flag, iterations, _ = solve_slot(
        slots.handles, slots.data, slots.senses, 0, p, bad, lower, upper, a, a_lower, a_upper,
        FEASIBILITY_TOLERANCE,
    )  # fmt: skip
    assert (code, flag, iterations) == (BAD_INPUT, 0, 0)
    assert not slots.handles[0, :128].any()  # the workspace was never set up
