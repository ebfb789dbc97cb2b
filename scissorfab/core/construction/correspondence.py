"""Vertex correspondence between two polylines (paper §5, after [33]).

After correspondence both shapes have K matched vertices. A correspondence is a chain of
*anchors*, pairs of original vertices matched to each other; between two consecutive
anchors the vertices of both sub-chains are merged by relative arc length, so every vertex
of one curve gets a partner inserted on an edge of the other. Inside such a block every
matched edge has the same length ratio, which keeps the cost local to the block.

The automatic correspondence is the least-cost chain of blocks (dynamic programming over
the two polylines), with a cost mixing

* stretch: (log of the block's length ratio - log of the overall ratio)^2, weighted by the
  block's mean share of the two curves' lengths;
* bend: (turning angle at one anchor - turning angle at its partner)^2, and turning^2 for
  a vertex whose partner is an inserted (straight) point;
* short edges: a penalty for merged edges much shorter than the curves' own edges, since
  the shortest edge sets the unit size (u0 = 0.2 L_min).

Closed curves try every starting offset of the target (and both directions round it).
With one curve open and the other closed (the paper's line -> Mickey) the closed curve is
cut at one vertex and becomes an open chain whose two ends are that vertex: the structure
is open, and its two end unit lines meet there (at t = 1 for a closed target, at t = 0
for a closed source). Open curves are matched end to end in the order given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import Code, Problem, TopologyError
from ..model.geometry import Curve, cross2, douglas_peucker, douglas_peucker_closed
from .matching import (Chain, allowed_block, block_costs, block_windows, make_chain, reorder,
                       turning_angles)

__all__ = ["Correspondence", "correspond", "simplify", "turning_angles", "DEFAULT_WEIGHTS"]

#: stretch, bend, short-edge weights of the automatic correspondence.
DEFAULT_WEIGHTS = (1.0, 0.1, 1.0)
# Above this much work (offsets x cells x block shapes) the offset search first ranks the
# offsets by a cheap alignment and runs the programme on the best few.
_FULL_SEARCH_WORK = 2e7
_CANDIDATE_OFFSETS = 12



def _refuse(rule: str, *, key: str = "correspondence") -> TopologyError:
    """The error for vertex pairs that cannot be matched as given."""
    return TopologyError(Problem(key, rule, Code.CORRESPONDENCE))


@dataclass(frozen=True, slots=True)
class Correspondence:
    """Two matched polylines.

    Attributes
    ----------
    source_points, target_points : ndarray, shape (K, 2)
        Matched vertices, in order. For an open chain cut from a closed curve (a *loop*
        side) the last point repeats the first.
    closed : bool
        Both curves closed: a closed chain of K segments; otherwise open, K - 1 segments.
    source_loop, target_loop : bool
        The open chain's two ends meet on that curve (it was cut from a closed curve).
    source_index, target_index : ndarray of int, shape (K,)
        Original vertex number of every matched vertex, -1 where it was inserted.
    pairs : ndarray of int, shape (P, 2)
        The anchors (source vertex, target vertex).
    cost : float
        Correspondence cost (0 for a manual one).
    """

    source_points: np.ndarray
    target_points: np.ndarray
    closed: bool
    source_loop: bool
    target_loop: bool
    source_index: np.ndarray
    target_index: np.ndarray
    pairs: np.ndarray
    cost: float

    @property
    def n_vertices(self) -> int:
        return int(len(self.source_points))

    @property
    def n_segments(self) -> int:
        k = self.n_vertices
        return k if self.closed else k - 1

    def _curve(self, points, loop) -> Curve:
        if self.closed or loop:
            return Curve(points[:-1] if loop else points, closed=True)
        return Curve(points, closed=False)

    @property
    def source(self) -> Curve:
        """The matched source as a Curve (closed again for a loop side)."""
        return self._curve(self.source_points, self.source_loop)

    @property
    def target(self) -> Curve:
        """The matched target as a Curve (closed again for a loop side)."""
        return self._curve(self.target_points, self.target_loop)


def simplify(curve: Curve, tolerance: float) -> tuple:
    """Drop vertices that move the curve by at most ``tolerance`` mm (Douglas-Peucker).

    Returns ``(curve, kept)`` with ``kept`` the original indices of the vertices kept. A
    closed curve is split at vertex 0 and the vertex farthest from it and keeps at least
    three vertices; an open one keeps its ends.
    """
    p = curve.points
    if tolerance <= 0 or len(p) <= (3 if curve.closed else 2):
        return curve, np.arange(len(p))
    if not curve.closed:
        kept = douglas_peucker(p, tolerance)
    else:
        kept = douglas_peucker_closed(p, tolerance)
        if len(kept) < 3:
            # A sliver: keep the vertex farthest from the chord 0-far as the third (kept is
            # then the two split vertices, or vertex 0 alone when all coincide).
            d = p[kept[-1]] - p[0]
            off = np.abs(cross2(p - p[0], np.broadcast_to(d, p.shape)))
            kept = np.unique(np.concatenate([kept, [int(np.argmax(off))]]))
    kept = np.sort(kept)
    out = Curve(p[kept], curve.closed)
    if out.problems():
        return curve, np.arange(len(p))
    return out, kept


# -- a chain as the dynamic programme sees it ----------------------------------------------
def _solve(A: Chain, B: Chain, offsets: np.ndarray, weights):
    """Least-cost block chains from (0, c) to (nA_edges, c + nB_edges) for every offset c.

    Vectorised over offsets and target positions: one Python step per source vertex.
    Returns (cost per offset, back-pointers) with back-pointers of shape
    (n_offsets, nA_edges + 1, nB_edges + 1, 2) holding (da, db).
    """
    wa, wb = block_windows(A, B)
    costs = block_costs(A, B, wa, wb, weights)
    ea, eb = A.n_edges, B.n_edges
    n_off = len(offsets)
    dp = np.full((n_off, ea + 1, eb + 1), np.inf)
    back = np.zeros((n_off, ea + 1, eb + 1, 2), dtype=np.int64)
    dp[:, 0, 0] = 0.0
    nb_start = costs.shape[2]
    jj = np.arange(eb + 1)
    for i in range(1, ea + 1):
        best = np.full((n_off, eb + 1), np.inf)
        arg = np.zeros((n_off, eb + 1, 2), dtype=np.int64)
        for da in range(1, min(wa, i) + 1):
            prev = dp[:, i - da]                                      # (n_off, eb + 1)
            i0 = (i - da) % A.n if A.cyclic else i - da
            for db in range(1, wb + 1):
                if not allowed_block(da, db):
                    continue
                j_prev = jj - db
                ok = j_prev >= 0
                jp = np.where(ok, j_prev, 0)
                start = (offsets[:, None] + jp[None]) % nb_start if B.cyclic else jp[None]
                c = costs[i0, da][start, db] if B.cyclic else costs[i0, da][jp, db][None]
                cand = np.where(ok[None], prev[:, jp] + c, np.inf)
                better = cand < best
                best = np.where(better, cand, best)
                arg[better] = (da, db)
        dp[:, i] = best
        back[:, i] = arg
    return dp[:, ea, eb], back


def _path(back: np.ndarray, ea: int, eb: int) -> list:
    i, j, out = ea, eb, [(ea, eb)]
    while i > 0 or j > 0:
        da, db = back[i, j]
        if da == 0 or db == 0:
            raise _refuse("no chain of matched edges joins the curves")
        i, j = i - da, j - db
        out.append((i, j))
    return out[::-1]


def _merge(A: Chain, B: Chain, anchors: list, offset_b: int):
    """Matched points and index maps from a chain of anchors (unrolled indices)."""
    sp, tp, si, ti = [], [], [], []
    for (i0, j0), (i1, j1) in zip(anchors[:-1], anchors[1:]):
        ja, jb = j0 + offset_b, j1 + offset_b
        a0, a1 = A.arc_at(i0), A.arc_at(i1)
        b0, b1 = B.arc_at(ja), B.arc_at(jb)
        ra = (A.arc_at(np.arange(i0 + 1, i1)) - a0) / (a1 - a0)
        rb = (B.arc_at(np.arange(ja + 1, jb)) - b0) / (b1 - b0)
        r = np.concatenate([[0.0], ra, rb])
        from_a = np.concatenate([[True], np.ones(len(ra), bool), np.zeros(len(rb), bool)])
        from_b = np.concatenate([[True], np.zeros(len(ra), bool), np.ones(len(rb), bool)])
        own_a = np.concatenate([[i0], np.arange(i0 + 1, i1), -np.ones(len(rb), int)])
        own_b = np.concatenate([[ja], -np.ones(len(ra), int), np.arange(ja + 1, jb)])
        order = np.argsort(r, kind="stable")
        r, from_a, from_b = r[order], from_a[order], from_b[order]
        own_a, own_b = own_a[order], own_b[order]
        sp.append(A.point_at(a0 + r * (a1 - a0)))
        tp.append(B.point_at(b0 + r * (b1 - b0)))
        si.append(np.where(from_a, A.index[np.mod(own_a, A.n)], -1))
        ti.append(np.where(from_b, B.index[np.mod(own_b, B.n)], -1))
    i_end, j_end = anchors[-1]
    sp.append(A.point_at(np.array([A.arc_at(i_end)])))
    tp.append(B.point_at(np.array([B.arc_at(j_end + offset_b)])))
    si.append(np.array([A.index[i_end % A.n]]))
    ti.append(np.array([B.index[(j_end + offset_b) % B.n]]))
    return (np.concatenate(sp), np.concatenate(tp), np.concatenate(si),
            np.concatenate(ti))


# -- public entry ----------------------------------------------------------------------------
def correspond(source: Curve, target: Curve, *, correspondence="auto",
               weights=DEFAULT_WEIGHTS) -> Correspondence:
    """Match the vertices of ``source`` and ``target``.

    Parameters
    ----------
    source, target : Curve
    correspondence : "auto" or sequence of (int, int)
        ``"auto"``, or the anchors as ``[source_vertex, target_vertex]`` pairs (original
        0-based vertex numbers), which override the automatic choice. Pairs must run
        forwards along both curves (cyclically for closed curves). Open curves always pair
        their ends; with one curve open and the other closed, the open curve's first
        vertex must be paired, and its partner is where the closed curve is cut.
    weights : (float, float, float)
        Stretch, bend and short-edge weights of the automatic cost.

    Returns
    -------
    Correspondence

    Raises
    ------
    TopologyError
        For pairs that do not run forwards along both curves.
    """
    for name, c in (("source", source), ("target", target)):
        problems = c.problems()
        if problems:
            raise TopologyError(Problem(name, problems[0], Code.SHAPE))
    if isinstance(correspondence, str):
        if correspondence != "auto":
            raise _refuse(f'must be "auto" or a list of '
                                f'[source_vertex, target_vertex] pairs, got {correspondence!r}')
        return _auto(source, target, tuple(float(w) for w in weights))
    return _manual(source, target, np.asarray(correspondence, dtype=np.int64).reshape(-1, 2))


def _result(A, B, anchors, offset, cost, swap, closed, loop_a, loop_b):
    pa, pb, ia, ib = _merge(A, B, anchors, offset)
    if swap:
        pa, pb, ia, ib, loop_a, loop_b = pb, pa, ib, ia, loop_b, loop_a
    if closed:
        pa, pb, ia, ib = pa[:-1], pb[:-1], ia[:-1], ib[:-1]
    pairs = np.array([(a, b) for a, b in zip(ia, ib) if a >= 0 and b >= 0], dtype=np.int64)
    return Correspondence(source_points=pa, target_points=pb, closed=closed,
                          source_loop=loop_a, target_loop=loop_b, source_index=ia,
                          target_index=ib, pairs=pairs.reshape(-1, 2), cost=float(cost))


def _cheap_rank(A: Chain, B: Chain, offsets: np.ndarray) -> np.ndarray:
    """Rank offsets by the bend cost of a plain arc-length alignment (no programme)."""
    ra = A.arc[:-1] / A.arc[-1]
    cost = np.empty(len(offsets))
    for k, c in enumerate(offsets):
        rb = (B.arc_at(np.arange(c, c + B.n)) - B.arc_at(c)) / B.arc[-1]
        near = np.clip(np.searchsorted(rb, ra), 0, B.n - 1)
        cost[k] = ((A.turn[: len(ra)] - B.turn[(near + c) % B.n]) ** 2).sum()
    return offsets[np.argsort(cost)[:_CANDIDATE_OFFSETS]]


def _auto(source: Curve, target: Curve, weights) -> Correspondence:
    both_closed = source.closed and target.closed
    # The dynamic programme runs along an open (or cut) row chain A and a column chain B
    # whose cut offsets it searches in one batch.
    swap = source.closed and not target.closed
    row, col = (target, source) if swap else (source, target)
    best = None
    if not row.closed:
        row_starts = [(row.points, np.arange(len(row.points)))]
    else:
        row_turn = turning_angles(row.points, True)
        cuts = np.argsort(-np.abs(row_turn), kind="stable")[:3]
        row_starts = [reorder(row, int(c), False) for c in cuts]
    directions = (False, True) if col.closed else (False,)
    for pts_a, idx_a in row_starts:
        if row.closed:
            A = make_chain(np.concatenate([pts_a, pts_a[:1]]), False,
                       np.concatenate([idx_a, idx_a[:1]]), end_turn=row_turn[idx_a[0]])
        else:
            A = make_chain(pts_a, False, idx_a)
        for rev in directions:
            if col.closed:
                pts_b, idx_b = reorder(col, 0, rev)
                B = make_chain(pts_b, True, idx_b)
                offsets = np.arange(B.n)
                wa, wb = block_windows(A, B)
                if B.n * A.n_edges * B.n_edges * wa * wb > _FULL_SEARCH_WORK:
                    offsets = _cheap_rank(A, B, offsets)
            else:
                B = make_chain(col.points, False, np.arange(len(col.points)))
                offsets = np.zeros(1, dtype=np.int64)
            cost, back = _solve(A, B, offsets, weights)
            k = int(np.argmin(cost))
            if not np.isfinite(cost[k]):
                continue
            if best is None or cost[k] < best[0]:
                best = (cost[k], A, B, back[k], int(offsets[k]))
    if best is None:
        raise _refuse("no chain of matched edges joins the curves")
    cost, A, B, back, offset = best
    anchors = _path(back, A.n_edges, B.n_edges)
    loop_a = row.closed and not both_closed
    loop_b = col.closed and not both_closed
    return _result(A, B, anchors, offset, cost, swap, both_closed, loop_a, loop_b)


def _manual(source: Curve, target: Curve, pairs: np.ndarray) -> Correspondence:
    ns, nt = len(source.points), len(target.points)
    if len(pairs) == 0:
        raise _refuse("needs at least one [source_vertex, "
                            "target_vertex] pair")
    for k, (i, j) in enumerate(pairs):
        if not (0 <= i < ns and 0 <= j < nt):
            raise _refuse(f"pair [{i}, {j}] is out of range (source 0..{ns - 1}, target "
                          f"0..{nt - 1})", key=f"correspondence[{k}]")
    both_closed = source.closed and target.closed
    swap = source.closed and not target.closed
    row, col = (target, source) if swap else (source, target)
    pr = pairs[:, ::-1] if swap else pairs
    names = ("target", "source") if swap else ("source", "target")
    n_row, n_col = len(row.points), len(col.points)
    if not row.closed:
        if col.closed:
            first = pr[pr[:, 0] == 0]
            if len(first) == 0:
                raise _refuse(f"pair {names[0]} vertex 0 (the open "
                                    f"curve's start) with the {names[1]} vertex where the "
                                    "closed curve is cut")
            cut = int(first[0, 1])
            last = pr[pr[:, 0] == n_row - 1]
            if len(last) and np.any(last[:, 1] != cut):
                raise _refuse(f"both ends of the open {names[0]} meet "
                                    f"where the closed {names[1]} is cut: pair its last vertex "
                                    f"with {names[1]} vertex {cut} too, or leave it out")
            pr = pr[pr[:, 0] != n_row - 1]
            col_pts, col_idx = reorder(col, cut, False)
            col_pts = np.concatenate([col_pts, col_pts[:1]])
            col_idx = np.concatenate([col_idx, col_idx[:1]])
            unrolled = (pr[:, 1] - cut) % n_col
            pr = np.stack([pr[:, 0], unrolled], axis=1)
            pr = np.concatenate([pr, [[n_row - 1, n_col]]])
        else:
            col_pts, col_idx = col.points, np.arange(n_col)
            ends = {(0, 0), (n_row - 1, n_col - 1)}
            for i, j in pr:
                if (i in (0, n_row - 1) or j in (0, n_col - 1)) and (int(i), int(j)) not in ends:
                    raise _refuse(f"pair [{i}, {j}] breaks the rule that "
                                        "open curves match end to end (first with first, last "
                                        "with last)")
            pr = np.concatenate([[[0, 0]], pr, [[n_row - 1, n_col - 1]]])
        row_pts, row_idx = row.points, np.arange(n_row)
    else:
        order = np.argsort(pr[:, 0], kind="stable")
        pr = pr[order]
        i0, j0 = int(pr[0, 0]), int(pr[0, 1])
        row_pts, row_idx = reorder(row, i0, False)
        col_pts, col_idx = reorder(col, j0, False)
        row_pts = np.concatenate([row_pts, row_pts[:1]])
        row_idx = np.concatenate([row_idx, row_idx[:1]])
        col_pts = np.concatenate([col_pts, col_pts[:1]])
        col_idx = np.concatenate([col_idx, col_idx[:1]])
        pr = np.stack([(pr[:, 0] - i0) % n_row, (pr[:, 1] - j0) % n_col], axis=1)
        pr = np.concatenate([pr, [[n_row, n_col]]])
    pr = np.unique(pr, axis=0) if len(pr) else pr
    pr = pr[np.argsort(pr[:, 0], kind="stable")]
    steps = np.diff(pr, axis=0)
    bad = np.flatnonzero((steps[:, 0] <= 0) | (steps[:, 1] <= 0))
    if bad.size:
        k = int(bad[0])
        raise _refuse(f"pairs must run forwards along both curves; "
                            f"the pairs near {names[0]} vertex {int(row_idx[pr[k + 1, 0]])} "
                            f"go backwards along the {names[1]}")
    A = make_chain(row_pts, False, row_idx)
    B = make_chain(col_pts, False, col_idx)
    anchors = [tuple(map(int, p)) for p in pr]
    return _result(A, B, anchors, 0, 0.0, swap, both_closed,
                   row.closed and not both_closed, col.closed and not both_closed)
