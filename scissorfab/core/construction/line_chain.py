"""Straight-arm chains from one open polyline to another, with the envelope on both.

The paper's wooden pieces (Fig. 15) deploy from a short line into an open polyline with
straight arms; Table 2 gives the star shelf 12 units and E_shape 0. The regular
construction (§5) cannot produce that: its straight arms are fitted after the fact
(:mod:`..optimisation.straighten`), so the envelope leaves the shapes, and it needs
several units per edge. Here the straight units are the unknowns instead:

* the chain has ``per_edge`` units on every target edge; the top pin of every unit line
  (the envelope) lies on the target at t = 1, on its vertices and, for extra units, along
  its edges, and along the source polyline, in order of arc length, at t = 0 (a straight
  line, as in the paper, or any open polyline: an arc, a wave);
* the unknowns are those slides and every line's bottom pin in both states;
* a unit made of two straight arms crossing at their pivot is rigid exactly when the pivot
  is as far from each of its four pins at t = 0 as at t = 1 (four equations per unit);
* hinge rows keep each pivot between ``FRACTION`` and ``1 - FRACTION`` of both arms, every
  line at least ``min_line`` long and consecutive t = 0 top pins ``min_pitch`` apart
  along the source;
  small regularising rows pull lines towards ``u0`` and ``u1`` and along the normals.

A second solve without the regularising rows takes the rigidity to round-off. The
structure is then built from the t = 0 pins alone, so its arms are rigid and straight by
construction; the deployment driven by the anchor reproduces the t = 1 state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from ...errors import Code, Problem, TopologyError
from ..model.assembly import assemble
from ..model.geometry import Curve, cross2, perp
from ..model.structure import Structure
from ..model.tolerance import TOL

__all__ = ["FRACTION", "LineChain", "construct_line_chain", "is_straight_line", "normals",
           "pivots", "source_polyline", "unrolled"]

#: Each pivot stays between this fraction and one minus it of both of its arms.
FRACTION = 0.2
_HINGE = 100.0       # weight of the hinge rows against the rigidity rows
_LIMIT = 10.0        # weight of the min_line and min_pitch rows
_REGULARISE = 1e-3   # weight of the pulls towards u0, u1 and the normals (first solve)
#: Rigidity misfit (mm) under which the chain counts as solved.
RIGID_TOL = 1e-6
#: Evaluations of the pulled solve before the polish (see :func:`construct_line_chain`).
_PULL_EVALUATIONS = 300
#: Steps of the continuation from a curved source's unrolled line to the source: started
#: on the curve itself, lines along a wave's alternating normals cross, and the pulled
#: solve ends with pivots off their arms (10 of 40 sizings of a 1.5-period wave to a bar
#: and of an arc to a zigzag; none with four steps).
CONTINUATION_STEPS = 4
#: A hinge rule broken by more than this fraction of itself (of ``min_line``, of
#: ``min_pitch``, or of an arm for the pivot's place) fails the chain.
HINGE_TOL = 0.02


@dataclass(frozen=True, slots=True)
class LineChain:
    """Outcome of :func:`construct_line_chain`.

    Attributes
    ----------
    structure : Structure
        Straight arms, pins at t = 0; ``per_edge`` units per segment, one segment per
        target edge.
    pins_t1 : ndarray, shape (A, 3, 2)
        Every arm's pins in the solved deployed state.
    rigidity : float
        Largest change of a pivot-to-pin distance between the two states (mm).
    success : bool
        ``rigidity`` below :data:`RIGID_TOL` and no hinge rule broken by more than
        :data:`HINGE_TOL` of itself.
    status : int
        0 solved, 1 not rigid, 2 a hinge rule (pivot place, line length, pitch) broken.
    message : str
    """

    structure: Structure
    pins_t1: np.ndarray
    rigidity: float
    success: bool
    status: int
    message: str


def is_straight_line(curve: Curve, *, tol: float | None = None) -> bool:
    """Whether an open curve's vertices lie on the segment between its ends, in order."""
    p = curve.points
    if curve.closed or len(p) < 2:
        return False
    d = p[-1] - p[0]
    length = float(np.hypot(*d))
    if length <= TOL.zero_edge:
        return False
    tol = TOL.constraint * 1e3 * length if tol is None else tol   # 1e-6 of the line
    off = np.abs(cross2(d, p - p[0])) / length
    along = (p - p[0]) @ d / length
    return bool(off.max() <= tol and np.all(np.diff(along) > 0))


