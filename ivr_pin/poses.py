"""Reading a user's joint configurations from a CSV file."""

import csv
import math
import os
from pathlib import Path

import numpy as np

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray


def read_poses(path: str | os.PathLike[str], nq: int = 4) -> list[FloatArray]:
    """The joint configurations in a CSV file, one per row, radians.

    Each row holds ``nq`` numbers (joint1..joint4); blank lines and lines starting with ``#`` are
    skipped, and a first row that is not numeric (``joint1,joint2,joint3,joint4``) is a header.

    Raises:
        InputError: the file is missing or unreadable, holds no pose, or a row is not ``nq``
            finite numbers (the message gives the line).
    """
    source = Path(path)
    try:
        lines = source.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read poses from {str(source)!r}: {error}") from None
    poses: list[FloatArray] = []
    for number, row in enumerate(csv.reader(lines), start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        try:
            values = [float(cell) for cell in cells]
        except ValueError:
            if not poses and number == 1:
                continue  # a header
            raise InputError(
                f"{source}:{number}: expected {nq} numbers (rad); got {','.join(cells)!r}"
            ) from None
        if len(values) != nq or not all(math.isfinite(v) for v in values):
            raise InputError(
                f"{source}:{number}: expected {nq} finite numbers (rad); got {','.join(cells)!r}"
            )
        poses.append(np.array(values))
    if not poses:
        raise InputError(f"{source} holds no pose (rows of {nq} joint angles in rad)")
    return poses
