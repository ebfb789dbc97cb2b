"""Feasibility before optimising: a pair too small for its printed parts is refused in
seconds with the scale at which it builds, and ``build --fit`` builds it there."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from scissorfab.cli import main
from scissorfab.errors import DesignError, ScissorfabError, SizeError
from scissorfab.fab.sizing import round_scale_up
from scissorfab.fitting import scale_design
from scissorfab.io.design_file import parse_design
from scissorfab.pipeline import construct_and_fit

#: A pair too small for the default printed parts (a shared fixture).
SMALL = (Path(__file__).parent / "fixtures" / "too-small.toml").read_text()


def test_round_scale_up_keeps_two_figures_and_never_rounds_down():
    assert round_scale_up(2.37) == 2.4
    assert round_scale_up(2.4) == 2.4
    assert round_scale_up(13.2) == 14
    assert round_scale_up(0.873) == 0.88
    assert math.isinf(round_scale_up(math.inf))


def test_size_error_is_a_design_error_and_a_value_error():
    assert issubclass(SizeError, DesignError)
    assert issubclass(SizeError, ScissorfabError) and issubclass(SizeError, ValueError)


def test_the_need_shrinks_as_the_shapes_grow():
    """The construction scales with the shapes, the parts do not: twice the size needs
    half the scale (the sizing's premise), for the unit size chosen at each size."""
    design = parse_design(SMALL)
    con1, fit1 = construct_and_fit(design, measure=True)
    con2, fit2 = construct_and_fit(scale_design(design, 2.0), measure=True)
    assert con2.structure.n_units == con1.structure.n_units
    np.testing.assert_allclose(con2.structure.pins, 2 * con1.structure.pins, atol=1e-6)
    assert fit1.need.scale > 2.0
    assert fit2.need.scale == pytest.approx(fit1.need.scale / 2, rel=1e-6)
    assert fit2.need.beam_scale == pytest.approx(fit1.need.beam_scale / 2, rel=1e-6)


def test_the_need_is_what_the_clearance_check_measures():
    """At the scale the need names, the closest pair's gap is the margin asked for."""
    from scissorfab.fab.clearance import check_clearance

    design = parse_design(SMALL)
    _, fit = construct_and_fit(design, measure=True)
    need = fit.need
    assert need.clearance_scale > need.beam_scale     # the arms crowd, the beams are fine
    bigger = scale_design(design, need.scale)
    con, _ = construct_and_fit(bigger, measure=True)
    result = check_clearance(con.structure, design.fabrication)
    assert result.collisions == ()
    assert result.min_gap == pytest.approx(need.margin, abs=0.01)


def test_a_pair_too_small_is_refused_before_optimising_with_the_scale(tmp_path, capsys):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    code = main(["build", str(path), "--out", str(out), "--no-slice", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(path) in err and "[fabrication]" in err
    offered = float(err.split("set scale = ")[1].split(" ")[0])
    assert 2 < offered < 10
    assert "--fit" in err
    assert not out.exists()
    # the second answer: the scale with the smallest printed parts, which is smaller
    smallest = err.split("with the smallest printed parts (")[1]
    assert smallest.startswith("pin_diameter = 2, head_diameter = 3.5, arm_width = 4.1")
    assert 1 < float(smallest.split("it builds at ")[1].split("x")[0]) < offered


def test_advice_names_the_scales_the_file_already_has(tmp_path):
    text = SMALL.replace("[source]\n", "[source]\nscale = 0.5\n").replace(
        "[target]\n", "[target]\nscale = 0.5\n")
    path = tmp_path / "half.toml"
    path.write_text(text)
    with pytest.raises(SizeError) as info:
        from scissorfab.pipeline import design_structure

        design_structure(path, optimize=False, require_parts=True)
    _, fit = construct_and_fit(parse_design(text, path=path), measure=True)
    offered = float(str(info.value).split("set scale = ")[1].split(" ")[0])
    # the key to set is the file's own 0.5 times the factor the drawing needs
    from scissorfab.fitting import fit_scale

    assert fit.need.scale > 2
    assert offered == pytest.approx(0.5 * fit_scale(fit.need.scale), rel=1e-9)


def test_a_design_that_fits_is_not_refused():
    from scissorfab.pipeline import default_design_path

    from scissorfab.io.design_file import read_design

    _, fit = construct_and_fit(read_design(default_design_path()), measure=True)
    assert fit.need.fits and not fit.need.overlaps


@pytest.mark.slow
def test_fit_builds_the_pair_at_the_offered_scale(tmp_path, capsys):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    code = main(["build", str(path), "--out", str(out), "--no-slice", "--quiet", "--fit"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    report = json.loads((out / "report.json").read_text())
    fitted = [n for n in report["notes"] if n.startswith("--fit: built at")]
    assert fitted, report["notes"]
    assert report["sizing"] == "scaled"
    assert json.loads((out / "clearance.json").read_text())["collisions"] == []
    factor = float(fitted[0].split("built at ")[1].split("x")[0])
    structure = json.loads((out / "structure.json").read_text())
    pts = np.array(structure["source"]["points"])
    assert np.ptp(pts, axis=0).max() == pytest.approx(30 * factor, rel=1e-6)


SHIPPED = sorted((Path(__file__).resolve().parent.parent / "designs").glob("*.toml"))


@pytest.mark.slow
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_design_is_large_enough_for_its_parts(path):
    """``scissorfab build`` with no option would not refuse a shipped design as too small."""
    from scissorfab.io.design_file import read_design

    from scissorfab.construction import fit_as_drawn

    design = read_design(path)
    built, _, (con, fit) = fit_as_drawn(design)
    if fit is None:      # wood and line chains: their slats are checked after straightening
        assert design.fabrication.process == "wood" or design.topology["method"] == "line-chain"
        return
    assert not fit.need.overlaps, fit.need.limit
    if path.stem.startswith("desk-"):    # drawn at desk size: built as drawn another way
        assert built != design and fit.need.fits


def test_smaller_parts_offered_at_the_drawn_size_do_fit(tmp_path):
    """Triangle -> hexagon as first drawn (no scale) is a little too small for 6 mm arms;
    the advice offers narrower arms and smaller heads, and with them it fits as drawn."""
    from scissorfab.pipeline import design_structure

    root = Path(__file__).resolve().parent.parent
    text = (root / "designs" / "triangle-hexagon.toml").read_text().replace("scale = 1.2\n", "")
    path = tmp_path / "th.toml"
    path.write_text(text)
    with pytest.raises(SizeError) as info:
        design_structure(path, optimize=False, require_parts=True)
    keys = str(info.value).split("or, at this size, set ")[1].split(" in [fabrication]")[0]
    changes = dict(part.split(" = ") for part in keys.split(", "))
    assert set(changes) <= {"pin_diameter", "arm_width", "head_diameter"}
    table = "\n[fabrication]\n" + "".join(f"{k} = {v}\n" for k, v in changes.items())
    path.write_text(text + table)
    design = parse_design(path.read_text(), path=path)
    _, fit = construct_and_fit(design, measure=True)
    assert fit.need.fits


TRIANGLE_PENTAGON = """
[source]
closed = true
points = [[0.0, 70.0], [-60.622, -35.0], [60.622, -35.0]]

[target]
closed = true
points = [[0.0, 170.0], [-161.679, 52.533], [-99.923, -137.533], [99.923, -137.533],
          [161.679, 52.533]]
"""


def test_units_are_chosen_among_ratios_unless_the_design_gives_one():
    """Triangle -> pentagon (3 to 5 vertices, automatic correspondence) at 3.2x: at the
    paper's ratio 2 the larger units jam near t = 0.08; the search also tries larger
    ratios and keeps a structure that deploys with every pose converged (a ratio-4 one
    whose parts would clear has poses that stop converging near t = 0.43, by a
    bifurcation, so it comes after). A given ratio is kept."""
    design = scale_design(parse_design(TRIANGLE_PENTAGON), 3.2)
    con, fit = construct_and_fit(design, measure=True)
    assert fit.need.deploys and fit.need.converged
    assert any(n.deploys and not n.converged and n.fits for _, n in fit.options)
    assert con.u0 / con.u1 != pytest.approx(2.0)
    given = scale_design(parse_design(TRIANGLE_PENTAGON.replace(
        "[target]", "[topology]\nratio = 2.0\n\n[target]")), 3.2)
    con2, _ = construct_and_fit(given, measure=True)
    assert con2.u0 / con2.u1 == pytest.approx(2.0)


LINE_TO_ARC = """
[source]
closed = false
points = [[-75, 0], [-50, 0], [-25, 0], [0, 0], [25, 0], [50, 0], [75, 0]]

[target]
closed = false
points = [[-169.1, 58.4], [-137.9, 4.3], [-84.5, -42.1], [0.0, -60.0], [84.5, -42.1],
          [137.9, 4.3], [169.1, 58.4]]
"""


def test_an_open_pair_too_small_for_the_construction_builds_as_a_line_chain():
    """A 150 mm line -> a 338 mm arc: the paper's construction gives 36 units whose 6 mm
    arms overlap (it needs about 3x); at the drawn size a line chain of a few long
    straight units clears with the same parts, and the build says why it chose it."""
    from scissorfab.construction import fit_as_drawn

    design = parse_design(LINE_TO_ARC)
    _, fit = construct_and_fit(design, measure=True)
    assert fit.need.overlaps and fit.need.scale > 2
    built, note, (con, chain_fit) = fit_as_drawn(design)
    assert built.topology["method"] == "line-chain"
    assert built.fabrication == design.fabrication          # the parts are kept
    assert chain_fit.need.fits and chain_fit.need.deploys
    assert con.structure.n_units < fit.construction.structure.n_units / 3
    assert "line chain" in note and fit.need.limit in note
    assert note.how == "line chain"                          # said in parts, too
    # a design that chose its own unit size keeps the paper's construction
    own = parse_design(LINE_TO_ARC + "\n[topology]\nu0 = 7.5\n")
    kept, note, _ = fit_as_drawn(own)
    assert kept.topology["method"] == "scissor" and note == ""


SQUARE_TO_DIAMOND = """
[source]
closed = true
points = [[40.305, 40.305], [-40.305, 40.305], [-40.305, -40.305], [40.305, -40.305]]

[target]
closed = true
points = [[140.0, 0.0], [0.0, 140.0], [-140.0, 0.0], [0.0, -140.0]]
"""


def test_a_print_left_to_default_parts_gets_the_largest_smaller_parts_that_fit():
    """An 81 mm square -> a 280 mm diamond needs about 1.5x for 6 mm arms on 3 mm pins;
    a design that sets no part size is built as drawn with thinner pins and narrower
    arms, the largest that fit, named in the note; one that sets them is refused."""
    from scissorfab.construction import fit_as_drawn
    from scissorfab.fab.sizing import measure_size_need

    design = parse_design(SQUARE_TO_DIAMOND)
    built, note, (con, fit) = fit_as_drawn(design)
    p = built.fabrication
    assert p.pin_diameter < design.fabrication.pin_diameter
    assert p.arm_width < design.fabrication.arm_width
    assert not p.problems()                                  # the wall rule holds
    assert fit.need.fits and not fit.need.overlaps
    assert measure_size_need(con.structure, p).fits          # measured, not assumed
    # the unit size was searched for the smallest parts, and its note says so
    assert any("smallest printed parts (4.1 mm arms on 2 mm pins) overlap" in m
               for m in con.messages)
    for key in ("arm_width", "pin_diameter"):
        assert f"{key} = {getattr(p, key):g}" in note
    assert "--fit" in note and note.how == "smaller parts"
    given = parse_design(SQUARE_TO_DIAMOND + "\n[fabrication]\narm_width = 6\n")
    kept, note, (_, fit) = fit_as_drawn(given)
    assert kept.fabrication == given.fabrication and note == "" and fit.need.overlaps


def test_the_smallest_parts_keep_the_wall_rule():
    from scissorfab.fab.params import FabricationParams
    from scissorfab.fab.sizing import SMALLEST_PIN, smallest_parts
    from scissorfab.fab.sizes import WALL

    p = smallest_parts(FabricationParams())
    assert p.pin_diameter == SMALLEST_PIN
    assert p.arm_width >= p.hole_diameter + 2 * WALL - 1e-9
    assert p.arm_width < p.hole_diameter + 2 * WALL + 0.1
    assert p.head_diameter > p.hole_diameter and not p.problems()
