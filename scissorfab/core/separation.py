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

import numpy as np
from scipy.spatial import cKDTree

from .structure import Topology
from .tolerance import TOL

__all__ = ["segment_distance", "SameLayerPairs", "SeparationRule", "deployed_pins"]


def segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Distance between segments p1-q1 and p2-q2, pairwise; inputs (..., 2), output (...).

    Closest points by clamping the line parameters (Ericson, Real-Time Collision
    Detection, 5.1.9), degenerate and parallel segments included.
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
    return np.hypot(gap[..., 0], gap[..., 1])


class SameLayerPairs:
    """Closest approach of same-layer, unjoined arm pairs of one topology.

    Parameters
    ----------
    topology : Topology
    """

    # Samples per k-d tree: bounds the memory of the candidate pairs.
    chunk = 101

    def __init__(self, topology: Topology):
        self.n_arms = topology.n_arms
        self.side = np.asarray(topology.arm_side)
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
        if len(pins) > self.chunk:
            parts = [self.distances(pins[i: i + self.chunk], reach)
                     for i in range(0, len(pins), self.chunk)]
            n_a = pins.shape[1]
            key = np.concatenate([p[:, 0] * n_a + p[:, 1] for p, _ in parts])
            dist = np.concatenate([d for _, d in parts])
            uniq, inv = np.unique(key, return_inverse=True)
            least = np.full(len(uniq), np.inf)
            np.minimum.at(least, inv, dist)
            return np.stack([uniq // n_a, uniq % n_a], axis=1), least
        n_s, n_a = pins.shape[:2]
        o = pins[:, :, 1]
        ends = pins[:, :, [0, 2]]                                   # (S, A, 2, 2)
        mid = (o[:, :, None] + ends) / 2                            # (S, A, 2 beams, 2)
        half = 0.5 * float(np.sqrt(((ends - o[:, :, None]) ** 2).sum(-1)).max())
        radius = 2 * half + reach
        step = 4.0 * radius + 1.0
        pts = np.concatenate([mid.reshape(-1, 2),
                              np.repeat(np.arange(n_s) * step, n_a * 2)[:, None]], axis=1)
        found = cKDTree(pts).query_pairs(radius, output_type="ndarray")
        if len(found) == 0:
            return np.empty((0, 2), dtype=np.int64), np.empty(0)
        k = found[:, 0] // (2 * n_a)
        ai, bi = (found[:, 0] % (2 * n_a)) // 2, found[:, 0] % 2
        aj, bj = (found[:, 1] % (2 * n_a)) // 2, found[:, 1] % 2
        keep = (ai != aj) & (self.side[ai] == self.side[aj])
        lo, hi = np.minimum(ai, aj), np.maximum(ai, aj)
        keep &= ~np.isin(lo * n_a + hi, self._joined)
        k, ai, bi, aj, bj, lo, hi = (x[keep] for x in (k, ai, bi, aj, bj, lo, hi))
        if len(k) == 0:
            return np.empty((0, 2), dtype=np.int64), np.empty(0)
        d = segment_distance(o[k, ai], ends[k, ai, bi], o[k, aj], ends[k, aj, bj])
        near = d <= reach
        if not near.any():
            return np.empty((0, 2), dtype=np.int64), np.empty(0)
        key = lo[near] * n_a + hi[near]
        uniq, inv = np.unique(key, return_inverse=True)
        least = np.full(len(uniq), np.inf)
        np.minimum.at(least, inv, d[near])
        return np.stack([uniq // n_a, uniq % n_a], axis=1), least


def deployed_pins(pins: np.ndarray, angles: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """World pins (K, A, 3, 2) of t = 0 pins (A, 3, 2) moved by simulator poses (K, A)."""
    c, s = np.cos(angles)[:, :, None], np.sin(angles)[:, :, None]
    x, y = pins[None, ..., 0], pins[None, ..., 1]
    out = np.empty((len(angles),) + pins.shape)
    out[..., 0] = c * x - s * y + offsets[:, :, None, 0]
    out[..., 1] = s * x + c * y + offsets[:, :, None, 1]
    return out


class SeparationRule:
    """Same-layer unjoined arms at least ``separation`` apart, or (pairs the input already
    has closer) no closer than the input.

    Parameters
    ----------
    topology : Topology
    separation : float
        Least allowed distance between the centre-line beams (mm).
    input_pins : ndarray, shape (K, A, 3, 2)
        The input's world pins over its deployment, for the pairs it already has closer.
    """

    def __init__(self, topology: Topology, separation: float, input_pins: np.ndarray):
        self.pairs = SameLayerPairs(topology)
        self.separation = float(separation)
        self.n_arms = topology.n_arms
        pairs, dist = self.pairs.distances(input_pins, self.separation)
        close = dist < self.separation
        self._keys = pairs[close, 0] * self.n_arms + pairs[close, 1]
        self._floor = dist[close]

    @property
    def n_input_close(self) -> int:
        """Pairs the input already has closer than the separation."""
        return len(self._keys)

    def violations(self, pins: np.ndarray):
        """Pairs (P, 2) closer than allowed at ``pins`` (S, A, 3, 2), and their distances."""
        pairs, dist = self.pairs.distances(pins, self.separation)
        allowed = np.full(len(dist), self.separation)
        key = pairs[:, 0] * self.n_arms + pairs[:, 1]
        if len(self._keys):
            at = np.minimum(np.searchsorted(self._keys, key), len(self._keys) - 1)
            hit = self._keys[at] == key
            allowed[hit] = self._floor[at[hit]]
        bad = dist < allowed * (1 - 1e-9) - TOL.length
        return pairs[bad], dist[bad]
