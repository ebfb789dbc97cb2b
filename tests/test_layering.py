"""Package boundaries: the core imports with every CAD package blocked."""

from __future__ import annotations

import subprocess
import sys

BLOCKER = r"""
import sys
BLOCKED = {"manifold3d", "trimesh", "build123d", "OCP", "ezdxf", "lxml", "networkx",
           "svgelements", "PIL", "matplotlib", "cadquery"}
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked: {name}")
        return None
sys.meta_path.insert(0, Block())
"""


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCKER + code], capture_output=True,
                          text=True, timeout=120)


def test_core_imports_and_simulates_with_cad_packages_blocked():
    proc = _run("""
import scissorfab.core as core
from scissorfab.core.model.examples import hoberman_ring
dep = core.simulate(hoberman_ring(6, radii=(35.0, 50.0)), samples=5)
assert dep.success
print("ok", sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED))
""")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok []"


def test_version_needs_no_cad_package():
    proc = _run("""
from scissorfab.cli import main
raise SystemExit(main(["--version"]))
""")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("scissorfab ")


def test_core_never_imports_fab_io_or_cli():
    import pathlib
    import re

    core = pathlib.Path(__file__).resolve().parent.parent / "scissorfab" / "core"
    pattern = re.compile(r"^\s*(from|import)\s+(\.\.|scissorfab\.)(fab|io|cli|viz)\b", re.M)
    offenders = [p.name for p in core.glob("*.py") if pattern.search(p.read_text())]
    assert offenders == []
