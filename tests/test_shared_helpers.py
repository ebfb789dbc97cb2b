"""The geometry and grouping helpers the package shares: closed Douglas-Peucker, the curve
check's structured crossing, the greedy clusterer, and the catalogue's hardware labels."""

from __future__ import annotations

import numpy as np

from scissorfab.core.construction.correspondence import simplify
from scissorfab.core.model.geometry import (Curve, CurveIssue, curve_issue, curve_problems,
                                            douglas_peucker_closed)
from scissorfab.core.optimisation.sharing import greedy_clusters
from scissorfab.fab.hardware import COUNTERSUNK_SCREW, M2, M3
from scissorfab.io.svg import simplify_polyline

# A 100 mm square with a collinear point in the middle of every side, starting mid-side.
SQUARE = np.array([[50.0, 0.0], [100.0, 0.0], [100.0, 50.0], [100.0, 100.0], [50.0, 100.0],
                   [0.0, 100.0], [0.0, 50.0], [0.0, 0.0]])


def test_closed_douglas_peucker_keeps_the_split_vertices_and_the_corners():
    kept = douglas_peucker_closed(SQUARE, 1e-6)
    # vertex 0 survives although it lies mid-side; the other midpoints go
    assert kept.tolist() == [0, 1, 3, 5, 7]
    # the SVG reader then drops vertex 0, which lies on the chord of its neighbours
    assert simplify_polyline(SQUARE, True, 1e-6).tolist() == SQUARE[[1, 3, 5, 7]].tolist()


def test_closed_douglas_peucker_of_one_repeated_point_keeps_vertex_zero():
    assert douglas_peucker_closed(np.zeros((5, 2)), 0.1).tolist() == [0]


def test_the_correspondence_keeps_the_corners_and_its_start_and_names_them():
    out, kept = simplify(Curve(SQUARE, True), 1e-6)
    assert kept.tolist() == [0, 1, 3, 5, 7]
    assert out.closed and np.array_equal(out.points, SQUARE[[0, 1, 3, 5, 7]])


def test_a_self_crossing_curve_names_its_edges_in_the_record_and_the_message():
    bow_tie = np.array([[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]])
    issue = curve_issue(bow_tie, True)
    assert issue == CurveIssue("edges 0 and 2 cross: the curve must be simple", (0, 2))
    assert curve_problems(bow_tie, True) == [issue.message]


def test_other_broken_rules_carry_no_edges_and_a_valid_curve_no_issue():
    issue = curve_issue(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]]), False)
    assert issue is not None and issue.edges is None
    assert issue.message.startswith("edge 0 (vertex 0 to 1) has zero length")
    assert curve_issue(SQUARE, True) is None and curve_problems(SQUARE, True) == []


def test_greedy_clusters_group_within_the_tolerance_numbered_by_first_row():
    coords = np.array([[5.0, 1.0], [1.0, 1.0], [5.05, 1.0], [1.08, 0.95], [9.0, 9.0]])
    labels, leaders = greedy_clusters(coords, 0.1)
    assert labels.tolist() == [0, 1, 0, 1, 2]
    # each group is opened by its lexicographically smallest row
    assert leaders.tolist() == [0, 1, 4]
    shuffled = [4, 2, 0, 3, 1]
    again, _ = greedy_clusters(coords[shuffled], 0.1)
    # the same partition whatever the order of the rows
    assert {frozenset(np.array(shuffled)[again == g]) for g in range(3)} == {
        frozenset(np.flatnonzero(labels == g)) for g in range(3)}


def test_greedy_clusters_never_join_rows_of_different_classes():
    coords = np.array([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    labels, leaders = greedy_clusters(coords, 0.5, classes=np.array([True, False, True]))
    assert labels.tolist() == [0, 1, 0]
    assert leaders.tolist() == [0, 1]


def test_hardware_labels_come_from_the_catalogue():
    assert M3.nut_label == "M3 nylon-insert lock nut, ISO 10511"
    assert M3.washer_label == "M3 flat washer 3.2 x 7 x 0.5, ISO 7089"
    assert M2.washer_label == "M2 flat washer 2.2 x 4.5 x 0.3, ISO 7092"
    assert M3.screw_label(16.0) == "M3 x 16 socket head cap screw, ISO 4762"
    assert M3.screw_label(8.0, kind=COUNTERSUNK_SCREW) == "M3 x 8 countersunk screw, ISO 10642"
