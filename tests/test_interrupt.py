"""Interrupted builds (issue 8): SIGINT or SIGTERM in the middle of ``scissorfab build``
leaves the previous outputs as they were, byte for byte, and no partial file anywhere.

The previous outputs are the fixture's reference build (tests/builds.py), each file
marked so that a replaced one shows. A second build into the same folder is started and
signalled as soon as its staging folder (``.out.*.partial`` beside ``out``) appears, that
is while it fabricates.
"""

from __future__ import annotations

import os
import shutil
import signal
import threading
import subprocess
import sys
import textwrap
import time

import pytest

from scissorfab.io.output_paths import MANIFEST

from builds import ROOT, file_bytes, reference_build, start_build

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX signals")

EXIT_INTERRUPTED = 130
#: Longest wait for the second build to start fabricating (s); not a timing assertion.
WAIT = 600


def _wait_for_staging(proc: subprocess.Popen, parent) -> list:
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        staging = list(parent.glob(".out.*.partial"))
        if staging:
            return staging
        if proc.poll() is not None:
            pytest.fail(f"the build ended ({proc.returncode}) before it fabricated:\n"
                        f"{proc.stderr.read()}")
        time.sleep(0.01)
    proc.kill()
    pytest.fail("the build did not start fabricating")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_build_keeps_the_previous_outputs(tmp_path, signum):
    out = tmp_path / "out"
    shutil.copytree(reference_build(), out)
    # Builds are deterministic, so a new file would look like the old one: mark the old
    # ones, so that a file the interrupted build replaced shows.
    for f in out.iterdir():
        f.write_bytes(f.read_bytes() + b"\nprevious build\n")
    before = file_bytes(out)
    proc = start_build(out)
    staging = _wait_for_staging(proc, tmp_path)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=WAIT)

    assert proc.returncode == EXIT_INTERRUPTED, stderr
    assert "interrupted" in stderr.splitlines()[-1]
    assert "Traceback" not in stderr
    assert file_bytes(out) == before
    assert not any(p.exists() for p in staging)
    leftovers = [p for p in tmp_path.rglob("*") if p.name != MANIFEST
                 and (p.name.startswith(".") or p.suffix in (".partial", ".tmp"))]
    assert leftovers == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def _steps_around_a_held_signal(send) -> list:
    """What runs of a held block in which ``send()`` raises SIGINT, and after it."""
    from scissorfab.io.staging import signals_held

    done = []
    # A runner started in the background inherits SIGINT ignored: install Python's own
    # handler, as an interactive shell would have it.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_held():
                send()
                time.sleep(0.05)                    # the main thread runs its handlers
                done.append("every file moved")     # reached: the signal is held back
            done.append("after the block")          # not reached: it is delivered here
    finally:
        signal.signal(signal.SIGINT, previous)
    return done


def test_a_signal_while_files_are_moved_in_waits_until_the_move_is_done():
    # To the main thread (a process-wide kill may land on another thread of the runner).
    main = threading.main_thread().ident
    assert _steps_around_a_held_signal(
        lambda: signal.pthread_kill(main, signal.SIGINT)) == ["every file moved"]


def test_a_signal_that_lands_on_another_thread_is_held_too():
    # A process-wide signal may go to any thread that does not block it, such as
    # manifold3d's workers; Python still runs the handler in the main thread.
    def from_a_worker():
        worker = threading.Thread(
            target=lambda: signal.pthread_kill(threading.get_ident(), signal.SIGINT))
        worker.start()
        worker.join()

    assert _steps_around_a_held_signal(from_a_worker) == ["every file moved"]


def test_a_signal_held_under_the_default_action_still_ends_the_process():
    # With SIGTERM at its default action the held signal must still end the run.
    script = textwrap.dedent("""
        import signal, time
        from scissorfab.io.staging import signals_held
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        with signals_held():
            signal.raise_signal(signal.SIGTERM)
            time.sleep(0.05)
            print("every file moved", flush=True)
        print("after the block", flush=True)
    """)
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == -signal.SIGTERM
    assert done.stdout.splitlines() == ["every file moved"]


def test_a_build_with_fewer_plates_removes_the_extra_old_plates_and_nothing_else(tmp_path):
    # Plates left from an earlier build with more plates would be printed twice; a file
    # named like a plate that no run of ours wrote is the user's, and stays.
    from scissorfab.io.output_paths import read_manifest
    from scissorfab.io.staging import move_in, staging_folder

    out = tmp_path / "out"

    def run(names):
        with staging_folder(out) as stage:
            for name in names:
                (stage / name).write_text("new")
            return move_in(stage, out, [stage / n for n in names])

    run(["plate.3mf", "plate.stl", "plate-2.3mf", "plate-2.stl", "plate-3.stl"])
    (out / "plate-7.stl").write_text("the user's")
    run(["plate.3mf", "plate.stl"])
    assert sorted(p.name for p in out.iterdir()) == [".scissorfab-outputs.json",
                                                     "plate-7.stl", "plate.3mf", "plate.stl"]
    assert read_manifest(out) == ["plate.3mf", "plate.stl"]
    run(["cutlist.dxf"])
    assert sorted(p.name for p in out.iterdir()) == [".scissorfab-outputs.json",
                                                     "cutlist.dxf", "plate-7.stl"]


def test_a_staging_folder_left_by_a_killed_run_is_removed_by_the_next(tmp_path):
    from scissorfab.io.staging import staging_folder

    out = tmp_path / "out"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    left = tmp_path / ".out.abc123.partial"
    left.mkdir()
    (left / ".owner").write_text(dead)
    (left / "plate.3mf").write_text("half")
    live = tmp_path / ".out.def456.partial"       # another run, still going
    live.mkdir()
    (live / ".owner").write_text(str(os.getpid()))
    with staging_folder(out) as stage:
        assert not left.exists() and live.exists() and stage.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.def456.partial"]


def test_an_interrupt_inside_exec_code_still_exits_130(tmp_path):
    # The interrupt often lands while a module imports, inside the code dataclasses and
    # namedtuples make with exec(). CPython 3.11 then marks it unhandled although the CLI
    # caught it, and ``python -m scissorfab`` then ended by SIGINT (-2) after the orderly
    # report. Run as a module, like that.
    script = tmp_path / "interrupted_run.py"
    script.write_text(textwrap.dedent("""
        import sys
        import scissorfab.cli.simulate as command

        def interrupted(args):
            exec("raise KeyboardInterrupt")

        command.run = interrupted
        sys.argv = ["scissorfab", "simulate", "any.structure.json"]
        from scissorfab.cli import run_command_line
        run_command_line()
    """))
    done = subprocess.run([sys.executable, "-m", script.stem], cwd=ROOT, capture_output=True,
                          env=dict(os.environ, PYTHONPATH=str(tmp_path)), text=True,
                          timeout=120, preexec_fn=lambda: signal.signal(signal.SIGINT,
                                                                        signal.SIG_DFL))
    assert done.returncode == EXIT_INTERRUPTED, done.stderr
    assert done.stderr.splitlines() == [
        "scissorfab simulate: interrupted; earlier outputs were left as they were"]