def source_polyline(curve: Curve) -> np.ndarray:
    """The polyline a chain's t = 0 envelope pins slide along, (n, 2): a straight line's
    two ends (its inner vertices change nothing), otherwise the vertices without their
    zero-length edges. Its length is the arc length the pins share."""
    p = np.asarray(curve.points, float)
    if is_straight_line(curve):
        return p[[0, -1]]
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1)
                           > TOL.zero_edge])
    return p[keep]


def unrolled(points: np.ndarray) -> np.ndarray:
    """A polyline ``points`` (n, 2) laid out straight with the same edge lengths, (n, 2):
    along its chord (or its first edge, when its ends meet), centred on the chord's
    midpoint."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    d = points[-1] - points[0]
    if np.hypot(*d) <= TOL.zero_edge:
        d = points[1] - points[0]
    d = d / np.hypot(*d)
    return 0.5 * (points[0] + points[-1]) + (arc - 0.5 * arc[-1])[:, None] * d


def normals(points: np.ndarray) -> np.ndarray:
    """Unit normals on the left of an open polyline, bisectors at its inner vertices;
    ``points`` (..., n, 2)."""
    def unit(v):
        # pins may meet during a solve: a zero vector stays zero instead of NaN
        return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), TOL.length)

    t = np.diff(points, axis=-2)
    n = unit(perp(t))
    return unit(np.concatenate([n[..., :1, :], n[..., :-1, :] + n[..., 1:, :],
                                n[..., -1:, :]], axis=-2))


def pivots(top: np.ndarray, bottom: np.ndarray):
    """Crossing of A1 (top i -> bottom i+1) and A2 (bottom i -> top i+1) of every unit,
    and where it lies along each (fractions)."""
    r, s = bottom[1:] - top[:-1], top[1:] - bottom[:-1]
    q = bottom[:-1] - top[:-1]
    den = cross2(r, s)
    tiny = np.finfo(float).tiny         # parallel arms: no crossing, a huge fraction instead
    den = np.where(np.abs(den) > tiny, den, tiny)
    along1, along2 = cross2(q, s) / den, cross2(q, r) / den
    return top[:-1] + along1[:, None] * r, along1, along2


class _Problem:
    """Unknowns, residual and Jacobian sparsity for one chain."""

    def __init__(self, source, target, per, u0, u1, min_line, min_pitch):
        self.src = np.asarray(source, float)
        self.a, self.b = self.src[0], self.src[-1]
        # arc length at every source vertex, and as fractions of the whole (0 ... 1)
        self.arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.src, axis=0),
                                                                   axis=1))])
        self.frac = self.arc / self.arc[-1]
        self.t = target
        self.per = per
        self.m = per * (len(target) - 1)
        self.u = (u0, u1)
        self.min_line, self.min_pitch = min_line, min_pitch
        m, e = self.m, len(target) - 1
        n_s0, n_s1 = m - 1, e * (per - 1)
        self.n = n_s0 + n_s1 + 4 * (m + 1)
        k = np.arange(m + 1)
        # the unknowns each line k depends on, per state: [slide or -1, bottom x, bottom y]
        slide0 = np.where((k > 0) & (k < m), k - 1, -1)
        j, f = np.divmod(k, per)
        slide1 = np.where(f > 0, n_s0 + np.minimum(j, e - 1) * (per - 1) + f - 1, -1)
        base = n_s0 + n_s1
        self.owns = [np.stack([slide0, base + 2 * k, base + 2 * k + 1], 1),
                     np.stack([slide1, base + 2 * (m + 1) + 2 * k,
                               base + 2 * (m + 1) + 2 * k + 1], 1)]

    def unpack(self, x):
        """Top pins ``(top0, top1)``, each (m + 1, 2), and bottom pins (2, m + 1, 2) of
        every unit line in both states, from the unknowns ``x`` (n,)."""
        m, per, t = self.m, self.per, self.t
        s0, k = x[:m - 1], m - 1
        s1 = x[k:k + (len(t) - 1) * (per - 1)].reshape(len(t) - 1, per - 1)
        bottom = x[k + s1.size:].reshape(2, m + 1, 2)
        top0 = np.vstack([self.a, self.on_source(s0)[0], self.b])
        frac = np.hstack([np.zeros((len(t) - 1, 1)), s1]).reshape(-1)
        j = np.repeat(np.arange(len(t) - 1), per)
        top1 = np.vstack([t[j] + frac[:, None] * (t[j + 1] - t[j]), t[-1:]])
        return (top0, top1), bottom

    def on_source(self, s):
        """Points at arc-length fractions ``s`` (k,) of the source, (k, 2), and the
        source edge each lies on (k,); beyond the ends the end edges go on straight."""
        j = np.clip(np.searchsorted(self.frac, s, side="right") - 1, 0, len(self.src) - 2)
        # an edge of a continuation's polyline may pass through zero length
        f = (s - self.frac[j]) / np.maximum(self.frac[j + 1] - self.frac[j],
                                            np.finfo(float).tiny)
        return self.src[j] + f[:, None] * (self.src[j + 1] - self.src[j]), j

    def along(self, x, top0):
        """Arc length along the source (m + 1,), mm, of the t = 0 top pins ``top0``
        (m + 1, 2) that the unknowns ``x`` place."""
        s = np.concatenate([[0.0], x[:self.m - 1], [1.0]])
        j = self.on_source(s)[1]
        # on a two-vertex source: the distance from its first end
        return self.arc[j] + np.linalg.norm(top0 - self.src[j], axis=1)

    def start(self):
        """Unknowns (n,): pins evenly along both shapes, lines along the normals."""
        edge = np.linalg.norm(np.diff(self.t, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(np.repeat(edge / self.per, self.per))])
        s0 = along[1:-1] / along[-1]
        s1 = np.tile(np.arange(1, self.per) / self.per, (len(self.t) - 1, 1)).ravel()
        x = np.concatenate([s0, s1, np.zeros(4 * (self.m + 1))])
        tops, _ = self.unpack(x)
        bottom = [tops[s] + self.u[s] * normals(tops[s]) for s in (0, 1)]
        return np.concatenate([s0, s1, np.ravel(bottom)])

    def states(self, x):
        """``(tops, bottom, crossings)``: :meth:`unpack` and, per state, :func:`pivots`."""
        tops, bottom = self.unpack(x)
        return tops, bottom, [pivots(top, bot) for top, bot in zip(tops, bottom)]

    def rigidity(self, x, states=None):
        """Change of every pivot-to-pin distance between the states (4 m,), mm."""
        tops, bottom, crossings = states or self.states(x)
        reach = []
        for top, bot, (o, _, _) in zip(tops, bottom, crossings):
            ends = np.stack([top[:-1], bot[1:], bot[:-1], top[1:]], 1)
            reach.append(np.linalg.norm(o[:, None] - ends, axis=2))
        return (reach[0] - reach[1]).ravel()

    def hinges(self, x, states=None):
        """Rows that are 0 when the pivot, line and pitch rules hold (negative otherwise)."""
        tops, bottom, crossings = states or self.states(x)
        rows = [np.minimum(np.diff(self.along(x, tops[0])) - self.min_pitch, 0.0)]
        for top, bot, (_, f1, f2) in zip(tops, bottom, crossings):
            for f in (f1, f2):
                rows += [np.minimum(f - FRACTION, 0.0), np.minimum(1 - FRACTION - f, 0.0)]
            rows.append(np.minimum(np.linalg.norm(bot - top, axis=1) - self.min_line, 0.0))
        return rows

    def residual(self, x, regularise):
        """Rigidity, pitch, pivot and line rows, and with ``regularise`` the pulls."""
        states = self.states(x)
        tops, bottom, _ = states
        h = self.hinges(x, states)
        rows = [self.rigidity(x, states), _LIMIT * h[0]]
        for s in (0, 1):
            rows += [_HINGE * r for r in h[1 + 5 * s:5 + 5 * s]] + [_LIMIT * h[5 + 5 * s]]
            if regularise:
                line = bottom[s] - tops[s]
                rows += [regularise * (np.linalg.norm(line, axis=1) - self.u[s]),
                         regularise * cross2(normals(tops[s]), line)]
        return np.concatenate(rows)

    def sparsity(self, regularise):
        """Which unknowns each residual row can depend on (the rows of :meth:`residual`)."""
        m = self.m
        both = [np.concatenate([self.owns[0][k], self.owns[1][k]]) for k in range(m + 1)]
        rows = [np.concatenate([both[i], both[i + 1]]) for i in range(m) for _ in range(4)]
        rows += [np.concatenate([self.owns[0][k], self.owns[0][k + 1]]) for k in range(m)]
        for s in (0, 1):
            own = self.owns[s]
            unit = [np.concatenate([own[i], own[i + 1]]) for i in range(m)]
            rows += unit * 4 + [own[k] for k in range(m + 1)]
            if regularise:
                # the normal at line k follows the top pins of lines k - 1 to k + 1
                near = [np.concatenate([own[k]] + [own[q][:1] for q in (k - 1, k + 1)
                                                   if 0 <= q <= m]) for k in range(m + 1)]
                rows += [own[k] for k in range(m + 1)] + near
        pattern = lil_matrix((len(rows), self.n), dtype=int)
        for r, cols in enumerate(rows):
            cols = cols[cols >= 0]
            pattern[r, cols] = 1
        return pattern.tocsr()

    def pins(self, x):
        """(U, 2, 3, 2) in both states: A1 from a top pin to the next bottom one, A2 the
        other way, both through the pivot."""
        tops, bottom, crossings = self.states(x)
        out = []
        for top, bot, (o, _, _) in zip(tops, bottom, crossings):
            out.append(np.stack([np.stack([top[:-1], o, bot[1:]], 1),
                                 np.stack([bot[:-1], o, top[1:]], 1)], 1))
        return out


class _GroupedJacobian:
    """Forward-difference Jacobian that perturbs every group of columns sharing no row at
    once (Curtis-Powell-Reid), returned dense: the chain has a few dozen unknowns, where
    the exact trust-region solver beats an iterative sparse one."""

    def __init__(self, pattern, fun):
        self.pattern, self.fun = pattern.tocsc(), fun
        n = pattern.shape[1]
        self.group = np.full(n, -1)
        used = []                                  # rows touched by each group so far
        for c in range(n):
            rows = set(self.pattern.indices[self.pattern.indptr[c]:self.pattern.indptr[c + 1]])
            g = next((g for g, taken in enumerate(used) if not taken & rows), len(used))
            if g == len(used):
                used.append(set())
            used[g] |= rows
            self.group[c] = g
        rows, cols = self.pattern.nonzero()
        # per group: its columns, and the pattern's entries in them
        self.entries = [(np.flatnonzero(self.group == g), rows[self.group[cols] == g],
                         cols[self.group[cols] == g]) for g in range(len(used))]

    def __call__(self, x, *args):
        f0 = self.fun(x)
        jac = np.zeros((len(f0), len(x)))
        step = 1.5e-8 * np.maximum(1.0, np.abs(x))
        for cols, r, c in self.entries:
            dx = np.zeros_like(x)
            dx[cols] = step[cols]
            jac[r, c] = (self.fun(x + dx) - f0)[r] / step[c]
        return jac


def _polish(prob: _Problem, x: np.ndarray, *, steps: int = 20) -> np.ndarray:
    """Gauss-Newton on the rigidity rows alone, each step the least change (the rows are
    fewer than the unknowns); returns the most rigid iterate. Near a flat unit the rows
    are steep (a pivot slides fast along nearly parallel arms), so one step may overshoot
    before the next ones converge: steps are not required to improve."""
    jac = _GroupedJacobian(prob.sparsity(0.0)[:4 * prob.m], prob.rigidity)
    r = prob.rigidity(x)
    best = (np.abs(r).max(), x)
    for _ in range(steps):
        if best[0] <= 1e-3 * TOL.length or not np.isfinite(r).all():
            break
        x = x - np.linalg.lstsq(jac(x), r, rcond=None)[0]
        r = prob.rigidity(x)
        if np.abs(r).max() < best[0]:
            best = (np.abs(r).max(), x)
    return best[1]


def _pulled(prob: _Problem, x: np.ndarray) -> np.ndarray:
    """The regularised solve from ``x``: it chooses the basin and keeps the hinge rules;
    its optimum is a compromise that converges slowly and rests on hinge kinks. The polish
    (:func:`_polish`) then solves the rigidity rows alone (smooth, with more unknowns than
    rows) by the least change, which moves the pins by about the misfit left, far below
    any hinge's margin."""
    pulled = _GroupedJacobian(prob.sparsity(_REGULARISE),
                              lambda v: prob.residual(v, _REGULARISE))
    return least_squares(prob.residual, x, jac=pulled, args=(_REGULARISE,), x_scale="jac",
                         max_nfev=_PULL_EVALUATIONS).x


