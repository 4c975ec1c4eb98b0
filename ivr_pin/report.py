"""Numbers printed in the 2020 coursework report (its FK table), kept as data to compare against.

The report's forward-kinematics table (section 3.1) lists ten joint configurations with the
end-effector position from its K(q) and from its vision pipeline, to two decimals. Two things in
it are not what the labels say, both checked by ``tests/test_report.py``:

* Row 5 is an erratum: it lists q = (-1, -0.5, -0.1, 1), but its printed FK value
  (4.20, 2.09, 5.76) is K(-1, -0.5, 0.1, -1), with the signs of q3 and q4 swapped.
  K of the listed q is (-0.08, 0.55, 8.18).
* Rows 9 and 10 label q with pi, pi/2 and pi/4, but were evaluated with 3.14, 1.57 and 0.785:
  with exact pi, x and y round to ±4.59, not ±4.58 (K is ±4.5856 there).
"""

from dataclasses import dataclass
from math import pi


@dataclass(frozen=True)
class ReportFkRow:
    """One row of the report's FK table.

    Attributes:
        label: q as the report prints it.
        q: the configuration the label means, rad.
        q_evaluated: the configuration the printed FK value actually belongs to, rad.
        fk: the end-effector position the report prints as "Estimated via FK", m.
        vision: the position the report prints as "Estimated via Images", m.
        note: why ``q_evaluated`` differs from ``q``, or "".
    """

    label: str
    q: tuple[float, float, float, float]
    q_evaluated: tuple[float, float, float, float]
    fk: tuple[float, float, float]
    vision: tuple[float, float, float]
    note: str = ""


def _row(
    label: str,
    q: tuple[float, float, float, float],
    fk: tuple[float, float, float],
    vision: tuple[float, float, float],
) -> ReportFkRow:
    return ReportFkRow(label=label, q=q, q_evaluated=q, fk=fk, vision=vision)


_ROUNDED_PI = "evaluated with pi ~ 3.14, pi/2 ~ 1.57, pi/4 ~ 0.785"

REPORT_FK_TABLE: tuple[ReportFkRow, ...] = (
    _row("1, 0.5, 0.1, -1", (1.0, 0.5, 0.1, -1.0), (0.47, 0.31, 8.18), (0.33, 0.33, 8.76)),
    _row("-1, -1, -1, 1", (-1.0, -1.0, -1.0, 1.0), (-1.52, 4.15, 6.12), (-1.36, 3.68, 6.59)),
    _row(
        "0.25, 0.25, 0.25, 0.25",
        (0.25, 0.25, 0.25, 0.25),
        (2.09, -1.79, 8.33),
        (2.24, -2.06, 9.16),
    ),
    _row("1, 1, 0.5, 0.5", (1.0, 1.0, 0.5, 0.5), (6.05, -0.39, 4.20), (6.11, -0.59, 4.64)),
    ReportFkRow(
        label="-1, -0.5, -0.1, 1",
        q=(-1.0, -0.5, -0.1, 1.0),
        q_evaluated=(-1.0, -0.5, 0.1, -1.0),
        fk=(4.20, 2.09, 5.76),
        vision=(3.68, 2.72, 6.22),
        note=(
            "erratum: printed FK is K(-1, -0.5, 0.1, -1); K of the listed q is (-0.08, 0.55, 8.18)"
        ),
    ),
    _row("1, 1, 1, -1", (1.0, 1.0, 1.0, -1.0), (3.14, 3.10, 6.12), (2.54, 3.72, 6.77)),
    _row(
        "-0.25, -0.25, -0.25, -0.25",
        (-0.25, -0.25, -0.25, -0.25),
        (-0.98, 2.58, 8.33),
        (-0.92, 2.43, 8.65),
    ),
    _row("-1, -1, -0.5, -0.5", (-1.0, -1.0, -0.5, -0.5), (2.88, 5.34, 4.20), (2.13, 6.33, 4.97)),
    ReportFkRow(
        label="pi, pi/2, pi/4, -0.1",
        q=(pi, pi / 2, pi / 4, -0.1),
        q_evaluated=(3.14, 1.57, 0.785, -0.1),
        fk=(-4.58, 4.59, 2.80),
        vision=(-3.72, 3.64, 3.86),
        note=_ROUNDED_PI,
    ),
    ReportFkRow(
        label="-pi, -pi/2, -pi/4, 0.1",
        q=(-pi, -pi / 2, -pi / 4, 0.1),
        q_evaluated=(-3.14, -1.57, -0.785, 0.1),
        fk=(4.59, -4.58, 2.80),
        vision=(6.07, -6.15, 2.43),
        note=_ROUNDED_PI,
    ),
)
"""The ten rows of the report's FK table, in its order."""
