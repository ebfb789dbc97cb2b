"""How well a structure's envelope follows its shapes (paper Eqs. 13-14), and coverage.

* :func:`shape_error` is Eq. 13: the mean of first-power distances from the envelope pins
  to the polygonal shape (NOTES item 6).
* :func:`e_shape` is Eq. 14: its sum over the two end states.
* :func:`coverage` is the other direction: the largest distance from a point of the shape
  to the polyline through the envelope pins, so that a structure whose pins all sit on
  part of the shape cannot look perfect.
"""

from __future__ import annotations

import numpy as np

from ..errors import StructureError
from .geometry import Curve, point_polyline_distance
from .structure import Structure

__all__ = ["envelope_points", "envelope_curve", "shape_error", "e_shape", "coverage",
           "COVERAGE_SAMPLES"]

#: Points per curve (at least) at which :func:`coverage` measures the distance.
COVERAGE_SAMPLES = 2000


def _check_pins(structure: Structure, arm_pins) -> np.ndarray:
    pins = np.asarray(arm_pins, dtype=float)
    if pins.shape != (structure.n_arms, 3, 2):
        raise StructureError(f"arm_pins: expected shape ({structure.n_arms}, 3, 2), "
                             f"got {pins.shape}")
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
        raise StructureError("source/target: the structure carries no shapes to compare with")
    d0 = shape_error(structure, pins_t0, source)
    d1 = shape_error(structure, pins_t1, target)
    return d0 + d1, d0, d1


def coverage(structure: Structure, arm_pins, curve: Curve, *,
             samples: int = COVERAGE_SAMPLES) -> float:
    """Largest distance from ``curve`` to the polyline through the envelope pins (mm).

    The curve is sampled at its vertices and at least ``samples`` points spread evenly
    along its length.
    """
    spacing = curve.length / max(int(samples), 1)
    pts = curve.sample(spacing)
    env = envelope_curve(structure, arm_pins)
    # Chunks keep the (points x edges) distance table small for structures of many units.
    step = max(1, int(2_000_000 // max(len(env.points), 1)))
    return float(max(point_polyline_distance(pts[k:k + step], env).max()
                     for k in range(0, len(pts), step)))
