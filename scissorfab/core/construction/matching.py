"""The pieces of the vertex correspondence's dynamic programme (:mod:`.correspondence`).

A curve is walked as a :class:`Chain` of vertices with their turning angles and edge
lengths; a block joins ``wa`` edges of one chain to ``wb`` of the other, and its cost is
the stretch, bend and short-edge terms the correspondence module describes, computed for
every block of one shape at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.geometry import Curve, cross2

__all__ = ["turning_angles", "Chain", "make_chain", "reorder", "block_costs", "allowed_block",
           "block_windows"]

# Blocks with interior vertices on both curves are at most this many edges on each.
_CROSS_BLOCK = 4


def turning_angles(points: np.ndarray, closed: bool) -> np.ndarray:
    """Signed turn at every vertex, counter-clockwise positive; 0 at open ends. Shape (n,)."""
    p = np.asarray(points, float)
    if closed:
        d_in = p - np.roll(p, 1, axis=0)
        d_out = np.roll(p, -1, axis=0) - p
        return np.arctan2(cross2(d_in, d_out), np.einsum("ij,ij->i", d_in, d_out))
    out = np.zeros(len(p))
    if len(p) > 2:
        d_in, d_out = p[1:-1] - p[:-2], p[2:] - p[1:-1]
        out[1:-1] = np.arctan2(cross2(d_in, d_out), np.einsum("ij,ij->i", d_in, d_out))
    return out


@dataclass(frozen=True, slots=True)
class Chain:
    points: np.ndarray      # (n, 2) original vertices
    cyclic: bool            # indices wrap (a closed curve or a loop side)
    turn: np.ndarray        # (n,) turn at every vertex (0 at the ends of an open curve)
    arc: np.ndarray         # cumulative length at every vertex, plus one lap if cyclic
    index: np.ndarray       # (n,) original vertex numbers
    min_edge: float

    @property
    def n(self) -> int:
        return len(self.points)

    @property
    def n_edges(self) -> int:
        return self.n if self.cyclic else self.n - 1

    def arc_at(self, k) -> np.ndarray:
        """Arc length at unrolled vertex k (k may exceed n for cyclic chains)."""
        k = np.asarray(k)
        if not self.cyclic:
            return self.arc[k]
        laps, r = np.divmod(k, self.n)
        return laps * self.arc[-1] + self.arc[r]

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """Point at unrolled arc length s; shape (k, 2)."""
        total = self.arc[-1]
        s = np.asarray(s, float)
        if self.cyclic:
            s = np.mod(s, total)
        pts = np.concatenate([self.points, self.points[:1]]) if self.cyclic else self.points
        k = np.clip(np.searchsorted(self.arc, s, side="right") - 1, 0, len(pts) - 2)
        f = (s - self.arc[k]) / (self.arc[k + 1] - self.arc[k])
        return pts[k] + f[:, None] * (pts[k + 1] - pts[k])


def make_chain(curve_points: np.ndarray, cyclic: bool, index: np.ndarray,
           end_turn: float | None = None) -> Chain:
    """A chain for the programme; ``end_turn`` is the turn at both ends of a closed curve
    unrolled from a cut vertex (an open chain whose last point repeats the first)."""
    pts = np.asarray(curve_points, float)
    nxt = np.concatenate([pts[1:], pts[:1]]) if cyclic else pts[1:]
    lengths = np.linalg.norm(nxt - pts[: len(nxt)], axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    turn = turning_angles(pts, cyclic)
    if end_turn is not None:
        turn[0] = turn[-1] = end_turn
    return Chain(pts, cyclic, turn, arc, np.asarray(index), float(lengths.min()))


def reorder(curve: Curve, start: int, reverse: bool) -> tuple:
    """Points and original indices of a closed curve read from ``start``, either way."""
    n = len(curve.points)
    idx = (start - np.arange(n)) % n if reverse else (start + np.arange(n)) % n
    return curve.points[idx], idx


# -- block costs -----------------------------------------------------------------------------
def _interior_sq(chain: Chain, width: int) -> np.ndarray:
    """Sum of turn^2 over the interior vertices of every block; shape (n_start, width + 1)."""
    t2 = chain.turn ** 2
    reps = (width // chain.n + 2) if chain.cyclic else 1
    t2 = np.tile(t2, reps) if chain.cyclic else t2
    cs = np.concatenate([[0.0], np.cumsum(t2)])
    n_start = chain.n if chain.cyclic else chain.n_edges
    starts = np.arange(n_start)[:, None]
    w = np.arange(width + 1)[None]
    hi = np.minimum(starts + w, len(t2))
    lo = np.minimum(starts + 1, len(t2))
    out = cs[hi] - cs[lo]
    return np.where(w >= 1, out, 0.0)


def block_costs(A: Chain, B: Chain, wa: int, wb: int, weights) -> np.ndarray:
    """Cost of every block (i, da, j, db); shape (nA_start, wa + 1, nB_start, wb + 1).

    Entries with da = 0 or db = 0, or running past the end of an open chain, are inf.
    """
    w_stretch, w_bend, w_short = weights
    na = A.n if A.cyclic else A.n_edges
    nb = B.n if B.cyclic else B.n_edges
    ia = np.arange(na)[:, None] + np.arange(wa + 1)[None]          # (na, wa+1) end vertex
    jb = np.arange(nb)[:, None] + np.arange(wb + 1)[None]
    valid_a = (np.arange(wa + 1)[None] >= 1) & (A.cyclic | (ia <= A.n_edges))
    valid_b = (np.arange(wb + 1)[None] >= 1) & (B.cyclic | (jb <= B.n_edges))
    shape_ok = np.array([[da >= 1 and db >= 1 and allowed_block(da, db) for db in range(wb + 1)]
                         for da in range(wa + 1)])
    ia_c = np.minimum(ia, A.n_edges) if not A.cyclic else ia
    jb_c = np.minimum(jb, B.n_edges) if not B.cyclic else jb
    s_len = A.arc_at(ia_c) - A.arc_at(np.arange(na))[:, None]
    t_len = B.arc_at(jb_c) - B.arc_at(np.arange(nb))[:, None]
    total_a, total_b = A.arc[-1], B.arc[-1]
    log_ratio = np.log(total_b / total_a)
    s_safe = np.where(s_len > 0, s_len, 1.0)
    t_safe = np.where(t_len > 0, t_len, 1.0)
    stretch = (np.log(t_safe[None, None] / s_safe[:, :, None, None]) - log_ratio) ** 2
    # Weighted by the block's share of both curves: a short piece of one curve matched to
    # a long stretch of the other is as costly as its long side.
    # Scaled by the vertex count so that stretch and bend have comparable totals.
    share = 0.5 * ((s_len / total_a)[:, :, None, None] + (t_len / total_b)[None, None])
    stretch = w_stretch * (A.n + B.n) * stretch * share
    turn_a = A.turn[np.mod(ia_c, A.n)]
    turn_b = B.turn[np.mod(jb_c, B.n)]
    bend = (turn_a[:, :, None, None] - turn_b[None, None]) ** 2
    bend = bend + _interior_sq(A, wa)[:, :, None, None] + _interior_sq(B, wb)[None, None]
    cost = stretch + w_bend * bend
    cost = cost + w_short * _short_penalty(A, B, wa, wb, s_len, t_len)
    ok = valid_a[:, :, None, None] & valid_b[None, None] & shape_ok[None, :, None, :]
    return np.where(ok, cost, np.inf)


def allowed_block(da: int, db: int) -> bool:
    """Block shapes: long blocks against one edge, or small blocks of both curves."""
    return min(da, db) == 1 or max(da, db) <= _CROSS_BLOCK


def _short_penalty(A: Chain, B: Chain, wa: int, wb: int, s_len, t_len) -> np.ndarray:
    """Penalty for merged edges made by an inserted point next to a vertex of the other curve.

    Only blocks with interior vertices on both curves can make such an edge; one that is
    shorter than half of its curve's shortest edge is penalised by log(ratio)^2.
    """
    na, nb = s_len.shape[0], t_len.shape[0]
    out = np.zeros((na, wa + 1, nb, wb + 1))
    ref_a, ref_b = 0.5 * A.min_edge, 0.5 * B.min_edge
    for da in range(2, min(wa, _CROSS_BLOCK) + 1):
        for db in range(2, min(wb, _CROSS_BLOCK) + 1):
            ra = _relative_interior(A, da, s_len[:, da])                # (na, da - 1)
            rb = _relative_interior(B, db, t_len[:, db])                # (nb, db - 1)
            gap = np.abs(ra[:, None, :, None] - rb[None, :, None, :])    # (na, nb, da-1, db-1)
            ls = gap * s_len[:, da][:, None, None, None]
            lt = gap * t_len[:, db][None, :, None, None]
            pa = np.maximum(0.0, np.log(ref_a / np.maximum(ls, 1e-300))) ** 2
            pb = np.maximum(0.0, np.log(ref_b / np.maximum(lt, 1e-300))) ** 2
            out[:, da, :, db] = (pa + pb).sum(axis=(2, 3))
    return out


def _relative_interior(chain: Chain, width: int, lengths: np.ndarray) -> np.ndarray:
    n_start = len(lengths)
    starts = np.arange(n_start)
    k = starts[:, None] + np.arange(1, width)[None]
    if not chain.cyclic:
        k = np.minimum(k, chain.n_edges)
    rel = chain.arc_at(k) - chain.arc_at(starts)[:, None]
    return rel / np.where(lengths > 0, lengths, 1.0)[:, None]


# -- the dynamic programme -----------------------------------------------------------------
def block_windows(A: Chain, B: Chain) -> tuple:
    ea, eb = A.n_edges, B.n_edges
    wa = min(ea, max(3, int(np.ceil(2.0 * ea / eb)) + 1))
    wb = min(eb, max(3, int(np.ceil(2.0 * eb / ea)) + 1))
    return wa, wb
