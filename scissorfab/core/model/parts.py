"""Sizes of made parts that the solver needs as well as the fabrication layer: the printed
wall, the default pin and its hole, and the shortest beam that carries its two pin holes.

Lengths are millimetres, ``MM = 1`` (the build123d convention). The fabrication layer
(:mod:`scissorfab.fab.sizes`) takes these names from here, so that the optimiser's floor on
beam lengths and the fabrication check of the same beams are one rule.
"""

from __future__ import annotations

__all__ = ["MM", "WALL", "FIT", "PIN_DIAMETER", "HOLE_CLEARANCE", "hole_diameter",
           "least_beam"]

MM = 1.0
#: Least printed wall between a hole and an edge or another hole.
WALL = 0.8 * MM
#: Sums of decimal millimetres round in binary (2.2 + 2 x 0.8 > 3.8): sizes that meet a
#: rule within this much meet it.
FIT = 1e-9 * MM
#: The default pin (``[fabrication] pin_diameter``) and its radial play per side
#: (``hole_clearance``, FDM 0.2-0.3 mm): the fabrication parameters' defaults, and the
#: optimiser's hole for a structure without a ``fabrication`` record.
PIN_DIAMETER = 3.0 * MM
HOLE_CLEARANCE = 0.25 * MM


def hole_diameter(pin_diameter: float, hole_clearance: float) -> float:
    """A pin's hole: its diameter plus the clearance on each side (mm)."""
    return float(pin_diameter) + 2.0 * float(hole_clearance)


def least_beam(hole: float) -> float:
    """The shortest beam (pin centre to pin centre, mm) that carries two holes of diameter
    ``hole`` with a :data:`WALL` of material between them."""
    return float(hole) + WALL
