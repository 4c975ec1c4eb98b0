"""Reading joint configurations from CSV."""

from pathlib import Path

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.poses import read_poses


def test_rows_header_comments_and_blank_lines(tmp_path: Path) -> None:
    path = tmp_path / "poses.csv"
    path.write_text("joint1,joint2,joint3,joint4\n# a comment\n1, 0.5, 0.1, -1\n\n0,0,0,0\n")
    poses = read_poses(path)
    assert len(poses) == 2
    np.testing.assert_array_equal(poses[0], [1, 0.5, 0.1, -1])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2,3\n", r":1: expected 4 finite numbers"),
        ("1,2,3,4\n1,2,x,4\n", r":2: expected 4 numbers"),
        ("1,2,3,nan\n", r":1: expected 4 finite numbers"),
        ("joint1,joint2,joint3,joint4\n", "holds no pose"),
        ("", "holds no pose"),
    ],
)
def test_bad_files_name_the_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "poses.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_poses(path)


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nowhere\.csv"):
        read_poses(tmp_path / "nowhere.csv")
