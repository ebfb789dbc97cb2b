"""``scissorfab design``: writes a structure file with its metrics and prints the summary."""

from __future__ import annotations

import json
from pathlib import Path

from scissorfab.cli import main
from scissorfab.core.simulate import simulate
from scissorfab.io.structure_file import read_structure

ROOT = Path(__file__).resolve().parent.parent


def test_design_writes_a_structure_that_deploys_and_prints_the_summary(tmp_path, capsys):
    out = tmp_path / "line-arc.json"
    assert main(["design", str(ROOT / "designs" / "line-arc.toml"), "-o", str(out),
                 "--no-optimize", "--samples", "21"]) == 0
    text = capsys.readouterr().out
    for needle in ("units", "arms", "E_shape  t = 0:", "t = 1:", "D        t = 0:",
                   "max over 21 samples", "locks    none", "optimisation skipped"):
        assert needle in text
    s = read_structure(out)
    m = s.metrics
    assert m["units"] == s.n_units and m["arms"] == s.n_arms
    assert m["D_t0"] <= 1e-6 and m["D_t1"] <= 1e-6 and m["D_max"] <= 1e-6
    assert m["E_shape"] == m["E_shape_t0"] + m["E_shape_t1"]
    assert m["locks"] == []
    dep = simulate(s, samples=11)
    assert dep.success and dep.D_max <= 1e-6


def test_design_json_report_for_a_closed_design(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["design", str(ROOT / "designs" / "square-circle.toml"), "-o", str(out),
                 "--samples", "21", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["closed"] and report["units"] > 0 and report["locks"] == []
    assert report["D_t0"] <= 1e-6 and report["D_t1"] <= 1e-6
    assert any("not wired" in m for m in report["messages"])   # no optimisation is faked
    assert json.loads(out.read_text())["metrics"]["D_max"] == report["D_max"]


def test_design_refuses_a_missing_file_without_output(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["design", str(tmp_path / "nope.toml"), "-o", str(out)]) == 2
    assert "file not found" in capsys.readouterr().err
    assert not out.exists()
