"""Run sweep candidates on Dask: an embedded local cluster by default, or a cluster's
scheduler when given one. The code is the same either way; only the client differs.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from typing import Callable

from ..errors import Code, Problem, ScissorfabError
from .evaluate import evaluate_candidate

__all__ = ["SweepRun", "SweepError", "run_sweep"]


class SweepError(ScissorfabError):
    """The sweep could not run: Dask is missing, or its scheduler cannot be reached."""


@dataclass(frozen=True, slots=True)
class SweepRun:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    records : dict
        Candidate index -> record (:data:`~scissorfab.sweep.evaluate.RECORD_FIELDS`), for
        every candidate that finished.
    interrupted : bool
        The run was stopped (Ctrl-C) before every candidate finished.
    workers : int
        Worker threads the candidates ran on.
    seconds : float
        Wall time from the first submission to the last result.
    where : str
        ``"local"`` or the scheduler's address.
    """

    records: dict
    interrupted: bool
    workers: int
    seconds: float
    where: str


def _client(workers: int | None, scheduler: str | None, connect_timeout: float):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise SweepError(Problem("", "sweeps run on Dask: pip install 'scissorfab[sweep]' (or "
                                     "dask[distributed])", Code.SERVICE)) from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=f"{connect_timeout}s"), None
        except (OSError, TimeoutError) as exc:
            raise SweepError(Problem(
                f"--scheduler {scheduler}", f"cannot connect ({exc})", Code.SERVICE)) from None
    n = workers or os.cpu_count() or 1
    # One single-threaded worker process per core: each candidate's solver is serial, and
    # processes keep one candidate's memory from another's.
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _threads(client) -> int:
    info = client.scheduler_info()
    return sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values())


def run_sweep(candidates, *, workers: int | None = None, scheduler: str | None = None,
              optimize: bool = True, samples: int = 51, connect_timeout: float = 10.0,
              wait_for_workers: float = 30.0, progress: Callable | None = None) -> SweepRun:
    """Build every candidate on Dask and collect the records.

    Parameters
    ----------
    candidates : sequence of Candidate
    workers : int, optional
        Worker processes of the embedded local cluster (default: one per core).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``); ``workers`` is then
        ignored and the cluster's own workers run the candidates.
    optimize : bool
    samples : int
        Interior times of each candidate's clearance check.
    connect_timeout : float
        Seconds to wait for the scheduler to answer.
    wait_for_workers : float
        Seconds to wait for a scheduler to have at least one worker.
    progress : callable, optional
        ``progress(done, refused, running, total)`` after every finished candidate.

    Raises
    ------
    SweepError
        When Dask is not installed, or the scheduler cannot be reached or has no worker.
    """
    if workers is not None and workers < 1:
        raise SweepError(Problem("--workers", f"must be at least 1, got {workers}", Code.VALUE))
    candidates = list(candidates)
    say = progress or (lambda *a: None)
    client, cluster = _client(workers, scheduler, connect_timeout)
    records, interrupted, threads = {}, False, 0
    start = time.perf_counter()
    try:
        try:
            client.wait_for_workers(1, timeout=wait_for_workers)
        except TimeoutError:
            raise SweepError(Problem(
                f"--scheduler {scheduler}", "no worker joined within "
                                            f"{wait_for_workers:g} s", Code.SERVICE)) from None
        threads = max(_threads(client), 1)
        from distributed import as_completed

        futures = {client.submit(evaluate_candidate, c.text, optimize=optimize,
                                 samples=samples, key=c.key, pure=True): c.index
                   for c in candidates}
        refused = 0
        say(0, 0, min(threads, len(candidates)), len(candidates))
        try:
            for future in as_completed(futures):
                record = future.result()
                records[futures[future]] = record
                refused += record["status"] != "built"
                left = len(candidates) - len(records)
                say(len(records), refused, min(threads, left), len(candidates))
        except KeyboardInterrupt:
            interrupted = True
            client.cancel(list(futures))
    finally:
        seconds = time.perf_counter() - start
        client.close()
        if cluster is not None:
            cluster.close()
    return SweepRun(records=records, interrupted=interrupted,
                    workers=threads, seconds=seconds,
                    where=scheduler or "local")
