"""The PlaCo anchor (anchors/placo_dynamics.py through ivr_pin.runs.placo_anchor): its torques and
accelerations satisfy the arm's equation of motion as the project's own pinocchio computes it.

The anchor runs in its own venv (``make anchor``); where that is missing, the tests that need the
server are skipped and only the "missing" error is checked.
"""

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ivr_pin.resources import arm_urdf_path
from ivr_pin.runs.placo_anchor import (
    AnchorError,
    AnchorUnavailable,
    PlacoAnchor,
    default_venv,
)

EFFORT_LIMIT = 1000.0
"""N m, every joint's effort limit in urdf/ivr_arm.urdf."""


@pytest.fixture(scope="module")
def anchor() -> Iterator[PlacoAnchor]:
    python = default_venv() / "bin" / "python"
    if not python.is_file():
        pytest.skip(f"the PlaCo anchor's venv is missing ({python}): run `make anchor`")
    with PlacoAnchor(torque_limits=True) as server:
        yield server


@pytest.fixture(scope="module")
def dynamics() -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromUrdf(str(arm_urdf_path()))
    return model, model.createData()


def test_a_missing_venv_raises_anchor_unavailable_naming_make_anchor(tmp_path: Path) -> None:
    with pytest.raises(AnchorUnavailable, match="make anchor"):
        PlacoAnchor(venv=tmp_path / "no-such-venv")


def test_the_anchor_reports_its_versions_and_joints(anchor: PlacoAnchor) -> None:
    assert anchor.versions["placo"] == "0.10.2"
    assert anchor.versions["pinocchio"] == "3.8.0"
    assert anchor.joints == ("joint1", "joint2", "joint3", "joint4")


def test_torques_and_accelerations_satisfy_the_equation_of_motion(
    anchor: PlacoAnchor, dynamics: tuple[pin.Model, pin.Data], rng: np.random.Generator
) -> None:
    model, data = dynamics
    frame = model.getFrameId("end_effector")
    for k in range(8):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        v = rng.uniform(-3.0, 3.0, model.nv)
        pin.framesForwardKinematics(model, data, q)
        # near targets (torques within the limits) and far ones (torques on the limits)
        offset = rng.uniform(-0.05, 0.05, 3) if k % 2 else rng.uniform(-3.0, 3.0, 3)
        target = data.oMf[frame].translation + offset
        solution = anchor.solve(q, v, target, rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3))
        tau, qdd = solution.tau, solution.qdd
        assert np.isfinite(tau).all() and np.isfinite(qdd).all()
        assert np.abs(tau).max() <= EFFORT_LIMIT * (1 + 1e-9)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        h = pin.nonLinearEffects(model, data, q, v)
        residual = np.abs(M @ qdd + h - tau).max()
        assert residual <= 1e-6 * max(1.0, float(np.abs(tau).max())), (k, residual)
        assert solution.solve_s > 0.0 and solution.round_trip_s >= solution.solve_s


def test_torque_returns_the_torques_and_the_solve_time(anchor: PlacoAnchor) -> None:
    q = np.array([0.0, 0.2, 0.2, 0.3])
    tau, solve_s = anchor.torque(q, np.zeros(4), [0.5, -1.0, 7.0], [0.0, 0.0, 0.0], [0, 0, 0])
    assert tau.shape == (4,) and tau.dtype == np.float64 and np.isfinite(tau).all()
    assert 0.0 < solve_s < 1.0


