"""Topology construction from two curves (paper §5): ``construct(source, target)``.

1. Vertex correspondence (:mod:`.correspondence`): both curves get K matched vertices.
2. Structure-segment topology (§5.1, :mod:`.segments`): one segment per matched edge, a
   joint unit line on every vertex's angle bisector in both states.
3. Segment-unit topology (§5.2): a symmetric joint unit at each end of every segment
   (:mod:`.joint_units`, Eqs. 8-9) and parallel units between them
   (:mod:`.parallel_units`, Eq. 10).
4. Assembly (:func:`.assembly.assemble`, Eqs. 1-2): anchor on X11's left unit line, A1 on
   the top layer, the envelope pins in order along the curve.

Every joint line has length u(t) in both states: symmetric units keep their two lines
equal and each segment's parallel units return to the line length they start from. So an
open structure driven by its anchor line passes through both constructed states exactly,
and no unit locks in between, provided every unit has the same handedness in both states
and every arm the same bend, which the construction ensures.

Defaults follow the paper (u0 = e0 = 0.2 L_min, u0 = 2 u1) with these adaptations, each
reported in ``Construction.messages``:

* with an automatic correspondence, curves are first simplified (Douglas-Peucker within
  ``simplify`` x their diagonal): a densely flattened curve has tiny edges, and
  u0 = 0.2 L_min would need thousands of units;
* u0 (and a default e0) is halved while the envelope misses ``shape_tolerance`` or
  ``coverage_tolerance`` in either state, or while the joint units do not fit on the
  shortest edges: the envelope's distance from the curve scales with u0;
* when e0 is not given, each joint unit takes the top side from ``E0_CHOICES`` x u0 that
  keeps it farthest from locking (its beams meeting) in both states, preferring e0 = u0;
* a joint line's envelope pin moves along its bisector so that the envelope stays on the
  edges (:func:`.segments.pin_offsets`), and each segment's parallel units are the nearer
  of floor(N) and ceil(N) rather than the paper's n* = ceil(N)
  (:func:`.parallel_units.choose_count`): both keep the envelope closer to the curve.

A closed structure only closes exactly at t = 0 and t = 1; with ``anchor="auto"`` it is
numbered from a matched vertex whose least-squares deployment does not lock
(:mod:`.anchoring`), trying the other side of the curves too when every anchor tried
locks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ...errors import Code, Problem, TopologyError
from .anchoring import choose_anchor
from .construct_once import E0_CHOICES, MAX_UNITS, Built, build_once
from .correspondence import Correspondence, correspond
from .correspondence import simplify as simplify_curve
from ..model.geometry import Curve
from .layout import MAX_SCALE, MatchedPair
from ..model.structure import Structure

__all__ = ["Construction", "construct", "DEFAULT_FRACTION", "E0_CHOICES", "MAX_UNITS",
           "MAX_SCALE"]

#: u0 = e0 = DEFAULT_FRACTION x the shortest matched source edge (paper §5.2: mu = 0.2).
DEFAULT_FRACTION = 0.2
#: Default Douglas-Peucker tolerance for automatic correspondences (x the diagonal).
SIMPLIFY = 0.005
_MAX_HALVINGS = 8


@dataclass(frozen=True, slots=True)
class Construction:
    """A constructed structure and how it was made.

    Attributes
    ----------
    structure : Structure
        Pins at t = 0, anchor placements at t = 0 and t = 1, and the user's shapes (the
        target scaled by ``target_scale``).
    pins_t1 : ndarray, shape (A, 3, 2)
        Every arm's pins in the constructed deployed state (t = 1).
    target_scale : float
        Factor applied to the target (about its bounding-box centre) to make it feasible.
    source, target : Curve
        The matched curves as used (K vertices; the target scaled). ``structure.source``
        and ``structure.target`` are the user's shapes (the target scaled the same way),
        which the metrics compare with; they differ only where ``simplify`` dropped
        vertices.
    correspondence : Correspondence
        The vertex correspondence (before scaling and before any reversal for the side).
    u0, u1 : float
        Joint unit-line length at t = 0 and t = 1 (mm).
    e0 : ndarray, shape (m, 2)
        Top side at t = 0 of every segment's first and last joint unit (mm).
    counts : ndarray of int, shape (m,)
        Units per segment (two joint units plus the parallel units).
    quality : Mapping
        Constructed E_shape (Eq. 13) and coverage at t = 0 and t = 1 (mm), the shapes'
        diagonals, and the least joint-unit health (see :func:`.joint_units.joint_health`).
    messages : tuple of str
        What the construction decided for the user (scaling, unit size, side).
    """

    structure: Structure
    pins_t1: np.ndarray
    target_scale: float
    source: Curve
    target: Curve
    correspondence: Correspondence
    u0: float
    u1: float
    e0: np.ndarray
    counts: np.ndarray
    quality: Mapping = field(default_factory=dict)
    messages: tuple = ()


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TopologyError(Problem(name, f"must be a positive number, got {value!r}"))
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise TopologyError(Problem(name, f"must be a positive number, got {value!r}"))
    return v


# -- public entry --------------------------------------------------------------------------
def construct(source: Curve, target: Curve, *, correspondence="auto", u0=None, e0=None,
              ratio=2.0, scale_target: bool = True, side: str = "auto", anchor="auto",
              simplify: float = SIMPLIFY, shape_tolerance: float = 0.01,
              coverage_tolerance: float = 0.025) -> Construction:
    """Build a scissor structure whose envelope is ``source`` at t = 0 and ``target`` at t = 1.

    Parameters
    ----------
    source, target : Curve
        The compact and the deployed shape (simple polylines, open or closed).
    correspondence : "auto" or sequence of (int, int)
        See :func:`.correspondence.correspond`.
    u0, e0 : float, optional
        Joint unit-line length and joint-unit top side at t = 0 (mm). By default
        0.2 x the shortest matched source edge, adapted as the module notes say; given
        values are used as they are.
    ratio : float
        lambda = u0 / u1 > 1 (paper: 2).
    scale_target : bool
        Scale a too-small target up to the smallest feasible size (else refuse it).
    side : "auto", "right" or "left"
        Which side of the matched curves (in their order) the structure's body lies on;
        ``"auto"`` builds both and keeps the one that needs the least scaling of the
        target, then the one with fewer units.
    anchor : "auto" or int
        Closed structures: the matched vertex whose joint line is the anchor (X11's left
        unit line); ``"auto"`` picks one whose deployment does not lock (module notes).
        Open structures always start at the first matched vertex.
    simplify : float
        With ``correspondence="auto"``, vertices that move a curve by at most this fraction
        of its bounding-box diagonal are dropped first (Douglas-Peucker): a densely
        flattened curve (an SVG, a fine circle) would otherwise have very short edges,
        and u0 = 0.2 L_min would need thousands of units. 0 keeps every vertex; manual
        correspondences always do, since their pairs name vertices.
    shape_tolerance, coverage_tolerance : float
        Targets for the default unit size, as fractions of each shape's bounding-box
        diagonal: E_shape (Eq. 13) and the coverage distance, in both states. They are
        measured against the user's shapes (the target scaled), which the structure
        records as its ``source`` and ``target``.

    Returns
    -------
    Construction

    Raises
    ------
    TopologyError
        The shapes cannot be joined as asked; the message names the edge or vertex.
    """
    lam, user_u0, user_e0, tol = _checked_options(
        source, target, ratio=ratio, u0=u0, e0=e0, side=side, anchor=anchor,
        simplify=simplify, shape_tolerance=shape_tolerance,
        coverage_tolerance=coverage_tolerance)
    messages: list = []
    corr, base = _matched_pair(source, target, correspondence=correspondence,
                               simplify=simplify, messages=messages)
    candidates = _candidates(base, side=side, shapes=(source, target), lam=lam,
                             user_u0=user_u0, user_e0=user_e0, tol=tol,
                             scale_target=scale_target)
    name, built, u0_used = _chosen(candidates, closed=corr.closed, anchor=anchor,
                                   messages=messages)
    messages.extend(_summary(built, name))
    return Construction(structure=built.structure, pins_t1=built.pins_t1,
                        target_scale=built.scale, source=built.matched[0],
                        target=built.matched[1],
                        correspondence=corr, u0=u0_used, u1=u0_used / lam, e0=built.e0,
                        counts=built.counts, quality=built.quality, messages=tuple(messages))


def _candidates(base: MatchedPair, *, side: str, shapes: tuple, lam: float, user_u0,
                user_e0, tol: tuple, scale_target: bool) -> list:
    """``(side name, Built, u0, notes)`` for each side tried, best first: within the
    tolerances, then the least scaling of the target, then the fewest units; the first
    side's TopologyError when no side can be built."""
    options = {"right": [("right", base)], "left": [("left", base.reversed())]}
    options["auto"] = options["right"] + options["left"]
    candidates, errors = [], []
    for name, match in options[side]:
        try:
            built, u0_used, notes = _adapt(match, shapes, lam, user_u0, user_e0, tol,
                                           scale_target)
        except TopologyError as exc:
            errors.append(exc)
            continue
        candidates.append((name, built, u0_used, notes))
    if not candidates:
        raise errors[0]
    candidates.sort(key=lambda c: (not c[1].quality["within"], round(c[1].scale, 6),
                                   int(c[1].counts.sum()), c[1].quality["score"]))
    return candidates


