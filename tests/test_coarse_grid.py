"""The fast method's coarse grid (scissorfab.core.optimisation.coarse): which samples it
keeps, how the full grid's poses follow from it, and when the full grid is run."""

from __future__ import annotations

import numpy as np
import pytest

import scissorfab.core.optimisation.coarse as coarse
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.optimisation.objective import DeploymentObjective, initial_poses
from scissorfab.core.optimisation.optimize import optimize
from scissorfab.core.optimisation.validity import closure_bar
from test_optimize import perturbed_ring


@pytest.mark.parametrize("samples, stride", [(100, 4), (50, 2), (200, 8), (60, 2),
                                             (30, 1), (24, 1), (2, 1)])
def test_the_coarse_grid_keeps_both_ends_and_at_least_25_intervals(samples, stride):
    assert coarse.coarse_stride(samples, closed=True) == stride
    assert samples % stride == 0 and (stride == 1 or samples // stride >= 25)


def test_open_structures_keep_every_sample():
    assert coarse.coarse_stride(100, closed=False) == 1


def test_full_grid_poses_from_the_coarse_ones_are_those_of_a_fresh_solve():
    ring = perturbed_ring(12)
    obj = DeploymentObjective(ring, samples=100, weight=1e-3, straight_arms=False,
                              smoothing=0.1)
    g = obj.initial_geometry()
    full = initial_poses(obj, g, ring)
    sub = coarse.coarse_batch(full, 4)
    assert len(sub.x) == 26
    np.testing.assert_array_equal(sub.pins[-1], full.pins[-1])
    again = coarse.full_batch(obj, g, sub, 4, full)
    assert again is not None and again.converged.all()
    np.testing.assert_allclose(again.pins, full.pins, atol=1e-7)


def test_full_grid_poses_that_jump_away_from_the_interpolation_are_refused():
    ring = perturbed_ring(12)
    obj = DeploymentObjective(ring, samples=100, weight=1e-3, straight_arms=False,
                              smoothing=0.1)
    g = obj.initial_geometry()
    full = initial_poses(obj, g, ring)
    sub = coarse.coarse_batch(full, 4)
    x = sub.x.copy()
    x[10, 3] += 1.0 * obj.rho[3]    # one arm turned by a radian at one coarse sample
    turned = type(sub)(x, sub.residual, sub.pins, sub.converged, sub.iterations)
    assert coarse.full_batch(obj, g, turned, 4, full) is None


def test_a_closed_structure_is_optimised_on_the_coarse_grid_and_closes_on_the_dense_one():
    ring = perturbed_ring(12)
    result = optimize(ring)
    h = result.history
    assert h.samples[0] == 25 and len(h.samples) == len(h.E) == result.iterations + 1
    # E falls on each grid; the entries of one grid come in one run
    for k in np.unique(h.samples):
        on = np.flatnonzero(h.samples == k)
        assert np.array_equal(on, np.arange(on[0], on[-1] + 1))
        assert np.all(np.diff(h.E[on]) < 0)
    check = simulate(result.structure, samples=1001)
    assert result.valid and check.D_max <= closure_bar(result.structure)


def test_the_full_grid_runs_when_the_coarse_optimum_does_not_close_on_it(monkeypatch):
    ring = perturbed_ring(12)
    monkeypatch.setattr("scissorfab.core.optimisation.optimize.needs_full_grid",
                        lambda prepared, batch: True)
    result = optimize(ring, max_iterations=40)
    h = result.history
    assert set(np.unique(h.samples)) == {25, 100}
    first_full = int(np.flatnonzero(h.samples == 100)[0])
    assert np.all(h.samples[:first_full] == 25) and np.all(h.samples[first_full:] == 100)
    assert len(h.E) == result.iterations + 1 and result.valid


def test_the_full_grid_is_needed_above_the_closure_bar_or_the_inputs_deflection():
    class Prepared:
        def __init__(self, structure, reference):
            self.structure, self._ref = structure, reference

        def closure_ok(self, d):
            return d <= self._ref

    class Batch:
        def __init__(self, d):
            self.D_max = d

    ring = perturbed_ring(12)
    bar = closure_bar(ring)
    assert not coarse.needs_full_grid(Prepared(ring, 1.0), Batch(0.5 * bar))
    assert coarse.needs_full_grid(Prepared(ring, 1.0), Batch(2.0 * bar))
    # an input that closes better than the bar may not be made worse
    assert coarse.needs_full_grid(Prepared(ring, 0.1 * bar), Batch(0.5 * bar))
