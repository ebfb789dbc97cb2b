"""The fast optimiser's shortcuts give what the long way gives (issue 19)."""

from __future__ import annotations

import numpy as np

from scissorfab.core.kinematics.batch_poses import LOOSE
from scissorfab.core.optimisation.fast_method import _Model
from scissorfab.core.optimisation.objective import (DeploymentObjective, LeastSquaresModel,
                                                    initial_poses)
from scissorfab.core.kinematics.simulate import simulate
from test_optimize import perturbed_ring


def _objective(ring, samples=20):
    obj = DeploymentObjective(ring, samples=samples, weight=1e-3, straight_arms=False,
                              smoothing=0.3)
    g = obj.initial_geometry()
    return obj, g, initial_poses(obj, g, ring, simulate(ring, times=obj.times))


def test_a_gram_matrix_derived_from_a_cached_one_equals_the_product_formed_again():
    rng = np.random.default_rng(4)
    for rows, cols in ((30, 80), (80, 30)):  # wide (M x M system) and tall (n x n)
        jac = rng.standard_normal((rows, cols))
        model = _Model(LeastSquaresModel(rng.standard_normal(rows), jac, ()))
        free = np.ones(cols, bool)
        fewer = free.copy()
        fewer[rng.choice(cols, 9, replace=False)] = False
        model.step(1e-3, free, model.f)           # caches the Gram of every column
        _, (jf, wide, gram) = model._system(fewer)  # derived from that one
        assert wide == (rows < fewer.sum())
        direct = jf @ jf.T if wide else jf.T @ jf
        assert np.allclose(gram, direct, rtol=0, atol=1e-12 * np.abs(direct).max())
        fresh = _Model(LeastSquaresModel(model.f, jac, ()))
        assert np.allclose(model.step(1e-3, fewer, model.f), fresh.step(1e-3, fewer, model.f),
                           rtol=1e-9, atol=1e-12)


def test_loose_samples_stop_sooner_with_the_same_deflections_to_rounding():
    obj, g, batch = _objective(perturbed_ring(12))
    g_try = g + 0.05 * np.random.default_rng(1).standard_normal(len(g))
    start = obj.predict_poses(g, batch, g_try - g)
    strict = obj.solve_poses(g_try, start)
    loose = obj.solve_poses(g_try, start, loose=True)
    assert strict.converged.all() and loose.converged.all()
    assert loose.iterations <= strict.iterations
    # some samples between the ends did stop on the looser tolerance
    assert not np.array_equal(loose.x, strict.x)
    # the end samples (the envelope pins' poses) are solved as strictly as ever
    ends = [0, obj.n_samples - 1]
    assert np.array_equal(loose.x[ends], strict.x[ends])
    # the others stop within LOOSE x the step tolerance; D^T D is stationary there
    scale = max(obj.problem.length_scale, 1.0)
    assert np.abs(loose.x - strict.x).max() <= 10 * LOOSE * 1e-11 * scale
    assert np.allclose(loose.cost, strict.cost, rtol=1e-8, atol=1e-14)


def test_the_envelope_guard_decides_as_the_full_check_does(monkeypatch):
    import scissorfab.core.optimisation.validity as validity
    from scissorfab.core.optimisation.validity import EnvelopeGuard, envelope, envelope_exceeds

    ring = perturbed_ring(12)
    dep = simulate(ring, samples=11)
    ends = (dep.arm_pins(ring.pins, 0), dep.arm_pins(ring.pins, 10))
    figures = envelope(ring, ends)
    rng = np.random.default_rng(7)
    for headroom in (1e-6, 1e-4, 1e-3):
        # limits just above the start's figures (fractions of the diagonal): small moves
        # pass by the bound, larger ones need the full measurement, some of which fail
        limits = {key: value + headroom for key, value in figures.items()}
        guard = EnvelopeGuard(ring, limits)
        answers, measured = [], []
        for size in (1e-4, 1e-4, 1e-3, 1e-2, 1e-1, 1.0):
            moved = tuple(p + size * rng.standard_normal(p.shape) for p in ends)
            answers.append(envelope_exceeds(ring, moved, limits))
            calls: list = []
            monkeypatch.setattr(validity, "envelope",
                                lambda *a, calls=calls: calls.append(1) or envelope(*a))
            assert guard.exceeds(moved) == answers[-1]
            monkeypatch.setattr(validity, "envelope", envelope)
            measured.append(bool(calls))
        assert not answers[0]
        if headroom == 1e-3:
            # the small moves are decided by the bound alone
            assert not all(measured) and measured[-1]
    assert any(answers)
