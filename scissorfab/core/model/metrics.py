"""How well a structure's envelope follows its shapes (paper Eqs. 13-14), and coverage.

* :func:`shape_error` is Eq. 13: the mean of first-power distances from the envelope pins
  to the polygonal shape (docs/paper-notes.md §6).
* :func:`e_shape` is Eq. 14: its sum over the two end states.
* :func:`coverage` is the other direction: the largest distance from a point of the shape
  to the polyline through the envelope pins, so that a structure whose pins all sit on
  part of the shape cannot look perfect.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ...errors import Code, Problem, StructureError
from .geometry import Curve, point_polyline_distance
from .structure import Structure

__all__ = ["envelope_points", "envelope_curve", "shape_error", "e_shape", "coverage",
           "COVERAGE_SAMPLES"]

#: Points per curve (at least) at which :func:`coverage` measures the distance.
COVERAGE_SAMPLES = 2000
#: :func:`coverage` may exceed the exact distance by this fraction of the curve's diagonal.
COVERAGE_SLACK = 1e-4


def _check_pins(structure: Structure, arm_pins) -> np.ndarray:
    pins = np.asarray(arm_pins, dtype=float)
    if pins.shape != (structure.n_arms, 3, 2):
        raise StructureError(Problem("arm_pins", f"expected shape ({structure.n_arms}, 3, 2), "
                                                 f"got {pins.shape}", Code.VALUE))
    return pins


def envelope_points(structure: Structure, arm_pins) -> np.ndarray:
    """World positions of the envelope pins, in order along the curve; shape (E, 2)."""
    pins = _check_pins(structure, arm_pins)
    return pins.reshape(-1, 2)[structure.topology.envelope]


def envelope_curve(structure: Structure, arm_pins) -> Curve:
    """The polyline through the envelope pins (closed for a closed structure)."""
    return Curve(envelope_points(structure, arm_pins), closed=structure.closed)


def shape_error(structure: Structure, arm_pins, curve: Curve) -> float:
    """Eq. 13: mean distance from the envelope pins to ``curve`` (mm).

    Parameters
    ----------
    structure : Structure
    arm_pins : ndarray, shape (A, 3, 2)
        World pins of every arm in the state measured (for example
        ``Deployment.arm_pins(structure.pins, k)``).
    curve : Curve
        The shape of that state.
    """
    return float(point_polyline_distance(envelope_points(structure, arm_pins), curve).mean())


def e_shape(structure: Structure, pins_t0, pins_t1, *, source: Curve | None = None,
            target: Curve | None = None) -> tuple:
    """Eq. 14: ``(D0 + D1, D0, D1)`` with D of Eq. 13 at t = 0 and t = 1 (mm).

    ``source`` and ``target`` default to the structure's own.
    """
    source = structure.source if source is None else source
    target = structure.target if target is None else target
    if source is None or target is None:
        raise StructureError(Problem(
            "source/target", "the structure carries no shapes to compare with", Code.MISSING))
    d0 = shape_error(structure, pins_t0, source)
    d1 = shape_error(structure, pins_t1, target)
    return d0 + d1, d0, d1


def coverage(structure: Structure, arm_pins, curve: Curve, *,
             samples: int = COVERAGE_SAMPLES) -> float:
    """Largest distance from ``curve`` to the polyline through the envelope pins (mm).

    The curve is sampled at its vertices and at least ``samples`` points spread evenly
    along its length; each distance is exact or at most ``COVERAGE_SLACK`` x the
    diagonal too large, never too small.
    """
    spacing = curve.length / max(int(samples), 1)
    pts = curve.sample(spacing)
    env = envelope_curve(structure, arm_pins)
    return float(_distance_to_polyline(pts, env, 2 * COVERAGE_SLACK * curve.diagonal).max())


def _distance_to_polyline(points: np.ndarray, polyline: Curve, step: float) -> np.ndarray:
    """Distance from points to a long polyline, exact or at most ``step / 2`` too large.

    The polyline is sampled every ``step`` at most; the nearest sample (a k-d tree) names
    an edge whose distance is within step / 2 of the least, and the exact distance to
    that edge and its two neighbours is returned. That keeps the cost near-linear where
    the full (points x edges) table grows with the square of the unit count.
    """
    e = polyline.edges
    a, d = e[:, 0], e[:, 1] - e[:, 0]
    length = np.linalg.norm(d, axis=1)
    count = np.maximum(np.ceil(length / max(step, 1e-12)).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(e)), count)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    frac = (np.arange(count.sum()) - np.repeat(start, count)) / np.repeat(count, count)
    samples = a[seg] + frac[:, None] * d[seg]
    _, nearest = cKDTree(samples).query(points)
    best = np.full(len(points), np.inf)
    m = len(e)
    for shift in (-1, 0, 1):
        k = seg[nearest] + shift
        k = np.mod(k, m) if polyline.closed else np.clip(k, 0, m - 1)
        dd = np.einsum("ij,ij->i", d[k], d[k])
        rel = points - a[k]
        s = np.clip(np.einsum("ij,ij->i", rel, d[k]) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(rel - s[:, None] * d[k], axis=1))
    return best
