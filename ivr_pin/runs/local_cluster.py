"""A Dask cluster on this machine for closed-loop runs: one single-threaded process per worker.

A closed-loop run renders headless through an EGL context and holds a MuJoCo World, both per
process, and spends most of its time in the renderer (Mesa's llvmpipe on a CPU machine): runs
go in parallel as processes, not threads. ``ivr-pin sweep`` and ``ivr-pin compare --suite``
both run on :func:`local_client`.
"""

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ivr_pin.errors import InputError

if TYPE_CHECKING:
    # imported only where a cluster starts: the serial paths and the CLI's start stay light
    from distributed import Client


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity; ``os.cpu_count()`` where the
    platform has none), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def check_workers(workers: object) -> int:
    """``workers`` as a count of processes.

    Raises:
        InputError: not an integer ≥ 1 (a bool is not one).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be an integer ≥ 1; got {workers!r}")
    return workers


@contextmanager
def local_client(workers: int) -> Iterator["Client"]:
    """A Dask client on a local cluster of ``workers`` processes, one thread each, started
    here and shut down on leaving.

    Raises:
        InputError: ``workers`` not an integer ≥ 1.
    """
    from distributed import Client, LocalCluster

    check_workers(workers)
    # distributed leaves many functions unannotated: its calls below are ignored by name
    with (
        LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers,
            threads_per_worker=1,
            # a process per worker: MuJoCo's GL context and the World are per process
            processes=True,
            # no dashboard, and its HTTP server on a free port: the default 8787 may be
            # taken (another cluster), and distributed then warns
            dashboard_address=None,
            scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"},
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,  # type: ignore[no-untyped-call]
    ):
        yield client
