"""The report's forward-kinematics table recomputed: K(q), Pinocchio's FK, the printed values,
and the end effector estimated from the two camera images of the simulated world."""

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ivr_pin import analytic
from ivr_pin.camera import CameraModel
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel
from ivr_pin.report import REPORT_FK_TABLE


@dataclass(frozen=True, eq=False)
class FkTableRow:
    """One row; positions in the base frame, metres.

    Attributes:
        label: q as listed (the report's text, or the user's numbers).
        q: the configuration, rad.
        analytic: K(q).
        pinocchio: Pinocchio's end-effector position at q.
        report_fk: the report's printed FK value, or None for a user's pose.
        note: what is odd about the report's row, or "".
        from_images: the end effector estimated from the two camera images with the arm placed
            at q, or None when not computed.
    """

    label: str
    q: FloatArray
    analytic: FloatArray
    pinocchio: FloatArray
    report_fk: tuple[float, float, float] | None = None
    note: str = ""
    from_images: FloatArray | None = None

    @property
    def report_difference_m(self) -> float:
        """Distance between Pinocchio's FK and the report's printed value, m (NaN if none)."""
        if self.report_fk is None:
            return math.nan
        return float(np.linalg.norm(self.pinocchio - np.asarray(self.report_fk)))

    @property
    def images_error_m(self) -> float:
        """Distance between the image estimate and Pinocchio's FK, m (NaN if not computed)."""
        if self.from_images is None:
            return math.nan
        return float(np.linalg.norm(self.from_images - self.pinocchio))


def compute_fk_table(
    model: ArmModel | None = None,
    poses: Sequence[FloatArray] | None = None,
    from_images: bool = True,
    cameras: Mapping[str, CameraModel] | None = None,
) -> list[FkTableRow]:
    """The table's rows: the report's ten poses, or ``poses`` (rad) when given.

    With ``from_images`` each pose is placed in the simulated world, both cameras are rendered,
    and the joint angles are estimated from the images alone (a cold start, no history; the
    perception given ``cameras``, or the world's true ones); the end effector "from images" is
    the model's at those angles.
    """
    model = ArmModel() if model is None else model
    if poses is None:
        rows = [
            FkTableRow(
                label=row.label,
                q=np.array(row.q),
                analytic=analytic.fk(np.array(row.q)),
                pinocchio=model.frame_position(np.array(row.q), "end_effector"),
                report_fk=row.fk,
                note=row.note,
            )
            for row in REPORT_FK_TABLE
        ]
    else:
        rows = [
            FkTableRow(
                label=", ".join(f"{x:g}" for x in q),
                q=np.asarray(q, dtype=np.float64),
                analytic=analytic.fk(q),
                pinocchio=model.frame_position(q, "end_effector"),
            )
            for q in poses
        ]
    if not from_images:
        return rows
    estimates = estimate_end_effector_from_images(model, [row.q for row in rows], cameras)
    return [
        replace(row, from_images=estimate) for row, estimate in zip(rows, estimates, strict=True)
    ]


def estimate_end_effector_from_images(
    model: ArmModel,
    poses: Sequence[FloatArray],
    cameras: Mapping[str, CameraModel] | None = None,
) -> list[FloatArray]:
    """For each pose: place the arm, render both cameras, estimate q (perception given
    ``cameras``, or the world's true ones), return FK(q̂), m."""
    from ivr_pin.camera_file import matching_cameras
    from ivr_pin.sim import World
    from ivr_pin.vision.perception import Perception

    estimates = []
    with World(urdf=model.urdf_path) as world:
        models = (
            world.camera_models()
            if cameras is None
            else matching_cameras(cameras, world.resolutions)
        )
        perception = Perception(models, model)
        for q in poses:
            world.reset(q)
            estimate = perception.perceive_still(world.render(), world.t)
            estimates.append(model.frame_position(estimate.q, "end_effector"))
    return estimates


def format_fk_table(rows: list[FkTableRow]) -> str:
    """The table as aligned text, with the report's oddities as numbered notes below it."""

    def xyz(v: FloatArray | tuple[float, ...] | None, decimals: int = 3) -> str:
        if v is None:
            return "-"
        return " ".join(f"{x:{decimals + 4}.{decimals}f}" for x in v)

    with_report = any(row.report_fk is not None for row in rows)
    with_images = any(row.from_images is not None for row in rows)
    header = ["#", "q (rad, as listed)", "K(q) (m)", "Pinocchio FK (m)"]
    if with_report:
        header += ["report (m)", "|FK - report| (m)"]
    if with_images:
        header += ["from images (m)", "|images - FK| (m)"]
    notes: list[str] = []
    body = []
    for i, row in enumerate(rows, start=1):
        cells = [str(i), row.label, xyz(row.analytic), xyz(row.pinocchio)]
        if with_report:
            mark = ""
            if row.note:
                if row.note not in notes:
                    notes.append(row.note)
                mark = f" [{notes.index(row.note) + 1}]"
            cells += [xyz(row.report_fk, decimals=2), f"{row.report_difference_m:.3f}{mark}"]
        if with_images:
            cells += [xyz(row.from_images), f"{row.images_error_m:.3f}"]
        body.append(cells)
    widths = [max(len(r[c]) for r in (header, *body)) for c in range(len(header))]
    lines = [
        "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
        for r in (header, *body)
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    worst = max(float(np.max(np.abs(r.analytic - r.pinocchio))) for r in rows)
    lines.append("")
    lines.append(f"max |K(q) - Pinocchio| over the table: {worst:.1e} m")
    if with_images:
        errors = [row.images_error_m for row in rows]
        lines.append(
            f"end effector from images: mean error {np.mean(errors):.3f} m, "
            f"max {np.max(errors):.3f} m (the report: 1.03 m mean)"
        )
    lines.extend(f"[{n}] {note}" for n, note in enumerate(notes, start=1))
    return "\n".join(lines)


def write_fk_table(rows: list[FkTableRow], out: Path) -> dict[str, float]:
    """Write ``fk_table.txt`` and ``metrics.json`` (``ee_err_mean_m``, ``ee_err_max_m``)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "fk_table.txt").write_text(format_fk_table(rows) + "\n")
    errors = [row.images_error_m for row in rows]
    metrics = {
        "ee_err_mean_m": float(np.mean(errors)),
        "ee_err_max_m": float(np.max(errors)),
        "poses": len(rows),
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    return metrics
