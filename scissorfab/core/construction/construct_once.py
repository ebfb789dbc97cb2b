"""One topology construction at a given unit size (paper §5.2 and the assembly).

:func:`build_once` lays the matched curves out (:mod:`.layout`), solves the symmetric joint
units (Eqs. 8-9) and the parallel units between them (Eq. 10), assembles the structure
(Eqs. 1-2) and checks that its connections meet in both constructed states.
:func:`.topology.construct` chooses the unit size, the side and the anchor around it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import Code, Problem, TopologyError
from ..model.assembly import assemble
from ..model.geometry import Curve
from .joint_units import joint_health, joint_unit_pins, solve_joint_units
from .layout import MatchedPair, layout
from ..model.metrics import coverage, shape_error
from .parallel_units import parallel_pins, solve_parallel
from .segments import SegmentAxes
from ..model.structure import Structure
from ..model.tolerance import TOL

__all__ = ["Built", "build_once", "check_closure", "construction_quality", "segment_pins",
           "E0_CHOICES", "HEALTHY", "MAX_UNITS"]

#: Top sides a joint unit may take, as multiples of u0, when e0 is not given.
E0_CHOICES = (1.0, 0.75, 0.5, 1.5, 0.25)
#: A joint unit this far from locking keeps e0 = u0 (|sin| of its beams' angle).
HEALTHY = 0.35
#: A construction needing more units than this is refused (raise u0 to get fewer).
MAX_UNITS = 5000
#: Constructed connections may differ by round-off: this fraction of the largest
#: coordinate, and never less than ``TOL.length``. Designs meet to about 1e-16 of it; joint
#: units at the edge of fitting leave about 1e-11 (the tilt solve is flat there); the
#: defects this guards against left micrometres, 1e-5 and more.
_CLOSURE_RELATIVE = 1e-9


def _joint_solutions(u0, u1, e_f, e_l, axes0: SegmentAxes, axes1: SegmentAxes):
    first = solve_joint_units(u0, u1, e_f, axes0.theta_first, axes1.theta_first)
    last = solve_joint_units(u0, u1, e_l, axes0.theta_last, axes1.theta_last)
    return first, last


def _choose_top_sides(match, u0, u1, *, scale_target: bool):
    """Per joint unit, the e0 of ``E0_CHOICES`` x u0 that keeps it farthest from locking."""
    m = match.n_segments
    e_f = np.full(m, u0)
    e_l = np.full(m, u0)
    lay = layout(match, u0, u1, e_f, e_l, scale_target=scale_target)
    a0, a1 = lay.axes
    best_f = np.full(m, -1.0)
    best_l = np.full(m, -1.0)
    for mult in E0_CHOICES:
        e = u0 * mult
        hf = joint_health(solve_joint_units(u0, u1, e, a0.theta_first, a1.theta_first),
                          u0, u1, a0.theta_first, a1.theta_first)
        hl = joint_health(solve_joint_units(u0, u1, e, a0.theta_last, a1.theta_last),
                          u0, u1, a0.theta_last, a1.theta_last)
        # e0 = u0 (the first choice) stays when healthy; otherwise the healthiest wins.
        take_f = (hf > best_f) & ((best_f < HEALTHY) | (mult == E0_CHOICES[0]))
        take_l = (hl > best_l) & ((best_l < HEALTHY) | (mult == E0_CHOICES[0]))
        e_f, best_f = np.where(take_f, e, e_f), np.where(take_f, hf, best_f)
        e_l, best_l = np.where(take_l, e, e_l), np.where(take_l, hl, best_l)
    return e_f, e_l


@dataclass(frozen=True, slots=True)
class Built:
    """One construction at a given unit size, before :class:`.topology.Construction`.

    Attributes
    ----------
    structure : Structure
        The assembled structure at t = 0.
    pins_t1 : ndarray, shape (A, 3, 2)
        Every arm's pins in the constructed deployed state.
    scale : float
        Factor applied to the target about its bounding-box centre.
    counts : ndarray of int, shape (m,)
        Units per segment.
    e0 : ndarray, shape (m, 2)
        Top side of every segment's first and last joint unit (mm).
    quality : dict
        :func:`construction_quality` and the least joint health; the caller adds its
        acceptance keys.
    source, target : Curve
        The user's shapes (target scaled): what the structure follows.
    matched : tuple of Curve
        The matched curves as used (target scaled).
    segments : tuple
        Per-segment unit pins at t = 0 and at t = 1, each a tuple of (n_j, 2, 3, 2) arrays.
    """

    structure: Structure
    pins_t1: np.ndarray
    scale: float
    counts: np.ndarray
    e0: np.ndarray
    quality: dict
    source: Curve
    target: Curve
    matched: tuple
    segments: tuple

    def starting_at(self, k: int) -> "Built":
        """The same closed structure numbered from segment k (its anchor moves there)."""
        seg0, seg1 = (list(s[k:]) + list(s[:k]) for s in self.segments)
        p1 = np.concatenate(seg1).reshape(-1, 3, 2)
        structure = assemble(seg0, closed=True, anchor_t1=p1[[0, 1], 0],
                             source=self.source, target=self.target)
        return Built(structure, p1, self.scale, np.roll(self.counts, -k),
                      np.roll(self.e0, -k, axis=0), dict(self.quality), self.source,
                      self.target, self.matched, (tuple(seg0), tuple(seg1)))


def build_once(match: MatchedPair, shapes: tuple, u0: float, u1: float, e0, *,
               scale_target: bool) -> Built:
    """Lay out, solve and assemble one structure with unit lines u0, u1 (mm).

    Parameters
    ----------
    match : MatchedPair
        The matched curves, on the side to build.
    shapes : tuple of Curve
        The user's source and target, which the structure records (target scaled).
    u0, u1 : float
        Joint unit-line lengths at t = 0 and t = 1 (mm).
    e0 : float or None
        Every joint unit's top side at t = 0; None chooses each from ``E0_CHOICES``.
    scale_target : bool
        Scale a too-small target up to the smallest feasible size (else refuse it).

    Raises
    ------
    TopologyError
        A joint unit cannot turn its unit lines, more than ``MAX_UNITS`` units would be
        needed, or the constructed connections do not meet.
    """
    m = match.n_segments
    if e0 is None:
        e_f, e_l = _choose_top_sides(match, u0, u1, scale_target=scale_target)
    else:
        e_f, e_l = np.full(m, e0), np.full(m, e0)
    lay = layout(match, u0, u1, e_f, e_l, scale_target=scale_target)
    a0, a1 = lay.axes
    joints = _joint_solutions(u0, u1, e_f, e_l, a0, a1)
    for which, sol, th0, th1 in (("first", joints[0], a0.theta_first, a1.theta_first),
                                 ("last", joints[1], a0.theta_last, a1.theta_last)):
        bad = np.flatnonzero(~sol.ok)
        if bad.size:
            j = int(bad[0])
            v = j if which == "first" else int(match.next_vertex(j))
            raise TopologyError(Problem(
                f"matched vertex {v}",
                f"no symmetric joint unit turns its unit lines from "
                f"{math.degrees(th0[j]):.1f} to {math.degrees(th1[j]):.1f} degrees with "
                f"u0 = {u0:.4g} mm, e0 = {sol.e0[j]:.4g} mm: {sol.why(j)}", Code.JOINT_UNIT))
    par = solve_parallel(a0.span, a1.span, u0, u1)
    counts = par.count + 2
    if counts.sum() > MAX_UNITS:
        raise TopologyError(Problem("u0", f"{u0:.4g} mm would need {int(counts.sum())} "
                                    f"units (more than {MAX_UNITS}); raise u0",
                                    Code.TOO_MANY_UNITS))
    seg0 = segment_pins(a0, lay.pins[0], joints, par, u0, state=0, closed=match.closed)
    seg1 = segment_pins(a1, lay.pins[1], joints, par, u1, state=1, closed=match.closed)
    src = shapes[0]
    tgt = Curve(match.scale_about_centre(shapes[1].points, lay.scale), shapes[1].closed)
    matched = (match.curve(match.source, match.source_loop),
               match.curve(match.scaled_target(lay.scale), match.target_loop))
    p1 = np.concatenate(seg1).reshape(-1, 3, 2)
    structure = assemble(seg0, closed=match.closed, anchor_t1=p1[[0, 1], 0], source=src,
                         target=tgt)
    check_closure(structure, p1, match)
    quality = construction_quality(structure, p1, src, tgt)
    health = min(float(joint_health(joints[0], u0, u1, a0.theta_first, a1.theta_first).min()),
                 float(joint_health(joints[1], u0, u1, a0.theta_last, a1.theta_last).min()))
    quality["joint_health"] = health
    return Built(structure, p1, lay.scale, counts, np.stack([e_f, e_l], axis=1), quality,
                  src, tgt, matched, (tuple(seg0), tuple(seg1)))


def check_closure(structure: Structure, pins_t1: np.ndarray, match: MatchedPair) -> None:
    """Refuse constructed pins whose connections do not meet in either state.

    Every connection (revolute joints and pin pairs, including the ring's closing line)
    must coincide at t = 0 and at t = 1, or the simulator cannot reproduce the constructed
    states (the end-deflection bar). A gap here is a construction defect, not the user's shapes.
    """
    conn = structure.topology.connections
    extent = max(float(np.abs(structure.pins).max()), float(np.abs(pins_t1).max()))
    limit = max(TOL.length, _CLOSURE_RELATIVE * extent)
    for t, pins in ((0, structure.pins), (1, pins_t1)):
        flat = pins.reshape(-1, 2)
        gap = np.linalg.norm(flat[conn[:, 0]] - flat[conn[:, 1]], axis=1)
        k = int(np.argmax(gap))
        if gap[k] > limit:
            j = int(structure.topology.arm_segment[conn[k, 0] // 3])
            raise TopologyError(Problem(
                match.edge_name(j),
                f"its constructed units leave a connection {gap[k]:.3g} mm apart at "
                f"t = {t} (more than {limit:.1g} mm): a topology construction defect, "
                "please report it with the design", Code.DEFECT))


def segment_pins(axes: SegmentAxes, pins: np.ndarray, joints, par, u: float, *, state: int,
                 closed: bool) -> list:
    """Per-segment unit pins, each (n_j, 2, 3, 2), in one state."""
    m = len(axes.d)
    first, last = joints
    uu = np.full(m, u)
    starts = pins[:m] if closed else pins[:-1]
    (t_first, m_first), (t_last, m_last) = axes.frame_first, axes.frame_last
    jf = joint_unit_pins(starts, t_first, m_first, axes.e_first, uu, axes.theta_first,
                         first.z0 if state == 0 else first.z1)
    jl = joint_unit_pins(axes.q_b, t_last, m_last, axes.e_last, uu, axes.theta_last,
                         last.z0 if state == 0 else last.z1)
    phi = par.phi0 if state == 0 else par.phi1
    out = []
    for j in range(m):
        mid = parallel_pins(axes.q_a[j], axes.d[j], axes.n[j], a=par.a[j], b=par.b[j],
                            phi=phi[j], count=int(par.count[j]))
        out.append(np.concatenate([jf[j:j + 1], mid, jl[j:j + 1]]))
    return out


def construction_quality(structure: Structure, pins_t1: np.ndarray, source: Curve,
                         target: Curve) -> dict:
    """E_shape (Eq. 13) and coverage of both constructed states (mm), the shapes'
    diagonals, and the larger of each as a fraction of its diagonal."""
    d0, d1 = source.diagonal, target.diagonal
    e0 = shape_error(structure, structure.pins, source)
    e1 = shape_error(structure, pins_t1, target)
    c0 = coverage(structure, structure.pins, source)
    c1 = coverage(structure, pins_t1, target)
    return {"E_shape_t0": e0, "E_shape_t1": e1, "coverage_t0": c0, "coverage_t1": c1,
            "diagonal_t0": d0, "diagonal_t1": d1,
            "shape_ratio": max(e0 / d0, e1 / d1), "coverage_ratio": max(c0 / d0, c1 / d1)}
