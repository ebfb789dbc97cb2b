"""``scissorfab build``: one command from a design to every file needed to make it."""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import scissorfab
from scissorfab.cli import main
from scissorfab.io.output_paths import MANIFEST, read_manifest
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.io.structure_file import read_structure

ROOT = Path(__file__).resolve().parent.parent

PRINT_FILES = {"structure.json", "report.json", "plate.3mf", "plate.stl", "assembly.stl",
               "assembly.step", "clearance.json", "bom.csv", "bom.md", "deployment.svg",
               "deployment.gif", "deflection.svg", "viewer.html", "assembly.pdf"}
WOOD_FILES = {"structure.json", "report.json", "clearance.json", "cutlist.dxf",
              "cutlist.csv", "cutlist.md", "bom.csv", "bom.md", "deployment.svg",
              "deployment.gif", "deflection.svg", "viewer.html", "assembly.pdf"}


@pytest.fixture(scope="module")
def default_build(tmp_path_factory):
    out = tmp_path_factory.mktemp("default") / "out"
    code = main(["build", "--out", str(out), "--quiet"])
    return code, out


@pytest.mark.slow
def test_default_build_writes_every_output(default_build, capsys):
    code, out = default_build
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert PRINT_FILES <= names
    assert not [n for n in names if n.startswith(".") and n != MANIFEST or n.endswith(".partial")]
    assert sorted(read_manifest(out)) == sorted(names - {MANIFEST})
    # What it wrote deploys as it claims, by the plain simulator.
    s = read_structure(out / "structure.json")
    dep = simulate(s, samples=201)
    assert dep.success and not dep.locks
    assert dep.D_max <= 1.01 * s.metrics["D_max"] + 1e-9
    clearance = json.loads((out / "clearance.json").read_text())
    assert clearance["collisions"] == []
    report = json.loads((out / "report.json").read_text())
    assert report["topology"]["units"] == s.n_units
    assert report["sizing"] == "as drawn"        # the default design's parts fit as drawn
    # The file says which geometry was made, and the metrics are that geometry's.
    built = report[{"topology": "topology", "optimized": "optimized"}[report["built"]]]
    assert s.metrics["D_max"] == built["D_max"]
    # every printed arm carries a mark, and the bill says which arms each part is
    assert not [n for n in report["notes"] if n.startswith(("engraving:", "marking:"))]
    with open(out / "bom.csv", newline="") as fh:
        listed = [i for r in csv.DictReader(fh) if r["item"].startswith("arm ")
                  for i in r["arms"].split()]
    assert sorted(listed) == sorted(s.topology.ids)
    ET.parse(out / "deployment.svg")
    ET.parse(out / "deflection.svg")


@pytest.mark.slow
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
    clearance = json.loads((out / "clearance.json").read_text())
    assert clearance["success"] and clearance["collisions"] == []


def test_python_api_returns_the_structure_metrics_and_paths(tmp_path):
    result = scissorfab.build(ROOT / "tests" / "fixtures" / "square-ring.toml",
                              out=tmp_path / "ring", optimize=False, pictures=False,
                              allow_collisions=True)
    assert result.name == "square-ring"
    assert result.structure.n_units == result.metrics["units"]
    assert all(Path(p).exists() for p in result.paths)
    assert result.metrics["collisions"] is not None
    from scissorfab.viz.drawing import structure_svg

    svg = structure_svg(result.structure)
    assert ET.fromstring(svg).tag.endswith("svg")


def test_every_subcommand_has_help_with_examples(capsys):
    for cmd in ("build", "design", "simulate", "fabricate", "coupon"):
        with pytest.raises(SystemExit) as exc:
            main([cmd, "--help"])
        assert exc.value.code == 0
        assert "examples:" in capsys.readouterr().out


# The paper's designs that build in well under a minute (open: no ring to optimise).
FAST_PAPER = ("line-mickey", "s-g")


@pytest.mark.slow
@pytest.mark.parametrize("name", FAST_PAPER)
def test_paper_design_builds_with_no_option(name, tmp_path):
    out = tmp_path / name
    assert main(["build", str(ROOT / "designs" / f"{name}.toml"), "--out", str(out),
                 "--quiet"]) == 0
    assert PRINT_FILES <= {p.name for p in out.iterdir()}
    clearance = json.loads((out / "clearance.json").read_text())
    assert clearance["success"] and clearance["collisions"] == []
    report = json.loads((out / "report.json").read_text())
    s = read_structure(out / "structure.json")
    assert s.metrics["D_max"] == report[report["built"]]["D_max"]


def _ring_star(**topology) -> str:
    """A 10-gon deploying into a five-pointed star, printed with 4.2 mm arms on 2 mm pins:
    at the default unit size (0.2 x the shortest edge: 70 units) neighbouring arms collide."""
    import numpy as np

    k = np.arange(10)
    a = np.pi / 2 + np.pi / 5 * k
    src = 100.0 * np.stack([np.cos(a), np.sin(a)], 1)
    tgt = np.where(k % 2 == 0, 150.0, 60.0)[:, None] * np.stack([np.cos(a), np.sin(a)], 1)

    def pts(p):
        return "[" + ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in p) + "]"

    top = "".join(f"{key} = {value}\n" for key, value in topology.items())
    return (f'name = "ring-star"\n[source]\nclosed = true\npoints = {pts(src)}\n'
            f"[target]\nclosed = true\npoints = {pts(tgt)}\n[topology]\n{top}"
            "[fabrication]\narm_width = 4.2\npin_diameter = 2.0\nhole_clearance = 0.1\n"
            "head_diameter = 3.4\n")


