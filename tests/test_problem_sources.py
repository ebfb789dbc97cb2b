"""Core errors are built from their parts where they are raised: each holds the key, the
rule and the code it was made with, and still reads as the same one line."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import scissorfab.errors as errors
from scissorfab.core.construction.line_chain import construct_line_chain
from scissorfab.core.kinematics.simulate import simulate, solve_pose
from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.model.geometry import Curve
from scissorfab.core.model.metrics import e_shape
from scissorfab.core.model.structure import Arm, ScissorUnit
from scissorfab.core.model.units import generalised_unit, parallel_unit
from scissorfab.core.optimisation.optimize import optimize
from scissorfab.core.optimisation.straighten import fit_straight_arms
from scissorfab.errors import (Code, DesignError, Problem, ScissorfabError, SizeError,
                               StructureError, TopologyError)

CORE = Path(errors.__file__).resolve().parent / "core"
LINE = Curve(np.array([[0.0, 0.0], [300.0, 0.0]]), False)
ZIGZAG = Curve(np.array([[0.0, 0.0], [250.0, 150.0], [500.0, 0.0], [750.0, 150.0]]), False)
CHAIN = {"u0": 200.0, "u1": 80.0}

#: Our exception classes, by name, as a raise in core spells them.
OURS = {name for name in errors.__all__
        if isinstance(getattr(errors, name), type)
        and issubclass(getattr(errors, name), ScissorfabError)}
#: Core files that still raise with a line, each with the count of such raises it holds
#: (none): an allowance that is no longer needed fails the scan, so that it is removed.
STILL_LINES: dict = {}


def _raised(call):
    with pytest.raises(ScissorfabError) as info:
        call()
    return info.value


@pytest.mark.parametrize("call, cls, key, code, line", [
    (lambda: solve_pose(lazy_tong(), 1.5), StructureError, "t", Code.VALUE,
     "t: must lie in [0, 1], got 1.5"),
    (lambda: simulate(lazy_tong(), samples=1), StructureError, "samples", Code.VALUE,
     "samples: must be an integer of at least 2, got 1"),
    (lambda: simulate(lazy_tong(), times=[0.5, 0.2]), StructureError, "times", Code.VALUE,
     "times: must be strictly increasing"),
    (lambda: optimize(lazy_tong(), samples=1), DesignError, "optimize.samples", Code.VALUE,
     "optimize.samples: must be an integer of at least 2, got 1"),
    (lambda: optimize(lazy_tong(), optimizer="newton"), DesignError, "optimize.optimizer",
     Code.VALUE, "optimize.optimizer: must be one of 'fast', 'paper', got 'newton'"),
    (lambda: construct_line_chain(LINE, ZIGZAG, **CHAIN, per_edge=0), TopologyError,
     "per_edge", Code.VALUE, "per_edge: must be a whole number of units, at least 1, got 0"),
    (lambda: construct_line_chain(LINE, ZIGZAG, u0=-1.0, u1=80.0), TopologyError, "u0",
     Code.VALUE, "u0: must be a positive length, got -1.0"),
    (lambda: construct_line_chain(Curve(np.zeros((2, 2)), False), ZIGZAG, **CHAIN),
     TopologyError, "source", Code.SHAPE,
     "source: must have a positive length (its vertices all coincide)"),
    (lambda: generalised_unit(-2.0, np.pi, 1, 1, np.pi, 1, opening=1.0), StructureError,
     "b1l", Code.VALUE, "b1l: must be a positive length, got -2.0"),
    (lambda: parallel_unit(1.0, 2.0, 1.0, 1.0, opening=1.0), StructureError, "", Code.VALUE,
     "parallel unit needs b1l*b2r = b1r*b2l, got 1 and 2"),
    (lambda: ScissorUnit(Arm([1, 0], [0, 0], [-1, 0]), Arm([0, 1], [5, 5], [0, -1])),
     StructureError, "", Code.LINKAGE,
     "the two arms of a scissor unit must share the revolute joint o"),
    (lambda: fit_straight_arms(hoberman_ring(), (None, None), floor=0.0), StructureError,
     "fit_straight_arms", Code.VALUE, "fit_straight_arms: the structure must be open"),
    (lambda: e_shape(lazy_tong(), None, None), StructureError, "source/target", Code.MISSING,
     "source/target: the structure carries no shapes to compare with"),
])
def test_a_core_error_holds_the_parts_it_was_raised_with(call, cls, key, code, line):
    exc = _raised(call)
    assert type(exc) is cls
    p = exc.problems[0]
    assert isinstance(p, Problem) and (p.key, p.code, p.where) == (key, code, "")
    assert str(exc) == p == line
    assert exc.code is code


def test_a_bad_line_chain_input_is_still_a_value_error():
    # callers that catch the built-in keep working now that it is a TopologyError
    with pytest.raises(ValueError, match="^min_pitch: must be a length of at least 0"):
        construct_line_chain(LINE, ZIGZAG, **CHAIN, min_pitch=-1.0)


def _line_raises(tree) -> list:
    """Line numbers of ``raise X(<str or f-string>)`` where X is one of our errors or a
    built-in ValueError / RuntimeError / TypeError."""
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call)):
            continue
        func = node.exc.func
        name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
        first = node.exc.args[0] if node.exc.args else None
        text = isinstance(first, ast.JoinedStr) or (isinstance(first, ast.Constant)
                                                    and isinstance(first.value, str))
        if text and name in OURS | {"ValueError", "RuntimeError", "TypeError"}:
            found.append(node.lineno)
    return found


def test_no_core_error_is_raised_with_a_formatted_line():
    counts = {}
    for path in sorted(CORE.rglob("*.py")):
        lines = _line_raises(ast.parse(path.read_text(encoding="utf-8")))
        if lines:
            counts[path.relative_to(CORE).as_posix()] = len(lines)
    assert counts == STILL_LINES


def test_the_scan_finds_a_raise_with_a_line():
    tree = ast.parse('def f(t):\n    raise StructureError(f"t: bad {t}")\n'
                     'def g():\n    raise ValueError("x: y")\n'
                     'def h(t):\n    raise StructureError(Problem("t", f"bad {t}"))\n')
    assert _line_raises(tree) == [2, 4]


#: A pair too small for the default printed parts (a shared fixture).
SMALL = (Path(__file__).parent / "fixtures" / "too-small.toml").read_text()


def test_a_design_too_small_for_its_parts_is_a_part_fit_of_its_file(tmp_path):
    from scissorfab.pipeline import design_structure

    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    with pytest.raises(SizeError) as info:
        design_structure(path, optimize=False, require_parts=True)
    p = info.value.problems[0]
    assert (p.code, p.key, p.where) == (Code.PART_FIT, "", str(path))
    assert p.rule.startswith("[source] and [target] are too small for the ")
    assert str(info.value) == f"{path}: {p.rule}"


def test_a_file_that_cannot_be_read_is_a_file_problem_placed_in_it(tmp_path):
    from scissorfab.io.structure_file import read_structure

    missing, folder, text = tmp_path / "none.json", tmp_path / "dir.json", tmp_path / "x.json"
    folder.mkdir()
    text.write_bytes(b"\xff\xfe{")
    for path, rule in ((missing, "file not found"),
                       (folder, "is a folder, not a structure file"),
                       (text, "cannot be read (not UTF-8 text at byte 0)")):
        with pytest.raises(StructureError) as info:
            read_structure(path)
        p = info.value.problems[0]
        assert (p.code, p.key, p.where, p.rule) == (Code.FILE, "", str(path), rule)
        assert str(info.value) == f"{path}: {rule}"


def test_a_line_chain_that_is_refused_too_keeps_the_first_refusal_first():
    from scissorfab.errors import BuildError
    from scissorfab.io.design_file import parse_design
    from scissorfab.line_chains import falls_back_to_line_chain

    design = parse_design("[source]\nclosed = false\npoints = [[0, 0], [300, 0]]\n"
                          "[target]\nclosed = false\n"
                          "points = [[0, 0], [250, 150], [500, 0], [750, 150]]\n"
                          "[optimize]\nstraight_arms = true\n")
    tried = []

    def refuse(d, **options):
        tried.append(d.topology.get("method"))
        raise BuildError(Problem("", f"refused {len(tried)}", Code.DEPLOYMENT, where="chair"))

    with pytest.raises(BuildError) as info:
        falls_back_to_line_chain(refuse)(design)
    assert tried[1] == "line-chain"
    p = info.value.problems[0]
    assert (p.code, p.key, p.where) == (Code.DEPLOYMENT, "", "chair")
    assert str(info.value) == ('chair: refused 1; as a line chain ([topology] method = '
                               '"line-chain") it is not built either: chair: refused 2')


def test_an_svg_the_design_names_that_is_missing_is_a_file_problem_of_its_key(tmp_path):
    from scissorfab.io.design_file import read_design

    path = tmp_path / "drawn.toml"
    path.write_text('[source]\nsvg = "nowhere.svg"\n'
                    "[target]\nclosed = true\npoints = [[0, 0], [40, 0], [40, 40], [0, 40]]\n")
    with pytest.raises(DesignError) as info:
        read_design(path)
    p = info.value.problems[0]
    assert (p.code, p.key, p.where) == (Code.FILE, "source.svg", str(path))
    assert p.rule.startswith("no such file ") and "nowhere.svg" in p.rule


@pytest.mark.parametrize("values", ["1979-05-27,2", "[1, 12:00:00]", "{ at = 1979-05-27 }"])
def test_a_swept_date_is_refused_by_its_flag_not_when_the_candidate_is_written(values):
    from scissorfab.sweep import parse_vary

    with pytest.raises(DesignError) as info:
        parse_vary(f"topology.u0={values}")
    p = info.value.problems[0]
    assert (p.code, p.key) == (Code.VALUE, f"--vary topology.u0={values}")
    assert p.rule.endswith("is or holds a date or time, which no design key takes")
