"""The fast method of :func:`.optimize.optimize`: projected Levenberg-Marquardt with
geodesic acceleration on the variable-projection model of :mod:`.objective`, with the
same-layer separation carried as hinge rows and every trial step checked (poses converge,
no jump or flip, separation, envelope guard).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import scipy.linalg

from ..errors import StructureError
from .tolerance import TOL
from .validity import EnvelopeGuard

__all__ = []

# Converged when E decreases by less than _FTOL (relative) in _PATIENCE iterations running:
# the L1-like shape term then only creeps (IRLS converges linearly).
_FTOL = 1e-4
_PATIENCE = 3
# ... or by less than _WINDOW_FTOL (relative) over the last _WINDOW iterations: the
# shape term's linear creep (the default design gained 1 % of E per 10 iterations for
# its last 40) is not worth its time.
_WINDOW_FTOL = 1e-2
_WINDOW = 10
# Iterations running without one that could be returned (no worse than the input in
# E_shape and D_max) after which the loop stops: on the default design the closure term
# traded the largest deflection, already below a tenth of the target, for a better fit,
# and 57 of 64 iterations (20 s) went into iterates that were then thrown away.
_STALE = 10
# ... unless the excess over the input halved in this many iterations (it is on its way
# back: a fit that the closure first spoiled and then regains).
_STALE_TREND = 5
# Pose iterations for a trial geometry (from the first-order prediction).
_TRIAL_POSE_ITERATIONS = 80


class _Model:
    """The Gauss-Newton model 0.5 |F + J dg|^2 and its damped, bounded steps.

    Marquardt scaling D = diag(J^T J). With fewer rows than free columns (large
    structures), the step comes from the M x M system (J~ J~^T + mu I) instead of the
    n x n one: the same step (push-through identity), at a fraction of the cost.

    The last ``hinge`` rows are one-sided, max(f + J dg, 0) (:meth:`_Spacing.entering`):
    a step uses those active at it, found by growing the set from the step without them.
    """

    def __init__(self, lsq, hinge: int = 0):
        self.lsq = lsq
        self.f, self.jac = lsq.f, lsq.jac
        self.hinge = int(hinge)
        self._n = len(self.f) - self.hinge
        self._used = np.arange(len(self.f)) < self._n
        n = self._n
        self.grad = (self.jac[:n].T @ self.f[:n]
                     + self.jac[n:].T @ np.maximum(self.f[n:], 0.0))
        # the damping's scale from the two-sided rows only: rows not in use leave a
        # step as it was
        diag = np.einsum("ij,ij->j", self.jac[:n], self.jac[:n])
        self.scale = np.sqrt(np.maximum(diag, 1e-10 * max(diag.max(), 1e-300)))
        self._gram: dict = {}
        self._factor: tuple = (None, None)

    def _system(self, free: np.ndarray):
        used = self._used.tobytes()
        key = free.tobytes() + used
        if key not in self._gram:
            jf = self.jac[self._used][:, free] / self.scale[free]
            wide = jf.shape[0] < jf.shape[1]
            gram = self._from_cached(free, used, wide)
            if gram is None:
                gram = jf @ jf.T if wide else jf.T @ jf
            if len(self._gram) >= 4:
                self._gram.pop(next(iter(self._gram)))
            self._gram[key] = (jf, wide, gram, free.copy(), used)
        return key, self._gram[key][:3]

    def _from_cached(self, free, used, wide):
        """The Gram matrix of ``free`` from a cached one of more free columns: a bounded
        step pins a few more columns per round (blob-star: 918, 731, 683, 669 of 1236),
        and removing them costs a fraction of forming the product again."""
        for _, c_wide, c_gram, c_free, c_used in reversed(list(self._gram.values())):
            if c_used != used or c_wide != wide or np.any(free & ~c_free):
                continue
            gone = c_free & ~free
            if not wide:
                keep = free[c_free]
                return c_gram[np.ix_(keep, keep)]
            if gone.sum() < free.sum():
                jg = self.jac[self._used][:, gone] / self.scale[gone]
                return c_gram - jg @ jg.T
        return None

    def step(self, mu: float, free: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Damped Gauss-Newton step for residual ``f`` (all rows) on the ``free`` columns,
        with the rows in use."""
        key, (jf, wide, gram) = self._system(free)
        f = f[self._used]
        if self._factor[0] != (mu, key):
            a = gram + mu * np.eye(len(gram))
            self._factor = ((mu, key), scipy.linalg.cho_factor(a, check_finite=False))
        c = self._factor[1]
        if wide:
            y = -(jf.T @ scipy.linalg.cho_solve(c, f, check_finite=False))
        else:
            y = -scipy.linalg.cho_solve(c, jf.T @ f, check_finite=False)
        out = np.zeros(len(self.scale))
        out[free] = y / self.scale[free]
        return out

    def bounded_step(self, mu, g, lo, hi, free):
        """Projected step: variables that would leave their bounds stop there; one-sided
        rows active at the step are taken in (at most three rounds).

        Returns the step and the columns it left free.
        """
        self._used[self._n:] = False
        step, free_now = self._projected(mu, g, lo, hi, free)
        for _ in range(3 if self.hinge else 0):
            act = self.f[self._n:] + self.jac[self._n:] @ step > 0
            grow = act & ~self._used[self._n:]
            if not grow.any():
                break
            self._used[self._n:] |= grow
            step, free_now = self._projected(mu, g, lo, hi, free)
        return step, free_now

    def _projected(self, mu, g, lo, hi, free):
        free = free.copy()
        pinned = np.zeros_like(free)
        shift = np.zeros(len(g))
        for _ in range(8):
            f = self.f + self.jac @ shift if pinned.any() else self.f
            step = self.step(mu, free, f)
            step[pinned] = shift[pinned]
            out = free & ((g + step < lo) | (g + step > hi))
            if not out.any():
                return step, free
            shift[out] = np.clip(g[out] + step[out], lo[out], hi[out]) - g[out]
            pinned |= out
            free &= ~out
            if not free.any():
                break
        return np.clip(g + step, lo, hi) - g, free

    def predicted(self, step: np.ndarray) -> float:
        """Decrease of E the model predicts for ``step``."""
        js = self.jac @ step
        n = self._n
        f, moved = self.f[:n], self.f[:n] + js[:n]
        h0 = np.maximum(self.f[n:], 0.0)
        h1 = np.maximum(self.f[n:] + js[n:], 0.0)
        return float(0.5 * (f @ f - moved @ moved + h0 @ h0 - h1 @ h1))

    def with_rows(self, f: np.ndarray, jac: np.ndarray) -> "_Model":
        """This model with one-sided rows appended."""
        lsq = replace(self.lsq, f=np.concatenate([self.f, f]),
                      jac=np.concatenate([self.jac, jac]))
        return _Model(lsq, self.hinge + len(f))


