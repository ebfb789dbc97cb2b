"""Tracing helpers for the example designs: strokes, resampling, matched vertices.

Used by ``make_paper_designs.py``. numpy only (no scissorfab import), so the design files
can be regenerated without the package.

A pair of curves is resampled to the same number of vertices K: both curves are walked by
arc length between matched landmarks and every sharp corner of either curve keeps a vertex,
so vertex i of one corresponds to vertex i of the other and matched edges keep nearly one
length ratio (free vertices are then relaxed so that a corner kept on one curve only does
not leave a single short edge).
"""

from __future__ import annotations

import math

import numpy as np

# A bend sharper than this between consecutive dense segments is a corner that keeps a vertex.
CORNER_TURN = math.radians(20.0)
# Dense sampling step of arcs and Bezier strokes, as a turning angle (arcs) or count (Bezier).
ARC_STEP = math.radians(2.0)
BEZIER_SAMPLES = 64


class Path2:
    """A dense polyline built from strokes, in order; coordinates in mm."""

    def __init__(self, start):
        self.pts = [np.asarray(start, float)]

    @property
    def end(self) -> np.ndarray:
        return self.pts[-1]

    def line_to(self, *points) -> "Path2":
        for p in points:
            self.pts.append(np.asarray(p, float))
        return self

    def arc(self, centre, radius, a0, a1) -> "Path2":
        """Arc from angle a0 to a1 (degrees; a1 < a0 runs clockwise), joined by a line."""
        c = np.asarray(centre, float)
        n = max(2, int(math.ceil(abs(math.radians(a1 - a0)) / ARC_STEP)))
        a = np.radians(np.linspace(a0, a1, n + 1))
        pts = c + radius * np.stack([np.cos(a), np.sin(a)], 1)
        if np.linalg.norm(pts[0] - self.end) < 1e-9:
            pts = pts[1:]
        self.pts.extend(pts)
        return self

    def bezier(self, *controls) -> "Path2":
        """Bezier stroke from the current end through the given control points to the last."""
        ctrl = np.vstack([self.end[None], np.asarray(controls, float)])
        deg = len(ctrl) - 1
        s = np.linspace(0.0, 1.0, BEZIER_SAMPLES + 1)[1:, None]
        coef = [math.comb(deg, k) for k in range(deg + 1)]
        pts = sum(coef[k] * s ** k * (1 - s) ** (deg - k) * ctrl[k] for k in range(deg + 1))
        self.pts.extend(pts)
        return self

    def array(self, closed: bool) -> np.ndarray:
        p = np.asarray(self.pts)
        keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
        p = p[keep]
        if closed and np.linalg.norm(p[0] - p[-1]) < 1e-9:
            p = p[:-1]
        return p


def polygon(*points) -> np.ndarray:
    return np.asarray(points, float)


def circle(centre, radius, *, start=-90.0) -> np.ndarray:
    """Dense counter-clockwise circle starting at angle ``start`` (degrees)."""
    return Path2(np.asarray(centre) + radius * np.array(
        [math.cos(math.radians(start)), math.sin(math.radians(start))])).arc(
        centre, radius, start, start + 360.0).array(closed=True)


def signed_area(p: np.ndarray) -> float:
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def counter_clockwise(p: np.ndarray) -> np.ndarray:
    """The closed curve walked counter-clockwise, keeping its first vertex."""
    return p if signed_area(p) > 0 else np.vstack([p[:1], p[:0:-1]])


def _nearest(dense: np.ndarray, point) -> int:
    return int(np.argmin(np.linalg.norm(dense - np.asarray(point, float), axis=1)))


def _corners(dense: np.ndarray, closed: bool) -> np.ndarray:
    """Indices of dense vertices where the curve turns sharply (plus open ends)."""
    prev = dense - np.roll(dense, 1, axis=0)
    nxt = np.roll(dense, -1, axis=0) - dense
    turn = np.abs(np.arctan2(prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0],
                             np.einsum("ij,ij->i", prev, nxt)))
    sharp = turn > CORNER_TURN
    if not closed:
        sharp[0] = sharp[-1] = True
    return np.flatnonzero(sharp)


def _arc(dense: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]


