"""Sizes that every fabrication rule shares, below all other fabrication modules.

Lengths are millimetres: ``MM = 1`` (the build123d convention), so ``6 * MM`` reads as
what it is. :mod:`scissorfab.fab.params` re-exports these names.
"""

from __future__ import annotations

__all__ = ["MM", "WALL", "FIT"]

MM = 1.0
WALL = 0.8 * MM  # least printed wall between a hole and an edge or another hole
# Sums of decimal millimetres round in binary (2.2 + 2 x 0.8 > 3.8): sizes that meet a
# rule within this much meet it.
FIT = 1e-9 * MM
