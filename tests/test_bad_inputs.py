"""The bad-input corpus (issue 8): every case in tests/bad/expected.toml is refused with
exactly its expected line, exit status 2, no traceback, and nothing written in the output
folder; a case with the default command line is refused the same way by a second command
(``build`` for a design file, ``fabricate`` for a structure file).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from scissorfab.cli import main
from scissorfab.errors import DesignError, TopologyError
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import construct_design

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
BAD = ROOT / "tests" / "bad"
CASES = tomllib.loads((BAD / "expected.toml").read_text(encoding="utf-8"))
DESIGN_ARGS = ["design", "{file}", "-o", "{out}/s.json"]
STRUCTURE_ARGS = ["simulate", "{file}"]
# The second command of a case with the default command line, and its name in the line.
ALSO = {"design": (["build", "{file}", "--out", "{out}/b"], "build"),
        "simulate": (["fabricate", "{file}", "--out", "{out}/fab"], "fabricate")}
DESIGN_PREFIX = "scissorfab design: error: "


def _file(case: str) -> str:
    return CASES[case].get("file", f"{case}.toml")


def _default_args(case: str) -> list:
    return DESIGN_ARGS if _file(case).endswith(".toml") else STRUCTURE_ARGS


def _args(case: str) -> list:
    return CASES[case].get("args", _default_args(case))


def _design_cases(stage: str) -> list:
    return sorted(c for c in CASES if _args(c)[0] == "design" and _file(c).endswith(".toml")
                  and CASES[c].get("stage", "read") == stage)


READ_CASES = _design_cases("read")
CONSTRUCT_CASES = _design_cases("construct")
RUNS = sorted([(c, None) for c in CASES]
              + [(c, _args(c)[0]) for c in CASES if "args" not in CASES[c]],
              key=lambda run: (run[0], run[1] or ""))


def test_corpus_is_complete():
    inputs = {p.name for p in BAD.glob("*") if p.suffix in (".toml", ".json")}
    inputs.discard("expected.toml")
    listed = {_file(c) for c in CASES}
    assert inputs - listed == set(), "inputs without an expected line"
    assert listed - inputs == set(), "expected lines without an input"
    assert len(READ_CASES) >= 25
    assert len(CONSTRUCT_CASES) >= 3
    assert sum(_file(c).endswith(".json") for c in CASES) >= 20
    for case in CASES:
        assert "\n" not in CASES[case]["stderr"]
        assert set(CASES[case]) <= {"file", "args", "stage", "stderr"}


@pytest.mark.parametrize("case", READ_CASES)
def test_design_reader_refuses_with_the_expected_line(case, monkeypatch):
    monkeypatch.chdir(ROOT)
    expected = CASES[case]["stderr"]
    assert expected.startswith(DESIGN_PREFIX)
    with pytest.raises(DesignError) as info:
        read_design(f"tests/bad/{_file(case)}")
    assert str(info.value) == expected[len(DESIGN_PREFIX):]
    assert info.value.problems[0] in str(info.value)


@pytest.mark.parametrize("case", CONSTRUCT_CASES)
def test_construction_refuses_a_design_that_reads_well(case, monkeypatch):
    monkeypatch.chdir(ROOT)
    design = read_design(f"tests/bad/{_file(case)}")
    with pytest.raises(TopologyError) as info:
        construct_design(design)
    assert str(info.value) == CASES[case]["stderr"][len(DESIGN_PREFIX):]


@pytest.mark.parametrize("case, first", RUNS,
                         ids=[f"{c}-{a}" if a else c for c, a in RUNS])
def test_cli_refuses_with_one_line_and_writes_nothing(case, first, tmp_path, monkeypatch,
                                                      capsys):
    monkeypatch.chdir(ROOT)
    expected = CASES[case]["stderr"]
    args = _args(case)
    if first is not None:  # the second command, with the same line
        args, name = ALSO[first]
        expected = expected.replace(f"scissorfab {first}: ", f"scissorfab {name}: ", 1)
    out = tmp_path / "out"
    out.mkdir()
    argv = [a.format(file=f"tests/bad/{_file(case)}", out=out) for a in args]
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse usage errors exit directly
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.splitlines() == [expected]
    assert sorted(p.name for p in out.iterdir()) == []
