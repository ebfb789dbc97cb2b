"""Clearance of wooden slats: square-ended arms are rectangles, not capsules.

A square end reaches half an arm width past its end pin across the whole width, so its
corners stick out of the rounded outline the print check assumes. The check must find
every pair whose rectangles overlap; this test decides overlap independently, by the
separating-axis theorem on the two rectangles at the reported time.
"""

from __future__ import annotations

import numpy as np

from scissorfab.core.model.examples import hoberman_ring
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.fab.clearance import check_clearance, segment_distances
from scissorfab.fab.params import FabricationParams

WIDTH = 5.0


def _params(square: bool) -> FabricationParams:
    return FabricationParams(process="wood", arm_width=WIDTH, thickness=6.0, pin_kind="m3",
                             pin_diameter=3.0, hole_clearance=0.2, square_ends=square)


def _rectangle(pins: np.ndarray) -> np.ndarray:
    """Corners of a straight slat l-o-r with square ends; shape (4, 2)."""
    l, _, r = pins
    d = (r - l) / np.linalg.norm(r - l)
    n = np.array([-d[1], d[0]]) * WIDTH / 2
    a, b = l - d * WIDTH / 2, r + d * WIDTH / 2
    return np.array([a - n, b - n, b + n, a + n])


def _overlap(p: np.ndarray, q: np.ndarray) -> float:
    """Least penetration of two convex polygons over their edge normals (> 0: overlap)."""
    depth = np.inf
    for poly in (p, q):
        edges = np.roll(poly, -1, axis=0) - poly
        for nx, ny in np.stack([-edges[:, 1], edges[:, 0]], 1):
            axis = np.array([nx, ny]) / np.hypot(nx, ny)
            a, b = p @ axis, q @ axis
            depth = min(depth, min(a.max(), b.max()) - max(a.min(), b.min()))
    return depth


def test_square_ends_find_the_corner_overlaps_rounded_ends_do_not_have():
    ring = hoberman_ring(12, straight=True)
    rounded = check_clearance(ring, _params(False), samples=21)
    square = check_clearance(ring, _params(True), samples=21)
    pairs = {(c.a, c.b) for c in rounded.collisions}
    extra = [c for c in square.collisions if (c.a, c.b) not in pairs]
    assert pairs <= {(c.a, c.b) for c in square.collisions}
    assert extra and square.min_gap <= rounded.min_gap
    ids = ring.topology.ids
    arm_extra = [c for c in extra if c.kind == "arm-arm"]
    assert arm_extra
    for c in arm_extra:
        a, b = ids.index(c.a), ids.index(c.b)
        dep = simulate(ring, times=[0.0, c.t] if c.t > 0 else [0.0])
        pins = dep.arm_pins(ring.pins, len(dep.times) - 1)
        # the rectangles overlap: a real collision of square-ended slats ...
        assert _overlap(_rectangle(pins[a]), _rectangle(pins[b])) > 1e-6
        # ... that the capsules about l-r (rounded ends) do not have
        gap = segment_distances(pins[a, 0], pins[a, 2], pins[b, 0], pins[b, 2]) - WIDTH
        assert gap >= -1e-9


def test_square_end_pairs_that_clear_are_not_reported():
    """Every reported pair's rectangles overlap at its first time (no false alarm from
    the conservative sweep past the ends)."""
    ring = hoberman_ring(12, straight=True)
    square = check_clearance(ring, _params(True), samples=21)
    ids = ring.topology.ids
    for c in square.collisions:
        if c.kind != "arm-arm":
            continue
        a, b = ids.index(c.a), ids.index(c.b)
        dep = simulate(ring, times=[0.0, c.t] if c.t > 0 else [0.0])
        pins = dep.arm_pins(ring.pins, len(dep.times) - 1)
        assert _overlap(_rectangle(pins[a]), _rectangle(pins[b])) > 0
