"""Vertex correspondence (paper §5): matched vertices, every offset, open <-> closed, manual."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from scissorfab.core.model import shapes
from scissorfab.core.construction.correspondence import correspond, turning_angles
from scissorfab.core.model.geometry import Curve, point_polyline_distance
from scissorfab.errors import TopologyError

from strategies import shape_pairs

SQUARE = Curve(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]]), True)


def _rolled(curve: Curve, k: int) -> Curve:
    return Curve(np.roll(curve.points, -k, axis=0), curve.closed)


def _check_matched(c, source: Curve, target: Curve):
    """Both matched polylines trace their curves and keep every original vertex once."""
    for pts, idx, curve, loop in ((c.source_points, c.source_index, source, c.source_loop),
                                  (c.target_points, c.target_index, target, c.target_loop)):
        assert len(pts) == c.n_vertices
        assert point_polyline_distance(pts, curve).max() < 1e-9
        orig = idx[idx >= 0]
        if loop:
            assert orig[0] == orig[-1]
            orig = orig[:-1]
        assert sorted(orig.tolist()) == list(range(len(curve.points)))
        np.testing.assert_allclose(pts[idx >= 0], curve.points[idx[idx >= 0]], atol=1e-9)
        # consecutive matched vertices are distinct and follow the curve in order
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert step.min() > 1e-9
        assert np.isclose(step.sum() + (np.linalg.norm(pts[0] - pts[-1]) if c.closed else 0.0),
                          curve.length, rtol=1e-9)


QUAD = Curve(np.array([[0.0, 0.0], [120.0, 0.0], [90.0, 60.0], [10.0, 80.0]]), True)


def test_quad_to_bigger_copy_from_any_start_matches_corner_to_corner():
    for k in range(4):
        target = _rolled(Curve(QUAD.points * 2.0 + 7.0, True), k)
        c = correspond(QUAD, target)
        assert c.closed and c.n_vertices == 4
        assert sorted(c.source_index.tolist()) == [0, 1, 2, 3]
        # source vertex i pairs with the target vertex at the same corner
        for i, j in c.pairs:
            np.testing.assert_allclose(target.points[j], QUAD.points[i] * 2.0 + 7.0)


def test_different_counts_insert_vertices_and_match_corners_to_corners():
    octagon = shapes.regular_polygon(8, 90.0, rotation=math.pi / 4)
    c = correspond(SQUARE, octagon)
    _check_matched(c, SQUARE, octagon)
    assert c.n_vertices == 8
    # all four square corners are anchors, each on an octagon vertex
    assert len(c.pairs) == 4 and sorted(c.pairs[:, 0].tolist()) == [0, 1, 2, 3]


def test_every_starting_offset_gives_the_same_matching():
    target = Curve(np.array([[0.0, 0.0], [150.0, -10.0], [200.0, 60.0], [160.0, 150.0],
                             [60.0, 170.0], [-20.0, 90.0]]), True)
    base = correspond(QUAD, target)
    base_pairs = {tuple(p) for p in base.pairs}
    for k in range(1, 6):
        c = correspond(QUAD, _rolled(target, k))
        shifted = {(int(i), int((j + k) % 6)) for i, j in c.pairs}
        assert shifted == base_pairs
        assert np.isclose(c.cost, base.cost)


def test_opposite_orientation_is_matched_the_same_way_round():
    star = shapes.star(5, 150.0, 70.0)
    cw = Curve(star.points[::-1], True)
    c = correspond(shapes.circle(80.0, n=10), cw)
    _check_matched(c, shapes.circle(80.0, n=10), cw)
    turn = turning_angles(c.target_points, True)
    src_turn = turning_angles(c.source_points, True)
    # the circle is counter-clockwise; the matched star must run the same way round
    assert turn.sum() > 0 and src_turn.sum() > 0


def test_open_source_closed_target_cuts_the_target_where_both_ends_meet():
    line = Curve(np.array([[0.0, 0.0], [40.0, 0.0], [80.0, 0.0], [120.0, 0.0]]), False)
    ring = shapes.circle(70.0, n=9)
    c = correspond(line, ring)
    assert not c.closed and c.target_loop and not c.source_loop
    _check_matched(c, line, ring)
    np.testing.assert_allclose(c.target_points[0], c.target_points[-1])
    assert c.source_index[0] == 0 and c.source_index[-1] == 3
    assert c.target.closed and len(c.target.points) == c.n_vertices - 1


def test_closed_source_open_target_is_the_mirror_case():
    ring = shapes.circle(30.0, n=7)
    line = Curve(np.array([[0.0, 0.0], [60.0, 10.0], [120.0, 0.0]]), False)
    c = correspond(ring, line)
    assert c.source_loop and not c.target_loop and not c.closed
    _check_matched(c, ring, line)
    assert c.target_index[0] == 0 and c.target_index[-1] == 2


def test_open_curves_match_end_to_end_in_the_given_order():
    a = Curve(np.array([[0.0, 0.0], [30.0, 20.0], [60.0, 0.0], [90.0, 20.0]]), False)
    b = Curve(np.array([[0.0, 0.0], [50.0, 50.0], [100.0, 0.0]]), False)
    c = correspond(a, b)
    assert c.source_index[0] == 0 and c.source_index[-1] == 3
    assert c.target_index[0] == 0 and c.target_index[-1] == 2


def test_a_corner_is_matched_to_the_corner_of_similar_turn():
    # source: straight, corner (90 deg left) at one third; target: many small steps and one
    # 90 degree left corner two thirds along
    src = Curve(np.array([[0.0, 0.0], [30.0, 0.0], [60.0, 0.0], [60.0, 60.0]]), False)
    tgt = Curve(np.array([[0.0, 0.0], [40.0, 2.0], [80.0, 0.0], [120.0, 0.0], [120.0, 100.0],
                          [121.0, 150.0]]), False)
    c = correspond(src, tgt)
    assert (2, 3) in {tuple(p) for p in c.pairs}


def test_manual_pairs_override_the_automatic_choice():
    octagon = shapes.regular_polygon(8, 90.0, rotation=math.pi / 4)
    pairs = [[0, 1], [1, 2], [2, 5], [3, 7]]
    c = correspond(SQUARE, octagon, correspondence=pairs)
    assert {tuple(p) for p in c.pairs} >= {(0, 1), (1, 2), (2, 5), (3, 7)}
    _check_matched(c, SQUARE, octagon)
    assert c.cost == 0.0


def test_manual_pairs_that_run_backwards_are_refused_with_the_vertex():
    octagon = shapes.regular_polygon(8, 90.0)
    with pytest.raises(TopologyError, match="run forwards"):
        correspond(SQUARE, octagon, correspondence=[[0, 0], [1, 5], [2, 3], [3, 7]])


def test_manual_pairs_out_of_range_are_refused():
    with pytest.raises(TopologyError, match=r"correspondence\[1\].*out of range"):
        correspond(SQUARE, SQUARE, correspondence=[[0, 0], [4, 1]])


def test_manual_open_pairs_must_keep_the_ends_together():
    a = Curve(np.array([[0.0, 0.0], [30.0, 20.0], [60.0, 0.0]]), False)
    with pytest.raises(TopologyError, match="end to end"):
        correspond(a, a, correspondence=[[0, 1], [1, 2]])


def test_manual_open_closed_needs_the_cut_vertex():
    line = Curve(np.array([[0.0, 0.0], [40.0, 0.0], [80.0, 0.0]]), False)
    ring = shapes.circle(40.0, n=6)
    with pytest.raises(TopologyError, match="where the closed curve is cut"):
        correspond(line, ring, correspondence=[[1, 3]])
    c = correspond(line, ring, correspondence=[[0, 2], [1, 5]])
    assert c.target_index[0] == 2 and c.target_index[-1] == 2


def test_an_invalid_curve_is_refused():
    bowtie = Curve(np.array([[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]]), True)
    with pytest.raises(TopologyError, match="source: edges"):
        correspond(bowtie, SQUARE)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.filter_too_much])
@given(shape_pairs())
def test_random_pairs_match_every_vertex_of_both_curves(pair):
    source, target = pair
    c = correspond(source, target)
    _check_matched(c, source, target)
    assert c.closed == (source.closed and target.closed)
    assert c.n_vertices >= max(len(source.points), len(target.points))


def test_one_douglas_peucker_serves_the_construction_and_the_svg_reader():
    """Ends kept, a vertex nearer the chord than the tolerance dropped, a corner kept; the
    SVG reader's simplification and the construction's give the same open polyline."""
    from scissorfab.core.construction.correspondence import simplify
    from scissorfab.core.model.geometry import Curve, douglas_peucker
    from scissorfab.io.svg import simplify_polyline

    pts = np.array([[0, 0], [5, 0.05], [10, 0], [10, 10], [10.04, 15], [10, 20.0]])
    assert douglas_peucker(pts, 0.1).tolist() == [0, 2, 5]
    assert douglas_peucker(pts, 0.01).tolist() == [0, 1, 2, 3, 4, 5]
    np.testing.assert_array_equal(simplify_polyline(pts, False, 0.1), pts[[0, 2, 5]])
    curve, kept = simplify(Curve(pts, False), 0.1)
    assert kept.tolist() == [0, 2, 5]
