"""The example designs in designs/: they read, their curves are simple, they can deploy.

Every ``designs/*.toml`` must read and give simple curves whose matched edges can deploy
(as given, or after the construction scales the target). The paper's examples (Figs.
13-15, written by designs/tools/make_paper_designs.py) must need no scaling, the script
must reproduce the committed files, and the simulator, driven only by the anchor, must
carry each one from its source to its target: open structures exactly and without a lock,
closed ones without a lock (their deflection is the optimiser's job).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scissorfab.core.construction.correspondence import correspond
from scissorfab.core.model.geometry import curve_problems
from scissorfab.core.model.bars import ENVELOPE_COVERAGE, ENVELOPE_SHAPE, EXACT_DEFLECTION
from scissorfab.core.model.metrics import coverage, shape_error
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.construction.topology import construct
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import construct_design

from design_tools import load_tool

ROOT = Path(__file__).resolve().parent.parent
DESIGNS = ROOT / "designs"
ALL = sorted(DESIGNS.glob("*.toml"))


GENERATOR = load_tool("make_paper_designs")
PAPER = {d.name: d for d in GENERATOR.designs()}


def _paper(path: Path) -> bool:
    return read_design(path).name in PAPER


def _build(design, *, scale_target=True):
    top = dict(design.topology)
    if top["method"] == "line-chain":
        return construct_design(design)     # solved onto both shapes: never scaled
    keys = {k: top[k] for k in ("u0", "e0") if top.get(k) is not None}
    return construct(design.source, design.target, correspondence=top["correspondence"],
                     ratio=top["ratio"], scale_target=scale_target, **keys)


def _matched_edges(points: np.ndarray, closed: bool) -> np.ndarray:
    nxt = np.roll(points, -1, axis=0) if closed else points[1:]
    return np.linalg.norm(nxt - points[: len(nxt)], axis=1)


def test_every_paper_figure_has_a_design():
    names = {read_design(p).name for p in ALL}
    wanted = {"line-mickey", "duck-bird", "mushroom-heart", "circle-house", "airplane-car",
              "capricorn-libra", "s-g", "circle-star", "square-car", "line-chair",
              "line-star-shelf"}
    assert wanted <= names


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_design_reads_with_simple_curves(path):
    d = read_design(path)
    assert d.name
    for curve in (d.source, d.target):
        assert curve_problems(curve.points, curve.closed) == []


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_pair_is_feasible_or_scalable(path):
    d = read_design(path)
    match = correspond(d.source, d.target, correspondence=d.topology["correspondence"])
    l0 = _matched_edges(match.source_points, match.closed)
    l1 = _matched_edges(match.target_points, match.closed)
    assert np.all(l0 > 0) and np.all(l1 > 0)
    if _paper(path):
        # Traced to be feasible as drawn: every source edge shorter than its target edge.
        assert np.max(l0 / l1) < 1.0
        assert _build(d, scale_target=False).target_scale == 1.0
    else:
        assert _build(d).target_scale >= 1.0


def test_generator_reproduces_the_committed_files(tmp_path):
    assert GENERATOR.main(["--out", str(tmp_path)]) == 0
    made = sorted(tmp_path.glob("*.toml"))
    assert [p.name for p in made] == sorted(f"{n}.toml" for n in PAPER)
    for p in made:
        assert p.read_text() == (DESIGNS / p.name).read_text(), p.name


def test_open_source_to_closed_target_meets_at_the_cut():
    """Line -> Mickey: the line's two ends both map to the target's vertex 0."""
    d = read_design(DESIGNS / "line-mickey.toml")
    c = _build(d)
    assert not c.structure.topology.closed
    dep = simulate(c.structure, samples=11)
    pins = dep.arm_pins(c.structure.pins, len(dep.times) - 1)
    env = pins.reshape(-1, 2)[c.structure.topology.envelope]
    gap = np.linalg.norm(env[0] - env[-1])
    assert gap <= 0.02 * d.target.diagonal


def _deploy_and_check(path, *, exact: bool):
    d = read_design(path)
    c = _build(d)
    s = c.structure
    dep = simulate(s, samples=101)
    assert dep.locks == ()
    assert dep.success
    last = len(dep.times) - 1
    # Both constructed states close (issue 3's bar), whatever happens in between.
    assert dep.deflections[0].max() <= EXACT_DEFLECTION
    assert dep.deflections[last].max() <= EXACT_DEFLECTION
    assert np.abs(dep.arm_pins(s.pins, 0) - s.pins).max() <= EXACT_DEFLECTION
    if exact:
        assert dep.D_max <= EXACT_DEFLECTION
    for k, curve in ((0, c.source), (last, c.target)):
        pins = dep.arm_pins(s.pins, k)
        assert shape_error(s, pins, curve) <= ENVELOPE_SHAPE * curve.diagonal
        assert coverage(s, pins, curve) <= ENVELOPE_COVERAGE * curve.diagonal


OPEN = [p for p in ALL if not (read_design(p).source.closed and read_design(p).target.closed)]
CLOSED = [p for p in ALL if p not in OPEN]


@pytest.mark.parametrize("path", OPEN, ids=lambda p: p.stem)
def test_open_design_deploys_exactly_without_lock(path):
    _deploy_and_check(path, exact=True)


@pytest.mark.slow
@pytest.mark.parametrize("path", CLOSED, ids=lambda p: p.stem)
def test_closed_design_deploys_without_lock(path):
    _deploy_and_check(path, exact=False)


# --------------------------------------------------------------------------- printing
PRINTED = [p for p in ALL if _paper(p) and read_design(p).fabrication.process == "print"]


def test_every_printed_paper_design_is_checked():
    assert {p.stem for p in PRINTED} == {n for n, d in PAPER.items()
                                         if d.tables["fabrication"]["process"] == "print"}
    assert len(PRINTED) == 9


@pytest.mark.parametrize("path", PRINTED, ids=lambda p: p.stem)
def test_paper_design_fabrication_is_printable(path):
    """Settings a resin or FDM printer makes: arms and pins not thinner than print,
    hole play in docs/paper-notes.md's range (SLA 0.1-0.2 mm on the diameter, FDM 0.2-0.3 per
    side)."""
    fab = read_design(path).fabrication
    assert fab.arm_width >= 3.0 and fab.pin_diameter >= 2.0 and fab.thickness >= 2.0
    assert 0.05 <= fab.hole_clearance <= 0.3


@pytest.mark.parametrize("path", PRINTED, ids=lambda p: p.stem)
def test_paper_design_prints_without_collisions(path):
    """The constructed structure, as ``scissorfab build`` makes it from the file, with the
    file's own [fabrication]: no two parts touch at any of the 53 times build checks, and
    the least gap keeps the generator's margin."""
    from scissorfab.fab.clearance import check_clearance
    from scissorfab.pipeline import construct_design

    d = read_design(path)
    s = construct_design(d).structure
    result = check_clearance(s, d.fabrication)
    assert result.complete, result.deployment_message
    assert result.collisions == (), result.message
    assert result.min_gap is None or result.min_gap >= GENERATOR.sizing_rules.MARGIN
    # unit counts like the paper's Table 2 (Figs. 13-14: 23-93 units), not hundreds
    assert 20 <= s.n_units <= 150
