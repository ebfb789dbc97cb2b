"""The fast method of :func:`.optimize.optimize`: projected Levenberg-Marquardt with
geodesic acceleration on the variable-projection model of :mod:`.objective`, with the
same-layer separation carried as hinge rows and every trial step checked (poses converge,
no jump or flip, separation, envelope guard).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import scipy.linalg

from ...errors import StructureError
from .spacing import Spacing
from ..model.tolerance import TOL
from .validity import EnvelopeGuard

__all__ = ["departs"]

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

    The last ``hinge`` rows are one-sided, max(f + J dg, 0) (:meth:`.spacing.Spacing.entering`):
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
    spacing = Spacing(obj, rule, batch, value) if rule is not None else None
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


def departs(obj, solved, start: np.ndarray, ref: np.ndarray, flips: int) -> bool:
    """Whether poses ``solved`` (from ``start``, shape (S, n_vars)) fail: a sample that did
    not converge, an arm that turned from its start by more than ``TOL.max_rotation_step``
    (a jump to another branch), or more units than ``flips`` whose crossing signs differ
    from ``ref``'s (the t = 0 signs)."""
    turn = np.abs(solved.x[:, : obj.n_arms] - start[:, : obj.n_arms]) / obj.rho
    return bool(not solved.converged.all() or turn.max() > TOL.max_rotation_step
                or int((obj.crossings(solved.pins) != ref).sum()) > flips)


def _trial(obj, g_try, batch, start, ref, flips, spacing=None, limits=None):
    """Poses for a trial geometry (from ``start``), or None when they fail, jump, flip
    another unit, bring same-layer arms closer than ``spacing``'s rule allows or leave the
    shapes by more than ``limits`` allows (a :class:`.validity.EnvelopeGuard`).

    Returns ``(trial or None, solved)``: ``solved`` the poses whenever they converged
    without a jump or flip and ``spacing`` is given (for :meth:`.spacing.Spacing.entering`), else
    None.

    Steps that break the separation are refused (Levenberg-Marquardt then shortens the
    step), so every iterate stays feasible; the model's hinge rows (:class:`.spacing.Spacing`)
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
    if departs(obj, trial, start, ref, flips):
        return None, None
    if spacing is not None and spacing.violated(trial):
        return None, trial
    # The envelope guard of the result, on every iterate: a step that leaves the shapes
    # is refused here rather than the whole result at the end (airplane-car ended 0.4 %
    # of a diagonal past the coverage bar, and the input was returned).
    if limits is not None and limits.exceeds((trial.pins[0], trial.pins[-1])):
        return None, trial if spacing is not None else None
    return trial, trial if spacing is not None else None

