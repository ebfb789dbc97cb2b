"""Problems are structured: callers branch on their code and key, never on their text,
and each still reads as the one line the user sees."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from scissorfab import making
from scissorfab.cli import fabricate
from scissorfab.construction import construct_design
from scissorfab.core.model.examples import hoberman_ring
from scissorfab.core.model.geometry import Curve
from scissorfab.core.construction.topology import construct
from scissorfab.errors import Code, DesignError, FabricationError, Problem, TopologyError
from scissorfab.fab.printed.layout import check_plate
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.wood.wood import check_straight
from scissorfab.io.design_file import parse_design
from scissorfab.io.svg import SVGError

SQUARE = Curve([[0, 0], [40, 0], [40, 40], [0, 40]], True)
BIG = Curve([[-20, -20], [60, -20], [60, 60], [-20, 60]], True)


def test_a_problem_reads_as_its_line_and_keeps_its_parts():
    p = Problem("u0", "must be a positive number, got -1", where="a.toml")
    assert p == "a.toml: u0: must be a positive number, got -1"
    assert (p.key, p.rule, p.code, p.where) == ("u0", "must be a positive number, got -1",
                                                Code.VALUE, "a.toml")
    moved = p.restated(key="topology.u0")
    assert moved == "a.toml: topology.u0: must be a positive number, got -1"
    assert moved.code is Code.VALUE
    assert Problem("correspondence[3]", "out of range").name == "correspondence"


def test_too_many_units_is_a_code_not_a_phrase(tmp_path):
    with pytest.raises(TopologyError) as info:
        construct(SQUARE, BIG, u0=0.001)
    assert info.value.code is Code.TOO_MANY_UNITS and info.value.problems[0].key == "u0"
    path = tmp_path / "tiny.toml"
    path.write_text("[source]\nclosed = true\npoints = [[0, 0], [40, 0], [40, 40], [0, 40]]\n"
                    "[target]\nclosed = true\n"
                    "points = [[-20, -20], [60, -20], [60, 60], [-20, 60]]\n"
                    "[topology]\nu0 = 0.001\n")
    with pytest.raises(TopologyError) as named:
        construct_design(parse_design(path.read_text(), path=path))
    first = named.value.problems[0]
    assert first.key == "topology.u0" and first.where == str(path)
    assert first.code is Code.TOO_MANY_UNITS
    assert str(named.value) == first


def test_a_source_edge_too_short_is_keyed_by_its_shape(tmp_path):
    with pytest.raises(TopologyError) as info:
        construct(SQUARE, BIG, u0=30.0)
    assert info.value.code is Code.SOURCE_EDGE
    assert info.value.problems[0].key.startswith("edge ")


def test_design_file_problems_name_their_keys():
    with pytest.raises(DesignError) as info:
        parse_design("[source]\nclosed = true\npoints = [[0, 0], [1, 0]]\n"
                     "[target]\nclosed = 3\npoints = [[0, 0], [9, 0], [9, 9]]\n")
    keys = {p.key for p in info.value.problems}
    assert {"source.points", "target.closed"} <= keys
    assert all(isinstance(p, Problem) and p.where == "<design>" for p in info.value.problems)


def test_fabrication_problems_are_keyed_by_their_parameter():
    with pytest.raises(FabricationError) as info:
        FabricationParams(arm_width=-1.0, thickness=-2.0).check()
    problems = info.value.problems
    assert [p.key for p in problems] == ["fabrication.arm_width", "fabrication.thickness"]
    assert [p.rule for p in problems] == ["must be a positive number of mm, got -1.0",
                                          "must be a positive number of mm, got -2.0"]
    assert info.value.code is Code.VALUE
    assert str(info.value) == f"{problems[0]} (and 1 more)"


def test_an_unknown_fabrication_key_has_its_own_code():
    with pytest.raises(FabricationError) as info:
        FabricationParams.from_mapping({"colour": "red"})
    first = info.value.problems[0]
    assert (first.key, first.code) == ("fabrication.colour", Code.UNKNOWN_KEY)
    assert first.rule.startswith("unknown key (known: arm_width, density,")


def test_parts_that_cannot_be_made_say_why_in_a_code():
    params = FabricationParams()
    (beam,) = params.beam_problems([[2.0, 30.0]], ["A7"])
    assert (beam.key, beam.code) == ("pin_diameter", Code.BEAM) and "arm A7" in beam.rule
    ring = hoberman_ring(12)
    with pytest.raises(FabricationError) as plate:
        check_plate(ring.pins, ring.topology.ids, FabricationParams(plate=(20.0, 20.0)))
    assert plate.value.code is Code.PART_FIT
    assert plate.value.problems[0].key == "fabrication.plate"
    with pytest.raises(FabricationError) as bent:
        check_straight(ring)
    assert bent.value.code is Code.BENT_ARM and bent.value.problems[0].key == "arms"


def test_fabricate_names_a_flag_by_its_flag_and_a_record_by_its_file():
    with pytest.raises(FabricationError) as flagged:
        fabricate._params("s.json", {"thickness": 0.1}, {"pin_diameter": 8.0})
    first, *rest = flagged.value.problems
    assert (first.key, first.where) == ("--pin-diameter", "")
    assert rest and all(p.where == "s.json" and p.key.startswith("fabrication.")
                        for p in rest)
    assert str(flagged.value) == f"{first} (and {len(rest)} more)"
    with pytest.raises(FabricationError) as recorded:
        fabricate._params("s.json", {"arm_width": -1}, {})
    assert recorded.value.where == "s.json"
    assert recorded.value.problems[0].key == "fabrication.arm_width"
    assert str(recorded.value) == ("s.json: fabrication.arm_width: must be a positive number "
                                   "of mm, got -1")


def test_the_pipeline_places_a_fabrication_error_in_its_design_once():
    design = SimpleNamespace(path=Path("d.toml"), name="d")
    exc = FabricationError(Problem("fabrication.plate", "part A (9 x 9 mm) does not fit",
                                   Code.PART_FIT))
    named = making.named(design, exc)
    assert type(named) is FabricationError and named.code is Code.PART_FIT
    assert (named.where, named.problems[0].key) == ("d.toml", "fabrication.plate")
    assert str(named) == "d.toml: fabrication.plate: part A (9 x 9 mm) does not fit"
    assert making.named(design, named) is named


def test_a_located_error_keeps_its_class_and_attributes():
    moved = SVGError("no path with id 'x'", key="svg_id").located("d.toml")
    assert type(moved) is SVGError and moved.key == "svg_id"
    assert str(moved) == moved.problems[0] == "d.toml: no path with id 'x'"


def test_design_file_codes_for_unknown_and_missing_keys():
    with pytest.raises(DesignError) as info:
        parse_design("colour = 3\n[source]\nshape = \"star\"\nouter = 10\ninner = 20\n")
    codes = {p.key: p.code for p in info.value.problems}
    assert codes["colour"] is Code.UNKNOWN_KEY
    assert codes["target"] is Code.MISSING
    assert codes["source.inner"] is Code.VALUE


def test_an_error_raised_with_a_line_holds_its_key_rule_and_code():
    """Errors raised with one ``key: rule`` line (most checks of the core) carry it as a
    Problem, so that callers read its key and code instead of its text; a line that does
    not start with a key is a rule of the whole input."""
    from scissorfab.errors import DesignError, StructureError

    keyed = DesignError("optimize.samples: must be an integer of at least 2, got 1")
    (problem,) = keyed.problems
    assert (problem.key, problem.rule, problem.code) == (
        "optimize.samples", "must be an integer of at least 2, got 1", Code.VALUE)
    assert str(keyed) == problem
    indexed = StructureError("arms[3]: pin coordinates must be finite numbers")
    assert indexed.problems[0].key == "arms[3]"
    sentence = StructureError("the structure jams at t = 0.15: unit 138 would flip")
    assert (sentence.problems[0].key, sentence.problems[0].rule) == (
        "", "the structure jams at t = 0.15: unit 138 would flip")


def test_problems_and_errors_survive_pickling_and_copying():
    """The build's worker processes send errors back pickled: a Problem, a str built
    from its parts, comes back with every part, and so does an error holding them."""
    import copy
    import pickle

    from scissorfab.errors import BuildError, DesignError

    problem = Problem("topology.u0", "must be positive", Code.VALUE, where="d.toml")
    back = pickle.loads(pickle.dumps(problem))
    assert (back, back.key, back.rule, back.code, back.where) == (
        problem, "topology.u0", "must be positive", Code.VALUE, "d.toml")
    for exc in (DesignError("optimize.weight: must be >= 0"), BuildError("it jams: unit 3")):
        again = pickle.loads(pickle.dumps(exc))
        assert type(again) is type(exc) and str(again) == str(exc)
        assert again.problems == exc.problems and again.code == exc.code
        assert copy.deepcopy(exc).problems == exc.problems


def test_a_copied_or_pickled_error_keeps_the_problems_it_was_built_with(monkeypatch):
    """Copies and pickles are not built again from the message (which would read the key
    "a" and the code VALUE from it here), and a subclass with its own constructor comes
    back too."""
    import copy
    import pickle

    from scissorfab.errors import BuildError
    from scissorfab.io.svg import SVGError

    built = Problem("fabrication.arm_width", "too narrow", Code.PART_FIT)
    exc = BuildError("a: b", [built])
    svg = SVGError("no path with that id", key="svg_id", code=Code.MISSING)

    def no_reading(cls, line, code=Code.VALUE):
        raise AssertionError(f"read again from its line: {line!r}")

    monkeypatch.setattr(Problem, "from_line", classmethod(no_reading))
    for again in (pickle.loads(pickle.dumps(exc)), copy.copy(exc), exc.located("d.toml")):
        assert [(p.key, p.code) for p in again.problems] == [("fabrication.arm_width",
                                                               Code.PART_FIT)]
    again = pickle.loads(pickle.dumps(svg))
    assert (type(again), str(again), again.key, again.code) == (SVGError, str(svg), "svg_id",
                                                                Code.MISSING)
