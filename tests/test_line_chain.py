"""Straight-arm chains from a line to an open polyline (core/line_chain.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize._numdiff import approx_derivative

from scissorfab.core import line_chain as lc
from scissorfab.core.geometry import Curve
from scissorfab.core.line_chain import construct_line_chain, is_straight_line
from scissorfab.core.optimize import measure
from scissorfab.core.separation import deployed_pins
from scissorfab.core.simulate import simulate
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
    ({"source": Curve(np.array([[0.0, 0.0], [100.0, 30.0], [300.0, 0.0]]), False)}, "source"),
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
