"""The coarse grid of the fast method on a closed structure: every d-th objective sample.

Between two objective samples of a smooth deployment the deflections are smooth too, so a
quarter of the paper's K = 100 samples already holds the closure over the dense grid: on
every shipped closed design the optimum of the 26-sample objective met the closure bar
(1e-4 x L_max^arm) over 1,001 samples, at 1.5-2 times less per iteration (the pose solves
and the reduced model are per sample). So the fast method runs on the coarse grid first,
and goes on over all K + 1 samples only when the coarse optimum does not close on them, or
brings same-layer beams too close between the coarse samples (:func:`needs_full_grid`).
A coarse run that cannot step, or whose poses over all samples cannot be solved from its
own, leaves the run to the full grid from the start; one that runs out of time or
iterations before the full grid it needs ends unconverged. The result is judged over the
dense grid either way (:func:`.outcome.select_result`).
"""

from __future__ import annotations

import numpy as np

from ..kinematics.batch_poses import PoseBatch
from ..model.tolerance import TOL
from .fast_method import departs
from .validity import closure_bar

__all__ = ["COARSE_INTERVALS", "coarse_stride", "coarse_batch", "full_batch", "needs_full_grid"]

#: Least number of intervals of the coarse grid.
COARSE_INTERVALS = 25


def coarse_stride(samples: int, *, closed: bool) -> int:
    """The stride d of the coarse grid of K = ``samples`` (1: no coarse grid).

    The largest divisor of K that leaves at least :data:`COARSE_INTERVALS` intervals, so
    that the coarse grid holds t = 0 and t = 1. Open structures deploy exactly and have
    nothing to close between samples; they keep the full grid.
    """
    if not closed:
        return 1
    return max((d for d in range(1, samples + 1)
                if samples % d == 0 and samples // d >= COARSE_INTERVALS), default=1)


def coarse_batch(batch: PoseBatch, stride: int) -> PoseBatch:
    """The poses of ``batch`` at every ``stride``-th sample (the samples are independent)."""
    return PoseBatch(batch.x[::stride], batch.residual[::stride], batch.pins[::stride],
                     batch.converged[::stride], batch.iterations)


def full_batch(obj, g: np.ndarray, coarse: PoseBatch, stride: int, ref: PoseBatch):
    """Poses of all of ``obj``'s samples for geometry ``g``, solved from the coarse
    ``coarse`` poses interpolated in time; None when a sample does not converge, turns
    away from its interpolation by a jump, or flips a unit that ``ref`` (the same
    samples, another geometry of the same branch) does not.
    """
    k = np.arange(obj.n_samples)
    lo = np.minimum(k // stride, len(coarse.x) - 2)
    w = (k - lo * stride)[:, None] / stride
    start = (1 - w) * coarse.x[lo] + w * coarse.x[lo + 1]
    batch = obj.solve_poses(g, start)
    signs = obj.crossings(ref.pins[:1])[0]
    flips = int((obj.crossings(ref.pins) != signs).sum())
    return None if departs(obj, batch, start, signs, flips) else batch


def needs_full_grid(prepared, batch: PoseBatch) -> bool:
    """Whether the coarse optimum with poses ``batch`` (all samples) leaves work to the
    full grid: D_max over the samples above the closure bar of its own arms, or worse
    than the input's (:meth:`.outcome.Prepared.closure_ok`), or same-layer beams closer
    than the separation rule allows at a sample the coarse run did not hold them at."""
    d_max = batch.D_max
    bar = closure_bar(prepared.structure.with_pins(batch.pins[0]))
    if d_max > bar * (1 + TOL.relative) or not prepared.closure_ok(d_max):
        return True
    rule = prepared.rule
    return rule is not None and len(rule.violations(batch.pins)[0]) > 0
