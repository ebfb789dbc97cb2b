"""The bad-input corpus (issue 8): every case in tests/bad/expected.toml is refused with
exactly its expected line, exit status 2, and nothing written in the output folder.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from scissorfab.cli import main
from scissorfab.errors import DesignError
from scissorfab.io.design_file import read_design

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
BAD = ROOT / "tests" / "bad"
CASES = tomllib.loads((BAD / "expected.toml").read_text(encoding="utf-8"))
DEFAULT_ARGS = ["design", "{file}", "-o", "{out}/s.json"]
DESIGN_PREFIX = "scissorfab design: error: "


def _file(case: str) -> str:
    return CASES[case].get("file", f"{case}.toml")


def _args(case: str) -> list:
    return CASES[case].get("args", DEFAULT_ARGS)


DESIGN_CASES = sorted(c for c in CASES if _args(c)[0] == "design" and _file(c).endswith(".toml"))


def test_corpus_is_complete():
    inputs = {p.name for p in BAD.glob("*") if p.suffix in (".toml", ".json")}
    inputs.discard("expected.toml")
    listed = {_file(c) for c in CASES}
    assert inputs - listed == set(), "inputs without an expected line"
    assert listed - inputs == set(), "expected lines without an input"
    assert len(DESIGN_CASES) >= 25
    for case in CASES:
        assert "\n" not in CASES[case]["stderr"]


@pytest.mark.parametrize("case", DESIGN_CASES)
def test_design_reader_refuses_with_the_expected_line(case, monkeypatch):
    monkeypatch.chdir(ROOT)
    expected = CASES[case]["stderr"]
    assert expected.startswith(DESIGN_PREFIX)
    with pytest.raises(DesignError) as info:
        read_design(f"tests/bad/{_file(case)}")
    assert str(info.value) == expected[len(DESIGN_PREFIX):]
    assert info.value.problems[0] in str(info.value)


def _command_missing(case: str):
    name = _args(case)[0]
    if importlib.util.find_spec(f"scissorfab.cli.{name}") is None:
        return f"scissorfab/cli/{name}.py does not exist yet (the `{name}` command is " \
               "being written); the reader is tested above"
    return None


@pytest.mark.parametrize("case", sorted(CASES))
def test_cli_refuses_with_one_line_and_writes_nothing(case, tmp_path, monkeypatch, capsys):
    reason = _command_missing(case)
    if reason:
        pytest.skip(reason)
    monkeypatch.chdir(ROOT)
    out = tmp_path / "out"
    out.mkdir()
    argv = [a.format(file=f"tests/bad/{_file(case)}", out=out) for a in _args(case)]
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse usage errors exit directly
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.splitlines() == [CASES[case]["stderr"]]
    assert sorted(p.name for p in out.iterdir()) == []
