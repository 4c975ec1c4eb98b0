"""The closed loop through faulted frames."""

import numpy as np

from ivr_pin.faults import Fault, FaultInjector
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_metrics import tracking_metrics

DT = 1.0 / 30.0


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
