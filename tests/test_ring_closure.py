"""Constructed structures close: every connection meets at t = 0 and t = 1 (issue 3's bar).

The axis of every segment is tilted so that the envelope pins where its two joint units
end lie on one line along it (``segments.solve_axes``). Next to a sharp reflex joint on a
short edge that tilt equation is nearly an oscillation for plain fixed-point iteration;
what was left of it became a gap of a few micrometres between a segment's last parallel
unit and its last joint unit (duck -> bird and mushroom -> heart, and the quadrilateral
below, cut from the duck).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scissorfab.core.construction import construct_once
from scissorfab.core.model.geometry import Curve, cross2
from scissorfab.core.construction.segments import edge_frames, pin_offsets, solve_axes
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.construction.topology import construct
from scissorfab.errors import TopologyError
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import construct_design
from design_tools import paper_design
from strategies import simple_polygons

DESIGNS = Path(__file__).resolve().parent.parent / "designs"
ROUND_OFF = 1e-9  # mm

# Duck -> bird vertices 14, 0, 1, 9: the bill's sharp reflex corner next to a 42.6 mm edge.
DUCK_QUAD = (np.array([[411.470, 149.463], [483.338, 190.925], [441.876, 200.599],
                       [226.746, 45.844]]),
             np.array([[522.245, 243.715], [651.563, 300.913], [552.088, 338.216],
                       [159.161, -22.382]]))


def _gaps(structure, pins):
    flat = pins.reshape(-1, 2)
    c = structure.topology.connections
    return np.linalg.norm(flat[c[:, 0]] - flat[c[:, 1]], axis=1)


def _quad():
    src, tgt = DUCK_QUAD
    return construct(Curve(src, True), Curve(tgt, True),
                     correspondence=[(i, i) for i in range(4)], u0=17.03, e0=12.77)


def test_closed_quadrilateral_with_a_sharp_reflex_joint_closes_in_both_states():
    con = _quad()
    s = con.structure
    assert s.topology.closed
    assert _gaps(s, s.pins).max() <= ROUND_OFF
    assert _gaps(s, con.pins_t1).max() <= ROUND_OFF
    # ... so the simulator, driven by the anchor alone, reproduces both constructed states.
    dep = simulate(s, times=[0.0, 1.0])
    assert dep.success
    assert dep.deflections[0].max() <= ROUND_OFF and dep.deflections[-1].max() <= ROUND_OFF
    assert np.abs(dep.arm_pins(s.pins, 0) - s.pins).max() <= ROUND_OFF
    assert np.abs(dep.arm_pins(s.pins, 1) - con.pins_t1).max() <= 1e-6


@pytest.mark.parametrize("name", ["duck-bird", "mushroom-heart"])
def test_paper_rings_that_left_a_gap_now_close_as_constructed(name):
    d = read_design(DESIGNS / f"{name}.toml")
    top = d.topology
    con = construct(d.source, d.target, correspondence=top["correspondence"],
                    u0=top["u0"], e0=top["e0"], ratio=top["ratio"])
    assert con.structure.topology.closed
    assert _gaps(con.structure, con.structure.pins).max() <= ROUND_OFF
    assert _gaps(con.structure, con.pins_t1).max() <= ROUND_OFF


@settings(max_examples=150, deadline=None)
@given(simple_polygons(), st.floats(0.1, 0.45))
def test_segment_axes_meet_their_joint_units_or_are_refused(polygon, fraction):
    """Q_b lies on the axis through Q_a (to round-off), or the segment has span <= 0."""
    frames = edge_frames(polygon.points, closed=True, loop=False)
    m = len(frames.d)
    e = np.full(m, fraction * frames.lengths.min())
    s = pin_offsets(frames, e, e, closed=True, loop=False)
    pins = polygon.points + s[:, None] * frames.b
    axes = solve_axes(frames, pins, lambda a, b: (e, e), closed=True)
    gap = axes.q_b - axes.q_a
    lateral = np.abs(cross2(axes.d, gap))
    usable = axes.span > 0
    assert np.all(lateral[usable] <= ROUND_OFF)
    assert np.all(axes.miss[usable] <= ROUND_OFF)
    assert np.all(np.abs(axes.tilt[usable]) < math.pi / 3)


def test_constructed_pins_that_do_not_meet_are_refused(monkeypatch):
    """A construction that leaves two connections apart says so rather than deploying."""
    original = construct_once.segment_pins

    def shifted(*args, **kwargs):
        out = original(*args, **kwargs)
        if kwargs.get("state") == 0:
            out[1] = out[1].copy()
            out[1][2] += np.array([1e-3, 0.0])    # one unit of edge 1 moved by 1 um
        return out

    monkeypatch.setattr(construct_once, "segment_pins", shifted)
    with pytest.raises(TopologyError, match=r"edge 1 .*apart at t = 0"):
        _quad()


def test_round_off_in_a_nearly_flat_joint_unit_is_not_called_a_defect():
    # e0 half the shortest source edge puts the joint units at the edge of fitting; the
    # tilt solve there leaves connections about 3e-9 mm apart (1e-11 of the extent),
    # far below the micrometres of a real construction defect.
    design = paper_design("line_star_shelf", scissor=True, diagonal=787.0, shrink=0.5,
                          u0=3.0, e0=0.5, ratio=3.0, at=(0.0, 0.0))
    structure = construct_design(design).structure
    assert structure.n_units == 40
