"""Straight arms (paper §7, woodwork) from two starting points.

The optimiser's own straightening keeps each arm's pivot and beam lengths and swings the
right beam opposite the left one. That keeps the arms' proportions, but it moves every
end pin, so the start no longer holds together at t = 0: on the line → star shelf the
two end units start crossed and the optimiser cannot leave that state. Straightening at
the chords keeps every end pin instead and moves each unit's pivot to where its two
arms' end-pin chords cross, so the t = 0 state is kept exactly and the t = 1 state
changes. Neither start is better on every design (the line → chair fits its target far
better from the first), so :func:`optimize_straight` runs both and keeps the better.
"""

from __future__ import annotations

import numpy as np

from .geometry import cross2
from .structure import Structure

__all__ = ["straighten_at_chords", "optimize_straight"]

#: A unit's chord crossing must lie this fraction of each chord inside its end pins:
#: nearer an end, one beam would be shorter than any pin hole allows.
CHORD_MARGIN = 0.05


def straighten_at_chords(structure: Structure) -> tuple[Structure, np.ndarray]:
    """Straight arms pivoting where each unit's two end-pin chords cross.

    Parameters
    ----------
    structure : Structure

    Returns
    -------
    straightened : Structure
        Every end pin (l, r) as in ``structure``; the pivot o of each unit whose chords
        A1.l–A1.r and A2.l–A2.r cross inside both (by :data:`CHORD_MARGIN`) moves to that
        crossing, which makes both its arms straight. Other units are unchanged.
    moved : ndarray of bool, shape (U,)
        The units whose pivot moved.
    """
    pins = structure.pins.copy()
    a1, a2 = structure.topology.units[:, 0], structure.topology.units[:, 1]
    l1, l2 = pins[a1, 0], pins[a2, 0]
    d1, d2 = pins[a1, 2] - l1, pins[a2, 2] - l2
    den = cross2(d1, d2)
    # Parallel chords (a unit folded flat) have no crossing to pivot at.
    moved = np.abs(den) > 1e-6 * np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    den = np.where(moved, den, 1.0)
    s = cross2(l2 - l1, d2) / den
    u = cross2(l2 - l1, d1) / den
    inside = CHORD_MARGIN, 1 - CHORD_MARGIN
    moved &= (s > inside[0]) & (s < inside[1]) & (u > inside[0]) & (u < inside[1])
    pivot = l1 + s[:, None] * d1
    pins[a1[moved], 1] = pivot[moved]
    pins[a2[moved], 1] = pivot[moved]
    return structure.with_pins(pins), moved


def optimize_straight(structure: Structure, *, separation_of=None, **options):
    """:func:`~scissorfab.core.optimize.optimize` with ``straight_arms=True`` from both
    starts (the optimiser's own straightening, then :func:`straighten_at_chords`).

    Parameters
    ----------
    structure : Structure
    separation_of : callable, optional
        ``separation_of(start) -> dict`` of the ``separation`` and ``contact`` options for
        a start (they may depend on its beam lengths); default none.
    **options
        Passed to ``optimize`` (not ``straight_arms``).

    Returns
    -------
    OptimizeResult
        The valid result with the lower E_overall; when neither is valid, the first
        start's result (its message says why).
    """
    from .optimize import optimize

    if "straight_arms" in options:
        raise TypeError("optimize_straight: straight_arms is always True")
    best = None
    for start in (structure, straighten_at_chords(structure)[0]):
        extra = separation_of(start) if separation_of is not None else {}
        got = optimize(start, straight_arms=True, **options, **extra)
        if best is None or (got.valid and (not best.valid
                                           or got.after.E_overall < best.after.E_overall)):
            best = got
    return best
