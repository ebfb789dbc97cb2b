"""Validity of an optimised structure: every physical rule it must keep.

Locks and flips over the dense grid, beam lengths, straight arms, open structures' zero
deflection, the envelope guard (:data:`ENVELOPE_SHAPE`, :data:`ENVELOPE_COVERAGE`) and the
same-layer separation.
"""

from __future__ import annotations

import numpy as np

from ..model.bars import ENVELOPE_COVERAGE, ENVELOPE_SHAPE
from ..model.metrics import COVERAGE_SLACK, coverage, shape_error
from .separation import deployed_pins
from ..model.structure import Structure
from ..model.tolerance import TOL

__all__ = ["problems", "ends", "envelope", "envelope_limits", "envelope_exceeds", "EnvelopeGuard",
           "OPEN_DEFLECTION", "CLOSED_DEFLECTION", "closure_bar", "deflection_rounding",
           "distinct_digits", "ENVELOPE_SHAPE", "ENVELOPE_COVERAGE"]

# An open structure deflects only by solver rounding: above this (relative to L_max^arm)
# something is wrong.
OPEN_DEFLECTION = 1e-9
# A closed structure closes when its largest connection deflection over the deployment is
# at most this fraction of its longest arm: 3.5 um on a 35 mm arm, far inside any pin's
# play, so the parts fold as simulated.
CLOSED_DEFLECTION = 1e-4
# The optimised envelope may not leave the shapes by more than the envelope bar
# (ENVELOPE_SHAPE, ENVELOPE_COVERAGE of :mod:`..model.bars`), or by more than the input
# already does: the shape term is weighted by lambda only, and on a soft structure the
# closure term alone can pull an open end's pins off the curve.


def deflection_rounding(structure: Structure) -> float:
    """The D_max (mm) that is solver rounding, not deflection: OPEN_DEFLECTION x L_max^arm
    for an open structure (it closes nothing, so D = 0 up to rounding), 0 for a closed one.
    The optimiser's never-worse rule uses it too: without it an open structure's 2e-9 mm
    "is worse than" its input's 9e-10 mm."""
    return 0.0 if structure.closed else OPEN_DEFLECTION * structure.max_arm_length


def closure_bar(structure: Structure) -> float:
    """The D_max (mm) at or under which ``structure`` closes over its deployment:
    CLOSED_DEFLECTION x L_max^arm for a closed structure, the solver rounding
    (:func:`deflection_rounding`'s OPEN_DEFLECTION x L_max^arm) for an open one."""
    rel = CLOSED_DEFLECTION if structure.closed else OPEN_DEFLECTION
    return rel * structure.max_arm_length


def problems(structure: Structure, row, dep, *, floor: np.ndarray,
              straight: bool, envelope: dict | None = None, rule=None) -> list:
    """Every physical rule the structure breaks (empty when it is valid).

    ``row`` is its Table 2 row (``D_max`` over the dense grid ``dep``).

    ``floor`` (A, 2) is the shortest length each beam may have (mm). ``envelope`` maps
    ``(end, measure)`` to the largest fraction of the shape's diagonal allowed (see
    :func:`envelope`); None skips the check. ``rule`` (a :class:`SeparationRule`) is
    checked at every time of ``dep``.
    """
    p = []
    if dep.locks:
        first = dep.locks[0].describe()
        more = f" (and {len(dep.locks) - 1} more units)" if len(dep.locks) > 1 else ""
        p.append(first + more)
    elif not dep.success:
        p.append(dep.message)
    short = structure.beam_lengths < floor * (1 - TOL.relative)
    if short.any():
        k = int(np.argwhere(short)[0, 0])
        p.append(f"beam lengths: {int(short.sum())} beams are shorter than allowed (arm "
                 f"{structure.topology.ids[k]}: {structure.beam_lengths[k].min():.4g} mm)")
    if straight:
        bent = [k for k in range(structure.n_arms)
                if not structure.arm(k).is_straight(tol=TOL.straight)]
        if bent:
            first = structure.topology.ids[bent[0]]
            p.append(f"{len(bent)} arms are not straight (first: {first})")
    if not structure.closed and row.D_max > deflection_rounding(structure):
        p.append(f"the open structure deflects by {row.D_max:.3g} mm")
    if envelope is not None:
        p.extend(envelope_problems(structure, dep, envelope))
    if rule is not None and len(dep.times):
        pairs, dist = rule.violations(deployed_pins(structure.pins, dep.angles, dep.offsets))
        if len(pairs):
            ids = structure.topology.ids
            k = int(np.argmin(dist))
            p.append(f"separation: {len(pairs)} same-layer arm pairs come closer than "
                     f"{rule.separation:.4g} mm (first {ids[pairs[k, 0]]} x "
                     f"{ids[pairs[k, 1]]}: {dist[k]:.4g} mm)")
    return p


