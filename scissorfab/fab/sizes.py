"""Sizes that every fabrication rule shares, below all other fabrication modules.

Lengths are millimetres: ``MM = 1`` (the build123d convention), so ``6 * MM`` reads as
what it is. They are the solver's own (:mod:`scissorfab.core.model.parts`): the optimiser's
floor on beam lengths is the fabrication rule. :mod:`scissorfab.fab.params` re-exports
these names.
"""

from __future__ import annotations

from ..core.model.parts import FIT, MM, WALL, hole_diameter, least_beam

__all__ = ["MM", "WALL", "FIT", "hole_diameter", "least_beam"]