def construct_line_chain(source: Curve, target: Curve, *, u0: float, u1: float,
                         per_edge: int = 1, min_line: float = 0.0,
                         min_pitch: float = 0.0) -> LineChain:
    """Solve for a straight-arm chain whose envelope lies on an open polyline ``source``
    at t = 0 and on an open polyline ``target`` at t = 1.

    Parameters
    ----------
    source : Curve
        An open polyline the t = 0 envelope pins slide along by arc length, both ends
        taken (:func:`source_polyline`: a straight line's inner vertices are ignored).
    target : Curve
        An open polyline; ``per_edge`` units on each of its edges.
    u0, u1 : float
        Unit-line lengths the solve is pulled towards at t = 0 and t = 1 (mm).
    per_edge : int
    min_line : float
        Shortest unit line in either state (mm).
    min_pitch : float
        Least arc length along the source between consecutive envelope pins at t = 0
        (mm); on a straight line, their distance.

    Returns
    -------
    LineChain
        A chain that is not rigid, or breaks a hinge rule, is returned with ``success``
        False; only impossible inputs raise.

    Raises
    ------
    TopologyError
        When an input is impossible (a ValueError); the message names the parameter.
    """
    src = _checked_source(source, target, u0=u0, u1=u1, per_edge=per_edge,
                          min_line=min_line, min_pitch=min_pitch)
    prob, x = _solved(src, np.asarray(target.points, float), per_edge=int(per_edge),
                      u0=float(u0), u1=float(u1), min_line=float(min_line),
                      min_pitch=float(min_pitch))
    return _chain(prob, x, source, target)