def _at(dense: np.ndarray, pos: np.ndarray) -> np.ndarray:
    s = _arc(dense)
    return np.stack([np.interp(pos, s, dense[:, 0]), np.interp(pos, s, dense[:, 1])], 1)


def _indices(want: np.ndarray, n: int) -> list:
    """Strictly increasing integers in 1..n-1 nearest to ``want`` (least squares, by DP)."""
    k = len(want)
    if k == 0:
        return []
    cost = np.full((k, n + 1), np.inf)
    back = np.zeros((k, n + 1), int)
    cost[0, 1:n] = (np.arange(1, n) - want[0]) ** 2
    for j in range(1, k):
        best = np.minimum.accumulate(cost[j - 1])          # best over indices <= i
        arg = np.array([int(np.argmin(cost[j - 1][: i + 1])) for i in range(n + 1)])
        for i in range(j + 1, n):
            cost[j, i] = best[i - 1] + (i - want[j]) ** 2
            back[j, i] = arg[i - 1]
    out = [int(np.argmin(cost[-1]))]
    for j in range(k - 1, 0, -1):
        out.append(int(back[j, out[-1]]))
    return out[::-1]


def _sample_pair(sd, sc, td, tc, n: int):
    """n + 1 matched points on each of two pieces, at common arc-length fractions.

    Every corner of either piece gets a vertex index near its own arc-length fraction; both
    pieces put a vertex at that fraction, so matched edges keep one length ratio (the ratio
    of the piece lengths) wherever both are straight. A corner of one piece that lies close
    to a corner of the other shares its index; each piece then keeps its own corner exactly.
    """
    ss, ts = _arc(sd), _arc(td)
    corners = sorted([(ss[c] / ss[-1], 0) for c in sc if 0 < c < len(sd) - 1]
                     + [(ts[c] / ts[-1], 1) for c in tc if 0 < c < len(td) - 1])
    groups = []
    for g, owner in corners:
        last = groups[-1] if groups else None
        if last and owner not in last and g - max(last.values()) < 0.5 / n:
            last[owner] = g
        else:
            groups.append({owner: g})
    n = max(n, len(groups) + 1)
    where = [float(np.mean(list(grp.values()))) for grp in groups]
    fixed = {0: (0.0, {}), n: (1.0, {})}
    for i, f, grp in zip(_indices(np.asarray(where) * n, n), where, groups):
        fixed[i] = (f, grp)
    keys = sorted(fixed)
    common = np.interp(np.arange(n + 1), keys, [fixed[k][0] for k in keys])
    f = [common.copy(), common.copy()]
    pinned = [np.zeros(n + 1, bool), np.zeros(n + 1, bool)]
    for owner in (0, 1):
        pinned[owner][[0, n]] = True
        for k in keys:
            if owner in fixed[k][1]:
                f[owner][k] = fixed[k][1][owner]
                pinned[owner][k] = True
    _relax(f, pinned)
    return [_at(sd, f[0] * ss[-1]), _at(td, f[1] * ts[-1])]


def _relax(f, pinned, sweeps: int = 300) -> None:
    """Slide the free vertices of both pieces (in place) so that matched edges keep equal
    length ratios: a corner kept on one piece only would otherwise make one short edge.

    A vertex free on both pieces sits midway on the target and follows on the source; a
    vertex pinned on one piece moves on the other so its two edges have equal ratios.
    """
    fs, ft = f
    n = len(fs) - 1
    for _ in range(sweeps):
        for i in range(1, n):
            if not pinned[1][i] and not pinned[0][i]:
                ft[i] = 0.5 * (ft[i - 1] + ft[i + 1])
            if not pinned[0][i]:
                w = (ft[i] - ft[i - 1]) / (ft[i + 1] - ft[i - 1])
                fs[i] = fs[i - 1] + w * (fs[i + 1] - fs[i - 1])
            elif not pinned[1][i]:
                w = (fs[i] - fs[i - 1]) / (fs[i + 1] - fs[i - 1])
                ft[i] = ft[i - 1] + w * (ft[i + 1] - ft[i - 1])


