"""The scripts in examples/ run as a user would run them, and print what they claim."""

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples"


def run_example(name: str, *arguments: str) -> str:
    """Run ``examples/<name>`` from the repository root; its output, after checking it ran."""
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *arguments],
        cwd=REPO,
        env={**os.environ, "MUJOCO_GL": "egl"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, f"{name} exited {result.returncode}:\n{result.stderr}"
    assert result.stdout.rstrip().endswith("OK"), result.stdout
    return result.stdout


def figure(pattern: str, text: str) -> float:
    """The number the regular expression's one group finds in ``text``."""
    found = re.search(pattern, text)
    assert found is not None, f"{pattern!r} not in:\n{text}"
    return float(found.group(1))


NUMBER = r"([-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?)"


def test_every_example_is_listed_and_says_how_to_run_it() -> None:
    listing = (EXAMPLES / "README.md").read_text()
    scripts = sorted(EXAMPLES.glob("*.py"))
    assert len(scripts) >= 4
    for script in scripts:
        assert f"`{script.name}`" in listing
        text = script.read_text()
        assert text.startswith('"""') and f"examples/{script.name}" in text.split('"""')[1]
        assert len(text.splitlines()) <= 70


def test_kinematics_pinocchio_equals_the_hand_written_k_and_j() -> None:
    out = run_example("kinematics.py", "--samples", "200")
    assert figure(rf"FK_pinocchio - K\(q\)\|\s+= {NUMBER} m", out) < 1e-12
    assert figure(rf"J_pinocchio - J\(q\)\|\s+= {NUMBER} m/rad", out) < 1e-12
    assert figure(rf"central difference\|\s+= {NUMBER} m/rad", out) < 1e-6


def test_null_space_step_meets_the_end_effector_and_moves_the_arm_from_the_box() -> None:
    out = run_example("null_space_step.py")
    alone = figure(rf"moves {NUMBER} mm away \(end effector alone\)", out)
    # the weighted QP trades a little of the first level (its lower levels' least damping,
    # w₂μ₀² = 2.5e-5 of the first's weight) and moves the arm away more gently (measured: 4.7e-6
    # m/s, 6 mm more than alone; the projector and the strict QP 3e-16 and 2e-10, 11.8 mm more)
    bounds = {"projector": (1e-7, 10.0), "weighted QP": (1e-5, 4.0), "strict QP": (1e-7, 10.0)}
    for name, (residual, farther) in bounds.items():
        assert figure(rf"{name}: .*max \|J q̇ - v\| = {NUMBER} m/s", out) < residual
        assert figure(rf"moves {NUMBER} mm away \({name}\)", out) > alone + farther
    assert figure(rf"projector against strict QP: max \|Δq̇\| = {NUMBER}", out) < 1e-6


def test_closed_loop_tracks_the_sphere_within_reach() -> None:
    out = run_example("closed_loop.py", "sim/scenarios/within-reach.toml", "--duration", "3")
    assert "90 frames" in out
    assert figure(rf"tracking error RMS {NUMBER} m", out) < 0.05
    assert figure(rf"above that: max {NUMBER} m", out) < 0.05
    assert "joint limit violations 0, refused estimates 0" in out


def test_closed_loop_refuses_a_run_shorter_than_its_settling_time() -> None:
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "closed_loop.py"), "--duration", "1"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "must be longer than --settle" in result.stderr


def test_panda_hand_on_its_circle_elbow_aside() -> None:
    out = run_example("panda.py")
    assert "7 joints" in out
    assert figure(rf"worst error {NUMBER} mm", out) < 2.0
    assert figure(rf"elbow moved {NUMBER} cm", out) > 3.0
    assert "projector fallbacks: 0" in out


def test_panda_hand_held_by_torques_while_the_elbow_moves() -> None:
    out = run_example("panda_operational_space.py")
    assert figure(rf"worst error {NUMBER} mm", out) < 2.0
    assert figure(rf"elbow moved {NUMBER} cm", out) > 5.0
