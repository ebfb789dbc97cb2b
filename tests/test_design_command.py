"""``scissorfab design``: writes a structure file with its metrics and prints the summary."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scissorfab.cli import main
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.fab.cutlist import group_parts
from scissorfab.io.structure_file import read_structure

ROOT = Path(__file__).resolve().parent.parent


def test_design_writes_a_structure_that_deploys_and_prints_the_summary(tmp_path, capsys):
    out = tmp_path / "line-arc.json"
    assert main(["design", str(ROOT / "designs" / "line-arc.toml"), "-o", str(out),
                 "--no-optimize", "--samples", "20"]) == 0
    text = capsys.readouterr().out
    for needle in ("units", "arms", "E_shape  t = 0:", "t = 1:", "D        t = 0:",
                   "max over 1001 samples", "locks    none", "optimisation skipped",
                   "Table 2"):
        assert needle in text
    s = read_structure(out)
    m = s.metrics
    assert m["units"] == s.n_units and m["arms"] == s.n_arms
    assert m["D_t0"] <= 1e-6 and m["D_t1"] <= 1e-6 and m["D_max"] <= 1e-6
    assert m["E_shape"] == m["E_shape_t0"] + m["E_shape_t1"]
    assert m["locks"] == []
    dep = simulate(s, samples=11)
    assert dep.success and dep.D_max <= 1e-6


def test_design_makes_the_structure_the_build_makes_of_a_desk_size_print(tmp_path, capsys):
    """A print drawn too small for the paper's construction's parts: ``scissorfab design``
    writes what ``scissorfab build`` would make of it (here the 6-unit line chain with
    the default parts), and its first note says why."""
    from scissorfab.pipeline import fit_as_drawn

    path = ROOT / "designs" / "desk-line-arc.toml"
    out = tmp_path / "s.json"
    assert main(["design", str(path), "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    built, note, _ = fit_as_drawn(path)
    s = read_structure(out)
    assert s.n_units == report["units"] == 6 and built.topology["method"] == "line-chain"
    assert report["messages"][0] == note
    assert "printed parts overlap at the drawn size" in note and "line chain" in note
    # the report beside the structure says so in parts, as the build's does
    assert json.loads((tmp_path / "report.json").read_text())["sizing"] == "line chain"


@pytest.mark.slow
def test_design_optimises_a_closed_design_and_writes_table_2(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["design", str(ROOT / "designs" / "circle-star.toml"), "-o", str(out),
                 "--samples", "20", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["closed"] and report["units"] > 0 and report["locks"] == []
    table = json.loads((tmp_path / "report.json").read_text())
    before, after = table["topology"], table["optimized"]
    assert table["optimized_run"] and after["iterations"] > 0
    # The optimiser really closed the ring better, as the plain simulator measures it.
    assert after["D_max"] < 0.5 * before["D_max"]
    assert after["E_shape"] <= before["E_shape"]
    s = read_structure(out)
    assert s.metrics["D_max"] == report["D_max"] == after["D_max"]
    assert simulate(s, samples=201).D_max <= 1.01 * after["D_max"] + 1e-9
    # Few distinct parts: the optimiser's all-different arms share shapes, and the
    # structure written has as many distinct arms as the report says, within the play.
    parts = table["parts"]
    assert parts["after"] < parts["before"] and parts["tolerance_mm"] > 0
    assert group_parts(s).n_distinct == parts["after"]
    assert after["D_max"] <= 0.2 * 0.25
    assert any(m.startswith(f"parts: {parts['before']} distinct arms -> {parts['after']}")
               for m in table["messages"])


def test_design_refuses_a_missing_file_without_output(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main(["design", str(tmp_path / "nope.toml"), "-o", str(out)]) == 2
    assert "file not found" in capsys.readouterr().err
    assert not out.exists()


def test_a_ring_that_deploys_onto_another_branch_is_refused_and_nothing_is_written(
        tmp_path, capsys):
    design = Path(__file__).parent / "fixtures" / "fuzz-bistable-ring.toml"
    out = tmp_path / "ring.json"
    assert main(["design", str(design), "-o", str(out), "--no-optimize"]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert err == ["scissorfab design: error: bistable-ring: the constructed structure does "
                   "not reach its target: driven by its anchor it is 0.00018 mm open at t = 1 "
                   "(it deploys on another branch); optimise it (leave out --no-optimize), or "
                   "change the shapes or [topology] u0"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_an_optimised_ring_that_misses_its_target_is_refused():

    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import BuildError, design_structure

    design = read_design(Path(__file__).parent / "fixtures" / "fuzz-branch-ring.toml")
    with pytest.raises(BuildError, match=r"^branch-ring: the structure does not reach its "
                                         r"target: at t = 1 its E_shape is \d+\.\d% of the "
                                         r"shape's diagonal \(at most 2\.0%\)"):
        design_structure(design)


@pytest.mark.slow
def test_a_ring_whose_deployment_depends_on_the_time_step_is_refused():

    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import BuildError, design_structure

    design = read_design(Path(__file__).parent / "fixtures" / "fuzz-bifurcating-ring.toml")
    # At 101 samples the march jams or, near the bifurcation, fails to converge (which of
    # the two depends on the solver's damping); at 1,001 it deploys: refused either way.
    with pytest.raises(BuildError, match=r"^bifurcating-ring: the deployment depends on the "
                                         r"time step: with 101 samples (the structure jams|"
                                         r"some poses did not converge)"):
        design_structure(design, optimize=False)


def test_straight_arms_may_miss_the_shapes_a_little_but_not_deploy_into_another_shape():
    # The line -> chair's straight arms end 0.7 % / 6.3 % (E_shape / coverage) of the
    # target's diagonal off and build; a straight chain that stays a lazy tong where a star
    # was asked for ends a whole diagonal off and must be refused, not built.
    from types import SimpleNamespace


    from scissorfab.core.model.geometry import Curve
    from scissorfab.acceptance import check_envelope as _check_envelope
    from scissorfab.pipeline import BuildError

    square = Curve(points=[[0, 0], [100, 0], [100, 100], [0, 100]], closed=True)
    structure = SimpleNamespace(source=None, target=square)
    design = SimpleNamespace(name="shelf", topology={})
    d = square.diagonal

    def metrics(shape, cover):
        return {"E_shape_t1": shape * d, "coverage_t1": cover * d}

    _check_envelope(design, structure, metrics(0.007, 0.063), {}, straight=True)
    with pytest.raises(BuildError, match="does not reach its target"):
        _check_envelope(design, structure, metrics(0.007, 0.063), {}, straight=False)
    with pytest.raises(BuildError, match=r"at t = 1 its E_shape is 100.0% .*straight arms"):
        _check_envelope(design, structure, metrics(1.0, 0.9), {}, straight=True)


@pytest.mark.slow
def test_a_ring_whose_poses_stop_converging_is_refused_without_marching_on():
    """Somewhere past t = 0.39 this ring's poses fail to converge solve after solve; the
    march used to halve and retry there for over 300 s. It now stops once 50 solves have
    failed within 0.02 of t, and the design is refused, saying where: on the dense grid
    (the deployment does not deploy), or, when the dense grid gets through, on a coarser
    one (the deployment depends on the time step)."""
    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import BuildError, design_structure

    design = read_design(Path(__file__).parent / "fixtures" / "fuzz-stalling-ring.toml")
    # where the solves stop converging moves with the solver's rounding (0.39 to 0.54
    # over the solvers this ring has met), and so does which grid finds it
    with pytest.raises(BuildError, match=r"(does not deploy|the deployment depends on the "
                                         r"time step): .*some poses did not converge to "
                                         r"the solver's tolerance: they stopped converging "
                                         r"near t = 0\.[3-5]\d*"):
        design_structure(design, optimize=False)
