"""A folder of outputs replaced as a whole: made in a staging folder, then moved in.

An interrupted or failed run leaves the previous outputs as they were, and a signal
never falls between two files being moved in. A staging folder left by a killed run
(its process is gone) is removed by the next run into the same place. Outputs of an
earlier run that this run did not make again are removed only when the folder's manifest
(``output_paths.MANIFEST``) lists them.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import time
from pathlib import Path

__all__ = ["staging_folder", "move_in", "signals_held", "remove_leftover_stages"]

_OWNER = ".owner"  # the staging process's id, inside each staging folder


@contextlib.contextmanager
def staging_folder(out_dir):
    """Yield a new, empty staging folder beside ``out_dir``; it is removed at the end.

    Its name, ``.<out_dir name>.*.partial``, marks it as unfinished to anyone looking.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    remove_leftover_stages(out_dir)
    stage = None
    try:
        # Held, so that a signal cannot fall between making the folder and naming it.
        with signals_held():
            stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".partial",
                                          dir=out_dir.parent))
            (stage / _OWNER).write_text(str(os.getpid()))
        yield stage
    finally:
        with signals_held():
            if stage is not None:
                shutil.rmtree(stage, ignore_errors=True)


def move_in(stage, out_dir, files, *, manifest: bool = True) -> list:
    """Move ``files`` (paths inside ``stage``) to the same places under ``out_dir``.

    Returns the new paths, without repeats. Files of ``out_dir`` not among them are kept,
    except those the folder's manifest says an earlier run wrote (plates beyond this run's
    plates would be printed twice); the manifest then lists this run's files. With
    ``manifest=False`` (files put into a folder of the user's, not one of outputs) nothing
    is removed and no manifest is written.
    """
    from .output_paths import read_manifest, write_manifest

    stage, out_dir = Path(stage), Path(out_dir)
    # Moving in is not interrupted half-way: a signal waits until every file is in.
    with signals_held():
        out_dir.mkdir(parents=True, exist_ok=True)
        earlier = read_manifest(out_dir) if manifest else []
        paths = []
        for f in dict.fromkeys(Path(f) for f in files):
            dest = out_dir / f.relative_to(stage)
            os.replace(f, dest)
            paths.append(dest)
        names = {p.name for p in paths}
        for name in earlier:
            old = out_dir / name
            if name not in names and old.is_file() and not old.is_symlink():
                old.unlink()
        if manifest:
            write_manifest(out_dir, names)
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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def remove_leftover_stages(out_dir) -> list:
    """Remove the staging folders beside ``out_dir`` whose run is gone (killed before it
    could clean up); returns what was removed. A stage of a live run is left alone."""
    out_dir = Path(out_dir)
    removed = []
    for stage in out_dir.parent.glob(f".{glob_escape(out_dir.name)}.*.partial"):
        try:
            pid = int((stage / _OWNER).read_text())
        except (OSError, ValueError):
            pid = None
        if not stage.is_dir() or stage.is_symlink():
            continue
        if pid is None:
            # No owner yet (another run is making it this instant) or an old stage: wait
            # until it is a minute old.
            try:
                gone = time.time() - stage.stat().st_mtime > 60.0
            except OSError:
                continue
        else:
            gone = not _alive(pid)
        if gone:
            shutil.rmtree(stage, ignore_errors=True)
            removed.append(stage)
    return removed


def glob_escape(name: str) -> str:
    """``name`` with glob's special characters taken literally."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)
