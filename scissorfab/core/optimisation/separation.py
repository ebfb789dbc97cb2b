"""Distances between the centre-line beams of same-layer arms over a deployment.

Two arms of one layer (A1 = top, A2 = bottom, paper §7 and Fig. 11) that are not joined
must stay at least a given distance apart at every time, or their printed bodies (beams of
some width) would hit each other. The caller turns its fabrication parameters into that
distance (core knows nothing of widths). Beams are the segments o-l and o-r of each arm.

Candidate pairs come from a k-d tree over beam midpoints, the samples stacked along a
third axis far enough apart never to pair across samples; the exact segment-segment
distances follow, vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..model.structure import Topology
from ..model.tolerance import TOL

__all__ = ["segment_distance", "segment_closest", "SameLayerPairs", "SeparationRule",
           "deployed_pins", "Approach"]


def segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Distance between segments p1-q1 and p2-q2, pairwise; inputs (..., 2), output (...)."""
    return segment_closest(p1, q1, p2, q2)[0]


def segment_closest(p1, q1, p2, q2):
    """Distance and closest points of segments p1-q1 and p2-q2, pairwise.

    Closest points by clamping the line parameters (Ericson, Real-Time Collision
    Detection, 5.1.9), degenerate and parallel segments included. Returns ``(d, s, t)``,
    each (...): the closest points are p1 + s (q1 - p1) and p2 + t (q2 - p2).
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    b = (d1 * d2).sum(-1)
    c = (d1 * r).sum(-1)
    f = (d2 * r).sum(-1)
    tiny = TOL.length ** 2
    a_ok, e_ok = a > tiny, e > tiny
    a_s, e_s = np.where(a_ok, a, 1.0), np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    general = denom > 1e-12 * a * e
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0, 1), 0.0)
    t = np.where(e_ok, (b * s + f) / e_s, 0.0)
    s = np.where(t < 0, np.clip(-c / a_s, 0, 1), np.where(t > 1, np.clip((b - c) / a_s, 0, 1), s))
    t = np.clip(t, 0, 1)
    s = np.where(a_ok, s, 0.0)
    t = np.where(a_ok, t, np.where(e_ok, np.clip(f / e_s, 0, 1), 0.0))
    s = np.where(a_ok & ~e_ok, np.clip(-c / a_s, 0, 1), s)
    gap = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.hypot(gap[..., 0], gap[..., 1]), s, t


@dataclass(frozen=True, slots=True)
class Approach:
    """The closest approach of same-layer arm pairs, each at its worst sample.

    Attributes
    ----------
    pairs : ndarray of int, shape (P, 2)
        Arm numbers, first < second.
    sample : ndarray of int, shape (P,)
        The sample at which the pair comes closest.
    pins : ndarray of int, shape (P, 4)
        Pin numbers (0 l, 1 o, 2 r) of the closest beams: o and end of the first arm's,
        o and end of the second arm's. Pin k belongs to ``pairs[:, k // 2]``.
    weights : ndarray, shape (P, 4, 2)
        d(distance) / d(world position of each of those pins): the unit normal between
        the closest points times the pin's share of its closest point.
    dist : ndarray, shape (P,)
    """

    pairs: np.ndarray
    sample: np.ndarray
    pins: np.ndarray
    weights: np.ndarray
    dist: np.ndarray


class SameLayerPairs:
    """Closest approach of same-layer, unjoined arm pairs of one topology.

    Parameters
    ----------
    topology : Topology
    """

    # Samples per k-d tree: bounds the memory of the candidate pairs.
    chunk = 101
    # Samples of a dense grid that share one k-d tree (:meth:`_near_blocks`).
    block = 10

    def __init__(self, topology: Topology):
        self.n_arms = topology.n_arms
        self.side = np.asarray(topology.arm_side)
        self._layers = [np.flatnonzero(self.side == v) for v in np.unique(self.side)]
        conn = topology.connections // 3
        a, b = np.minimum(conn[:, 0], conn[:, 1]), np.maximum(conn[:, 0], conn[:, 1])
        self._joined = np.unique(a * self.n_arms + b)

    def distances(self, pins: np.ndarray, reach: float):
        """Per pair, the least beam distance over the samples, for pairs within ``reach``.

        Parameters
        ----------
        pins : ndarray, shape (S, A, 3, 2)
            World pins of every arm at every sample.
        reach : float
            Pairs whose beams stay farther apart than this are left out (mm).

        Returns
        -------
        pairs : ndarray of int, shape (P, 2)
            Arm numbers, first < second.
        dist : ndarray, shape (P,)
            Least distance between any beam of one and any beam of the other (mm).
        """
        a = self.approach(pins, reach)
        return a.pairs, a.dist

    def approach(self, pins: np.ndarray, reach: float) -> Approach:
        """As :meth:`distances`, with where and how each pair comes closest."""
        return self.reduce(self.near(pins, reach))

    def near(self, pins: np.ndarray, reach: float) -> tuple:
        """Every beam pair within ``reach`` at every sample: arrays (sample, arm i, beam i,
        arm j, beam j, d, s, t, gap (., 2)), for :meth:`reduce` and :meth:`recheck`."""
        if len(pins) > self.chunk:
            return self._near_blocks(pins, reach)
        return self._near(pins, reach, 0)

    def _near_blocks(self, pins: np.ndarray, reach: float) -> tuple:
        """:meth:`near` for a dense grid: one k-d tree at the middle sample of every
        block of ``block`` samples, with the reach widened by twice the largest pin motion
        within the block (the distance of two beams changes by at most that), then the
        exact distances of those beam pairs at every sample of the block.

        Neighbouring samples of a dense grid have nearly the same pairs: a tree per
        sample found each of them a dozen times over.
        """
        n_s, size = len(pins), self.block
        first = np.arange(0, n_s, size)
        mid = np.minimum(first + size // 2, n_s - 1)
        owner = np.repeat(np.arange(len(first)), np.diff(np.r_[first, n_s]))
        # per block and arm, the largest pin motion from the middle sample: it bounds
        # how far the arm's beams move within the block (the pruning below)
        motion = np.maximum.reduceat(
            np.sqrt(((pins - pins[mid][owner]) ** 2).sum(-1)).max(axis=2), first, axis=0)
        wide = reach + 2.0 * float(motion.max())
        parts = [self._near(pins[mid[i: i + self.chunk]], wide, i)
                 for i in range(0, len(mid), self.chunk)]
        blk, ai, bi, aj, bj, d_mid = (np.concatenate(col) for col in list(zip(*parts))[:6])
        # A beam's distance to another changes by at most the larger motion of each one's
        # pins: pairs of arms that move little in their block and start far are out of
        # reach at all its samples (most of them: the tree's reach is the worst block's).
        bound = reach + motion[blk, ai] + motion[blk, aj]
        close = d_mid <= bound * (1 + TOL.relative) + TOL.length
        blk, ai, bi, aj, bj = (x[close] for x in (blk, ai, bi, aj, bj))
        lengths = np.diff(np.r_[first, n_s])[blk]
        k = np.repeat(first[blk], lengths) + (np.arange(lengths.sum())
                                              - np.repeat(np.cumsum(lengths) - lengths,
                                                          lengths))
        near = (k,) + tuple(np.repeat(x, lengths) for x in (ai, bi, aj, bj))
        return self.recheck(pins, near, reach)

    def recheck(self, pins: np.ndarray, near: tuple, reach: float) -> tuple:
        """The beam pairs of ``near`` (found at other pins) measured again at ``pins``,
        those within ``reach`` kept. Exact when no pin moved by more than half the
        difference of the two reaches."""
        k, ai, bi, aj, bj = near[:5]
        o, ends = pins[:, :, 1], pins[:, :, [0, 2]]
        p1, q1, p2, q2 = o[k, ai], ends[k, ai, bi], o[k, aj], ends[k, aj, bj]
        d, s, t = segment_closest(p1, q1, p2, q2)
        gap = (p1 + s[:, None] * (q1 - p1)) - (p2 + t[:, None] * (q2 - p2))
        keep = d <= reach
        return tuple(x[keep] for x in (k, ai, bi, aj, bj, d, s, t, gap))

    def reduce(self, near: tuple) -> Approach:
        """The closest approach of every pair among beam pairs ``near``."""
        k, ai, bi, aj, bj, d, s, t, gap = near
        n_a = self.n_arms
        key = np.minimum(ai, aj) * n_a + np.maximum(ai, aj)
        # the least distance of every pair: sort by (key, d), keep the first of each key;
        # ties (a pair closest at two beam pairs at once, as symmetric units are) go to
        # the earliest sample and the lowest beam numbers, whatever order found them
        order = np.lexsort((bj, aj, bi, ai, k, d, key))
        first = order[np.r_[True, key[order][1:] != key[order][:-1]]] if len(key) else order
        k, ai, bi, aj, bj, d, s, t, gap, key = (x[first] for x in
                                                (k, ai, bi, aj, bj, d, s, t, gap, key))
        normal = gap / np.where(d > 0, d, 1.0)[:, None]
        ends = np.array([0, 2])
        pins_of = np.stack([np.ones_like(ai), ends[bi], np.ones_like(aj), ends[bj]], axis=1)
        share = np.stack([1 - s, s, -(1 - t), -t], axis=1)
        swap = ai > aj
        pins_of[swap] = pins_of[swap][:, [2, 3, 0, 1]]
        share[swap] = -share[swap][:, [2, 3, 0, 1]]
        return Approach(np.stack([key // n_a, key % n_a], axis=1), k, pins_of,
                        share[..., None] * normal[:, None], d)

    def _near(self, pins: np.ndarray, reach: float, first: int):
        """Beam pairs of same-layer unjoined arms within ``reach``, per sample.

        Returns arrays (sample, arm i, beam i, arm j, beam j, d, s, t, gap (., 2)).
        """
        empty_i, empty_f = np.empty(0, dtype=np.int64), np.empty(0)
        empty = (empty_i,) * 5 + (empty_f,) * 3 + (np.empty((0, 2)),)
        n_s, n_a = pins.shape[:2]
        o = pins[:, :, 1]
        ends = pins[:, :, [0, 2]]                                   # (S, A, 2, 2)
        mid = ((o[:, :, None] + ends) / 2).reshape(n_s, -1, 2)      # (S, 2A beams, 2)
        half = 0.5 * np.sqrt(((ends - o[:, :, None]) ** 2).sum(-1)).reshape(n_s, -1)
        per_layer = [self._layer_pairs(mid, half, reach, arms) for arms in self._layers]
        found = (np.concatenate(per_layer) if per_layer
                 else np.empty((0, 2), dtype=np.int64))
        flat_mid, flat_half = mid.reshape(-1, 2), half.reshape(-1)
        gap_mid = flat_mid[found[:, 0]] - flat_mid[found[:, 1]]
        # beams whose midpoints are farther apart than their half-lengths and the reach
        # cannot come within the reach
        found = found[np.hypot(gap_mid[:, 0], gap_mid[:, 1])
                      <= flat_half[found[:, 0]] + flat_half[found[:, 1]] + reach]
        if len(found) == 0:
            return empty
        k = found[:, 0] // (2 * n_a)
        ai, bi = (found[:, 0] % (2 * n_a)) // 2, found[:, 0] % 2
        aj, bj = (found[:, 1] % (2 * n_a)) // 2, found[:, 1] % 2
        keep = ai != aj
        lo, hi = np.minimum(ai, aj), np.maximum(ai, aj)
        keep &= ~np.isin(lo * n_a + hi, self._joined)
        k, ai, bi, aj, bj = (x[keep] for x in (k, ai, bi, aj, bj))
        if len(k) == 0:
            return empty
        p1, q1, p2, q2 = o[k, ai], ends[k, ai, bi], o[k, aj], ends[k, aj, bj]
        d, s, t = segment_closest(p1, q1, p2, q2)
        near = d <= reach
        gap = (p1 + s[:, None] * (q1 - p1)) - (p2 + t[:, None] * (q2 - p2))
        return (k[near] + first, ai[near], bi[near], aj[near], bj[near], d[near], s[near],
                t[near], gap[near])


    @staticmethod
    def _layer_pairs(mid, half, reach, arms):
        """Beam pairs (flat indices sample * 2A + beam, first < second) of one layer's
        ``arms`` whose midpoints ``mid`` (S, 2A, 2) are close enough for the beams to come
        within ``reach``: one k-d tree over every sample, stacked along a third axis far
        enough apart never to pair across samples. One tree per layer: the other layer's
        beams, about half of all, never pair with these."""
        beams = (2 * arms[:, None] + np.arange(2)).reshape(-1)
        n_s, n_b = len(mid), len(beams)
        if n_b < 2:
            return np.empty((0, 2), dtype=np.int64)
        radius = 2 * float(half[:, beams].max()) + reach
        step = 4.0 * radius + 1.0
        pts = np.concatenate([mid[:, beams].reshape(-1, 2),
                              np.repeat(np.arange(n_s) * step, n_b)[:, None]], axis=1)
        found = cKDTree(pts).query_pairs(radius, output_type="ndarray")
        return (found // n_b) * mid.shape[1] + beams[found % n_b]


def deployed_pins(pins: np.ndarray, angles: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """World pins (K, A, 3, 2) of t = 0 pins (A, 3, 2) moved by simulator poses (K, A)."""
    c, s = np.cos(angles)[:, :, None], np.sin(angles)[:, :, None]
    x, y = pins[None, ..., 0], pins[None, ..., 1]
    out = np.empty((len(angles),) + pins.shape)
    out[..., 0] = c * x - s * y + offsets[:, :, None, 0]
    out[..., 1] = s * x + c * y + offsets[:, :, None, 1]
    return out


class SeparationRule:
    """Same-layer unjoined arms at least ``separation`` apart.

    A pair the input already has closer than the separation must not freeze the
    optimiser, which is what flooring it at its input distance did (every step that moved
    it closer was refused, so designs with many such pairs stopped where they started).
    Such a pair may come down to ``contact``, where the beams touch; a pair the input
    already has closer than ``contact`` collides in the input and is left to the
    fabrication clearance check, which judges the built structure anyway.

    Parameters
    ----------
    topology : Topology
    separation : float
        Least allowed distance between the centre-line beams (mm).
    input_pins : ndarray, shape (K, A, 3, 2)
        The input's world pins over its deployment.
    contact : float, optional
        Centre-line distance at which beams touch (mm), at most ``separation``; default
        ``separation`` (every pair the input has closer is left out).
    """

    def __init__(self, topology: Topology, separation: float, input_pins: np.ndarray,
                 contact: float | None = None):
        self.pairs = SameLayerPairs(topology)
        self.separation = float(separation)
        self.contact = self.separation if contact is None else min(float(contact),
                                                                    self.separation)
        self.n_arms = topology.n_arms
        pairs, dist = self.pairs.distances(input_pins, self.separation)
        close = dist < self.separation
        keys = pairs[:, 0] * self.n_arms + pairs[:, 1]
        self._keys = keys[close]
        # the floor of each such pair, or -inf for a pair left out
        self._floor = np.where(dist[close] >= self.contact, self.contact, -np.inf)

    @property
    def n_input_close(self) -> int:
        """Pairs the input already has closer than the separation."""
        return len(self._keys)

    @property
    def n_ignored(self) -> int:
        """Pairs the input already has closer than ``contact`` (left out)."""
        return int(np.isinf(self._floor).sum())

    def floors(self, pairs: np.ndarray) -> np.ndarray:
        """Least allowed distance (P,) of arm pairs (P, 2) (first < second); -inf when the
        pair is left out."""
        allowed = np.full(len(pairs), self.separation)
        key = pairs[:, 0] * self.n_arms + pairs[:, 1]
        if len(self._keys) and len(key):
            at = np.minimum(np.searchsorted(self._keys, key), len(self._keys) - 1)
            hit = self._keys[at] == key
            allowed[hit] = self._floor[at[hit]]
        return allowed

    def violations(self, pins: np.ndarray):
        """Pairs (P, 2) closer than allowed at ``pins`` (S, A, 3, 2), and their distances."""
        pairs, dist = self.pairs.distances(pins, self.separation)
        bad = dist < self.floors(pairs) * (1 - TOL.relative) - TOL.length
        return pairs[bad], dist[bad]

    def approach(self, pins: np.ndarray, margin: float, near: tuple | None = None):
        """Pairs within ``margin`` of their floor at ``pins`` (S, A, 3, 2), at their worst
        sample: ``(Approach, floors (P,))``. ``near`` (from :meth:`SameLayerPairs.near`
        with a larger reach, at pins close enough) limits the search to its beam pairs."""
        reach = self.separation + margin
        a = self.pairs.reduce(self.pairs.near(pins, reach) if near is None
                              else self.pairs.recheck(pins, near, reach))
        floor = self.floors(a.pairs)
        keep = a.dist < floor + margin
        return Approach(*(x[keep] for x in (a.pairs, a.sample, a.pins, a.weights,
                                            a.dist))), floor[keep]
