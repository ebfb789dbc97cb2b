"""Topology construction (paper §5): joint units, parallel units, corners, feasibility."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scissorfab.core.model import shapes
from scissorfab.core.model.bars import EXACT_DEFLECTION
from scissorfab.core.model.geometry import Curve, cross2
from scissorfab.core.construction.joint_units import joint_unit_pins, solve_joint_units
from scissorfab.core.model.metrics import coverage, e_shape, shape_error
from scissorfab.core.construction.parallel_units import parallel_pins, solve_parallel
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.construction.topology import construct
from scissorfab.core.model.units import unit_kinds
from scissorfab.errors import TopologyError


def _dims(p):
    """Beams, chord and bend (signed area) of arms (..., 3, 2)."""
    l, o, r = p[..., 0, :], p[..., 1, :], p[..., 2, :]
    return np.stack([np.linalg.norm(l - o, axis=-1), np.linalg.norm(r - o, axis=-1),
                     np.linalg.norm(l - r, axis=-1), cross2(o - l, r - l)], axis=-1)


def _frame_pins(sol, theta0, theta1, u0, u1):
    j = len(sol.e0)
    t_hat, m_hat = np.tile([1.0, 0.0], (j, 1)), np.tile([0.0, 1.0], (j, 1))
    p0 = joint_unit_pins(np.zeros((j, 2)), t_hat, m_hat, sol.e0, np.full(j, u0), theta0, sol.z0)
    p1 = joint_unit_pins(np.zeros((j, 2)), t_hat, m_hat, sol.e1, np.full(j, u1), theta1, sol.z1)
    return p0, p1


angles = st.floats(-1.45, 1.45)


@settings(max_examples=200, deadline=None)
@given(angles, angles, st.floats(0.5, 1.5))
def test_joint_unit_solves_the_four_equations_and_keeps_its_arms(theta0, theta1, e0):
    u0, u1 = 10.0, 5.0
    sol = solve_joint_units(u0, u1, np.array([e0 * u0]), np.array([theta0]), np.array([theta1]))
    if not sol.ok[0]:
        return
    p0, p1 = _frame_pins(sol, np.array([theta0]), np.array([theta1]), u0, u1)
    d0, d1 = _dims(p0[0]), _dims(p1[0])
    # the four equations: b1l = b2r in both states, b1l and b1r the same in both states
    assert abs(d0[0, 0] - d0[1, 1]) < 1e-9 and abs(d1[0, 0] - d1[1, 1]) < 1e-9
    assert np.allclose(d0[:, :3], d1[:, :3], atol=1e-9)
    # ... and the arm keeps its bend (no mirror image), so a rigid motion maps it
    assert np.allclose(d0[:, 3], d1[:, 3], atol=1e-9)
    # both unit lines have length u in each state (a symmetric unit)
    for p, u in ((p0[0], u0), (p1[0], u1)):
        assert abs(np.linalg.norm(p[0, 0] - p[1, 0]) - u) < 1e-9
        assert abs(np.linalg.norm(p[0, 2] - p[1, 2]) - u) < 1e-9
    # the unit keeps its handedness
    def hand(p):
        return cross2(p[0, 0] - p[0, 1], p[1, 0] - p[1, 1])
    assert hand(p0[0]) * hand(p1[0]) > 0


def test_joint_unit_top_side_at_t1_is_eq9_as_corrected():
    u0, u1, e0, t0, t1 = 10.0, 5.0, 8.0, 0.6, -0.4
    sol = solve_joint_units(u0, u1, np.array([e0]), np.array([t0]), np.array([t1]))
    d2 = (u0 * math.cos(t0 / 2)) ** 2 + (e0 - u0 * math.sin(t0 / 2)) ** 2      # Eq. 8
    # docs/paper-notes.md §2
    e1 = math.sqrt(d2 - (u1 * math.cos(t1 / 2)) ** 2) + u1 * math.sin(t1 / 2)
    assert sol.ok[0] and math.isclose(sol.e1[0], e1, rel_tol=1e-12)
    assert math.isclose(sol.d[0], math.sqrt(d2), rel_tol=1e-12)


def test_joint_unit_says_why_it_cannot_turn_that_far():
    # a sharp convex corner at t = 0 that must become a deep reflex one
    sol = solve_joint_units(10.0, 5.0, np.array([10.0]), np.array([1.5]), np.array([-1.4]))
    assert not sol.ok[0] and "flip" in sol.why(0)


@pytest.mark.parametrize("n_ideal", [1.6, 2.4, 3.5, 7.2])
def test_transition_units_solve_eq10_and_deploy_as_parallel_units(n_ideal):
    u0, u1 = 8.0, 4.0
    span0 = 40.0
    span1 = math.sqrt(span0 ** 2 + n_ideal ** 2 * (u0 ** 2 - u1 ** 2))
    par = solve_parallel(np.array([span0]), np.array([span1]), u0, u1)
    a, b, n = par.a[0], par.b[0], int(par.count[0])
    assert math.isclose(par.ideal[0], n_ideal, rel_tol=1e-12)
    assert n >= 2 and abs(n - n_ideal) < 1.0
    d, nrm = np.array([1.0, 0.0]), np.array([0.0, -1.0])
    pins = []
    for phi, u, span in ((par.phi0[0], u0, span0), (par.phi1[0], u1, span1)):
        # docs/paper-notes.md §5: u = 2 a cos(phi), L = 2 a sin(phi) + 2 (n - 1) b sin(phi)
        assert math.isclose(2 * a * math.cos(phi), u, rel_tol=1e-12)
        assert math.isclose(2 * a * math.sin(phi) + 2 * (n - 1) * b * math.sin(phi), span,
                            rel_tol=1e-12)
        p = parallel_pins(np.zeros(2), d, nrm, a=a, b=b, phi=phi, count=n)
        pins.append(p)
        # end lines of length u, the span measured between them, middle lines 2 b cos(phi)
        assert math.isclose(np.linalg.norm(p[0, 0, 0] - p[0, 1, 0]), u, rel_tol=1e-12)
        assert math.isclose(np.linalg.norm(p[-1, 0, 2] - p[-1, 1, 2]), u, rel_tol=1e-12)
        assert math.isclose(p[-1, 0, 2, 0] - p[0, 0, 0, 0], span, rel_tol=1e-12)
        if n > 2:
            assert math.isclose(np.linalg.norm(p[1, 0, 0] - p[1, 1, 0]), 2 * b * math.cos(phi),
                                rel_tol=1e-12)
    p0, p1 = pins
    assert np.allclose(_dims(p0), _dims(p1), atol=1e-9)          # rigid arms
    from scissorfab.core.model.structure import Arm, ScissorUnit
    for unit in p0:
        kinds = unit_kinds(ScissorUnit(Arm(*unit[0]), Arm(*unit[1])))
        assert "parallel" in kinds


def _deploys_exactly(con, samples=41):
    dep = simulate(con.structure, samples=samples)
    assert dep.success and not dep.locks, dep.message
    assert dep.D_max <= EXACT_DEFLECTION
    p1 = dep.arm_pins(con.structure.pins, len(dep.times) - 1)
    assert np.abs(p1 - con.pins_t1).max() < 1e-6
    return dep


def _corner_thetas(con):
    """Signed angle between the unit lines of every unit, at t = 0 and t = 1."""
    s = con.structure
    u = s.topology.units
    out = []
    for p in (s.pins, con.pins_t1):
        left = p[u[:, 1], 0] - p[u[:, 0], 0]
        right = p[u[:, 0], 2] - p[u[:, 1], 2]
        out.append(np.arctan2(cross2(left, right), np.einsum("ij,ij->i", left, right)))
    return out


def test_reflex_vertex_on_the_body_side_works():
    # An open "V": built with the body on either side, one of them sees a reflex corner.
    src = Curve(np.array([[0.0, 0.0], [40.0, 30.0], [80.0, 0.0]]), False)
    tgt = Curve(np.array([[0.0, 0.0], [90.0, 50.0], [180.0, 0.0]]), False)
    signs = set()
    for side in ("right", "left"):
        con = construct(src, tgt, side=side)
        _deploys_exactly(con)
        th0, _ = _corner_thetas(con)
        signs.add(np.sign(th0[np.argmax(np.abs(th0))]))
        # the vertex keeps an envelope pin close to it in both states
        env0 = con.structure.pins.reshape(-1, 2)[con.structure.topology.envelope]
        assert np.linalg.norm(env0 - [40.0, 30.0], axis=1).min() < con.u0
    assert signs == {-1.0, 1.0}


def test_convex_to_concave_change_deploys_exactly():
    src = Curve(np.array([[0.0, 0.0], [40.0, 0.0], [70.0, 30.0]]), False)      # turns left
    tgt = Curve(np.array([[0.0, 0.0], [90.0, 0.0], [160.0, -60.0]]), False)    # turns right
    con = construct(src, tgt, correspondence=[[0, 0], [1, 1], [2, 2]])
    _deploys_exactly(con)
    th0, th1 = _corner_thetas(con)
    flips = np.sign(th0) * np.sign(th1) < 0
    assert flips.any() and np.abs(th0[flips]).max() > 0.3 and np.abs(th1[flips]).max() > 0.3


def test_closed_reflex_and_concave_change_closes_at_both_ends():
    # a house whose roof apex (convex) becomes a notch (reflex) of a bigger square
    house = Curve(np.array([[0.0, 0.0], [60.0, 0.0], [60.0, 50.0], [30.0, 70.0],
                            [0.0, 50.0]]), True)
    notch = Curve(np.array([[0.0, 0.0], [130.0, 0.0], [130.0, 130.0], [65.0, 100.0],
                            [0.0, 130.0]]), True)
    con = construct(house, notch, correspondence=[[k, k] for k in range(5)])
    th0, th1 = _corner_thetas(con)
    assert (np.sign(th0) * np.sign(th1) < 0).any()
    dep = simulate(con.structure, samples=21)
    assert not dep.locks, dep.message
    assert dep.deflections[0].max() <= EXACT_DEFLECTION
    assert dep.deflections[-1].max() <= EXACT_DEFLECTION


def test_structure_layout_anchor_layers_and_envelope_order():
    src = Curve(np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 20.0]]), False)
    con = construct(src, shapes.arc(100.0, 2.0, n=5))
    s = con.structure
    top = s.topology
    first = top.units[0]
    assert list(top.anchor) == [3 * first[0], 3 * first[1]]        # X11's left unit line
    assert set(top.layers[k] for k in top.units[:, 0]) == {"top"}
    assert set(top.layers[k] for k in top.units[:, 1]) == {"bottom"}
    for pins, curve in ((s.pins, s.source), (con.pins_t1, s.target)):
        env = pins.reshape(-1, 2)[top.envelope]
        # arc length of each envelope pin's nearest point on the curve increases
        dense = curve.sample(curve.length / 4000)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
        nearest = np.argmin(np.linalg.norm(env[:, None] - dense[None], axis=2), axis=1)
        assert np.all(np.diff(arc[nearest]) >= -1e-9)


def test_too_small_target_is_scaled_to_the_smallest_feasible_size():
    src = shapes.regular_polygon(6, 60.0)
    small = shapes.regular_polygon(6, 50.0)      # every target edge shorter than its source edge
    con = construct(src, small)
    assert con.target_scale > 60.0 / 50.0
    assert any("scaled by" in m for m in con.messages)
    assert np.all(con.target.edge_lengths > con.source.edge_lengths)
    dep = simulate(con.structure, samples=21)
    assert dep.deflections[-1].max() <= EXACT_DEFLECTION
    # smallest for these unit lines: a touch smaller is refused, a touch larger needs none
    opts = {"u0": 5.0, "e0": 5.0, "side": "right"}
    scale = construct(src, small, **opts).target_scale
    lo = Curve(small.points * scale * (1 - 1e-4), True)
    hi = Curve(small.points * scale * (1 + 1e-4), True)
    with pytest.raises(TopologyError, match="too short to deploy"):
        construct(src, lo, scale_target=False, **opts)
    assert construct(src, hi, scale_target=False, **opts).target_scale == 1.0


def test_impossible_feasibility_names_the_edge_and_the_shortfall():
    src = Curve(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]]), True)
    tgt = Curve(src.points * 0.9, True)
    with pytest.raises(TopologyError, match=r"edge \d+ \(matched vertex \d+ to \d+\): the target "
                                            r"edge is too short.*scale the target up by \d"):
        construct(src, tgt, scale_target=False)


def test_source_edge_too_short_for_the_given_units_says_by_how_much():
    src = Curve(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 8.0], [0.0, 8.0]]), True)
    with pytest.raises(TopologyError, match=r"edge \d+ .*source edge \(8 mm\) is [\d.]+ mm too "
                                            r"short for the joint units"):
        construct(src, Curve(src.points * 2.0, True), u0=10.0)


@pytest.mark.parametrize("kw, key", [({"ratio": 1.0}, "ratio"), ({"ratio": float("nan")}, "ratio"),
                                     ({"u0": -1.0}, "u0"), ({"e0": 0.0}, "e0"),
                                     ({"side": "up"}, "side"), ({"anchor": -2}, "anchor")])
def test_bad_options_are_refused_naming_the_option(kw, key):
    sq = shapes.regular_polygon(4, 50.0)
    with pytest.raises(TopologyError, match=rf"^{key}:"):
        construct(sq, Curve(sq.points * 2, True), **kw)


def test_defaults_follow_the_paper_when_the_envelope_allows():
    # big shapes with short edges: 0.2 x shortest source edge already follows both shapes
    src = shapes.circle(100.0, n=24)
    con = construct(src, shapes.circle(200.0, n=24))
    assert math.isclose(con.u0, 0.2 * src.edge_lengths.min(), rel_tol=1e-9)
    assert math.isclose(con.u1, con.u0 / 2, rel_tol=1e-12)
    assert np.allclose(con.e0, con.u0)


def test_metrics_shape_error_is_the_mean_and_coverage_sees_a_missing_part():
    con = construct(Curve(np.array([[0.0, 0.0], [60.0, 0.0], [120.0, 0.0]]), False),
                    Curve(np.array([[0.0, 0.0], [100.0, 80.0], [200.0, 0.0]]), False))
    s = con.structure
    env = s.pins.reshape(-1, 2)[s.topology.envelope]
    from scissorfab.core.model.geometry import point_polyline_distance
    assert math.isclose(shape_error(s, s.pins, s.source),
                        point_polyline_distance(env, s.source).mean(), rel_tol=1e-12)
    total, d0, d1 = e_shape(s, s.pins, con.pins_t1)
    assert math.isclose(total, d0 + d1) and d1 == shape_error(s, con.pins_t1, s.target)
    longer = Curve(np.array([[0.0, 0.0], [120.0, 0.0], [240.0, 0.0]]), False)
    assert coverage(s, s.pins, s.source) < 1.0
    assert math.isclose(coverage(s, s.pins, longer), 120.0, rel_tol=1e-3)


def test_dense_curves_are_simplified_and_measured_against_the_users_shapes():
    src, tgt = shapes.ellipse(80.0, 50.0, n=240), shapes.circle(180.0, n=300)
    con = construct(src, tgt)
    assert any(m.startswith("source simplified from 240") for m in con.messages)
    assert any(m.startswith("target simplified from 300") for m in con.messages)
    s = con.structure
    np.testing.assert_array_equal(s.source.points, src.points)   # the user's shape
    assert len(s.target.points) == 300 and con.target_scale == 1.0
    assert len(con.source.points) < 240                          # the matched curve as used
    assert con.quality["coverage_ratio"] <= 0.025 and con.quality["shape_ratio"] <= 0.01
    assert coverage(s, s.pins, src) <= 0.025 * src.diagonal


def test_manual_correspondence_keeps_every_vertex():
    src = shapes.circle(50.0, n=40)
    tgt = shapes.circle(100.0, n=40)
    con = construct(src, tgt, correspondence=[[k, k] for k in range(40)])
    assert not any("simplified" in m for m in con.messages)
    assert len(con.source.points) == 40


@pytest.mark.parametrize("closed_target", [True, False])
def test_open_closed_pairs_have_both_end_lines_meet_on_the_closed_curve(closed_target):
    line = Curve(np.array([[0.0, 0.0], [40.0, 0.0], [80.0, 0.0], [120.0, 0.0]]), False)
    ring = shapes.star(5, 120.0, 60.0)
    con = construct(line, ring) if closed_target else construct(Curve(ring.points / 3, True),
                                                                 line)
    s = con.structure
    assert not s.closed
    pins = con.pins_t1 if closed_target else s.pins         # the state on the closed curve
    u = s.topology.units
    # the first unit's left line and the last unit's right line are one line there
    assert np.linalg.norm(pins[u[0, 0], 0] - pins[u[-1, 1], 2]) < 1e-9
    assert np.linalg.norm(pins[u[0, 1], 0] - pins[u[-1, 0], 2]) < 1e-9
    _deploys_exactly(con, samples=21)