# Geodesic acceleration: the second-order correction must stay below this fraction of the
# first-order step (Transtrum and Sethna's alpha), else the step is too long for the model.
_ACCELERATION = 0.75


class _Spacing:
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
        bad = bool(np.any(a.dist < floor * (1 - 1e-9) - TOL.length))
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
# Look-ahead of :meth:`_Spacing.ahead` beyond the margin, relative to the separation.
_SPACING_AHEAD = 0.25
# Candidate sets kept (each found by one k-d tree over every sample).
_SPACING_SETS = 3
# Times per iteration the model takes in the pairs a refused step ran into before the
# damping is raised.
_ENTERING_ROUNDS = 3
# A step that moved by less than this (relative, scaled) after an entering round is the
# refused one again: its trial would fail the same way.
_REPEAT = 1e-2


def _fast(obj, g, batch, lo, hi, *, max_iterations, deadline, record, rule=None,
          limits=None, path=None, excess=None):
    """Projected Levenberg-Marquardt with geodesic acceleration on the variable-projection
    model (objective.py). Returns (g, batch, iterations, converged, reason); ``path``, a
    list, receives ``(t = 0 pins, E, E_shape, sampled D_max)`` of every accepted iterate.
    ``excess(E_shape, D_max)`` says how much worse than the input an iterate fits or
    closes (relative; 0 when it could be returned): after _STALE iterations running that
    could not, the loop stops unless the excess halved in the last _STALE_TREND.
    """
    ref = obj.crossings(batch.pins[:1])[0]
    flips = int((obj.crossings(batch.pins) != ref).sum())
    value = obj.value(batch)["E"]
    spacing = _Spacing(obj, rule, batch, value) if rule is not None else None
    guard = EnvelopeGuard(obj.structure, limits) if limits is not None else None

    def total(b):
        return obj.value(b)["E"] + (spacing.penalty(b) if spacing is not None else 0.0)

    value = total(batch)
    record(0, value, batch.D_max)
    values = [value]
    mu, small, last_fit, excesses = 1e-4, 0, 0, [0.0]
    for it in range(1, max_iterations + 1):
        if time.perf_counter() > deadline:
            return g, batch, it - 1, False, "time limit reached"
        try:
            model, value = _model_at(obj, g, batch, spacing, total, value)
        except StructureError as err:
            return g, batch, it - 1, False, f"stopped: {err}"
        grad = model.grad
        free = ~(((g <= lo) & (grad > 0)) | ((g >= hi) & (grad < 0)))
        if not free.any() or np.abs(grad[free]).max() == 0.0:
            return g, batch, it - 1, True, "the projected gradient vanishes"
        step = _accepted_step(obj, model, g, batch, lo, hi, free, mu=mu, value=value,
                              ref=ref, flips=flips, spacing=spacing, guard=guard, total=total)
        if step is None:
            return g, batch, it - 1, True, "no step decreases E further"
        g_try, trial, v_try, ratio, mu = step
        gain = value - v_try
        g, batch, value = g_try, trial, v_try
        e_shape = obj.value(batch)["E_shape"]
        if path is not None:
            path.append((batch.pins[0].copy(), v_try, e_shape, batch.D_max))
        excesses.append(0.0 if excess is None else excess(e_shape, batch.D_max))
        if excesses[-1] <= 0:
            last_fit = it
        flips = int((obj.crossings(batch.pins) != ref).sum())
        mu *= max(1 / 3, 1 - (2 * ratio - 1) ** 3)
        record(it, value, batch.D_max)
        values.append(value)
        small = small + 1 if gain <= _FTOL * value else 0
        reason = _stop_reason(values, it - last_fit, excesses, small)
        if reason:
            return g, batch, it, True, reason
    return g, batch, max_iterations, False, "iteration limit reached"


