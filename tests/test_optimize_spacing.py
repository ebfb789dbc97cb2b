"""The fast optimiser's steps against the same-layer separation (issue 4)."""

from __future__ import annotations

import numpy as np

from scissorfab.core.optimisation.fast_method import _Model
from scissorfab.core.optimisation.objective import LeastSquaresModel
from scissorfab.core.optimisation.optimize import optimize
from test_optimize import _closest_same_layer, perturbed_ring


def _model(f, jac, hinge_f, hinge_jac):
    base = _Model(LeastSquaresModel(np.asarray(f, float), np.asarray(jac, float), ()))
    return base.with_rows(np.asarray(hinge_f, float), np.asarray(hinge_jac, float))


def test_a_one_sided_row_stops_the_step_at_its_threshold_and_only_there():
    # the base rows want x = (1, 1); the one-sided row c max(x0 - 0.5, 0) (slack 0.5)
    c = 1e3
    lo, hi, free = np.full(2, -np.inf), np.full(2, np.inf), np.ones(2, bool)
    jac = np.eye(2)
    model = _model([-1.0, -1.0], jac, [-0.5 * c], [[c, 0.0]])
    step, _ = model.bounded_step(1e-9, np.zeros(2), lo, hi, free)
    assert abs(step[0] - 0.5) < 1e-3 and abs(step[1] - 1.0) < 1e-6
    # the prediction counts the row only where it is active
    free_gain = 0.5 * (2.0 - (1 - step[0]) ** 2 - (1 - step[1]) ** 2)
    assert np.isclose(model.predicted(step),
                      free_gain - 0.5 * (c * max(step[0] - 0.5, 0.0)) ** 2)
    # a row with more slack than the step uses is not taken in: it does not pull the step
    # towards its threshold (a two-sided row would stop x0 at 5)
    loose = _model([-1.0, -1.0], jac, [-5.0 * c], [[c, 0.0]])
    step, _ = loose.bounded_step(1e-9, np.zeros(2), lo, hi, free)
    assert np.allclose(step, [1.0, 1.0], atol=1e-6)
    assert np.isclose(loose.predicted(step), 1.0)


def test_a_binding_separation_costs_little_of_the_free_optimum():
    ring = perturbed_ring(12)
    free = optimize(ring, samples=20)
    separation = 5.0
    assert _closest_same_layer(free.structure) < separation < _closest_same_layer(ring)
    kept = optimize(ring, samples=20, separation=separation)
    assert kept.valid and kept.status == 0
    assert _closest_same_layer(kept.structure) >= separation * (1 - 1e-9)
    # the pairs that a step runs into join the model at the same damping, so the optimiser
    # slides along the separation instead of crawling at a raised damping (it stopped at
    # 5.7 x the free optimum's E, with 24 x its D_max, after 109 iterations)
    assert kept.after.E_overall <= 1.5 * free.after.E_overall
    assert kept.after.D_max <= 3 * free.after.D_max
    assert kept.iterations <= 60


def test_a_dense_grid_finds_the_same_close_pairs_as_one_search_per_sample():
    from scissorfab.core.optimisation.separation import SameLayerPairs, deployed_pins
    from scissorfab.core.kinematics.simulate import simulate

    ring = perturbed_ring(12)
    dep = simulate(ring, samples=1001)
    pins = deployed_pins(ring.pins, dep.angles, dep.offsets)
    pairs = SameLayerPairs(ring.topology)
    assert len(pins) > pairs.chunk  # the grid takes the blocked search
    reach = 30.0
    dense = pairs.near(pins, reach)
    single = [pairs._near(pins[k: k + 1], reach, k) for k in range(len(pins))]
    single = tuple(np.concatenate(col) for col in zip(*single))
    assert len(dense[0]) > 1000

    def rows(near):
        return sorted(zip(*(x.tolist() for x in near[:5])))

    # the same (sample, arm, beam, arm, beam) rows, and so the same closest approach
    assert rows(dense) == rows(single)
    a, b = pairs.reduce(dense), pairs.reduce(single)
    assert np.array_equal(a.pairs, b.pairs) and np.array_equal(a.sample, b.sample)
    assert np.allclose(a.dist, b.dist, rtol=0, atol=1e-12)
    # the same closest beams too, ties included (the ring's units are symmetric)
    assert np.array_equal(a.pins, b.pins)
    assert np.allclose(a.weights, b.weights, rtol=0, atol=1e-12)
