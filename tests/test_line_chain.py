"""Straight-arm chains from an open polyline (a line, an arc, a wave) to another
(core/construction/line_chain.py)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize._numdiff import approx_derivative

from scissorfab.core.construction import line_chain as lc
from scissorfab.core.model.geometry import Curve, point_polyline_distance
from scissorfab.core.construction.line_chain import construct_line_chain, is_straight_line
from scissorfab.core.optimisation.optimize import measure
from scissorfab.core.optimisation.separation import deployed_pins
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.io.design_file import read_design

DESIGNS = Path(__file__).resolve().parent.parent / "designs"
LINE = Curve(np.array([[0.0, 0.0], [300.0, 0.0]]), False)
ZIGZAG = Curve(np.array([[0.0, 0.0], [250.0, 150.0], [500.0, 0.0], [750.0, 150.0]]), False)


def test_a_line_deploys_exactly_onto_a_zigzag():
    chain = construct_line_chain(LINE, ZIGZAG, u0=200.0, u1=80.0)
    s = chain.structure
    assert chain.success and chain.rigidity < 1e-9
    assert s.n_units == 3
    assert all(s.arm(k).is_straight() for k in range(s.n_arms))
    dep = simulate(s, samples=101)
    assert dep.success
    pins = deployed_pins(s.pins, dep.angles, dep.offsets)
    np.testing.assert_allclose(pins[-1], chain.pins_t1, atol=1e-6)
    # the envelope pins are the zigzag's vertices at t = 1 and on the line at t = 0
    tops = np.vstack([chain.pins_t1.reshape(-1, 2, 3, 2)[:, 0, 0],
                      chain.pins_t1.reshape(-1, 2, 3, 2)[-1:, 1, 2]])
    np.testing.assert_allclose(tops, ZIGZAG.points, atol=1e-6)
    assert np.abs(s.pins.reshape(-1, 2, 3, 2)[:, 0, 0, 1]).max() < 1e-9
    assert measure(s, samples=20)[0].E_shape < 1e-6


def test_the_star_shelf_chain_has_one_unit_per_edge_and_no_shape_error():
    d = read_design(DESIGNS / "line-star-shelf.toml")
    chain = construct_line_chain(d.source, d.target, u0=250.0, u1=125.0, min_line=26.0,
                                 min_pitch=26.0)
    assert chain.success, chain.message
    assert chain.structure.n_units == len(d.target.points) - 1
    assert measure(chain.structure, samples=20)[0].E_shape < 1e-6


def test_two_units_per_edge_slide_along_the_edges():
    chain = construct_line_chain(LINE, ZIGZAG, u0=120.0, u1=50.0, per_edge=2)
    assert chain.success, chain.message
    assert chain.structure.n_units == 6
    assert len(set(chain.structure.topology.arm_segment)) == 3


@pytest.mark.parametrize("weight", [lc._REGULARISE, 0.0])
def test_the_grouped_jacobian_matches_finite_differences(weight):
    prob = lc._Problem(LINE.points, ZIGZAG.points, 2, 120.0, 50.0, 26.0, 26.0)
    x = prob.start() + 0.01 * np.sin(np.arange(prob.n))
    pattern = prob.sparsity(weight)
    jac = lc._GroupedJacobian(pattern, lambda v: prob.residual(v, weight))
    dense = approx_derivative(lambda v: prob.residual(v, weight), x, method="3-point")
    assert (np.abs(dense)[pattern.toarray() == 0] < 1e-9).all()   # the pattern holds all
    np.testing.assert_allclose(jac(x), dense, atol=1e-5 * np.abs(dense).max())
    assert jac.group.max() + 1 < prob.n / 2                         # and it saves calls


def test_a_pitch_the_line_cannot_hold_is_reported_not_raised():
    chain = construct_line_chain(LINE, ZIGZAG, u0=200.0, u1=80.0, min_pitch=200.0)
    assert not chain.success and chain.status == 2
    assert "hinge rule" in chain.message


@pytest.mark.parametrize("kwargs, match", [
    ({"source": Curve(np.array([[0.0, 0.0], [0.0, 0.0]]), False)}, "source: must have a "
                                                                   "positive length"),
    ({"source": Curve(np.array([[0.0, 0.0], [300.0, 0.0], [0.0, 50.0]]), True)}, "source"),
    ({"target": Curve(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), True)}, "target"),
    ({"u0": -1.0}, "u0"), ({"u1": 0.0}, "u1"), ({"per_edge": 0}, "per_edge"),
    ({"per_edge": 1.5}, "per_edge"), ({"min_pitch": -1.0}, "min_pitch"),
])
def test_impossible_inputs_are_refused_by_name(kwargs, match):
    args = {"source": LINE, "target": ZIGZAG, "u0": 200.0, "u1": 80.0, **kwargs}
    source, target = args.pop("source"), args.pop("target")
    with pytest.raises(ValueError, match=match):
        construct_line_chain(source, target, **args)


def test_a_line_with_inner_vertices_in_order_is_straight():
    assert is_straight_line(Curve(np.array([[0.0, 0.0], [50.0, 0.0], [300.0, 0.0]]), False))
    assert not is_straight_line(Curve(np.array([[0.0, 0.0], [350.0, 0.0], [300.0, 0.0]]),
                                      False))


ZIGZAG_DESIGN = """
name = "line-zigzag"
[source]
points = [[0, 0], [300, 0]]
closed = false
[target]
points = [[0, 0], [250, 150], [500, 0], [750, 150]]
closed = false
[topology]
method = "line-chain"
u0 = 200.0
ratio = 2.5
[optimize]
straight_arms = true
[fabrication]
process = "wood"
arm_width = 12.0
thickness = 6.0
pin_kind = "m3"
"""


def test_a_line_chain_design_is_built_exact_without_the_optimiser():
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import design_structure

    outcome = design_structure(parse_design(ZIGZAG_DESIGN))
    s = outcome.structure
    assert outcome.optimization is None
    assert s.n_units == 3 and s.metrics["u1"] == pytest.approx(80.0)
    assert s.metrics["E_shape"] < 1e-6 and s.metrics["D_max"] < 1e-6
    assert any("optimiser is not run" in m for m in outcome.messages)


def test_a_line_chain_that_deploys_on_another_branch_is_refused_with_its_keys():
    # One unit per chair edge at u0 = 300 mm solves exactly, but driven by its anchor the
    # chain swings into another shape, 15 % of the diagonal off the chair at t = 1.
    from dataclasses import replace

    from scissorfab.pipeline import BuildError, design_structure

    chair = read_design(DESIGNS / "line-chair.toml")
    design = replace(chair, topology={**chair.topology, "units_per_edge": 1, "u0": 300.0,
                                      "ratio": 2.0})
    with pytest.raises(BuildError, match=r"the line chain deploys on another branch; "
                       r"change \[topology\] u0, ratio or units_per_edge"):
        design_structure(design)


ARC = Curve(np.c_[150 * np.cos(np.radians(np.linspace(150, 30, 9))),
                  150 * np.sin(np.radians(np.linspace(150, 30, 9)))], False)
TEETH = Curve(np.array([[-350.0, 0.0], [-175.0, 150.0], [0.0, 0.0], [175.0, 150.0],
                        [350.0, 0.0]]), False)


def _envelope(pins: np.ndarray) -> np.ndarray:
    """Top pins of every unit line, (m + 1, 2), from arm pins (2 m, 3, 2)."""
    units = pins.reshape(-1, 2, 3, 2)
    return np.vstack([units[:, 0, 0], units[-1:, 1, 2]])


def _arc_length(points: np.ndarray, curve: Curve) -> np.ndarray:
    """Arc length along ``curve`` of points lying on it (on its nearest edge)."""
    e = curve.edges
    d = e[:, 1] - e[:, 0]
    rel = points[:, None] - e[None, :, 0]
    s = np.clip(np.einsum("kij,ij->ki", rel, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    edge = np.linalg.norm(points[:, None] - (e[None, :, 0] + s[..., None] * d), axis=2
                          ).argmin(axis=1)
    start = np.concatenate([[0.0], np.cumsum(curve.edge_lengths)])
    return start[edge] + s[np.arange(len(points)), edge] * curve.edge_lengths[edge]


def test_an_arc_deploys_rigidly_onto_a_zigzag_of_straight_arms():
    chain = construct_line_chain(ARC, TEETH, u0=140.0, u1=70.0, per_edge=2, min_line=26.0,
                                 min_pitch=26.0)
    assert chain.success, chain.message
    s = chain.structure
    assert s.n_units == 8 and all(s.arm(k).is_straight() for k in range(s.n_arms))
    # re-simulated from the t = 0 pins alone, driven by the anchor: no deflection anywhere
    dep = simulate(s, samples=201)
    assert dep.success and dep.deflections.max() < 1e-8
    pins = deployed_pins(s.pins, dep.angles, dep.offsets)
    np.testing.assert_allclose(pins[-1], chain.pins_t1, atol=1e-6)
    # the envelope slides along the arc at t = 0, in order and a pitch apart along it,
    # from one end to the other, and sits on the zigzag at t = 1 (its vertices among them)
    top0 = _envelope(s.pins)
    assert point_polyline_distance(top0, ARC).max() < 1e-9
    along = _arc_length(top0, ARC)
    assert along[0] == pytest.approx(0.0, abs=1e-9)
    assert along[-1] == pytest.approx(ARC.length, abs=1e-9)
    assert np.diff(along).min() > 26.0 * (1 - lc.HINGE_TOL)
    top1 = _envelope(pins[-1])
    assert point_polyline_distance(top1, TEETH).max() < 1e-6
    np.testing.assert_allclose(top1[::2], TEETH.points, atol=1e-6)
    assert measure(s, samples=20)[0].E_shape < 1e-6


def test_a_straight_source_solves_as_its_two_ends():
    # inner vertices of a straight line change nothing: the same chain, to the bit
    dotted = Curve(np.array([[0.0, 0.0], [40.0, 0.0], [170.0, 0.0], [300.0, 0.0]]), False)
    a = construct_line_chain(dotted, ZIGZAG, u0=200.0, u1=80.0)
    b = construct_line_chain(LINE, ZIGZAG, u0=200.0, u1=80.0)
    np.testing.assert_array_equal(a.structure.pins, b.structure.pins)
    np.testing.assert_array_equal(a.pins_t1, b.pins_t1)


def test_a_wave_design_builds_exactly_with_straight_arms():
    from scissorfab.pipeline import design_structure

    d = read_design(DESIGNS / "wave-line.toml")
    outcome = design_structure(d)
    s = outcome.structure
    assert outcome.optimization is None and s.n_units == len(d.target.points) - 1
    assert all(s.arm(k).is_straight() for k in range(s.n_arms))
    assert s.metrics["E_shape"] < 1e-6 and s.metrics["D_max"] < 1e-6
    assert point_polyline_distance(_envelope(s.pins), d.source).max() < 1e-9


def test_a_curved_source_too_short_for_its_units_is_refused_naming_file_and_key(tmp_path):
    from scissorfab.errors import TopologyError
    from scissorfab.pipeline import construct_design

    path = tmp_path / "short-arc.toml"
    # 9 units 26 mm apart need 234 mm along the curve; this arc is 182.5 mm long
    path.write_text(ZIGZAG_DESIGN.replace("points = [[0, 0], [300, 0]]",
                                          "points = [[0, 0], [40, 30], [80, 40], "
                                          "[120, 30], [160, 0]]")
                    .replace("u0 = 200.0", "units_per_edge = 3")
                    .replace("arm_width = 12.0", "arm_width = 20.0"))
    d = read_design(path)
    with pytest.raises(TopologyError, match=rf"^{re.escape(str(path))}: topology."
                       r"units_per_edge: 9 units .* need a source polyline 234 mm long "
                       r"\(along the curve\), it is 182.5 mm$") as err:
        construct_design(d)
    assert "\n" not in str(err.value)


# the line -> zigzag pair on the paper's construction: three optimiser iterations leave
# its straight arms 10 % of the line's diagonal off the line at t = 0 (refused, 10 s)
PAPER_ZIGZAG = (ZIGZAG_DESIGN.replace('method = "line-chain"\nu0 = 200.0\nratio = 2.5\n', "")
                .replace("[optimize]\n", "[optimize]\nmax_iterations = 3\n"))


@pytest.mark.slow
def test_an_open_pair_refused_straight_on_the_paper_construction_builds_as_a_line_chain(
        tmp_path):
    from scissorfab import pipeline
    from scissorfab.io.design_file import parse_design
    from scissorfab.line_chains import falls_back_to_line_chain

    d = parse_design(PAPER_ZIGZAG)
    assert d.topology["method"] == "scissor"
    # the paper's construction alone refuses it ...
    paper_only = pipeline.design_structure.__wrapped__
    with pytest.raises(pipeline.BuildError, match=r'with straight arms it deploys into '
                       r'another shape\): set \[topology\] method = "line-chain", '):
        paper_only(d)
    # ... and the pipeline's design step is that step wrapped, once
    wrapped = pipeline.design_structure
    assert falls_back_to_line_chain(wrapped) is wrapped
    out = tmp_path / "zigzag"
    # (at the default u0 two pairs of its 12 mm slats touch near t = 0, by 0.5-2.6 mm)
    result = pipeline.build(d, out=out, pictures=False, allow_collisions=True)
    s = result.structure
    assert result.outcome.construction.correspondence is None            # a line chain
    assert any("built as a line chain" in m for m in result.outcome.messages)
    assert s.n_units == 3 and all(s.arm(k).is_straight() for k in range(s.n_arms))
    assert s.metrics["E_shape"] < 1e-6 and s.metrics["D_max"] < 1e-6
    report = json.loads((out / "report.json").read_text())
    assert any("built as a line chain" in m for m in report["messages"])
    assert (out / "cutlist.dxf").exists()


def test_only_open_straight_armed_pairs_on_the_paper_construction_fall_back():
    from dataclasses import replace

    from scissorfab.io.design_file import parse_design
    from scissorfab.line_chains import as_line_chain

    d = parse_design(PAPER_ZIGZAG)
    assert as_line_chain(d).topology["method"] == "line-chain"
    assert as_line_chain(as_line_chain(d)) is None                      # already a chain
    assert as_line_chain(replace(d, optimize={**d.optimize, "straight_arms": False})) is None
    closed = Curve(np.array([[0.0, 0.0], [300.0, 0.0], [300.0, 300.0]]), True)
    assert as_line_chain(replace(d, target=closed)) is None
