"""Determinism (issue 8): the same design and version give the same files, byte for byte,
apart from timestamps and timings.

The fixture is built twice in separate processes with different hash seeds, so that an
output depending on set or dict order of strings, on the time or on a random draw shows
up as a difference. The one timestamp, the STEP header's, is the time of writing unless
``SOURCE_DATE_EPOCH`` is set (reproducible-builds.org); the builds set it, so the STEP
files must match too. report.json records measured times (``time_ms``): those are left
out, and nothing else. The builds skip the optimiser (to stay quick), so its result is
compared on its own: a small closed ring optimised for a few iterations, in two processes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from builds import ROOT, STEP_TIME, file_bytes, reference_build, run_build

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not hasattr(os, "fork"),
                                 reason="builds run in POSIX subprocesses")]


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k != "time_ms"}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _comparable(name: str, data: bytes):
    if name == "report.json":
        return _without_timings(json.loads(data))
    return data


@pytest.fixture(scope="module")
def two_builds(tmp_path_factory):
    first = file_bytes(reference_build())
    out = tmp_path_factory.mktemp("second") / "out"
    done = run_build(out, hash_seed="1")
    assert done.returncode == 0, done.stderr
    return first, file_bytes(out)


def test_two_builds_write_the_same_files(two_builds):
    first, second = two_builds
    assert sorted(first) == sorted(second)
    assert {"structure.json", "plate.3mf", "plate.stl", "assembly.stl", "assembly.step"} \
        <= set(first)


@pytest.mark.parametrize("name", ["structure.json", "plate.3mf", "plate.stl", "assembly.stl",
                                  "assembly.step", "assembly.pdf"])
def test_structure_file_and_meshes_are_byte_identical(two_builds, name):
    first, second = two_builds
    assert first[name] == second[name]


def test_every_other_output_is_identical_apart_from_timings(two_builds):
    first, second = two_builds
    assert [n for n in first if _comparable(n, first[n]) != _comparable(n, second[n])] == []


def test_the_step_header_records_the_source_date_epoch(two_builds):
    first, _ = two_builds
    header = first["assembly.step"][:2000].decode("ascii", "replace")
    assert f"FILE_NAME('Open CASCADE Shape Model','{STEP_TIME}'" in header


OPTIMISE = '''
import sys
from pathlib import Path
from scissorfab.io.design_file import parse_design
from scissorfab.io.structure_file import write_structure
from scissorfab.pipeline import design_structure

RING = """
[source]
points = [[0, 0], [40, 0], [40, 40], [0, 40]]
closed = true
[target]
points = [[-20, -20], [60, -20], [60, 60], [-20, 60]]
closed = true
[topology]
u0 = 10
[optimize]
samples = 20
max_iterations = 3
"""
outcome = design_structure(parse_design(RING, path=Path("ring.toml")), optimize=True)
assert outcome.report["optimizer"]["message"].startswith("not converged: iteration limit")
write_structure(outcome.structure, sys.argv[1])
'''


def test_the_optimised_structure_file_is_byte_identical(tmp_path):
    files = []
    for seed in ("0", "1"):
        path = tmp_path / f"ring-{seed}.json"
        done = subprocess.run([sys.executable, "-c", OPTIMISE, str(path)], cwd=ROOT,
                              env=dict(os.environ, PYTHONHASHSEED=seed), capture_output=True,
                              text=True, timeout=900)
        assert done.returncode == 0, done.stderr
        files.append(path.read_bytes())
    assert files[0] == files[1]
