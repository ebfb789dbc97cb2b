"""Hypothesis strategies for shapes nobody drew: random simple polygons and polylines.

* :func:`simple_polygons` — closed, star-shaped about a random centre: vertices at strictly
  increasing angles with random radii, so the polygon is simple by construction; convex
  and deeply concave ones both come out.
* :func:`simple_polylines` — open: a random walk with random turns (up to 140 degrees
  either way) and edge lengths, kept when it does not cross itself.
* :func:`shape_pairs` — a source and a target of either kind, the target 1.2 to 2.5 times
  larger (by default), randomly placed and turned.

By default every shape has 3 to 12 vertices (an open one at least 3 too, so that it bends),
no edge shorter than ``MIN_EDGE`` (4 %) of its bounding-box diagonal and no corner sharper
than ``MIN_CORNER`` (12 degrees): simple with a margin, as a user's drawing would be, so a
failure is the construction's and not a rounding accident. Every bound is a parameter, for
wilder profiles.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from scissorfab.core.model.geometry import Curve

__all__ = ["place_curve", "simple_polygons", "simple_polylines", "simple_curves", "shape_pairs",
           "MIN_EDGE", "MIN_CORNER"]

MIN_EDGE = 0.04          # fraction of the bounding-box diagonal
MIN_CORNER = math.radians(12)

_unit = st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False)


def _well_shaped(points: np.ndarray, closed: bool, min_edge: float, min_corner: float) -> bool:
    curve = Curve(points, closed)
    if curve.problems():
        return False
    if curve.edge_lengths.min() < min_edge * curve.diagonal:
        return False
    p = points
    if closed:
        d_in, d_out = p - np.roll(p, 1, axis=0), np.roll(p, -1, axis=0) - p
    else:
        d_in, d_out = p[1:-1] - p[:-2], p[2:] - p[1:-1]
    cos = np.einsum("ij,ij->i", -d_in, d_out) / (np.linalg.norm(d_in, axis=1)
                                                  * np.linalg.norm(d_out, axis=1))
    corner = np.arccos(np.clip(cos, -1.0, 1.0))   # interior angle at each vertex
    return bool(corner.size == 0 or corner.min() >= min_corner)


def place_curve(points: np.ndarray, size: float, turn: float, shift) -> np.ndarray:
    """Scale to bounding-box diagonal ``size``, turn and move."""
    p = points - points.mean(axis=0)
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    c, s = math.cos(turn), math.sin(turn)
    p = (p * (size / diag)) @ np.array([[c, s], [-s, c]])
    return p + np.asarray(shift, float)


@st.composite
def simple_polygons(draw, *, min_vertices: int = 3, max_vertices: int = 12,
                    size: float = 100.0, min_edge: float = MIN_EDGE,
                    min_corner: float = MIN_CORNER) -> Curve:
    """A closed simple polygon (star-shaped) of bounding-box diagonal ``size`` mm."""
    n = draw(st.integers(min_vertices, max_vertices))
    gaps = np.array(draw(st.lists(st.floats(0.25, 1.0), min_size=n, max_size=n)))
    angles = np.cumsum(gaps / gaps.sum() * 2 * math.pi)
    radii = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n)))
    pts = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    pts = place_curve(pts, size, draw(_unit) * 2 * math.pi, (draw(_unit) * 50, draw(_unit) * 50))
    assume(_well_shaped(pts, True, min_edge, min_corner))
    return Curve(pts, closed=True)


@st.composite
def simple_polylines(draw, *, min_vertices: int = 3, max_vertices: int = 12,
                     size: float = 100.0, min_edge: float = MIN_EDGE,
                     min_corner: float = MIN_CORNER) -> Curve:
    """An open simple polyline of bounding-box diagonal ``size`` mm."""
    n = draw(st.integers(min_vertices, max_vertices))
    turns = np.radians(draw(st.lists(st.floats(-140.0, 140.0), min_size=n - 2,
                                     max_size=n - 2)))
    lengths = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=n - 1, max_size=n - 1)))
    heading = np.concatenate([[0.0], np.cumsum(turns)])
    steps = lengths[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    pts = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    pts = place_curve(pts, size, draw(_unit) * 2 * math.pi, (draw(_unit) * 50, draw(_unit) * 50))
    assume(_well_shaped(pts, False, min_edge, min_corner))
    return Curve(pts, closed=False)


def simple_curves(*, closed: bool | None = None, size: float = 100.0, **kw):
    """Either kind of curve (or the one asked for)."""
    if closed is True:
        return simple_polygons(size=size, **kw)
    if closed is False:
        return simple_polylines(size=size, **kw)
    return st.one_of(simple_polygons(size=size, **kw), simple_polylines(size=size, **kw))


@st.composite
def shape_pairs(draw, *, source_closed: bool | None = None, target_closed: bool | None = None,
                grow=(1.2, 2.5), **shape) -> tuple:
    """(source, target): the target ``grow`` times the source's size (bounding boxes).

    ``shape`` passes ``min_vertices``, ``max_vertices``, ``min_edge``, ``min_corner``.
    """
    source = draw(simple_curves(closed=source_closed, size=100.0, **shape))
    factor = draw(st.floats(*grow))
    target = draw(simple_curves(closed=target_closed, size=100.0 * factor, **shape))
    return source, target
