"""The report's forward-kinematics table recomputed: K(q), Pinocchio's FK and the printed values."""

from dataclasses import dataclass

import numpy as np

from ivr_pin import analytic
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel
from ivr_pin.report import REPORT_FK_TABLE, ReportFkRow


@dataclass(frozen=True)
class FkTableRow:
    """One recomputed row; positions in the base frame, metres.

    Attributes:
        report: the row as the report prints it.
        analytic: K(q) of the listed q.
        pinocchio: Pinocchio's end-effector position at the listed q.
    """

    report: ReportFkRow
    analytic: FloatArray
    pinocchio: FloatArray

    @property
    def difference_m(self) -> float:
        """Distance between Pinocchio's FK and the report's printed FK value, m."""
        return float(np.linalg.norm(self.pinocchio - np.asarray(self.report.fk)))


def compute_fk_table(model: ArmModel | None = None) -> list[FkTableRow]:
    """K(q) and Pinocchio's FK of every row of the report's table, at the q each row lists."""
    model = ArmModel() if model is None else model
    return [
        FkTableRow(
            report=row,
            analytic=analytic.fk(np.array(row.q)),
            pinocchio=model.frame_position(np.array(row.q), "end_effector"),
        )
        for row in REPORT_FK_TABLE
    ]


def format_fk_table(rows: list[FkTableRow]) -> str:
    """The table as aligned text, with the report's oddities as numbered notes below it."""

    def xyz(v: FloatArray | tuple[float, ...], decimals: int = 3) -> str:
        return " ".join(f"{x:{decimals + 4}.{decimals}f}" for x in v)

    header = (
        "#",
        "q (rad, as listed)",
        "K(q) (m)",
        "Pinocchio FK (m)",
        "report (m)",
        "|Pinocchio - report| (m)",
    )
    notes: list[str] = []
    body = []
    for i, row in enumerate(rows, start=1):
        mark = ""
        if row.report.note:
            if row.report.note not in notes:
                notes.append(row.report.note)
            mark = f" [{notes.index(row.report.note) + 1}]"
        body.append(
            (
                str(i),
                row.report.label,
                xyz(row.analytic),
                xyz(row.pinocchio),
                xyz(row.report.fk, decimals=2),
                f"{row.difference_m:.3f}{mark}",
            )
        )
    widths = [max(len(r[c]) for r in (header, *body)) for c in range(len(header))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
        for r in (header, *body)
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    worst = max(float(np.max(np.abs(r.analytic - r.pinocchio))) for r in rows)
    lines.append("")
    lines.append(f"max |K(q) - Pinocchio| over the table: {worst:.1e} m")
    lines.extend(f"[{n}] {note}" for n, note in enumerate(notes, start=1))
    return "\n".join(lines)
