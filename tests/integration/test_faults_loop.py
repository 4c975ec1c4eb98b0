"""The closed loop through faulted frames."""

from pathlib import Path

import numpy as np
import pytest

from ivr_pin.faults import Fault, FaultInjector
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_metrics import tracking_metrics
from ivr_pin.scenario import load_scenario

DT = 1.0 / 30.0
REPO = Path(__file__).resolve().parents[2]


def test_the_loop_runs_through_a_dropped_blacked_out_and_noisy_second() -> None:
    injector = FaultInjector(
        [
            # half a frame off the frame times, so that each lasts exactly 15 frames
            Fault("drop", 2.51, 3.01, camera="camera1"),
            Fault("black", 3.01, 3.51, camera="camera2"),
            Fault("noise", 3.51, 4.01, std=25.0),
        ]
    )
    log = run_tracking(4.5, fault=injector)
    assert np.all(np.isfinite(log.q_command)) and log.refused.sum() == 0
    assert injector.frames_by_kind["drop"] == injector.frames_by_kind["black"] == 15
    assert log.dropped.sum() == 15 and (log.faults > 0).sum() == 45
    metrics = tracking_metrics(log, settle_s=2.0)
    assert metrics["fault_frames"] == 45 and metrics["dropped_views"] == 15
    assert metrics["fault_frames_by_kind"] == injector.frames_by_kind
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    # one camera cannot place the sphere, which coasts meanwhile: the bound allows for that
    assert error[log.t > 2.3].max() < 0.2


@pytest.mark.xfail(
    strict=True,
    reason="a steady latency of both cameras leaves perception blind: every late view is stale "
    "and left out, none re-timed (within-reach, both cameras a frame late for 5 s: 0.30 m RMS "
    "above the reach floor, 0.74 m worst); re-timing needs the estimate's clock to follow the "
    "newest data and predict to now, not to advance on frames left out (docs/design.md, "
    "'Time stamps')",
)
def test_both_cameras_a_frame_late_are_re_timed_not_left_out() -> None:
    """Both cameras deliver each frame a frame late for 2 s, each stamped with when it was
    taken, as a camera pipeline with a steady latency does: the pair is consistent, only late,
    and the arm should keep tracking within 5 cm."""
    scenario = load_scenario(REPO / "sim" / "scenarios" / "within-reach.toml")
    injector = FaultInjector([Fault("delay", 2.51, 4.51, frames=1)])
    log = run_tracking(5.0, scenario=scenario, fault=injector)
    assert np.all(np.isfinite(log.q_command))
    error = np.linalg.norm(log.end_effector - log.sphere_true, axis=1)
    assert error[log.t > 2.3].max() < 0.05
