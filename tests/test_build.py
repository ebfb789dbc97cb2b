"""``scissorfab build``: one command from a design to every file needed to make it."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import scissorfab
from scissorfab.cli import main
from scissorfab.core.simulate import simulate
from scissorfab.io.structure_file import read_structure

ROOT = Path(__file__).resolve().parent.parent

PRINT_FILES = {"structure.json", "report.json", "plate.3mf", "plate.stl", "assembly.stl",
               "assembly.step", "clearance.json", "bom.csv", "bom.md", "deployment.svg",
               "deployment.gif", "deflection.svg", "viewer.html"}
WOOD_FILES = {"structure.json", "report.json", "cutlist.dxf", "cutlist.csv", "cutlist.md",
              "bom.csv", "bom.md", "deployment.svg", "deployment.gif", "deflection.svg",
              "viewer.html"}


@pytest.fixture(scope="module")
def default_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("default") / "out"
    code = main(["build", "--out", str(out), "--quiet"])
    return code, out


def test_default_build_writes_every_output(default_build, capsys):
    code, out = default_build
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert PRINT_FILES <= names
    assert not [n for n in names if n.startswith(".") or n.endswith(".partial")]
    # What it wrote deploys as it claims, by the plain simulator.
    s = read_structure(out / "structure.json")
    dep = simulate(s, samples=201)
    assert dep.success and not dep.locks
    assert dep.D_max <= 1.01 * s.metrics["D_max"] + 1e-9
    clearance = json.loads((out / "clearance.json").read_text())
    assert clearance["collisions"] == []
    report = json.loads((out / "report.json").read_text())
    assert report["topology"]["units"] == s.n_units
    # The file says which geometry was made, and the metrics are that geometry's.
    built = report[{"topology": "topology", "optimized": "optimized"}[report["built"]]]
    assert s.metrics["D_max"] == built["D_max"]
    ET.parse(out / "deployment.svg")
    ET.parse(out / "deflection.svg")


def test_default_build_prints_a_summary_with_the_files(tmp_path, capsys):
    code = main(["build", "--out", str(tmp_path / "o"), "--quiet", "--no-optimize"])
    text = capsys.readouterr().out
    assert code == 0
    for needle in ("units", "arms", "D_max", "E_shape", "collisions", "files:",
                   "plate.3mf", "Bill of materials"):
        assert needle in text


def test_paper_chair_builds_as_wood_with_straight_arms(tmp_path):
    out = tmp_path / "chair"
    assert main(["build", str(ROOT / "designs" / "line-chair.toml"), "--out", str(out),
                 "--quiet"]) == 0
    assert WOOD_FILES <= {p.name for p in out.iterdir()}
    s = read_structure(out / "structure.json")
    assert all(s.arm(k).is_straight(tol=1e-6) for k in range(s.n_arms))
    assert s.metrics["D_max"] < 1e-6  # open: no deflection


def test_python_api_returns_the_structure_metrics_and_paths(tmp_path):
    result = scissorfab.build(ROOT / "tests" / "fixtures" / "square-ring.toml",
                              out=tmp_path / "ring", optimize=False, pictures=False,
                              allow_collisions=True)
    assert result.name == "square-ring"
    assert result.structure.n_units == result.metrics["units"]
    assert all(Path(p).exists() for p in result.paths)
    assert result.metrics["collisions"] is not None
    svg = result.structure._repr_svg_()
    assert ET.fromstring(svg).tag.endswith("svg")


def test_every_subcommand_has_help_with_examples(capsys):
    for cmd in ("build", "design", "simulate", "fabricate", "coupon"):
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0
        assert "examples:" in capsys.readouterr().out