def _checked_source(source, target, *, u0, u1, per_edge, min_line, min_pitch) -> np.ndarray:
    """:func:`construct_line_chain`'s inputs checked in order (TopologyError naming the
    first bad one); returns the source polyline the pins slide along, shape (n, 2)."""
    if not isinstance(source, Curve) or source.closed or len(source.points) < 2:
        raise TopologyError(Problem(
            "source", "must be an open polyline of at least two vertices", Code.SHAPE))
    src = source_polyline(source)
    if len(src) < 2:
        raise TopologyError(Problem(
            "source", "must have a positive length (its vertices all coincide)", Code.SHAPE))
    if not isinstance(target, Curve) or target.closed or len(target.points) < 2:
        raise TopologyError(Problem(
            "target", "must be an open polyline of at least two vertices", Code.SHAPE))
    for name, value in (("u0", u0), ("u1", u1)):
        if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value)
                and value > 0):
            raise TopologyError(Problem(
                name, f"must be a positive length, got {value!r}", Code.VALUE))
    if isinstance(per_edge, bool) or not isinstance(per_edge, (int, np.integer)) or per_edge < 1:
        raise TopologyError(Problem(
            "per_edge", f"must be a whole number of units, at least 1, got {per_edge!r}",
            Code.VALUE))
    for name, value in (("min_line", min_line), ("min_pitch", min_pitch)):
        if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value)
                and value >= 0):
            raise TopologyError(Problem(
                name, f"must be a length of at least 0, got {value!r}", Code.VALUE))
    return src