def _model_at(obj, g, batch, spacing, total, value):
    """The Gauss-Newton model at ``g`` with the separation's hinge rows, and the value
    ``value`` of E it is a model of (with the hinge penalty rescaled to the current E)."""
    lsq = obj.least_squares_model(g, batch)
    if spacing is not None:
        spacing.rescale(obj.value(batch)["E"])
        value = total(batch)
        lsq = spacing.extend(lsq, g, batch)
    model = _Model(lsq)
    if spacing is not None:
        f_new, j_new = spacing.ahead(g, batch)
        model = model.with_rows(f_new, j_new) if len(f_new) else model
    return model, value


def _accepted_step(obj, model, g, batch, lo, hi, free, *, mu, value, ref, flips, spacing,
                   guard, total):
    """The first trial step from ``g`` that decreases E: ``(g_try, trial, E, ratio, mu)``,
    with the damping ``mu`` it was found at; None when the damping passed 1e12 first.

    A refused step whose trial ran into same-layer pairs the model did not hold is tried
    again, at the same damping, with those pairs as rows (at most _ENTERING_ROUNDS times);
    otherwise the damping goes up.
    """
    nu, rounds, refused = 2.0, 0, None
    while True:
        step, free_now = model.bounded_step(mu, g, lo, hi, free)
        accepted, trial, ratio = False, None, np.nan
        # Rows taken in that (nearly) stay inactive at the step give the step just
        # refused: the damping goes up without trying it again (nor more such rounds).
        repeat = (refused is not None and np.linalg.norm(model.scale * (step - refused))
                  <= _REPEAT * np.linalg.norm(model.scale * refused))
        refused, first = None, step
        if repeat:
            rounds = _ENTERING_ROUNDS
        # The gain is judged against the first-order step's prediction: the correction
        # only bends the path so that the model's prediction holds further out.
        pred = 0.0 if repeat else model.predicted(step)
        if pred > 0:
            rvv = obj.shape_curvature(g, batch, model.lsq, step)
            if np.any(rvv):
                second = model.step(mu, free_now, rvv)
                size = np.linalg.norm(model.scale * step)
                if 2 * np.linalg.norm(model.scale * second) <= _ACCELERATION * size:
                    step = np.clip(g + step + 0.5 * second, lo, hi) - g
                else:
                    pred = 0.0
        if pred > 0:
            g_try = np.clip(g + step, lo, hi)
            trial, solved = _trial(obj, g_try, batch,
                                   obj.predict_poses(g, batch, g_try - g), ref, flips,
                                   spacing, guard)
            if trial is not None:
                v_try = total(trial)
                ratio = (value - v_try) / pred
                accepted = ratio > 1e-4
            if not accepted and solved is not None and rounds < _ENTERING_ROUNDS:
                f_new, j_new = spacing.entering(g, batch, solved)
                if len(f_new):
                    # the same damping again, with the pairs the step ran into
                    rounds += 1
                    model = model.with_rows(f_new, j_new)
                    refused = first
                    continue
        if accepted:
            return g_try, trial, v_try, ratio, mu
        mu *= nu
        nu *= 2
        if mu > 1e12:
            return None


