"""A folder of outputs replaced as a whole: made in a staging folder, then moved in.

An interrupted or failed run leaves the previous outputs as they were, and a signal
never falls between two files being moved in.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from pathlib import Path

__all__ = ["staging_folder", "move_in", "signals_held", "remove_stale_plates"]


@contextlib.contextmanager
def staging_folder(out_dir):
    """Yield a new, empty staging folder beside ``out_dir``; it is removed at the end.

    Its name, ``.<out_dir name>.*.partial``, marks it as unfinished to anyone looking.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    stage = None
    try:
        # Held, so that a signal cannot fall between making the folder and naming it.
        with signals_held():
            stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".partial",
                                          dir=out_dir.parent))
        yield stage
    finally:
        with signals_held():
            if stage is not None:
                shutil.rmtree(stage, ignore_errors=True)


def move_in(stage, out_dir, files) -> list:
    """Move ``files`` (paths inside ``stage``) to the same places under ``out_dir``.

    Returns the new paths, without repeats. Files of ``out_dir`` not among them are kept,
    except plates beyond this run's plates (:func:`remove_stale_plates`).
    """
    stage, out_dir = Path(stage), Path(out_dir)
    # Moving in is not interrupted half-way: a signal waits until every file is in.
    with signals_held():
        out_dir.mkdir(parents=True, exist_ok=True)
        paths = []
        for f in dict.fromkeys(Path(f) for f in files):
            dest = out_dir / f.relative_to(stage)
            os.replace(f, dest)
            paths.append(dest)
        remove_stale_plates(out_dir, paths)
    return paths


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM back while files are moved in or staging is removed.

    A signal that arrives meanwhile is recorded and handed to the previous handler when the
    block ends. The handlers are swapped rather than the thread's signal mask blocked: a
    process-wide signal goes to any thread that does not block it (manifold3d's workers),
    and Python would still run the handler in the main thread inside the block. Outside
    the main thread, where handlers cannot be set, the block runs unprotected.
    """
    caught = []

    def record(signum, frame):
        caught.append(signum)

    previous = {}
    try:
        for signum in (signal.SIGINT, getattr(signal, "SIGTERM", signal.SIGINT)):
            previous[signum] = signal.signal(signum, record)
    except ValueError:  # not the main thread
        pass
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if caught:
            _deliver(caught[0], previous.get(caught[0]))


def _deliver(signum: int, handler) -> None:
    """What the handler in place before :func:`signals_held` would have done."""
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_DFL:
        signal.raise_signal(signum)


def remove_stale_plates(out_dir: Path, written) -> None:
    """Plates an earlier build made beyond this build's plates would be printed twice
    (the rule of :func:`scissorfab.fab.mesh_export.write_plates`)."""
    n = sum(1 for p in written if Path(p).suffix == ".3mf" and Path(p).name.startswith("plate"))
    if not n:
        return
    for stale in out_dir.glob("plate-*.*"):
        number = stale.stem.partition("-")[2]
        if stale.suffix in (".3mf", ".stl") and number.isdigit() and int(number) > n:
            stale.unlink()
