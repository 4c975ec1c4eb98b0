"""The data folders ship with the package: found in this checkout and inside a built wheel."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import ivr_pin
from ivr_pin.resources import arm_urdf_path, data_dir

REPO = Path(__file__).resolve().parents[2]


def test_a_checkout_uses_its_own_data_folders() -> None:
    # editing urdf/ in a checkout must take effect without reinstalling
    assert arm_urdf_path() == REPO / "urdf" / "ivr_arm.urdf"
    assert data_dir("sim") == REPO / "sim"
    with pytest.raises(ivr_pin.IvrPinError, match="'meshes' is missing"):
        data_dir("meshes")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(out),
            str(REPO),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (built,) = out.glob("ivr_pin-*.whl")
    return built


def test_the_wheel_carries_the_urdf_and_the_world(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "ivr_pin/_data/urdf/ivr_arm.urdf" in names
    assert "ivr_pin/_data/sim/world.xml" in names
    assert "ivr_pin/py.typed" in names
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    assert "ivr-pin = ivr_pin.runs.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()


def test_the_installed_wheel_loads_its_own_urdf(wheel: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    probe = (
        "import ivr_pin, numpy as np;"
        "arm = ivr_pin.ArmModel();"
        "print(ivr_pin.__file__); print(arm.urdf_path);"
        "print(arm.frame_position(np.zeros(4), 'end_effector').tolist())"
    )
    # PYTHONPATH comes before site-packages, so the unpacked wheel shadows this checkout
    env = {**os.environ, "PYTHONPATH": str(site)}
    result = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    module, urdf, tip = result.stdout.splitlines()
    assert Path(module).is_relative_to(site)
    assert Path(urdf) == site / "ivr_pin" / "_data" / "urdf" / "ivr_arm.urdf"
    assert tip == "[0.0, 0.0, 9.0]"
