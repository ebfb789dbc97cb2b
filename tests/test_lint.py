"""Static checks of the source: ruff and mypy with the settings in pyproject.toml, and the
paper's equations tagged where they are computed (docs/equations.md).

The tools run as the CI runs them, from the repository root, so that a lint or type error
fails the suite with the tool's own report.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_ruff_finds_nothing():
    done = _run("ruff", "check", "--no-cache", "scissorfab", "bench", "designs/tools", "tests")
    assert done.returncode == 0, done.stdout + done.stderr


def test_mypy_finds_nothing():
    done = _run("mypy", "--cache-dir", str(ROOT / ".pytest_cache" / "mypy"))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Success: no issues found" in done.stdout


def test_every_equation_of_docs_equations_is_tagged_where_it_is_computed():
    table = (ROOT / "docs" / "equations.md").read_text()
    numbers = [int(n) for n in re.findall(r"^\| (\d+) \|", table, re.M)]
    assert numbers == list(range(1, 16))        # the paper numbers Eqs. 1 to 15
    source = "\n".join(p.read_text() for p in (ROOT / "scissorfab").rglob("*.py"))
    assert [n for n in numbers if not re.search(rf"Eq\. {n}\b", source)] == []
