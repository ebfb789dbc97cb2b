"""Straight arms fitted to a constructed open chain, unit by unit from the anchor (§7).

Straightening an arm in place (its two beam lengths kept, the bend set to π) changes the
turn of every joint unit. An open chain is driven from its anchor line, so those turns add
up along it: on the line → star shelf the chain's free end swings round until the two end
units cross, and the optimiser, started there, does not recover (Eq. 15's shape term
107 mm where the construction has 8.8 mm).

This fit keeps the chain where the construction put it instead. Walking from the anchor,
each unit gets the four straight beams (A1: l, r; A2: l, r) that carry the line it
actually receives from its predecessor (the anchor line for the first) as close as they
can, in both states t = 0 and t = 1, to the next unit line of the constructed structure.
A straight unit is fixed by its left line and its beams: the pivot is the apex of the
triangle on that line with sides b_l(A1), b_l(A2), and each arm continues straight
through it by b_r. So each unit is one small least-squares problem (8 residuals, 4
unknowns), and the next unit starts from the line this one really reaches, which stops
the drift. Whatever a unit cannot match (a straight unit cannot keep parallel lines at
t = 0 and turn a corner at t = 1) is left to the optimiser, which starts from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ...errors import Code, Problem, StructureError
from ..model.geometry import cross2, perp
from ..model.structure import Structure
from ..model.tolerance import TOL

__all__ = ["StraightFit", "fit_straight_arms"]

# A unit whose pivot comes nearer its left line than this fraction of the constructed
# distance is close to flat: a fit ending there (its beams nearly along the line) jams as
# soon as the chain moves, so the residual below holds the pivot off, at this weight per
# mm. Triangles that cannot close (|b1 - b2| > line or b1 + b2 < line) count as negative.
_FLAT_FRACTION, _FLAT_WEIGHT = 0.25, 10.0


@dataclass(frozen=True, slots=True)
class StraightFit:
    """Straight beams of every arm and how closely each unit reaches its next line.

    Attributes
    ----------
    beams : ndarray, shape (A, 2)
        b_l, b_r of every arm (mm): pin l and pin r at these distances from the pivot.
    miss : ndarray, shape (U,)
        Root-mean-square distance (mm) of each unit's two right pins, at t = 0 and t = 1,
        from the constructed ones.
    """

    beams: np.ndarray
    miss: np.ndarray


def _apex(p1: np.ndarray, p2: np.ndarray, b1: float, b2: float, side: float):
    """The point at b1 from p1 and b2 from p2 on ``side`` of p1 -> p2, and the squared
    height of that triangle (negative when it cannot close)."""
    v = p2 - p1
    length = float(np.hypot(v[0], v[1]))
    e = v / length
    along = (b1 * b1 - b2 * b2 + length * length) / (2.0 * length)
    h2 = b1 * b1 - along * along
    h = np.sqrt(max(h2, 0.0))
    return p1 + along * e + side * h * perp(e), h2


def _reach(left: list, beams: np.ndarray, sides: np.ndarray):
    """Right pins (A1 r, A2 r) in both states of a straight unit on the left lines
    ``left[t] = (A1 l, A2 l)``, and the signed heights (mm) of its two triangles."""
    b1l, b1r, b2l, b2r = beams
    out, heights = [], []
    for t in (0, 1):
        p1, p2 = left[t]
        pivot, h2 = _apex(p1, p2, b1l, b2l, sides[t])
        out.append((pivot + b1r * (pivot - p1) / b1l, pivot + b2r * (pivot - p2) / b2l))
        heights.append(np.sqrt(h2) if h2 >= 0 else -np.sqrt(-h2))
    return out, np.array(heights)


def fit_straight_arms(structure: Structure, end_pins: tuple, *, floor) -> StraightFit:
    """Straight beams for an open structure that follow its constructed chain.

    Parameters
    ----------
    structure : Structure
        An open chain; ``topology.units`` in chain order from the anchor unit, whose left
        line (pins l of A1 and A2) is the anchor line.
    end_pins : tuple of ndarray, shape (A, 3, 2) each
        World pins of the constructed structure at t = 0 and at t = 1.
    floor : ndarray, shape (A, 2)
        Shortest allowed length of every beam (mm).

    Returns
    -------
    StraightFit
    """
    topo = structure.topology
    if topo.closed:
        raise StructureError(Problem("fit_straight_arms", "the structure must be open", Code.VALUE))
    units = topo.units
    partner = {}
    for a, b in topo.connections:
        partner[int(a)], partner[int(b)] = int(b), int(a)
    floor = np.broadcast_to(np.asarray(floor, float), (structure.n_arms, 2))
    w = [np.asarray(end_pins[0], float), np.asarray(end_pins[1], float)]
    built_beams = structure.beam_lengths
    beams = np.zeros((structure.n_arms, 2))
    miss = np.zeros(len(units))
    if sorted(int(p) for p in topo.anchor) != sorted((3 * units[0, 0], 3 * units[0, 1])):
        raise StructureError(Problem(
            "fit_straight_arms", "the anchor must be the first unit's left line", Code.LINKAGE))
    left = [(w[t][units[0, 0], 0], w[t][units[0, 1], 0]) for t in (0, 1)]
    reached: dict = {}
    for i, (a1, a2) in enumerate(units):
        if i:
            try:
                left = [tuple(reached[partner[3 * a]][t] for a in (a1, a2)) for t in (0, 1)]
            except KeyError:
                raise StructureError(Problem(
                    "fit_straight_arms", f"unit {i}'s left line is not joined to the right "
                                         "pins of the units before it", Code.LINKAGE)) from None
        goal = [(w[t][a1, 2], w[t][a2, 2]) for t in (0, 1)]
        # the pivot stays on the side of the left line the construction has it on, and
        # at least _FLAT_FRACTION of the construction's distance off it
        line = [w[t][a2, 0] - w[t][a1, 0] for t in (0, 1)]
        area = np.array([cross2(line[t], w[t][a1, 1] - w[t][a1, 0]) for t in (0, 1)])
        sides = np.where(area < 0, -1.0, 1.0)
        held = _FLAT_FRACTION * np.abs(area) / np.linalg.norm(line, axis=1)
        x0 = built_beams[[a1, a2]].reshape(-1)
        lo = np.array([floor[a1, 0], floor[a1, 1], floor[a2, 0], floor[a2, 1]])

        def residual(b, left=left, goal=goal, sides=sides, held=held):
            got, heights = _reach(left, b, sides)
            r = [got[t][k] - goal[t][k] for t in (0, 1) for k in (0, 1)]
            return np.concatenate(r + [_FLAT_WEIGHT * np.minimum(heights - held, 0.0)])

        sol = least_squares(residual, np.maximum(x0, lo * (1 + TOL.relative)), bounds=(lo, np.inf),
                            x_scale="jac")
        beams[a1], beams[a2] = sol.x[:2], sol.x[2:]
        got, _ = _reach(left, sol.x, sides)
        miss[i] = float(np.sqrt(np.mean([np.sum((got[t][k] - goal[t][k]) ** 2)
                                         for t in (0, 1) for k in (0, 1)])))
        for k, a in enumerate((a1, a2)):
            reached[3 * a + 2] = (got[0][k], got[1][k])
    return StraightFit(beams=beams, miss=miss)
