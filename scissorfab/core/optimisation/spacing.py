"""Same-layer separation inside the fast method's model (:mod:`.fast_method`): hinge rows
for the beam pairs near their floor, so that Levenberg-Marquardt slides along the floor
instead of running into it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..model.tolerance import TOL

__all__ = ["Spacing"]


class Spacing:
    """Hinge rows c (floor + m - d) for same-layer pairs within a margin m of their floor.

    The separation was kept by refusing trial steps only; the model did not know of it, so
    once a pair reached its floor every step the model proposed moved it closer, was
    refused, and Levenberg-Marquardt shrank the step until it gave up (square-car stalled
    at 3.6 x the closure it reaches without the rule). With the hinge rows the model
    slides along the floor. The refusal stays as the hard guard; the margin keeps the
    pairs a little away from the floor between the samples, and c makes a pair that
    crosses the whole margin cost as much as the current E (:meth:`rescale`, every
    iteration): a near-barrier that does not compete with the deflections elsewhere. Each
    pair counts once, at its worst sample. (Scaled to the input's E, a pair a hundredth
    of the margin inside cost as much as the whole predicted gain once E had come down
    thirtyfold, and most trial steps of duck-bird were refused for it.)
    """

    def __init__(self, obj, rule, batch0, value0: float):
        self.obj, self.rule = obj, rule
        self.margin = _SPACING_MARGIN * rule.separation
        self.c = math.sqrt(2.0 * max(value0, 1e-300)) / self.margin
        self._last: list = []
        self._near: list = []
        self._extra = _SPACING_REACH * rule.separation
        self._ahead = _SPACING_AHEAD * rule.separation
        # A pair already inside its margin at the start hinges at its start distance: the
        # rows resist coming closer and never push it out (a start penalty made the
        # optimiser trade the whole shape fit for spacing: airplane-car's E_shape x 14).
        a, floor = rule.approach(batch0.pins, self.margin)
        self._keys = a.pairs[:, 0] * obj.n_arms + a.pairs[:, 1]
        self._start = np.minimum(a.dist, floor + self.margin)

    def _threshold(self, pairs, floor):
        out = floor + self.margin
        key = pairs[:, 0] * self.obj.n_arms + pairs[:, 1]
        if len(self._keys) and len(key):
            at = np.minimum(np.searchsorted(self._keys, key), len(self._keys) - 1)
            hit = self._keys[at] == key
            out[hit] = np.minimum(out[hit], self._start[at[hit]])
        return out

    def _candidates(self, pins):
        """Beam pairs that can come within the margin at ``pins``: those found within a
        wider reach at pins that no pin has left by more than half the extra reach (the
        distance of two beams changes by at most twice the largest pin motion)."""
        for at, near in self._near:
            if np.sqrt(((pins - at) ** 2).sum(-1)).max() <= 0.5 * self._extra:
                return near
        near = self.rule.pairs.near(pins, self.rule.separation + self.margin + self._extra)
        # the iterate's set and those of its trials: a refused long step must not evict
        # the set the shorter steps after it still fall inside
        self._near = [(pins, near)] + self._near[:_SPACING_SETS - 1]
        return near

    def _measure(self, batch):
        for b, out in self._last:
            if b is batch:
                return out
        a, floor = self.rule.approach(batch.pins, self.margin, self._candidates(batch.pins))
        bad = bool(np.any(a.dist < floor * (1 - TOL.relative) - TOL.length))
        f = np.maximum(self._threshold(a.pairs, floor) - a.dist, 0.0)
        keep = f > 0
        a = type(a)(*(x[keep] for x in (a.pairs, a.sample, a.pins, a.weights, a.dist)))
        # the current iterate and its latest trials
        self._last = [(batch, (a, f[keep], bad))] + self._last[:2]
        return self._last[0][1]

    def rows(self, batch):
        """Approach of the pairs in the margin and their residuals c (threshold - d)."""
        a, gap, _ = self._measure(batch)
        return a, self.c * gap

    def rescale(self, value: float) -> None:
        """Make a pair that crosses the whole margin cost ``value`` (the current E)."""
        self.c = math.sqrt(2.0 * max(value, 1e-300)) / self.margin

    def violated(self, batch) -> bool:
        """Whether a pair comes closer than its floor (the rule's hard check)."""
        return self._measure(batch)[2]

    def entering(self, g, batch, trial):
        """One-sided rows (f, jac), linearised at ``batch``, of the pairs that are inside
        their margin at ``trial`` but not at ``batch``.

        The model only holds the pairs inside their margin, so a step that carries a
        pair from outside it to its floor (or past it) is seen only by the trial: it was
        refused, or its penalty cost tens of times the predicted gain, and
        Levenberg-Marquardt raised the damping a hundredfold before a step short enough
        to stay outside passed (circle-house then crept for ten iterations while the
        damping came down, and the stopping rule fired on the creep). With these rows
        the same damping gives a step that stops such pairs at their threshold.
        """
        a_t, _ = self.rows(trial)
        a_b, _ = self.rows(batch)
        n = self.obj.n_arms
        new = ~np.isin(a_t.pairs[:, 0] * n + a_t.pairs[:, 1], a_b.pairs[:, 0] * n + a_b.pairs[:, 1])
        if not new.any():
            return np.zeros(0), np.zeros((0, self.obj.n_geo))
        pairs, pins = a_t.pairs[new], a_t.pins[new]
        near = (a_t.sample[new], pairs[:, 0], pins[:, 1] // 2, pairs[:, 1], pins[:, 3] // 2)
        a = self.rule.pairs.reduce(self.rule.pairs.recheck(batch.pins, near, np.inf))
        f = self.c * (self._threshold(a.pairs, self.rule.floors(a.pairs)) - a.dist)
        arms = a.pairs[:, [0, 0, 1, 1]]
        jac = -self.c * self.obj.distance_rows(g, batch, a.sample, arms, a.pins, a.weights)
        return f, jac

    def ahead(self, g, batch):
        """One-sided rows (f, jac) at ``batch`` of the pairs outside their margin by less
        than the look-ahead: those a step is likely to carry in. Foreseen, they cost no
        refused trial (duck-bird: a third of its iterations had one) before
        :meth:`entering` takes them in. (The candidate sets are exact for the margin;
        at the edge of a set's validity the look-ahead may miss a pair, which only
        leaves it to :meth:`entering`.)"""
        a, floor = self.rule.approach(batch.pins, self.margin + self._ahead,
                                      self._candidates(batch.pins))
        gap = self._threshold(a.pairs, floor) - a.dist
        out = gap <= 0
        if not out.any():
            return np.zeros(0), np.zeros((0, self.obj.n_geo))
        arms = a.pairs[out][:, [0, 0, 1, 1]]
        jac = -self.c * self.obj.distance_rows(g, batch, a.sample[out], arms, a.pins[out],
                                               a.weights[out])
        return self.c * gap[out], jac

    def penalty(self, batch) -> float:
        return 0.5 * float((self.rows(batch)[1] ** 2).sum())

    def extend(self, lsq, g, batch):
        """The model ``lsq`` with the hinge rows appended (exact Jacobian, -c dd/dg)."""
        a, f = self.rows(batch)
        if not len(f):
            return lsq
        arms = a.pairs[:, [0, 0, 1, 1]]
        jac = -self.c * self.obj.distance_rows(g, batch, a.sample, arms, a.pins, a.weights)
        return replace(lsq, f=np.concatenate([lsq.f, f]), jac=np.concatenate([lsq.jac, jac]))


# Margin of the separation's hinge rows, and the extra reach of the beam pairs kept as
# candidates for the trial steps near one geometry, relative to the separation (at half
# the separation the pins of duck-bird's trial steps left it 48 times in 42 iterations).
_SPACING_MARGIN = 0.05
_SPACING_REACH = 1.5
# Look-ahead of :meth:`Spacing.ahead` beyond the margin, relative to the separation.
_SPACING_AHEAD = 0.25
# Candidate sets kept (each found by one k-d tree over every sample).
_SPACING_SETS = 3