@pytest.mark.parametrize(
    ("q", "v", "target", "message"),
    [
        ([0.0, 0.0, 0.0], [0.0] * 4, [0.0, 0.0, 6.0], r"q must have shape \(4,\)"),
        ([0.0] * 4, [0.0] * 5, [0.0, 0.0, 6.0], r"v must have shape \(4,\)"),
        ([0.0] * 4, [0.0] * 4, [0.0, 6.0], r"target must have shape \(3,\)"),
        ([0.0] * 4, [0.0] * 4, [[0.0, 0.0, 6.0]], r"target must have shape \(3,\)"),
        ([0.0, 0.0, np.nan, 0.0], [0.0] * 4, [0.0, 0.0, 6.0], "q must be finite"),
        ([0.0] * 4, [0.0, np.inf, 0.0, 0.0], [0.0, 0.0, 6.0], "v must be finite"),
        ([0.0] * 4, [0.0] * 4, ["a", "b", "c"], "target must be 3 numbers"),
    ],
)
def test_bad_inputs_raise_value_error_before_reaching_the_server(
    anchor: PlacoAnchor, q: list[float], v: list[float], target: list[float], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        anchor.torque(q, v, target, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"target_velocity must have shape \(3,\)"):
        anchor.torque([0.0] * 4, [0.0] * 4, [0.0, 0.0, 6.0], [0.0], [0.0, 0.0, 0.0])
    # the server is still in step: the next good request gets its own answer
    tau, _ = anchor.torque([0.0, 0.2, 0.2, 0.3], [0.0] * 4, [0.5, -1.0, 7.0])
    assert np.isfinite(tau).all()


def test_a_failed_solve_is_reported_and_the_server_keeps_serving(
    anchor: PlacoAnchor, dynamics: tuple[pin.Model, pin.Data]
) -> None:
    # (``anchor`` only to skip without the venv) a hard position task that the torque limits
    # cannot meet: PlaCo's QP has no solution
    model, data = dynamics
    q = np.array([0.0, 0.2, 0.2, 0.3])
    pin.framesForwardKinematics(model, data, q)
    here = data.oMf[model.getFrameId("end_effector")].translation
    with PlacoAnchor(position_priority="hard", torque_limits=True) as hard:
        with pytest.raises(AnchorError, match="no solution"):
            hard.torque(q, np.zeros(4), here + np.array([3.0, 3.0, -3.0]))
        # the next request is answered as if nothing had happened: holding still where it is
        tau, _ = hard.torque(q, np.zeros(4), here)
        assert np.isfinite(tau).all() and np.abs(tau).max() <= EFFORT_LIMIT


def test_bad_arguments_raise_value_error_before_the_venv_is_looked_for(tmp_path: Path) -> None:
    missing = tmp_path / "no-such-venv"
    with pytest.raises(ValueError, match="kp must be positive"):
        PlacoAnchor(venv=missing, kp=0.0)
    with pytest.raises(ValueError, match="kd must be a finite number"):
        PlacoAnchor(venv=missing, kd=float("nan"))
    with pytest.raises(ValueError, match="posture must be a finite 1-D vector"):
        PlacoAnchor(venv=missing, posture=[[0.0] * 4])
    with pytest.raises(ValueError, match="position_priority"):
        PlacoAnchor(venv=missing, position_priority="firm")  # type: ignore[arg-type]


def test_a_config_the_server_refuses_raises_value_error(anchor: PlacoAnchor) -> None:
    # (``anchor`` only to skip without the venv)
    with pytest.raises(ValueError, match="posture"):
        PlacoAnchor(posture=[0.0, 0.0])
    with pytest.raises(ValueError, match="no frame"):
        PlacoAnchor(frame="no_such_frame")


@pytest.mark.skipif(
    not (default_venv() / "bin" / "python").is_file(),
    reason="run `make anchor` to build .venv-anchor",
)
def test_placo_drives_the_torque_loop_on_the_same_physics() -> None:
    from ivr_pin.resources import data_dir
    from ivr_pin.runs.track import run_tracking
    from ivr_pin.scenario import load_scenario

    scenario = load_scenario(data_dir("sim") / "scenarios" / "within-reach.toml")
    log = run_tracking(2.0, scenario=scenario, drive="torque", torque_controller="placo")
    assert log.variant == "placo" and log.torque_peak is not None
    assert log.torque_peak.max() <= 1000.0
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert error[0] > 0.5 and error[-15:].max() < 0.05  # on the sphere within two seconds