def _densify(p: np.ndarray, closed: bool, parts: int = 2000) -> np.ndarray:
    """Insert collinear points so that landmarks can be found anywhere along an edge."""
    q = np.vstack([p, p[:1]]) if closed else p
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    step = seg.sum() / parts
    out = [q[:1]]
    for a, b, n in zip(q[:-1], q[1:], np.maximum(1, np.ceil(seg / step)).astype(int)):
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    out = np.vstack(out)
    return out[:-1] if closed else out


def split(dense: np.ndarray, closed: bool, marks) -> list:
    """Cut a dense curve at the vertices nearest to the landmark points ``marks``.

    For a closed curve the first mark is its start; it returns len(marks) pieces, each
    running from one mark to the next (the last back to the first). For an open curve the
    ends are implicit and it returns len(marks) + 1 pieces.
    """
    dense = _densify(dense, closed)
    if closed:
        start = _nearest(dense, marks[0])
        dense = np.roll(dense, -start, axis=0)
        idx = [0] + [_nearest(dense, m) for m in marks[1:]] + [len(dense)]
        ring = np.vstack([dense, dense[:1]])
        corner = _corners(dense, True)
    else:
        idx = [0] + [_nearest(dense, m) for m in marks] + [len(dense) - 1]
        ring = dense
        corner = _corners(dense, False)
    if any(a >= b for a, b in zip(idx, idx[1:])):
        raise ValueError(f"landmarks out of order along the curve: {idx}")
    pieces = []
    for a, b in zip(idx, idx[1:]):
        local = corner[(corner > a) & (corner < b)] - a
        pieces.append((ring[a:b + 1], local))
    return pieces


def path_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def matched(source, source_closed, target, target_closed, marks_source, marks_target, *,
            spacing: float, counts=None):
    """Both curves with matched vertices, piece by piece between landmarks.

    Each piece gets round(target length / spacing) edges unless ``counts`` gives them.
    Returns (source points, target points); for an open source and a closed target the
    source has one vertex more (its last one maps onto the target's vertex 0).
    """
    turn = [signed_area(c) > 0 for c, closed in ((source, source_closed),
                                                  (target, target_closed)) if closed]
    if len(set(turn)) > 1:
        raise ValueError("the two closed curves turn opposite ways: landmarks would mirror")
    if turn and not turn[0]:
        # Walk both closed curves counter-clockwise; the landmark order turns round too.
        source = counter_clockwise(source) if source_closed else source
        target = counter_clockwise(target) if target_closed else target
        marks_source = marks_source[:1] + marks_source[:0:-1]
        marks_target = marks_target[:1] + marks_target[:0:-1]
        counts = None if counts is None else counts[::-1]
    sp = split(source, source_closed, marks_source)
    tp = split(target, target_closed, marks_target)
    if len(sp) != len(tp):
        raise ValueError(f"{len(sp)} source pieces against {len(tp)} target pieces")
    src, tgt = [], []
    for k, ((sd, sc), (td, tc)) in enumerate(zip(sp, tp)):
        n = counts[k] if counts else max(1, int(round(path_length(td) / spacing)))
        s_pts, t_pts = _sample_pair(sd, sc, td, tc, n)
        src.append(s_pts if k == 0 else s_pts[1:])
        tgt.append(t_pts if k == 0 else t_pts[1:])
    src, tgt = np.vstack(src), np.vstack(tgt)
    if source_closed:
        src = src[:-1]
    if target_closed:
        tgt = tgt[:-1]
    return src, tgt


def edge_lengths(p: np.ndarray, closed: bool) -> np.ndarray:
    q = np.roll(p, -1, axis=0) if closed else p[1:]
    return np.linalg.norm(q - p[: len(q)], axis=1)


def fit_source(src, source_closed, tgt, target_closed, shrink: float, *, at=None):
    """Scale the source about its centre so max(source edge / target edge) == shrink,
    then move its centre to ``at`` (default: the target's bounding-box centre)."""
    l0 = edge_lengths(src, source_closed)
    l1 = edge_lengths(tgt, target_closed)
    m = min(len(l0), len(l1))
    scale = shrink / float(np.max(l0[:m] / l1[:m]))
    centre = 0.5 * (src.min(0) + src.max(0))
    goal = 0.5 * (tgt.min(0) + tgt.max(0)) if at is None else np.asarray(at, float)
    return (src - centre) * scale + goal