def _checked_options(source, target, *, ratio, u0, e0, side, anchor, simplify,
                     shape_tolerance, coverage_tolerance) -> tuple:
    """:func:`construct`'s arguments checked in order, the first bad one raising.

    Returns
    -------
    lam : float
        u0 / u1.
    user_u0, user_e0 : float or None
        The given unit sizes.
    tol : tuple of float
        (shape_tolerance, coverage_tolerance).
    """
    if not isinstance(source, Curve) or not isinstance(target, Curve):
        raise TopologyError(Problem("source/target", "must be Curve objects"))
    lam = _positive("ratio", ratio)
    if lam <= 1.0:
        raise TopologyError(Problem("ratio", f"u0 / u1 must be greater than 1, got {ratio!r}"))
    user_u0 = None if u0 is None else _positive("u0", u0)
    user_e0 = None if e0 is None else _positive("e0", e0)
    if side not in ("auto", "right", "left"):
        raise TopologyError(Problem("side", f'must be "auto", "right" or "left", got {side!r}'))
    tol = (_positive("shape_tolerance", shape_tolerance),
           _positive("coverage_tolerance", coverage_tolerance))
    if not (anchor == "auto" or (isinstance(anchor, (int, np.integer))
                                 and not isinstance(anchor, bool) and anchor >= 0)):
        raise TopologyError(Problem("anchor", f'must be "auto" or a matched vertex number, '
                                              f"got {anchor!r}"))
    if isinstance(simplify, bool) or not isinstance(simplify, (int, float, np.floating)) \
            or not math.isfinite(simplify) or not 0.0 <= simplify < 0.1:
        raise TopologyError(Problem("simplify", f"must be a fraction of the diagonal in "
                                                f"[0, 0.1), got {simplify!r}"))
    for name, curve in (("source", source), ("target", target)):
        problems = curve.problems()
        if problems:
            raise TopologyError(Problem(name, problems[0], Code.SHAPE))
    return lam, user_u0, user_e0, tol


