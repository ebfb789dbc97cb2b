"""A Dask scheduler and worker processes on this machine, started as a cluster's would be.

For trying ``scissorfab sweep --scheduler`` without a cluster, and for the tests and the
benchmark of that path: the processes are the ``dask scheduler`` and ``dask worker``
programs, each in a process of its own, talking over loopback TCP.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..errors import Code, Problem
from .run import SweepError

__all__ = ["free_port", "local_processes"]


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _wait_for_port(host: str, port: int, proc, deadline: float, log: Path) -> None:
    while True:
        try:
            socket.create_connection((host, port), timeout=1).close()
            return
        except OSError:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise SweepError(Problem(
                    "", f"the Dask scheduler did not start on {host}:{port}: "
                        f"{log.read_text()[-500:]}", Code.SERVICE)) from None
            time.sleep(0.2)


@contextlib.contextmanager
def local_processes(workers: int = 2, *, host: str = "127.0.0.1", start_timeout: float = 60.0):
    """Start a scheduler and ``workers`` single-threaded worker processes; yield the
    scheduler's address; stop them all on the way out (terminate, then kill).

    Their output goes to a log file in a temporary folder, removed at the end.
    """
    if host not in ("127.0.0.1", "localhost", "::1"):
        raise SweepError(Problem(
            "host", f"local processes listen on loopback only, got {host!r}", Code.VALUE))
    port = free_port(host)
    address = f"tcp://{host}:{port}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    procs = []
    with tempfile.TemporaryDirectory(prefix="scissorfab-dask-") as folder:
        log_path = Path(folder) / "dask.log"
        with open(log_path, "w") as log:
            try:
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", host,
                     "--port", str(port), "--no-dashboard"],
                    stdout=log, stderr=subprocess.STDOUT, env=env, cwd=folder))
                _wait_for_port(host, port, procs[0], time.monotonic() + start_timeout,
                               log_path)
                for k in range(workers):
                    procs.append(subprocess.Popen(
                        [sys.executable, "-m", "distributed.cli.dask_worker", address,
                         "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                         "--name", f"worker-{k}", "--death-timeout", str(start_timeout),
                         "--local-directory", str(Path(folder) / f"worker-{k}")],
                        stdout=log, stderr=subprocess.STDOUT, env=env, cwd=folder))
                yield address
            finally:
                for p in reversed(procs):
                    p.terminate()
                for p in reversed(procs):
                    try:
                        p.wait(timeout=20)
                    except subprocess.TimeoutExpired:
                        p.kill()
                        p.wait(timeout=10)
