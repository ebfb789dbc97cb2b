"""The paper's own optimiser (§6), kept only as a baseline to measure the fast one against.

BFGS on finite-difference gradients of E (Eq. 15), with the plain simulator re-run for
every evaluation: one evaluation per geometry parameter per gradient, which is why the
paper took minutes per shape (docs/paper-notes.md §8).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.optimize

from .objective import initial_poses, layout_of
from ..kinematics.simulate import simulate

__all__ = ["paper_value", "run_paper"]

# Forward-difference step (mm) and the value given to a geometry that locks.
_PAPER_STEP = 1e-6
_LOCKED_PENALTY = 1e6


class _OutOfTime(Exception):
    """The deadline passed inside an iteration (a gradient costs n_geo simulations)."""


def paper_value(obj, structure, g, lo, hi):
    """E by re-running the plain simulator for the geometry g (paper §6); inf when locked.

    Returns ``(E, Deployment)``.
    """
    g = np.clip(g, lo, hi)
    layout = layout_of(obj, structure, g)
    dep = simulate(layout, times=obj.times)
    if len(dep.times) < obj.n_samples:
        return math.inf, dep
    e_conn = float((dep.deflections ** 2).sum(axis=1).mean())
    smooth = 0.0
    for k, curve in obj._curves():
        d = obj._shape_terms(dep.arm_pins(layout.pins, k), curve)[0]
        smooth += float((np.sqrt(d ** 2 + obj.smoothing ** 2) - obj.smoothing).mean())
    return e_conn + obj.weight * smooth, dep


def run_paper(obj, structure, g, lo, hi, *, max_iterations, deadline, record, start=None):
    """BFGS with finite-difference gradients on E re-simulated for every geometry.

    ``start`` is the poses of ``g`` (a PoseBatch), returned as they are when the run stops
    before its first step. Returns ``(g, PoseBatch, iterations, converged, reason)`` like
    the fast method.
    """
    g = np.asarray(g, dtype=float)
    seen = {}
    state = {"it": 0, "x": np.asarray(g, dtype=float).copy()}

    def fun(x):
        # Checked per evaluation, not per iteration: one finite-difference gradient of a
        # 24-unit ring is 144 simulations, and time_limit = 3 ran 27.8 s when the check
        # waited for the iteration to end.
        if time.perf_counter() > deadline:
            raise _OutOfTime
        e, dep = paper_value(obj, structure, x, lo, hi)
        seen.clear()
        seen[x.tobytes()] = (e, dep.D_max)
        # BFGS needs finite values: a locked geometry gets a large penalty instead.
        return e if math.isfinite(e) else _LOCKED_PENALTY

    def callback(intermediate_result):
        state["it"] += 1
        x = intermediate_result.x
        state["x"] = np.array(x, dtype=float)
        hit = seen.get(x.tobytes())
        if hit is None:
            e, dep = paper_value(obj, structure, x, lo, hi)
            hit = (e, dep.D_max)
        record(state["it"], *hit)
        if time.perf_counter() > deadline:
            raise StopIteration

    try:
        res = scipy.optimize.minimize(fun, g, method="BFGS", callback=callback,
                                      options={"maxiter": max_iterations, "gtol": 1e-12,
                                               "eps": _PAPER_STEP})
    except _OutOfTime:
        # the last completed iterate, as when the callback stops between iterations
        g_best, converged, reason = np.clip(state["x"], lo, hi), False, "time limit reached"
    else:
        g_best = np.clip(res.x, lo, hi)
        converged = bool(res.success)
        reason = "converged" if converged else str(res.message)
        if time.perf_counter() > deadline:
            converged, reason = False, "time limit reached"
    if start is not None and np.array_equal(g_best, g):
        return g_best, start, state["it"], converged, reason
    batch = initial_poses(obj, g_best, layout_of(obj, structure, g_best))
    return g_best, batch, state["it"], converged, reason