def _matched_pair(source: Curve, target: Curve, *, correspondence, simplify: float,
                  messages: list) -> tuple:
    """The correspondence of the (simplified) curves and its :class:`.MatchedPair`, the
    target's bounding-box centre the pair's scaling centre; notes on simplification are
    appended to ``messages``."""
    used = []
    for name, curve in (("source", source), ("target", target)):
        if isinstance(correspondence, str) and simplify > 0:
            tol_mm = simplify * curve.diagonal
            simple, kept = simplify_curve(curve, tol_mm)
            if len(kept) < len(curve.points):
                messages.append(f"{name} simplified from {len(curve.points)} to {len(kept)} "
                                f"vertices (within {tol_mm:.3g} mm)")
            curve = simple
        used.append(curve)
    corr = correspond(*used, correspondence=correspondence)
    lo, hi = target.points.min(0), target.points.max(0)
    base = MatchedPair(np.array(corr.source_points), np.array(corr.target_points), corr.closed,
                       corr.source_loop, corr.target_loop, (lo + hi) / 2)
    return corr, base


def _chosen(candidates: list, *, closed: bool, anchor, messages: list) -> tuple:
    """The side's name, the built structure and its u0 from the sorted ``candidates``:
    for a closed structure the first with an anchor that deploys (:func:`_anchored`), for
    an open one the first; their notes are appended to ``messages``."""
    if closed:
        name, built, u0_used, notes, anchor_notes = _anchored(candidates, anchor)
        messages.extend(notes)
        messages.extend(anchor_notes)
        return name, built, u0_used
    if anchor not in ("auto", 0):
        raise TopologyError(Problem("anchor", "an open structure is driven from its "
                                              "first matched vertex (anchor 0)"))
    name, built, u0_used, notes = candidates[0]
    messages.extend(notes)
    return name, built, u0_used


