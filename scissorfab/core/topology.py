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

Defaults follow the paper (u0 = e0 = 0.2 L_min, u0 = 2 u1) with two adaptations, each
reported in ``Construction.messages``:

* u0 (and a default e0) is halved while the envelope misses ``shape_tolerance`` or
  ``coverage_tolerance`` in either state, or while the joint units do not fit on the
  shortest edges: the envelope's distance from the curve scales with u0;
* when e0 is not given, each joint unit takes the top side from ``E0_CHOICES`` x u0 that
  keeps it farthest from locking (its beams meeting) in both states, preferring e0 = u0.

A closed structure only closes exactly at t = 0 and t = 1; in between its least-squares
deployment (Eq. 7) spreads the misfit over the joints, and long lazy-tong segments amplify
joint deflections so much that this pose can drift until a unit flips (a jam), which
depends on where the anchor drives the ring. With ``anchor="auto"`` the ring is numbered
from the first matched vertex, in a spread-out order, whose anchor passes a coarse
deployment check (:func:`.simulate.simulate`, ``ANCHOR_CHECK_SAMPLES`` samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..errors import TopologyError
from .assembly import assemble
from .correspondence import Correspondence, correspond
from .geometry import Curve
from .joint_units import joint_health, joint_unit_pins, solve_joint_units, trapezoid_frame
from .metrics import coverage, shape_error
from .parallel_units import MIN_IDEAL_COUNT, ideal_count, parallel_pins, solve_parallel
from .segments import SegmentAxes, edge_frames, pin_offsets, solve_axes
from .simulate import SolverOptions, simulate
from .structure import Structure
from .tolerance import Tolerance

__all__ = ["Construction", "construct", "DEFAULT_FRACTION", "E0_CHOICES", "MAX_UNITS",
           "MAX_SCALE"]

#: u0 = e0 = DEFAULT_FRACTION x the shortest matched source edge (paper §5.2: mu = 0.2).
DEFAULT_FRACTION = 0.2
#: Top sides a joint unit may take, as multiples of u0, when e0 is not given.
E0_CHOICES = (1.0, 0.75, 0.5, 1.5, 0.25)
#: A joint unit this far from locking keeps e0 = u0 (|sin| of its beams' angle).
HEALTHY = 0.35
#: A construction needing more units than this is refused (raise u0 to get fewer).
MAX_UNITS = 5000
#: Largest automatic scaling of the target.
MAX_SCALE = 100.0
_MAX_HALVINGS = 8
#: Closed structures: anchors tried, and samples of the coarse deployment check of each.
ANCHOR_TRIES = 12
ANCHOR_CHECK_SAMPLES = 21
# The check only needs to find a lock, not to resolve its time finely.
_CHECK_OPTIONS = SolverOptions(tol=Tolerance(min_time_step=1e-3))
#: Largest deflection (mm) at t = 1 for the deployment to count as reaching the target.
CLOSURE = 1e-6


@dataclass(frozen=True, slots=True)
class Construction:
    """A constructed structure and how it was made.

    Attributes
    ----------
    structure : Structure
        Pins at t = 0, anchor placements at t = 0 and t = 1, matched shapes.
    pins_t1 : ndarray, shape (A, 3, 2)
        Every arm's pins in the constructed deployed state (t = 1).
    target_scale : float
        Factor applied to the target (about its bounding-box centre) to make it feasible.
    source, target : Curve
        The matched shapes as used (the target scaled), as in ``structure``.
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


@dataclass(frozen=True, slots=True)
class _Matched:
    """Matched vertices in the order the structure runs (its body on their right)."""

    source: np.ndarray
    target: np.ndarray
    closed: bool
    source_loop: bool
    target_loop: bool

    def reversed(self) -> "_Matched":
        if self.closed:
            s = np.roll(self.source[::-1], 1, axis=0)
            t = np.roll(self.target[::-1], 1, axis=0)
        else:
            s, t = self.source[::-1], self.target[::-1]
        return _Matched(s.copy(), t.copy(), self.closed, self.source_loop, self.target_loop)

    @property
    def n_segments(self) -> int:
        return len(self.source) if self.closed else len(self.source) - 1

    def next_vertex(self, j):
        return (np.asarray(j) + 1) % len(self.source) if self.closed else np.asarray(j) + 1

    def curve(self, points, loop) -> Curve:
        if self.closed or loop:
            return Curve(points[:-1] if loop else points, closed=True)
        return Curve(points, closed=False)

    def scaled_target(self, scale: float) -> np.ndarray:
        lo, hi = self.target.min(0), self.target.max(0)
        centre = (lo + hi) / 2
        return centre + scale * (self.target - centre)

    def edge_name(self, j: int) -> str:
        return f"edge {j} (matched vertex {j} to {int(self.next_vertex(j))})"


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TopologyError(f"{name}: must be a positive number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise TopologyError(f"{name}: must be a positive number, got {value!r}")
    return v


# -- the two states ----------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _Layout:
    scale: float
    frames: tuple          # Frames at t = 0 and t = 1
    pins: tuple            # joint-line envelope pins P at t = 0 and t = 1, each (K, 2)
    axes: tuple            # SegmentAxes at t = 0 and t = 1


def _source_state(match: _Matched, e_f: np.ndarray, e_l: np.ndarray):
    frames = edge_frames(match.source, closed=match.closed, loop=match.source_loop)
    s = pin_offsets(frames, e_f, e_l, closed=match.closed, loop=match.source_loop)
    pins = match.source + s[:, None] * frames.b
    axes = solve_axes(frames, pins, lambda a, b: (e_f, e_l), closed=match.closed)
    return frames, pins, axes


def _target_state(match: _Matched, u0, u1, e_f, e_l, axes0: SegmentAxes, scale: float):
    """State t = 1 with the target scaled by ``scale``: the top sides follow Eq. 9."""
    pts = match.scaled_target(scale)
    frames = edge_frames(pts, closed=match.closed, loop=match.target_loop)
    th0_f, th0_l = axes0.theta_first, axes0.theta_last

    def top_sides(th_f, th_l):
        return (solve_joint_units(u0, u1, e_f, th0_f, th_f).e1,
                solve_joint_units(u0, u1, e_l, th0_l, th_l).e1)

    j = np.arange(match.n_segments)
    _, _, th1_f = trapezoid_frame(frames.b[j], frames.n)
    _, _, th1_l = trapezoid_frame(frames.n, frames.b[match.next_vertex(j)])
    s = pin_offsets(frames, *top_sides(th1_f, th1_l), closed=match.closed,
                    loop=match.target_loop)
    pins = pts + s[:, None] * frames.b
    return frames, pins, solve_axes(frames, pins, top_sides, closed=match.closed)


def _units_that_fit(match, u0, u1, e_f, e_l, axes0, scale) -> np.ndarray:
    axes1 = _target_state(match, u0, u1, e_f, e_l, axes0, scale)[2]
    n = ideal_count(axes0.span, axes1.span, u0, u1)
    return np.where(np.isfinite(n), n, 0.0)


def _layout(match: _Matched, u0, u1, e_f, e_l, *, scale_target: bool) -> _Layout:
    """Both states, with the target scaled up just enough for every segment to deploy."""
    f0, p0, axes0 = _source_state(match, e_f, e_l)
    short = np.flatnonzero(axes0.span <= 0)
    if short.size:
        j = int(short[0])
        raise TopologyError(
            f"{match.edge_name(j)}: the source edge ({f0.lengths[j]:.4g} mm) is "
            f"{-axes0.span[j]:.3g} mm too short for the joint units at its ends "
            f"(u0 = {u0:.4g} mm, e0 up to {max(e_f[j], e_l[j]):.4g} mm); lower u0 and e0")
    n1 = _units_that_fit(match, u0, u1, e_f, e_l, axes0, 1.0)
    scale = 1.0
    if np.any(n1 < MIN_IDEAL_COUNT):
        j = int(np.argmin(n1))
        if not scale_target:
            raise TopologyError(
                f"{match.edge_name(j)}: the target edge is too short to deploy from the "
                f"source edge ({n1[j]:.3g} parallel units fit, at least {MIN_IDEAL_COUNT} "
                f"are needed); scale the target up by {_needed_scale(match, u0, u1, e_f, e_l, axes0):.4g}")
        scale = _needed_scale(match, u0, u1, e_f, e_l, axes0)
    f1, p1, axes1 = _target_state(match, u0, u1, e_f, e_l, axes0, scale)
    return _Layout(scale, (f0, f1), (p0, p1), (axes0, axes1))


def _needed_scale(match, u0, u1, e_f, e_l, axes0) -> float:
    """Smallest target scale >= 1 with N >= MIN_IDEAL_COUNT on every segment (bisection)."""
    def fits(scale):
        return bool(np.all(_units_that_fit(match, u0, u1, e_f, e_l, axes0, scale)
                           >= MIN_IDEAL_COUNT))

    lo, hi = 1.0, 2.0
    while not fits(hi):
        lo, hi = hi, 2 * hi
        if hi > MAX_SCALE:
            n = _units_that_fit(match, u0, u1, e_f, e_l, axes0, MAX_SCALE)
            j = int(np.argmin(n))
            raise TopologyError(
                f"{match.edge_name(j)}: even with the target scaled by {MAX_SCALE:g} its "
                f"edge is too short to deploy from the source edge")
    while hi - lo > 1e-7 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


# -- one construction ---------------------------------------------------------------------
def _joint_solutions(u0, u1, e_f, e_l, axes0: SegmentAxes, axes1: SegmentAxes):
    first = solve_joint_units(u0, u1, e_f, axes0.theta_first, axes1.theta_first)
    last = solve_joint_units(u0, u1, e_l, axes0.theta_last, axes1.theta_last)
    return first, last


def _choose_top_sides(match, u0, u1, *, scale_target: bool):
    """Per joint unit, the e0 of ``E0_CHOICES`` x u0 that keeps it farthest from locking."""
    m = match.n_segments
    e_f = np.full(m, u0)
    e_l = np.full(m, u0)
    lay = _layout(match, u0, u1, e_f, e_l, scale_target=scale_target)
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
class _Built:
    structure: Structure
    pins_t1: np.ndarray
    scale: float
    counts: np.ndarray
    e0: np.ndarray
    quality: dict
    source: Curve
    target: Curve
    segments: tuple        # per-segment unit pins at t = 0 and at t = 1

    def starting_at(self, k: int) -> "_Built":
        """The same closed structure numbered from segment k (its anchor moves there)."""
        seg0, seg1 = (list(s[k:]) + list(s[:k]) for s in self.segments)
        p1 = np.concatenate(seg1).reshape(-1, 3, 2)
        structure = assemble(seg0, closed=True, anchor_t1=p1[[0, 1], 0],
                             source=self.source, target=self.target)
        return _Built(structure, p1, self.scale, np.roll(self.counts, -k),
                      np.roll(self.e0, -k, axis=0), self.quality, self.source, self.target,
                      (tuple(seg0), tuple(seg1)))


def _build(match: _Matched, u0: float, u1: float, e0, *, scale_target: bool) -> _Built:
    m = match.n_segments
    if e0 is None:
        e_f, e_l = _choose_top_sides(match, u0, u1, scale_target=scale_target)
    else:
        e_f, e_l = np.full(m, e0), np.full(m, e0)
    lay = _layout(match, u0, u1, e_f, e_l, scale_target=scale_target)
    a0, a1 = lay.axes
    joints = _joint_solutions(u0, u1, e_f, e_l, a0, a1)
    for which, sol, th0, th1 in (("first", joints[0], a0.theta_first, a1.theta_first),
                                 ("last", joints[1], a0.theta_last, a1.theta_last)):
        bad = np.flatnonzero(~sol.ok)
        if bad.size:
            j = int(bad[0])
            v = j if which == "first" else int(match.next_vertex(j))
            raise TopologyError(
                f"matched vertex {v}: no symmetric joint unit turns its unit lines from "
                f"{math.degrees(th0[j]):.1f} to {math.degrees(th1[j]):.1f} degrees with "
                f"u0 = {u0:.4g} mm, e0 = {sol.e0[j]:.4g} mm: {sol.reason[j]}")
    par = solve_parallel(a0.span, a1.span, u0, u1)
    counts = par.count + 2
    if counts.sum() > MAX_UNITS:
        raise TopologyError(f"u0: {u0:.4g} mm would need {int(counts.sum())} units (more "
                            f"than {MAX_UNITS}); raise u0")
    seg0 = _segment_pins(a0, lay.pins[0], joints, par, u0, state=0, closed=match.closed)
    seg1 = _segment_pins(a1, lay.pins[1], joints, par, u1, state=1, closed=match.closed)
    src = match.curve(match.source, match.source_loop)
    tgt = match.curve(match.scaled_target(lay.scale), match.target_loop)
    p1 = np.concatenate(seg1).reshape(-1, 3, 2)
    structure = assemble(seg0, closed=match.closed, anchor_t1=p1[[0, 1], 0], source=src,
                         target=tgt)
    quality = _quality(structure, p1, src, tgt)
    health = min(float(joint_health(joints[0], u0, u1, a0.theta_first, a1.theta_first).min()),
                 float(joint_health(joints[1], u0, u1, a0.theta_last, a1.theta_last).min()))
    quality["joint_health"] = health
    return _Built(structure, p1, lay.scale, counts, np.stack([e_f, e_l], axis=1), quality,
                  src, tgt, (tuple(seg0), tuple(seg1)))


def _segment_pins(axes: SegmentAxes, pins: np.ndarray, joints, par, u: float, *, state: int,
                  closed: bool) -> list:
    """Per-segment unit pins, each (n_j, 2, 3, 2), in one state."""
    m = len(axes.d)
    first, last = joints
    uu = np.full(m, u)
    starts = pins[:m] if closed else pins[:-1]
    jf = joint_unit_pins(starts, *axes.frame_first, axes.e_first, uu, axes.theta_first,
                         first.z0 if state == 0 else first.z1)
    jl = joint_unit_pins(axes.q_b, *axes.frame_last, axes.e_last, uu, axes.theta_last,
                         last.z0 if state == 0 else last.z1)
    phi = par.phi0 if state == 0 else par.phi1
    out = []
    for j in range(m):
        mid = parallel_pins(axes.q_a[j], axes.d[j], axes.n[j], a=par.a[j], b=par.b[j],
                            phi=phi[j], count=int(par.count[j]))
        out.append(np.concatenate([jf[j:j + 1], mid, jl[j:j + 1]]))
    return out


def _quality(structure: Structure, pins_t1: np.ndarray, source: Curve, target: Curve) -> dict:
    d0, d1 = source.diagonal, target.diagonal
    e0 = shape_error(structure, structure.pins, source)
    e1 = shape_error(structure, pins_t1, target)
    c0 = coverage(structure, structure.pins, source)
    c1 = coverage(structure, pins_t1, target)
    return {"E_shape_t0": e0, "E_shape_t1": e1, "coverage_t0": c0, "coverage_t1": c1,
            "diagonal_t0": d0, "diagonal_t1": d1,
            "shape_ratio": max(e0 / d0, e1 / d1), "coverage_ratio": max(c0 / d0, c1 / d1)}


# -- public entry --------------------------------------------------------------------------
def construct(source: Curve, target: Curve, *, correspondence="auto", u0=None, e0=None,
              ratio=2.0, scale_target: bool = True, side: str = "auto", anchor="auto",
              shape_tolerance: float = 0.01, coverage_tolerance: float = 0.025) -> Construction:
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
    shape_tolerance, coverage_tolerance : float
        Targets for the default unit size, as fractions of each shape's bounding-box
        diagonal: E_shape (Eq. 13) and the coverage distance, in both states.

    Returns
    -------
    Construction

    Raises
    ------
    TopologyError
        The shapes cannot be joined as asked; the message names the edge or vertex.
    """
    if not isinstance(source, Curve) or not isinstance(target, Curve):
        raise TopologyError("source/target: must be Curve objects")
    lam = _positive("ratio", ratio)
    if lam <= 1.0:
        raise TopologyError(f"ratio: u0 / u1 must be greater than 1, got {ratio!r}")
    user_u0 = None if u0 is None else _positive("u0", u0)
    user_e0 = None if e0 is None else _positive("e0", e0)
    if side not in ("auto", "right", "left"):
        raise TopologyError(f'side: must be "auto", "right" or "left", got {side!r}')
    tol = (_positive("shape_tolerance", shape_tolerance),
           _positive("coverage_tolerance", coverage_tolerance))
    if not (anchor == "auto" or (isinstance(anchor, (int, np.integer))
                                 and not isinstance(anchor, bool) and anchor >= 0)):
        raise TopologyError(f'anchor: must be "auto" or a matched vertex number, got {anchor!r}')
    corr = correspond(source, target, correspondence=correspondence)
    base = _Matched(np.array(corr.source_points), np.array(corr.target_points), corr.closed,
                    corr.source_loop, corr.target_loop)
    options = {"right": [("right", base)], "left": [("left", base.reversed())]}
    options["auto"] = options["right"] + options["left"]
    candidates, errors = [], []
    for name, match in options[side]:
        try:
            built, u0_used, notes = _adapt(match, lam, user_u0, user_e0, tol, scale_target)
        except TopologyError as exc:
            errors.append(exc)
            continue
        candidates.append((name, built, u0_used, notes))
    if not candidates:
        raise errors[0]
    # Within the tolerances first, then the target as given (least scaling), then fewer units.
    name, built, u0_used, notes = min(
        candidates, key=lambda c: (not c[1].quality["within"], round(c[1].scale, 6),
                                   int(c[1].counts.sum()), c[1].quality["score"]))
    messages = list(notes)
    if corr.closed:
        built, note = _place_anchor(built, anchor)
        messages.extend(note)
    elif anchor not in ("auto", 0):
        raise TopologyError("anchor: an open structure is driven from its first matched "
                            "vertex (anchor 0)")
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
    return Construction(structure=built.structure, pins_t1=built.pins_t1,
                        target_scale=built.scale, source=built.source, target=built.target,
                        correspondence=corr, u0=u0_used, u1=u0_used / lam, e0=built.e0,
                        counts=built.counts, quality=q, messages=tuple(messages))


def _adapt(match: _Matched, lam, user_u0, user_e0, tol, scale_target):
    """Build with the given unit size, or with the default halved while it misses."""
    tol_e, tol_c = tol
    q = np.roll(match.source, -1, axis=0) if match.closed else match.source[1:]
    l_min = float(np.linalg.norm(q - match.source[: len(q)], axis=1).min())
    u_default = DEFAULT_FRACTION * l_min
    u0 = user_u0 if user_u0 is not None else u_default
    tries = 1 if user_u0 is not None else _MAX_HALVINGS + 1
    best, first_error = None, None
    for _ in range(tries):
        try:
            built = _build(match, u0, u0 / lam, user_e0, scale_target=scale_target)
        except TopologyError as exc:
            first_error = first_error or exc
            if str(exc).startswith("u0:"):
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


def _spread_order(k: int) -> list:
    """0, then the other indices of range(k) in a low-discrepancy (golden ratio) order."""
    order = [0]
    seen = {0}
    for i in range(1, 8 * k):
        j = int(((i * 0.6180339887498949) % 1.0) * k)
        if j not in seen:
            seen.add(j)
            order.append(j)
        if len(order) == k:
            break
    return order + [j for j in range(k) if j not in seen]


def _place_anchor(built: _Built, anchor):
    """Number a closed ring from the requested vertex, or from one that deploys."""
    k_all = len(built.counts)
    if anchor != "auto":
        if anchor >= k_all:
            raise TopologyError(f"anchor: matched vertex {anchor} is out of range "
                                f"(0 to {k_all - 1})")
        return (built.starting_at(int(anchor)) if anchor else built), []
    best = None
    for tried, k in enumerate(_spread_order(k_all)[:ANCHOR_TRIES], start=1):
        cand = built.starting_at(k) if k else built
        dep = simulate(cand.structure, samples=ANCHOR_CHECK_SAMPLES, options=_CHECK_OPTIONS)
        reach = float(dep.locks[0].t) if dep.locks else 1.0
        # Reaching t = 1 on another branch leaves the ring open there.
        closes = bool(dep.times[-1] == 1.0 and dep.deflections[-1].max() <= CLOSURE)
        if not dep.locks and not closes:
            reach = 0.999
        cand.quality["lsq_reach"] = reach
        cand.quality["lsq_D_max"] = dep.D_max
        if not dep.locks and closes:
            note = [] if k == 0 else [
                f"anchor on matched vertex {k}: from vertex 0 the least-squares deployment "
                + ("does not reach the target" if best[2] >= 0.999 else
                   f"locks at t = {best[2]:.3g}")]
            return cand, [n for n in note if n]
        if best is None or reach > best[2]:
            best = (cand, k, reach, dep)
    cand, k, reach, dep = best
    what = ("misses the target state" if reach >= 0.999 else f"locks at t = {reach:.3g}")
    return cand, [f"the least-squares deployment of this closed structure {what} from "
                  f"every one of the {min(ANCHOR_TRIES, k_all)} anchors tried (best: "
                  f"matched vertex {k}); geometry optimisation must remove that"]
