"""Structure files (docs/formats.md §2): exact round trip and clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scissorfab.cli import main
from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.model.geometry import Curve
from scissorfab.errors import Code, Problem, StructureError
from scissorfab.io.structure_file import (FORMAT, dumps_structure, read_structure,
                                          structure_from_dict, structure_to_dict,
                                          write_structure)


def _with_curves(structure):
    from dataclasses import replace

    src = Curve(structure.pins[:, 0].reshape(-1, 2)[::2], closed=structure.closed)
    return replace(structure, source=src, target=src,
                   metrics={"D_max": 0.1 + 0.2, "E_shape": 1 / 3},
                   fabrication={"arm_width": 6.0})


def test_round_trip_is_exact(tmp_path):
    ring = _with_curves(hoberman_ring(7, radii=(35.0, 60.0)))
    path = write_structure(ring, tmp_path / "ring.json")
    back = read_structure(path)
    assert np.array_equal(back.pins, ring.pins)
    assert np.array_equal(back.anchor_t1, ring.anchor_t1)
    assert np.array_equal(back.topology.connections, ring.topology.connections)
    assert back.topology.ids == ring.topology.ids
    assert np.array_equal(back.source.points, ring.source.points)
    assert back.metrics["D_max"] == 0.1 + 0.2
    assert dumps_structure(back) == path.read_text()


def test_file_has_every_contract_key():
    data = structure_to_dict(_with_curves(lazy_tong(3)))
    assert data["format"] == FORMAT and data["units"] == "mm"
    for key in ("closed", "source", "target", "arms", "connections", "anchor", "envelope",
                "fabrication", "metrics"):
        assert key in data
    arm = data["arms"][1]
    assert set(arm) >= {"id", "segment", "unit", "arm", "layer", "l", "o", "r"}
    assert (arm["arm"], arm["layer"]) == (2, "bottom")
    assert set(data["anchor"]) == {"a", "b", "t0", "t1"}
    assert data["anchor"]["a"] == [0, "l"] and data["anchor"]["b"] == [1, "l"]
    # every joint once: N revolute joints + 2 per link between consecutive units
    assert len(data["connections"]) == 3 + 2 * 2


def test_minimal_file_simulates_like_the_full_one():
    from scissorfab.core import simulate

    full = structure_to_dict(hoberman_ring(8, radii=(35.0, 60.0)))
    minimal = {"closed": full["closed"], "connections": full["connections"],
               "anchor": full["anchor"],
               "arms": [{k: a[k] for k in "lor"} for a in full["arms"]]}
    s = structure_from_dict(minimal)
    assert s.n_units == 8 and set(s.topology.layers) == {"top", "bottom"}
    assert simulate(s, samples=11).D_max < 1e-8


def _good():
    return structure_to_dict(lazy_tong(3))


def _case(name):
    d = _good()
    if name == "missing anchor":
        del d["anchor"]
    elif name == "missing pin":
        del d["arms"][2]["o"]
    elif name == "wrong pin name":
        d["connections"][1][0] = [0, "x"]
    elif name == "index out of range":
        d["connections"][2][1] = [99, "l"]
    elif name == "nan":
        d["arms"][0]["l"] = ["NaN", 0.0]
    elif name == "self connection":
        d["connections"][0] = [[2, "l"], [2, "r"]]
    elif name == "bad anchor arm":
        d["anchor"]["b"] = [0, "r"]
    elif name == "wrong format":
        d["format"] = "scissorfab/structure@9"
    elif name == "layer contradicts arm":
        d["arms"][0]["layer"] = "bottom"
    return d


CASES = {
    "missing anchor": "anchor: missing required key",
    "missing pin": "arms[2].o: missing required key",
    "wrong pin name": 'connections[1][0]: pin must be one of "l", "o", "r"',
    "index out of range": "connections[2][1]: arm index 99 is out of range 0..5",
    "nan": "arms[0].l: must be [x, y] with two finite numbers",
    "self connection": "connections[0]: joins arm 2 to itself",
    "bad anchor arm": "anchor: pins a and b must lie on two different arms",
    "wrong format": "format: must be 'scissorfab/structure@1'",
    "layer contradicts arm": 'arms[0].layer: must be "top" for arm 1',
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_file_gives_one_clear_line_and_exit_2(case, tmp_path, capsys):
    path = tmp_path / "bad.json"
    text = json.dumps(_case(case))
    if case == "nan":
        text = text.replace('"NaN"', "NaN")
    path.write_text(text)
    with pytest.raises(StructureError) as err:
        read_structure(path)
    assert CASES[case] in str(err.value)
    assert str(path) in str(err.value)
    code = main(["simulate", str(path)])
    out, errtext = capsys.readouterr()
    assert code == 2
    lines = errtext.strip().splitlines()
    assert len(lines) == 1 and CASES[case] in lines[0]
    assert "Traceback" not in errtext and out == ""


def test_unreadable_files_are_user_errors(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.json")]) == 2
    assert "file not found" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    assert main(["simulate", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_simulate_command_reports_json(tmp_path, capsys):
    path = write_structure(hoberman_ring(10, radii=(40.0, 80.0)), tmp_path / "ring.json")
    assert main(["simulate", str(path), "--samples", "21", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {"D_max", "D_max_t", "E_conn", "locks", "samples"} <= set(report)
    assert report["samples"] == 21 and report["locks"] == [] and report["D_max"] < 1e-8


def test_simulate_command_reports_a_jam_and_fails(tmp_path, capsys):
    ring = hoberman_ring(12, radii=(40.0, 60.0), straight=True)
    path = write_structure(ring, tmp_path / "ring.json")
    assert main(["simulate", str(path), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["locks"] and report["D_max"] > 0.1 and 0.3 < report["locks"][0]["t"] < 0.8


CODES = {
    "missing anchor": ("anchor", Code.MISSING),
    "missing pin": ("arms[2].o", Code.MISSING),
    "wrong pin name": ("connections[1][0]", Code.INDEX),
    "index out of range": ("connections[2][1]", Code.INDEX),
    "nan": ("arms[0].l", Code.VALUE),
    "self connection": ("connections[0]", Code.LINKAGE),
    "bad anchor arm": ("anchor", Code.VALUE),
    "wrong format": ("format", Code.VALUE),
    "layer contradicts arm": ("arms[0].layer", Code.VALUE),
}


@pytest.mark.parametrize("case", sorted(CODES))
def test_each_problem_of_a_file_has_its_key_code_and_file(case):
    data = _case(case)
    if case == "nan":
        data["arms"][0]["l"] = [float("nan"), 0.0]
    with pytest.raises(StructureError) as err:
        structure_from_dict(data, name="f.json")
    first = err.value.problems[0]
    assert isinstance(first, Problem)
    assert (first.key, first.code, first.where) == (*CODES[case], "f.json")
    assert str(err.value) == first and CASES[case] in first


def test_the_audit_reports_every_section_at_once():
    data = _good()
    data["closed"] = "no"
    del data["arms"][1]["r"]
    data["connections"][0] = [[0, "o"], [40, "o"]]
    data["anchor"]["t0"] = "here"
    data["metrics"] = []
    with pytest.raises(StructureError) as err:
        structure_from_dict(data, name="f.json")
    problems = err.value.problems
    assert [(p.key, p.code) for p in problems] == [
        ("closed", Code.VALUE), ("arms[1].r", Code.MISSING),
        ("connections[0][1]", Code.INDEX), ("anchor.t0", Code.VALUE),
        ("metrics", Code.VALUE)]
    assert str(err.value) == f"{problems[0]} (and 4 more problems)"
    assert problems[0] == "f.json: closed: must be true or false"


def test_a_broken_linkage_is_a_linkage_problem():
    data = _good()
    unit = next(i for i, (p, q) in enumerate(data["connections"]) if p[1] == q[1] == "o")
    del data["connections"][unit]
    with pytest.raises(StructureError) as err:
        structure_from_dict(data, name="f.json")
    assert err.value.code is Code.LINKAGE and err.value.problems[0].key.endswith(".o")
