"""Constructors for the paper's scissor unit types (§3.1), each validating its constraint.

A unit is placed with its revolute joint at ``o``: the l beams of A1 and A2 point at
``heading + opening / 2`` and ``heading - opening / 2``, and each arm's r beam is turned
by its bend angle phi from its l beam (phi = pi: a straight arm).
"""

from __future__ import annotations

import numpy as np

from ...errors import Code, Problem, StructureError
from .structure import Arm, ScissorUnit
from .tolerance import TOL

__all__ = ["generalised_unit", "parallel_unit", "isogonal_unit", "symmetric_unit",
           "unit_kinds"]


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise StructureError(Problem(name, f"must be a positive length, got {value!r}", Code.VALUE))
    return v


def generalised_unit(b1l, phi1, b1r, b2l, phi2, b2r, *, opening: float,
                     o=(0.0, 0.0), heading: float = 0.0) -> ScissorUnit:
    """Unit of arbitrary beams Q(X) = (b1l, phi1, b1r; b2l, phi2, b2r)."""
    b1l, b1r, b2l, b2r = (_positive(n, v) for n, v in
                          (("b1l", b1l), ("b1r", b1r), ("b2l", b2l), ("b2r", b2r)))
    for name, phi in (("phi1", phi1), ("phi2", phi2)):
        if not np.isfinite(phi) or not 0.0 < abs(phi) < 2 * np.pi:
            raise StructureError(Problem(
                name, "bend angle must lie strictly between 0 and 2 pi", Code.VALUE))
    if not np.isfinite(opening) or not 0.0 < abs(opening) < np.pi:
        raise StructureError(Problem("opening", "must lie strictly between 0 and pi", Code.VALUE))
    a1 = Arm.from_beams(b1l, phi1, b1r, o=o, heading=heading + opening / 2)
    a2 = Arm.from_beams(b2l, phi2, b2r, o=o, heading=heading - opening / 2)
    return ScissorUnit(a1, a2)


def parallel_unit(b1l, b1r, b2l, b2r, *, opening: float, o=(0.0, 0.0),
                  heading: float = 0.0, tol: float = TOL.constraint) -> ScissorUnit:
    """Straight arms with b1l * b2r = b1r * b2l: the unit lines stay parallel."""
    if abs(b1l * b2r - b1r * b2l) > tol * max(b1l * b2r, b1r * b2l):
        raise StructureError(Problem(
            "", f"parallel unit needs b1l*b2r = b1r*b2l, got {b1l * b2r:.9g} "
                f"and {b1r * b2l:.9g}", Code.VALUE))
    return generalised_unit(b1l, np.pi, b1r, b2l, np.pi, b2r, opening=opening, o=o,
                            heading=heading)


def isogonal_unit(b_l, b_r, phi1, phi2, *, opening: float, o=(0.0, 0.0),
                  heading: float = 0.0) -> ScissorUnit:
    """b1l = b2l and b1r = b2r: the angle between the unit lines stays constant."""
    return generalised_unit(b_l, phi1, b_r, b_l, phi2, b_r, opening=opening, o=o,
                            heading=heading)


def symmetric_unit(b_l, b_r, phi, *, opening: float, o=(0.0, 0.0),
                   heading: float = 0.0) -> ScissorUnit:
    """b1l = b2r, b1r = b2l, phi1 = phi2: the two unit lines stay equal in length."""
    return generalised_unit(b_l, phi, b_r, b_r, phi, b_l, opening=opening, o=o,
                            heading=heading)


def unit_kinds(unit: ScissorUnit, *, tol: float = 1e-9) -> frozenset:
    """Which of ``"parallel"``, ``"isogonal"``, ``"symmetric"`` a unit satisfies."""
    b1l, p1, b1r, b2l, p2, b2r = unit.beams
    scale = max(b1l, b1r, b2l, b2r)
    kinds = set()
    straight = unit.a1.is_straight(tol=tol * scale) and unit.a2.is_straight(tol=tol * scale)
    if straight and abs(b1l * b2r - b1r * b2l) <= tol * scale ** 2:
        kinds.add("parallel")
    if abs(b1l - b2l) <= tol * scale and abs(b1r - b2r) <= tol * scale:
        kinds.add("isogonal")
    if (abs(b1l - b2r) <= tol * scale and abs(b1r - b2l) <= tol * scale
            and abs(p1 - p2) <= tol):
        kinds.add("symmetric")
    return frozenset(kinds)