def _summary(built: Built, name: str) -> list:
    """Closing messages: the target's scaling, the side and size, a missed tolerance."""
    messages = []
    if built.scale > 1.0:
        messages.append(f"target scaled by {built.scale:.6g} about its bounding-box centre "
                        "so that every segment can deploy")
    messages.append(f"structure body on the {name} of the matched curves; "
                    f"{int(built.counts.sum())} units in {len(built.counts)} segments")
    q = built.quality
    if not q["within"]:
        messages.append(f"the envelope misses the tolerance: E_shape up to "
                        f"{q['shape_ratio']:.2%} and coverage up to {q['coverage_ratio']:.2%} "
                        "of the diagonal")
    return messages


def _adapt(match: MatchedPair, shapes: tuple, lam, user_u0, user_e0, tol, scale_target):
    """Build with the given unit size, or with the default halved while it misses."""
    tol_e, tol_c = tol
    u_default = DEFAULT_FRACTION * match.shortest_source_edge
    u0 = user_u0 if user_u0 is not None else u_default
    tries = 1 if user_u0 is not None else _MAX_HALVINGS + 1
    best, first_error = None, None
    for _ in range(tries):
        try:
            built = build_once(match, shapes, u0, u0 / lam, user_e0, scale_target=scale_target)
        except TopologyError as exc:
            first_error = first_error or exc
            if exc.code is Code.TOO_MANY_UNITS:
                break           # already too many units: smaller u0 only makes more
            u0 /= 2
            continue
        qd = built.quality
        qd["within"] = bool(qd["shape_ratio"] <= tol_e and qd["coverage_ratio"] <= tol_c)
        qd["score"] = max(qd["shape_ratio"] / tol_e, qd["coverage_ratio"] / tol_c)
        if best is None or qd["within"] or qd["score"] < best[0].quality["score"]:
            best = (built, u0)
        if qd["within"]:
            break
        u0 /= 2
    if best is None:
        assert first_error is not None       # every try failed, so one raised
        raise first_error
    built, u0 = best
    notes = []
    if user_u0 is None and u0 < u_default * 0.999:
        notes.append(f"u0 lowered from {u_default:.4g} mm (0.2 x shortest source edge) to "
                     f"{u0:.4g} mm so that the joint units fit and the envelope follows "
                     "both shapes")
    if user_e0 is None and np.any(np.abs(built.e0 - u0) > 1e-12 * u0):
        k = int(np.sum(np.abs(built.e0 - u0) > 1e-12 * u0))
        notes.append(f"{k} joint units use a top side e0 other than u0 to stay clear of "
                     "locking")
    return built, u0, tuple(notes)


def _anchored(candidates: list, anchor):
    """The first candidate (in preference order) with an anchor that deploys."""
    fallback = None
    for name, built, u0_used, notes in candidates:
        k_all = len(built.counts)
        if anchor != "auto":
            if anchor >= k_all:
                raise TopologyError(Problem("anchor", f"matched vertex {anchor} is out of "
                                                      f"range (0 to {k_all - 1})"))
            return name, built.starting_at(int(anchor)), u0_used, notes, []
        def numbered_from(j: int, b: Built = built) -> Structure:
            return b.starting_at(j).structure

        k, checks = choose_anchor(numbered_from, k_all)
        chosen = built.starting_at(k) if k else built
        chosen.quality["lsq_reach"] = next(c.reach for c in checks if c.vertex == k)
        chosen.quality["lsq_D_max"] = next(c.D_max for c in checks if c.vertex == k)
        if checks[-1].deploys:
            said = [] if k == 0 else [f"anchor on matched vertex {k}: from vertex 0 the "
                                      f"least-squares deployment {checks[0].describe()}"]
            return name, chosen, u0_used, notes, said
        if fallback is None:
            fallback = (name, chosen, u0_used, notes, [
                f"the least-squares deployment of this closed structure "
                f"{next(c for c in checks if c.vertex == k).describe()} from the best of "
                f"the {len(checks)} anchors tried (matched vertex {k}); geometry "
                "optimisation must remove that"])
    return fallback
