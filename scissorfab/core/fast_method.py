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
from .validity import envelope_exceeds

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
# Pose iterations for a trial geometry (from the first-order prediction).
_TRIAL_POSE_ITERATIONS = 80


class _Model:
    """The Gauss-Newton model 0.5 |F + J dg|^2 and its damped, bounded steps.

    Marquardt scaling D = diag(J^T J). With fewer rows than free columns (large
    structures), the step comes from the M x M system (J~ J~^T + mu I) instead of the
    n x n one: the same step (push-through identity), at a fraction of the cost.
    """

    def __init__(self, lsq):
        self.lsq = lsq
        self.f, self.jac = lsq.f, lsq.jac
        self.grad = self.jac.T @ self.f
        diag = np.einsum("ij,ij->j", self.jac, self.jac)
        self.scale = np.sqrt(np.maximum(diag, 1e-10 * max(diag.max(), 1e-300)))
        self._gram = {}
        self._factor = (None, None)

    def _system(self, free: np.ndarray):
        key = free.tobytes()
        if key not in self._gram:
            jf = self.jac[:, free] / self.scale[free]
            wide = jf.shape[0] < jf.shape[1]
            self._gram = {key: (jf, wide, jf @ jf.T if wide else jf.T @ jf)}
        return key, self._gram[key]

    def step(self, mu: float, free: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Damped Gauss-Newton step for residual ``f`` on the ``free`` columns."""
        key, (jf, wide, gram) = self._system(free)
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
        """Projected step: variables that would leave their bounds stop there.

        Returns the step and the columns it left free.
        """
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
        return float(-(self.grad @ step + 0.5 * js @ js))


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
    crosses the whole margin cost as much as the input's E: a near-barrier that does not
    compete with the deflections elsewhere. Each pair counts once, at its worst sample.
    """

    def __init__(self, obj, rule, batch0, value0: float):
        self.obj, self.rule = obj, rule
        self.margin = _SPACING_MARGIN * rule.separation
        self.c = math.sqrt(2.0 * max(value0, 1e-300)) / self.margin
        self._last = (None, None)
        self._near, self._extra = None, _SPACING_REACH * rule.separation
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
        if (self._near is None
                or np.sqrt(((pins - self._near[0]) ** 2).sum(-1)).max() > 0.5 * self._extra):
            self._near = (pins, self.rule.pairs.near(
                pins, self.rule.separation + self.margin + self._extra))
        return self._near[1]

    def rows(self, batch):
        """Approach of the pairs in the margin and their residuals c (threshold - d)."""
        if self._last[0] is not batch:
            a, floor = self.rule.approach(batch.pins, self.margin,
                                          self._candidates(batch.pins))
            bad = bool(np.any(a.dist < floor * (1 - 1e-9) - TOL.length))
            f = self.c * np.maximum(self._threshold(a.pairs, floor) - a.dist, 0.0)
            keep = f > 0
            a = type(a)(*(x[keep] for x in (a.pairs, a.sample, a.pins, a.weights, a.dist)))
            self._last = (batch, (a, f[keep], bad))
        return self._last[1][:2]

    def violated(self, batch) -> bool:
        """Whether a pair comes closer than its floor (the rule's hard check)."""
        self.rows(batch)
        return self._last[1][2]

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
# candidates for the trial steps near one geometry, relative to the separation.
_SPACING_MARGIN = 0.05
_SPACING_REACH = 0.5


def _fast(obj, g, batch, lo, hi, *, max_iterations, deadline, record, rule=None,
          limits=None, path=None):
    """Projected Levenberg-Marquardt with geodesic acceleration on the variable-projection
    model (objective.py). Returns (g, batch, iterations, converged, reason); ``path``, a
    list, receives ``(t = 0 pins, E, E_shape, sampled D_max)`` of every accepted iterate.
    """
    ref = obj.crossings(batch.pins[:1])[0]
    flips = int((obj.crossings(batch.pins) != ref).sum())
    value = obj.value(batch)["E"]
    spacing = _Spacing(obj, rule, batch, value) if rule is not None else None

    def total(b):
        return obj.value(b)["E"] + (spacing.penalty(b) if spacing is not None else 0.0)

    value = total(batch)
    record(0, value, batch.D_max)
    values = [value]
    mu, nu, small = 1e-4, 2.0, 0
    for it in range(1, max_iterations + 1):
        if time.perf_counter() > deadline:
            return g, batch, it - 1, False, "time limit reached"
        try:
            lsq = obj.least_squares_model(g, batch)
            if spacing is not None:
                lsq = spacing.extend(lsq, g, batch)
            model = _Model(lsq)
        except StructureError as err:
            return g, batch, it - 1, False, f"stopped: {err}"
        grad = model.grad
        free = ~(((g <= lo) & (grad > 0)) | ((g >= hi) & (grad < 0)))
        if not free.any() or np.abs(grad[free]).max() == 0.0:
            return g, batch, it - 1, True, "the projected gradient vanishes"
        while True:
            step, free_now = model.bounded_step(mu, g, lo, hi, free)
            accepted, trial, ratio = False, None, np.nan
            # The gain is judged against the first-order step's prediction: the correction
            # only bends the path so that the model's prediction holds further out.
            pred = model.predicted(step)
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
                trial = _trial(obj, g_try, batch, obj.predict_poses(g, batch, g_try - g),
                               ref, flips, spacing, limits)
                if trial is not None:
                    v_try = total(trial)
                    ratio = (value - v_try) / pred
                    accepted = ratio > 1e-4
            if accepted:
                gain = value - v_try
                g, batch, value = g_try, trial, v_try
                if path is not None:
                    path.append((batch.pins[0].copy(), v_try, obj.value(batch)["E_shape"],
                                 batch.D_max))
                flips = int((obj.crossings(batch.pins) != ref).sum())
                mu *= max(1 / 3, 1 - (2 * ratio - 1) ** 3)
                nu = 2.0
                break
            mu *= nu
            nu *= 2
            if mu > 1e12:
                return g, batch, it - 1, True, "no step decreases E further"
        record(it, value, batch.D_max)
        values.append(value)
        if len(values) > _WINDOW and values[-1 - _WINDOW] - value <= _WINDOW_FTOL * value:
            return g, batch, it, True, (f"E decreased by less than {_WINDOW_FTOL:g} relative "
                                        f"in {_WINDOW} iterations")
        small = small + 1 if gain <= _FTOL * value else 0
        if small >= _PATIENCE:
            return g, batch, it, True, (f"E decreased by less than {_FTOL:g} relative in "
                                        f"{_PATIENCE} iterations")
    return g, batch, max_iterations, False, "iteration limit reached"


def _trial(obj, g_try, batch, start, ref, flips, spacing=None, limits=None):
    """Poses for a trial geometry (from ``start``), or None when they fail, jump, flip
    another unit, bring same-layer arms closer than ``spacing``'s rule allows or leave the
    shapes by more than the envelope ``limits`` (:func:`.validity.envelope_limits`).

    Steps that break the separation are refused (Levenberg-Marquardt then shortens the
    step), so every iterate stays feasible; the model's hinge rows (:class:`_Spacing`)
    steer the steps away from the floor before it binds.
    """
    try:
        trial = obj.solve_poses(g_try, start, max_iterations=_TRIAL_POSE_ITERATIONS)
    except StructureError:
        return None
    # A jump to another branch is a departure from the first-order prediction, not a large
    # turn: near-mechanism modes of long chains turn arms by tenths of a radian, smoothly,
    # for geometry steps of hundredths of a mm.
    turn = np.abs(trial.x[:, : obj.n_arms] - start[:, : obj.n_arms]) / obj.rho
    if (not trial.converged.all() or turn.max() > TOL.max_rotation_step
            or int((obj.crossings(trial.pins) != ref).sum()) > flips):
        return None
    if spacing is not None and spacing.violated(trial):
        return None
    # The envelope guard of the result, on every iterate: a step that leaves the shapes
    # is refused here rather than the whole result at the end (airplane-car ended 0.4 %
    # of a diagonal past the coverage bar, and the input was returned).
    if limits is not None and envelope_exceeds(obj.structure, (trial.pins[0], trial.pins[-1]),
                                               limits):
        return None
    return trial

