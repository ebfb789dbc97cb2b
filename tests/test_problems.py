"""Problems are structured: callers branch on their code and key, never on their text,
and each still reads as the one line the user sees."""

from __future__ import annotations

import pytest

from scissorfab.construction import construct_design
from scissorfab.core.geometry import Curve
from scissorfab.core.topology import construct
from scissorfab.errors import Code, DesignError, Problem, TopologyError
from scissorfab.io.design_file import parse_design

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
