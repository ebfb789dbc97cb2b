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
def test_the_coarse_grid_is_the_sparsest_that_keeps_both_ends_and_25_intervals(samples,
                                                                                 stride):
    assert coarse.coarse_stride(samples, closed=True) == stride


def test_open_structures_keep_every_sample():
    assert coarse.coarse_stride(100, closed=False) == 1


def _ring_poses():
    """A bent 12-unit ring's objective on K = 100, its geometry and its solved poses."""
    ring = perturbed_ring(12)
    obj = DeploymentObjective(ring, samples=100, weight=1e-3, straight_arms=False,
                              smoothing=0.1)
    g = obj.initial_geometry()
    return obj, g, initial_poses(obj, g, ring)


def test_full_grid_poses_from_the_coarse_ones_are_those_of_a_fresh_solve():
    obj, g, full = _ring_poses()
    sub = coarse.coarse_batch(full, 4)
    assert len(sub.x) == 26
    np.testing.assert_array_equal(sub.pins[-1], full.pins[-1])
    again = coarse.full_batch(obj, g, sub, 4, full)
    assert again is not None and again.converged.all()
    np.testing.assert_allclose(again.pins, full.pins, atol=1e-7)


def test_full_grid_poses_that_jump_away_from_the_interpolation_are_refused():
    obj, g, full = _ring_poses()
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
    ring = perturbed_ring(12)

    class Prepared:
        def __init__(self, structure, reference):
            self.structure, self._ref, self.rule = structure, reference, None

        def closure_ok(self, d):
            return d <= self._ref

    class Batch:
        def __init__(self, d):
            self.D_max, self.pins = d, ring.pins[None]

    bar = closure_bar(ring)
    assert not coarse.needs_full_grid(Prepared(ring, 1.0), Batch(0.5 * bar))
    assert coarse.needs_full_grid(Prepared(ring, 1.0), Batch(2.0 * bar))
    # an input that closes better than the bar may not be made worse
    assert coarse.needs_full_grid(Prepared(ring, 0.1 * bar), Batch(0.5 * bar))


def test_a_coarse_optimum_that_must_go_on_but_is_out_of_time_is_not_converged(monkeypatch):
    ring = perturbed_ring(12)
    import scissorfab.core.optimisation.optimize as om

    monkeypatch.setattr(om, "needs_full_grid", lambda prepared, batch: True)
    real_fast = om._fast

    def coarse_then_late(*args, **kw):
        out = real_fast(*args, **kw)
        monkeypatch.setattr(om.time, "perf_counter", lambda: float("inf"))
        return out

    monkeypatch.setattr(om, "_fast", coarse_then_late)
    result = optimize(ring, max_iterations=40, time_limit=1e6)
    assert not result.success and result.status != 0
    assert "time limit reached" in result.message
    assert set(np.unique(result.history.samples)) == {25}


def test_coarse_poses_that_cannot_be_carried_to_every_sample_leave_it_to_the_full_grid(
        monkeypatch):
    ring = perturbed_ring(12)
    monkeypatch.setattr("scissorfab.core.optimisation.optimize.full_batch",
                        lambda *args: None)
    result = optimize(ring, max_iterations=40)
    h = result.history
    assert result.valid and 100 in set(h.samples.tolist())
    assert len(h.E) == result.iterations + 1
    check = simulate(result.structure, samples=1001)
    assert check.D_max <= closure_bar(result.structure)


def test_beams_too_close_between_the_coarse_samples_send_the_run_to_the_full_grid():
    class Rule:
        def __init__(self, bad):
            self.bad = bad

        def violations(self, pins):
            return (np.zeros((1 if self.bad else 0, 2), dtype=int), np.zeros(0))

    class Prepared:
        def __init__(self, structure, rule):
            self.structure, self.rule = structure, rule

        def closure_ok(self, d):
            return True

    class Batch:
        def __init__(self, pins):
            self.D_max, self.pins = 0.0, pins

    ring = perturbed_ring(12)
    pins = ring.pins[None]
    assert not coarse.needs_full_grid(Prepared(ring, None), Batch(pins))
    assert not coarse.needs_full_grid(Prepared(ring, Rule(False)), Batch(pins))
    assert coarse.needs_full_grid(Prepared(ring, Rule(True)), Batch(pins))


def test_the_kept_pose_hessians_give_the_rows_of_a_fresh_factorisation():
    obj, g, batch = _ring_poses()
    v, dv = obj.local_pins(g)
    ea, ep = obj.env_arm[:7], obj.env_pin[:7]
    direction = np.tile([0.6, 0.8], (7, 1))
    first = obj.pin_rows(v, dv, batch, 0, ea, ep, direction)
    again = obj.pin_rows(v, dv, batch, 0, ea, ep, direction)       # from the kept one
    obj._hessians = (None, None, None, {})
    fresh = obj.pin_rows(v, dv, batch, 0, ea, ep, direction)
    np.testing.assert_array_equal(again, fresh)
    np.testing.assert_array_equal(first, fresh)
    # another geometry at the same batch and sample is not served the kept one
    g2 = g * (1 + 1e-3)
    v2, dv2 = obj.local_pins(g2)
    moved = obj.pin_rows(v2, dv2, batch, 0, ea, ep, direction)
    obj._hessians = (None, None, None, {})
    np.testing.assert_array_equal(moved, obj.pin_rows(v2, dv2, batch, 0, ea, ep, direction))
    assert not np.array_equal(moved, fresh)