def ends(structure: Structure, dep) -> tuple:
    """World pins (A, 3, 2) at t = 0 and t = 1 of a deployment (None for an end not reached)."""
    last = len(dep.times) - 1
    return tuple(dep.arm_pins(structure.pins, k) if dep.times[k] == float(end) else None
                 for end, k in ((0, 0), (1, last)))


def envelope(structure: Structure, ends) -> dict:
    """Envelope-to-shape figures at both ends, as fractions of each shape's diagonal.

    ``ends`` holds the world pins (A, 3, 2) at t = 0 and at t = 1, None where unknown.
    Keys ``(end, measure)`` with end in {0, 1} and measure "E_shape" or "coverage"; ends
    without pins, or shapes the structure lacks, are left out.
    """
    out = {}
    for end, curve, pins in ((0, structure.source, ends[0]), (1, structure.target, ends[1])):
        if curve is None or pins is None or not curve.diagonal > 0:
            continue
        out[end, "E_shape"] = shape_error(structure, pins, curve) / curve.diagonal
        out[end, "coverage"] = coverage(structure, pins, curve) / curve.diagonal
    return out


def envelope_limits(*figures: dict) -> dict:
    """The least of the fixed bar and the worst of ``figures`` (from :func:`envelope`)."""
    limits: dict = {}
    for fig in figures:
        for key, value in fig.items():
            bar = ENVELOPE_SHAPE if key[1] == "E_shape" else ENVELOPE_COVERAGE
            limits[key] = max(limits.get(key, bar), value)
    return limits


def envelope_problems(structure: Structure, dep, limits: dict) -> list:
    """Ends at which the envelope leaves its shape by more than ``limits`` allows."""
    p = []
    for (end, what), value in envelope(structure, ends(structure, dep)).items():
        limit = limits.get((end, what))
        if limit is not None and value > limit * (1 + TOL.relative):
            p.append(f"the envelope leaves the {'target' if end else 'source'} at t = {end}: "
                     f"{what} {value:.2%} of its diagonal (allowed {limit:.2%})")
    return p


def envelope_exceeds(structure: Structure, end_pins, limits: dict) -> bool:
    """Whether world pins (A, 3, 2) at t = 0 and t = 1 (``end_pins``) leave the shapes by
    more than ``limits`` allows: the check of :func:`envelope_problems` on given poses."""
    return any(value > limits.get(key, np.inf) * (1 + TOL.relative)
               for key, value in envelope(structure, end_pins).items())


class EnvelopeGuard:
    """:func:`envelope_exceeds` for many nearby poses, computed only when a bound cannot
    decide.

    Moving every envelope pin by at most delta moves each envelope point, and each point
    of the polyline through them, by at most delta: E_shape and the coverage distance
    change by at most delta. So a pose within delta of the last one measured passes when
    that one's figures plus delta (and, for the coverage, its sampling slack) stay within
    the limits, which is when :func:`envelope_exceeds` would pass it too; only the others
    are measured (the optimiser's trial steps move pins by hundredths of a mm, far inside
    limits of a few % of a diagonal).

    Parameters
    ----------
    structure : Structure
    limits : dict
        As for :func:`envelope_exceeds`.
    """

    def __init__(self, structure: Structure, limits: dict):
        self.structure, self.limits = structure, limits
        self._measured: tuple | None = None  # (envelope points at both ends, figures)

    def _points(self, end_pins):
        env = self.structure.topology.envelope
        return [None if p is None else np.asarray(p).reshape(-1, 2)[env] for p in end_pins]

    def exceeds(self, end_pins) -> bool:
        """Whether world pins (A, 3, 2) at t = 0 and t = 1 leave the shapes by more
        than the limits allow."""
        points = self._points(end_pins)
        if self._measured is not None and self._within(points, *self._measured):
            return False
        figures = envelope(self.structure, end_pins)
        self._measured = (points, figures)
        return any(value > self.limits.get(key, np.inf) * (1 + TOL.relative)
                   for key, value in figures.items())

    def _within(self, points, measured, figures) -> bool:
        curves = (self.structure.source, self.structure.target)
        for (end, what), value in figures.items():
            curve = curves[end]
            if points[end] is None or measured[end] is None:
                return False
            delta = float(np.sqrt(((points[end] - measured[end]) ** 2).sum(-1)).max())
            slack = COVERAGE_SLACK if what == "coverage" else 0.0
            if curve is None:
                return False
            bound = value + delta / curve.diagonal + slack
            if bound > self.limits.get((end, what), np.inf) * (1 + TOL.relative):
                return False
        return True


def distinct_digits(new: float, old: float) -> tuple:
    """``new`` and ``old`` as text with the fewest significant digits (at least 6) that
    tell them apart, so that a message never says 1.60735 is worse than 1.60735."""
    for digits in range(6, 18):
        a, b = f"{new:.{digits}g}", f"{old:.{digits}g}"
        if a != b:
            return a, b
    return a, b