def _solved(src: np.ndarray, target: np.ndarray, *, per_edge: int, u0: float, u1: float,
            min_line: float, min_pitch: float) -> tuple:
    """The last stage's :class:`_Problem` and its polished unknowns.

    ``src`` of shape (n, 2) is the source polyline, ``target`` of shape (k, 2) the
    target's vertices.
    """
    # A curved source is reached from its unrolled line in steps, each solve starting
    # from the last: the slides are arc-length fractions, the same unknowns throughout.
    stages = [src]
    if len(src) > 2:
        line = unrolled(src)
        stages = [line + lam * (src - line)
                  for lam in np.linspace(0.0, 1.0, CONTINUATION_STEPS + 1)]
    x: np.ndarray | None = None
    for stage in stages:
        prob = _Problem(stage, target, per_edge, u0, u1, min_line, min_pitch)
        x = prob.start() if x is None else x
        x = _pulled(prob, x)
    assert x is not None      # stages is never empty
    return prob, _polish(prob, x)


def _chain(prob: _Problem, x: np.ndarray, source: Curve, target: Curve) -> LineChain:
    """The assembled chain of unknowns ``x``, its status from the hinge rules and the
    rigidity rows."""
    rigid = float(np.abs(prob.rigidity(x)).max())
    h = prob.hinges(x)
    # as fractions of each rule: the pivot rows are fractions of an arm already
    least_line = max(float(prob.min_line), TOL.length)
    scale = [max(float(prob.min_pitch), TOL.length)] + ([1.0] * 4 + [least_line]) * 2
    broken = float(-min((r / q).min() for r, q in zip(h, scale)))
    p0, p1 = prob.pins(x)
    per = prob.per
    segments = [p0[j * per:(j + 1) * per] for j in range(len(target.points) - 1)]
    structure = assemble(segments, closed=False, anchor_t1=p1[0, :, 0], source=source,
                         target=target)
    if broken > HINGE_TOL:
        status, message = 2, (f"a hinge rule (pivot place, line length or pitch) is broken "
                              f"by {broken:.1%} of itself")
    elif rigid > RIGID_TOL:
        status, message = 1, (f"the straight units are not rigid: a pivot moves {rigid:.3g} "
                              "mm relative to its pins between the two states")
    else:
        status, message = 0, f"{structure.n_units} straight units, rigid to {rigid:.2g} mm"
    return LineChain(structure=structure, pins_t1=p1.reshape(-1, 3, 2), rigidity=rigid,
                     success=status == 0, status=status, message=message)
