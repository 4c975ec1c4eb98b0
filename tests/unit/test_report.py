"""The report's FK table, reproduced to its two decimals, with its erratum and its rounded pi."""

import numpy as np
import pytest

from ivr_pin import ArmModel, analytic
from ivr_pin.report import REPORT_FK_TABLE, ReportFkRow


def rounded(values: np.ndarray) -> np.ndarray:
    # + 0.0 turns -0.0 into 0.0, so the comparison is of the printed digits
    return np.round(values, 2) + 0.0


@pytest.mark.parametrize("row", REPORT_FK_TABLE, ids=[r.label for r in REPORT_FK_TABLE])
def test_every_printed_fk_value_is_reproduced(arm: ArmModel, row: ReportFkRow) -> None:
    q = np.array(row.q_evaluated)
    np.testing.assert_array_equal(rounded(analytic.fk(q)), row.fk)
    np.testing.assert_array_equal(rounded(arm.frame_position(q, "end_effector")), row.fk)


def test_the_table_has_the_reports_ten_rows() -> None:
    assert len(REPORT_FK_TABLE) == 10
    assert [row.note == "" for row in REPORT_FK_TABLE].count(False) == 3


def test_row_five_is_an_erratum(arm: ArmModel) -> None:
    row = REPORT_FK_TABLE[4]
    assert row.q == (-1.0, -0.5, -0.1, 1.0)
    listed = arm.frame_position(np.array(row.q), "end_effector")
    # the correct value of the listed q
    np.testing.assert_array_equal(rounded(listed), [-0.08, 0.55, 8.18])
    assert np.linalg.norm(listed - np.array(row.fk)) > 5.0
    assert row.q_evaluated == (-1.0, -0.5, 0.1, -1.0)
    assert "erratum" in row.note


@pytest.mark.parametrize("index", [8, 9])
def test_rows_nine_and_ten_used_a_rounded_pi(arm: ArmModel, index: int) -> None:
    row = REPORT_FK_TABLE[index]
    exact = arm.frame_position(np.array(row.q), "end_effector")
    # with exact pi the printed x, y are off by one in the last digit (K = ±4.5856 there)
    assert not np.array_equal(rounded(exact), row.fk)
    np.testing.assert_allclose(exact, row.fk, atol=0.006)
    np.testing.assert_allclose(row.q_evaluated[:3], row.q[:3], atol=2e-3)
