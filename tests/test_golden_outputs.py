"""Golden digests: a change that should leave the outputs alone (a refactor, a move) must
leave every byte of them alone.

``tests/fixtures/golden/digests.json`` records the SHA-256 of

* the structure file every ``designs/*.toml`` constructs to (``scissorfab design
  --no-optimize``: the construction, the sizing for its parts, the line chains), and
* every file of the whole build of ``tests/fixtures/square-ring.toml`` that
  ``tests/builds.py`` makes (structure, meshes, 3MF, STEP, PDF, BOM, pictures, report;
  report.json without its measured times).

A change that means to alter them regenerates the file and says why in its commit::

    python tests/test_golden_outputs.py --write

Both are made with one BLAS thread (``builds.ONE_THREAD``): with more, a multi-threaded
BLAS sums in another order and a line chain's solves end in other last bits. The digests
hold only for the versions of the libraries that make the outputs, which the file
records: under others (a new numpy, another OpenCASCADE) the comparison is skipped, and
says which differ, since their rounding is not ours to keep.

The optimised outputs of the shipped designs take minutes to build, so they are compared
outside the suite: ``python designs/tools/output_digests.py`` (before and after a change,
then ``--compare``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata as metadata
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from builds import ONE_THREAD, ROOT, reference_build  # noqa: E402
from design_tools import load_tool  # noqa: E402

GOLDEN = ROOT / "tests" / "fixtures" / "golden" / "digests.json"
DESIGNS = sorted((ROOT / "designs").glob("*.toml"))
REGENERATE = "python tests/test_golden_outputs.py --write"
#: The distributions whose arithmetic or file writing the digested outputs depend on.
MAKERS = ("numpy", "scipy", "manifold3d", "trimesh", "build123d", "cadquery-ocp-novtk",
          "ezdxf", "pillow", "svgelements", "lxml")

pytestmark = pytest.mark.slow


def constructed_digest(path: Path) -> str:
    """SHA-256 of the structure file that ``path`` constructs to, unoptimised."""
    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import design_structure
    from scissorfab.structure_json import dumps_structure

    outcome = design_structure(read_design(path), optimize=False)
    return hashlib.sha256(dumps_structure(outcome.structure).encode()).hexdigest()


def constructed_digests() -> dict:
    """Every shipped design's :func:`constructed_digest`, computed in a process with one
    BLAS thread (as the fixture build is: ``builds.ONE_THREAD``)."""
    done = subprocess.run([sys.executable, __file__, "--constructed"], cwd=ROOT,
                          env=dict(os.environ, **ONE_THREAD), capture_output=True, text=True,
                          timeout=1800)
    if done.returncode != 0:
        raise AssertionError(f"the constructions failed:\n{done.stderr}")
    return json.loads(done.stdout)


def versions() -> dict:
    """The Python and the MAKERS versions installed (None for one that is not)."""
    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None
    return {"python": platform.python_version(), **{n: version(n) for n in MAKERS}}


def build_digests(folder: Path) -> dict:
    """SHA-256 of every file under ``folder`` (report.json without measured times)."""
    return load_tool("output_digests").folder_digests(folder)


@pytest.fixture(scope="module")
def golden() -> dict:
    record = json.loads(GOLDEN.read_text())
    here = versions()
    other = {k: (v, here.get(k)) for k, v in record["versions"].items() if here.get(k) != v}
    if other:
        pytest.skip("digests recorded with other versions (recorded, installed): "
                    + ", ".join(f"{k} {a} / {b}" for k, (a, b) in sorted(other.items())))
    return record


def test_every_shipped_design_is_recorded(golden):
    assert sorted(golden["constructed"]) == [p.stem for p in DESIGNS]


@pytest.fixture(scope="module")
def constructed(golden) -> dict:
    return constructed_digests()


@pytest.mark.parametrize("path", DESIGNS, ids=lambda p: p.stem)
def test_a_shipped_design_constructs_to_its_recorded_structure(path, golden, constructed):
    assert constructed[path.stem] == golden["constructed"][path.stem], \
        f"{path.name} constructs to another structure; if that is meant: {REGENERATE}"


def test_the_fixture_build_writes_its_recorded_files(golden):
    got, want = build_digests(reference_build()), golden["fixture_build"]
    assert sorted(got) == sorted(want)
    changed = [name for name in want if got[name] != want[name]]
    assert changed == [], f"these outputs changed; if that is meant: {REGENERATE}"


def main() -> int:
    if sys.argv[1:] == ["--constructed"]:
        print(json.dumps({p.stem: constructed_digest(p) for p in DESIGNS}))
        return 0
    if sys.argv[1:] != ["--write"]:
        print(f"usage: {REGENERATE}")
        return 2
    record = {"versions": versions(),
              "constructed": constructed_digests(),
              "fixture_build": build_digests(reference_build())}
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN.relative_to(ROOT)}: {len(record['constructed'])} designs, "
          f"{len(record['fixture_build'])} files of the fixture build")
    return 0


if __name__ == "__main__":
    sys.exit(main())