def test_default_unit_size_grows_until_the_printed_arms_clear():
    from scissorfab.core.construction.topology import construct
    from scissorfab.fab.clearance import check_clearance
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import COVER_BAR, SHAPE_BAR, construct_design

    d = parse_design(_ring_star())
    plain = construct(d.source, d.target)
    assert check_clearance(plain.structure, d.fabrication).collisions   # the core's default
    con = construct_design(d)
    assert con.u0 > plain.u0 and con.structure.n_units < plain.structure.n_units
    result = check_clearance(con.structure, d.fabrication)
    assert result.success and result.collisions == ()
    assert con.quality["shape_ratio"] <= SHAPE_BAR
    assert con.quality["coverage_ratio"] <= COVER_BAR
    assert con.target_scale == plain.target_scale
    assert any(f"u0 = {con.u0:.4g} mm" in m for m in con.messages)


def test_a_given_unit_size_is_used_as_given_even_when_arms_collide():
    from scissorfab.fab.clearance import check_clearance
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import construct_design

    d = parse_design(_ring_star(u0=12.0))
    con = construct_design(d)
    assert con.u0 == 12.0
    assert check_clearance(con.structure, d.fabrication).collisions


def _wood_tong(u0: float, width: float) -> str:
    """A line of 120 mm opening into one of 400 mm, cut from straight 6 mm wooden slats
    of ``width`` mm on M3 screws; ``u0`` sets how far apart its units stand at t = 0."""
    return (f'name = "wood-tong"\n[source]\nclosed = false\n'
            f"points = [[0, 0], [60, 0], [120, 0]]\n[target]\nclosed = false\n"
            f"points = [[0, 0], [200, 0], [400, 0]]\n[topology]\nu0 = {u0}\ne0 = 30.0\n"
            f"[optimize]\nstraight_arms = true\n[fabrication]\nprocess = \"wood\"\n"
            f"arm_width = {width}\nthickness = 6.0\npin_kind = \"m3\"\npin_diameter = 3.0\n"
            f"hole_clearance = 0.2\n")


@pytest.mark.slow
def test_wood_build_whose_slats_overlap_is_refused_and_nothing_written(tmp_path):
    """20 mm slats on units 80 mm tall at t = 0 lie on each other near t = 0."""
    from scissorfab.fab.clearance import check_clearance
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import BuildError, build, design_structure

    d = parse_design(_wood_tong(80.0, 20.0))
    s = design_structure(d).structure
    assert check_clearance(s, d.fabrication).collisions       # they do overlap
    out = tmp_path / "tong"
    with pytest.raises(BuildError, match="colliding pair"):
        build(d, out=out, pictures=False)
    assert not out.exists() and not list(tmp_path.iterdir())
    allowed = build(d, out=out, pictures=False, allow_collisions=True)
    report = json.loads((out / "clearance.json").read_text())
    assert allowed.metrics["collisions"] == len(report["collisions"]) > 0
    assert not report["success"] and {"cutlist.dxf", "bom.csv"} <= {p.name for p in
                                                                   out.iterdir()}


@pytest.mark.slow
def test_a_refusal_says_when_units_stand_closer_than_an_arm_is_wide(tmp_path):
    """22 units on a 120 mm line are 5.5 mm apart at t = 0: no geometry clears 20 mm slats,
    and the refusal names the key to change; 6 units (20 mm apart) collide for another
    reason and get no such hint."""
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import BuildError, build

    packed = parse_design(_wood_tong(20.0, 20.0).replace("e0 = 30.0", "e0 = 10.0"))
    with pytest.raises(BuildError, match=r"its 22 units stand 5\.45 mm apart along the "
                       r"source on average, closer than fabrication\.arm_width 20 mm") as hint:
        build(packed, out=tmp_path / "packed", pictures=False)
    four = "or set fabrication.layers = 4"
    assert (four in str(hint.value)) == (packed.fabrication.pin_kind == "m3")
    with pytest.raises(BuildError, match="colliding pair") as refused:
        build(parse_design(_wood_tong(80.0, 20.0)), out=tmp_path / "tall", pictures=False)
    assert "arm_width" not in str(refused.value)


def test_wood_build_whose_slats_clear_records_the_check(tmp_path):
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import build

    result = build(parse_design(_wood_tong(120.0, 10.0)), out=tmp_path / "tong",
                   pictures=False)
    report = json.loads((tmp_path / "tong" / "clearance.json").read_text())
    assert report["success"] and report["collisions"] == [] and report["min_gap"] > 0
    assert result.metrics["collisions"] == 0
    assert tmp_path / "tong" / "clearance.json" in result.paths
