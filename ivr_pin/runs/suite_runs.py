"""The suite's closed-loop runs (scenario × variant), in this process or in parallel.

A :class:`SuiteRun` is one :func:`~ivr_pin.runs.track.run_tracking` run of ``ivr-pin compare
--suite``, described by plain data so that it pickles to another process. :func:`run_suite_runs`
runs them all, one after the other here (``workers=1``, with a progress call every frame) or on a
local Dask cluster of ``workers`` processes (:mod:`ivr_pin.runs.local_cluster`; a progress call
as each run ends). Each run builds its own World from its scenario file, so the two give the same
logs; only the timings (``step_us``, ``vision_ms``) differ, and with runs side by side they
measure a shared machine.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ivr_pin.control import PIDGains
from ivr_pin.control.torque_tracker import TORQUE_CONTROLLERS
from ivr_pin.runs.local_cluster import check_workers, local_client
from ivr_pin.runs.track import run_tracking
from ivr_pin.runs.tracking_log import TrackingLog
from ivr_pin.scenario import load_scenario

TORQUE_PREFIX = "torque/"
"""A suite variant named ``torque/<controller>`` runs that torque-level controller
(:data:`~ivr_pin.control.torque_tracker.TORQUE_CONTROLLERS`) with the whole stack, on the
torque drive and the arm's encoders."""
TORQUE_VARIANTS: tuple[str, ...] = tuple(TORQUE_PREFIX + name for name in TORQUE_CONTROLLERS)
"""The torque-level variants the suite can run beside the velocity-level ones."""


@dataclass(frozen=True)
class SuiteRun:
    """One run of the suite.

    Attributes:
        scenario: the suite scenario's name.
        path: its TOML file (absolute: a worker's working directory may differ).
        variant: the null-space controller, or ``torque/<controller>`` (:data:`TORQUE_VARIANTS`).
        duration_s: s.
        gains: the PID's gains (``None``: :meth:`PIDGains.default`).
        start_q: the start pose, rad (``None``: upright).
        video: write the two views to ``<video>.mp4`` (``None``: no video).
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`).
    """

    scenario: str
    path: str
    variant: str
    duration_s: float
    gains: PIDGains | None = None
    start_q: tuple[float, ...] | None = None
    video: str | None = None
    robot: str = "coloured"


RunProgress = Callable[[SuiteRun, int, int], None]
"""Called with (the run, its frames done, its frames in all)."""
RunDone = Callable[[SuiteRun, TrackingLog], None]
"""Called as each run ends, with its log."""


def run_suite_run(run: SuiteRun, progress: Callable[[int, int], None] | None = None) -> TrackingLog:
    """Run one :class:`SuiteRun` in this process (its own World) and return its log.

    Raises:
        TrajectoryError: the scenario file is not a valid scenario.
        InputError: an unknown variant or robot.
    """
    q0 = None if run.start_q is None else np.asarray(run.start_q, dtype=np.float64)
    if run.variant.startswith(TORQUE_PREFIX):
        # the torque level's controller with the whole stack, on the encoders
        return run_tracking(
            run.duration_s,
            scenario=load_scenario(run.path),
            progress=progress,
            variant="qp-strict",
            q0=q0,
            drive="torque",
            torque_controller=run.variant.removeprefix(TORQUE_PREFIX),
            robot=run.robot,
        )
    return run_tracking(
        run.duration_s,
        run.gains,
        scenario=load_scenario(run.path),
        video=None if run.video is None else Path(run.video),
        progress=progress,
        variant=run.variant,
        q0=q0,
        robot=run.robot,
    )


def run_suite_runs(
    runs: Sequence[SuiteRun],
    workers: int = 1,
    progress: RunProgress | None = None,
    done: RunDone | None = None,
) -> list[TrackingLog]:
    """Run every run; return their logs in the runs' order.

    Args:
        runs: what to run.
        workers: 1: here, in order; more: a local cluster of that many processes (at most one
            per run is started).
        progress: here, after every frame; on a cluster, once as each run ends.
        done: as each run ends (in finishing order on a cluster).

    Raises:
        InputError: ``workers`` not an integer ≥ 1.
        Exception: whatever a run raised (on a cluster the runs not yet done are cancelled).
    """
    check_workers(workers)
    if workers == 1 or len(runs) <= 1:
        logs = []
        for run in runs:
            log = run_suite_run(run, None if progress is None else _for_run(progress, run))
            logs.append(log)
            if done is not None:
                done(run, log)
        return logs
    return _run_on_cluster(runs, min(workers, len(runs)), progress, done)


def _for_run(progress: RunProgress, run: SuiteRun) -> Callable[[int, int], None]:
    return lambda frames_done, frames: progress(run, frames_done, frames)


def _run_on_cluster(
    runs: Sequence[SuiteRun], workers: int, progress: RunProgress | None, done: RunDone | None
) -> list[TrackingLog]:
    from distributed import as_completed

    with local_client(workers) as client:
        # pure=False: every run runs, even two equal ones
        futures = client.map(run_suite_run, list(runs), pure=False)
        order = {future.key: index for index, future in enumerate(futures)}
        logs: list[TrackingLog | None] = [None] * len(runs)
        try:
            for future in as_completed(futures):  # type: ignore[no-untyped-call]
                index = order[future.key]
                log = future.result()  # re-raises a run's own exception
                assert isinstance(log, TrackingLog)
                logs[index] = log
                run = runs[index]
                if progress is not None:
                    progress(run, len(log.t), len(log.t))
                if done is not None:
                    done(run, log)
        finally:
            client.cancel([f for f in futures if not f.done()])  # type: ignore[no-untyped-call]
    return [log for log in logs if log is not None]
