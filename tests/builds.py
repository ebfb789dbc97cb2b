"""Whole builds in a subprocess, shared by tests/test_determinism.py and tests/test_interrupt.py.

The design is tests/fixtures/square-ring.toml, built with ``--no-optimize
--allow-collisions --no-slice``: a closed structure of 24 units that goes through every stage
(topology, dense simulation, print fabrication with STEP, BOM, pictures) in seconds.
:func:`reference_build` builds it once per test session and hands out the folder. Every
build here sets ``SOURCE_DATE_EPOCH``, the time a STEP header records.
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DESIGN = ROOT / "tests" / "fixtures" / "square-ring.toml"
# --no-slice: the print-time estimate is PrusaSlicer's, not ours, and it is not the same
# from run to run (5h 37m 2s, then 5h 37m 4s, for one plate.3mf), so the files compared
# here leave it out; tests/test_printer.py covers the slicer.
BUILD_ARGS = ("--no-optimize", "--allow-collisions", "--no-slice")


def build_command(out: Path) -> list:
    return [sys.executable, "-m", "scissorfab", "build", str(DESIGN), "--out", str(out),
            *BUILD_ARGS]


def _default_sigint() -> None:
    # A child started from a shell's background job inherits SIGINT ignored, and Python
    # then never raises KeyboardInterrupt; the test needs the user's Ctrl-C behaviour.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


#: The time every build here writes into its STEP header (reproducible-builds.org).
SOURCE_DATE_EPOCH = "1700000000"      # 2023-11-14T22:13:20 UTC
STEP_TIME = "2023-11-14T22:13:20"


#: One BLAS thread: a multi-threaded BLAS sums in another order, and the line chains'
#: least-squares solves then end in other last bits (wave-line constructs to another
#: structure file with two OpenBLAS threads than with one).
ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _env(hash_seed: str) -> dict:
    return dict(os.environ, PYTHONHASHSEED=hash_seed, SOURCE_DATE_EPOCH=SOURCE_DATE_EPOCH,
                **ONE_THREAD)


def start_build(out: Path, *, hash_seed: str = "0", stderr=subprocess.PIPE) -> subprocess.Popen:
    """``scissorfab build`` of the fixture into ``out``, running."""
    env = _env(hash_seed)
    return subprocess.Popen(build_command(out), cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=stderr, text=True, preexec_fn=_default_sigint)


def run_build(out: Path, *, hash_seed: str = "0") -> subprocess.CompletedProcess:
    """``scissorfab build`` of the fixture into ``out``, to completion."""
    env = _env(hash_seed)
    return subprocess.run(build_command(out), cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900, preexec_fn=_default_sigint)


def file_bytes(folder: Path) -> dict:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@functools.lru_cache(maxsize=None)
def reference_build() -> Path:
    """The fixture built once (hash seed 0); do not modify the folder, copy it."""
    folder = Path(tempfile.mkdtemp(prefix="scissorfab-build-"))
    atexit.register(shutil.rmtree, folder, True)
    out = folder / "out"
    done = run_build(out)
    if done.returncode != 0:
        raise AssertionError(f"the reference build failed ({done.returncode}):\n{done.stderr}")
    return out