def _stop_reason(values: list, since_fit: int, excesses: list, small: int) -> str:
    """Why the loop stops after the iterate just accepted ("" when it goes on):
    ``values`` the E of every iterate, ``since_fit`` iterations since the last one that
    could be returned, ``excesses`` each iterate's excess over the input, ``small`` the
    iterations running that gained less than _FTOL."""
    value = values[-1]
    if len(values) > _WINDOW and values[-1 - _WINDOW] - value <= _WINDOW_FTOL * value:
        return f"E decreased by less than {_WINDOW_FTOL:g} relative in {_WINDOW} iterations"
    if since_fit >= _STALE and excesses[-1] > 0.5 * excesses[-1 - _STALE_TREND]:
        return f"no iterate of the last {_STALE} fits or closes as well as the input"
    if small >= _PATIENCE:
        return f"E decreased by less than {_FTOL:g} relative in {_PATIENCE} iterations"
    return ""


def _trial(obj, g_try, batch, start, ref, flips, spacing=None, limits=None):
    """Poses for a trial geometry (from ``start``), or None when they fail, jump, flip
    another unit, bring same-layer arms closer than ``spacing``'s rule allows or leave the
    shapes by more than ``limits`` allows (a :class:`.validity.EnvelopeGuard`).

    Returns ``(trial or None, solved)``: ``solved`` the poses whenever they converged
    without a jump or flip and ``spacing`` is given (for :meth:`_Spacing.entering`), else
    None.

    Steps that break the separation are refused (Levenberg-Marquardt then shortens the
    step), so every iterate stays feasible; the model's hinge rows (:class:`_Spacing`)
    steer the steps away from the floor before it binds.
    """
    # A unit that the first-order poses already flip is refused before the solve: near
    # a lock the steps that LM shrinks towards it are short and their prediction exact
    # (blob-star ended on one refused flip after another).
    predicted = obj.world_pins(obj.local_pins(g_try)[0], start, np.arange(len(start)))
    if int((obj.crossings(predicted) != ref).sum()) > flips:
        return None, None
    try:
        trial = obj.solve_poses(g_try, start, max_iterations=_TRIAL_POSE_ITERATIONS, loose=True)
    except StructureError:
        return None, None
    # A jump to another branch is a departure from the first-order prediction, not a large
    # turn: near-mechanism modes of long chains turn arms by tenths of a radian, smoothly,
    # for geometry steps of hundredths of a mm.
    turn = np.abs(trial.x[:, : obj.n_arms] - start[:, : obj.n_arms]) / obj.rho
    if (not trial.converged.all() or turn.max() > TOL.max_rotation_step
            or int((obj.crossings(trial.pins) != ref).sum()) > flips):
        return None, None
    if spacing is not None and spacing.violated(trial):
        return None, trial
    # The envelope guard of the result, on every iterate: a step that leaves the shapes
    # is refused here rather than the whole result at the end (airplane-car ended 0.4 %
    # of a diagonal past the coverage bar, and the input was returned).
    if limits is not None and limits.exceeds((trial.pins[0], trial.pins[-1])):
        return None, trial if spacing is not None else None
    return trial, trial if spacing is not None else None

