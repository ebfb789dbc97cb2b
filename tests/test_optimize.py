"""Geometry optimisation (paper §6, issue 4): exact derivatives, validity, straight arms."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import scissorfab.core.optimisation.optimize as optimize_module
from scissorfab.core.model.examples import hoberman_pins, hoberman_ring, lazy_tong, lazy_tong_pins
from scissorfab.core.model.bars import ENVELOPE_COVERAGE
from scissorfab.core.model.geometry import Curve
from scissorfab.core.optimisation.objective import DeploymentObjective
from scissorfab.core.optimisation.optimize import (deflection_rounding, measure,
                                                   never_worse_problems, optimize,
                                                   table2_report)
from scissorfab.core.model.tolerance import TOL
from scissorfab.core.optimisation.validity import closure_bar
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.errors import DesignError


def _bump(pins: np.ndarray, amplitude: float, wavelength: float) -> np.ndarray:
    """A smooth deformation of the plane applied to every pin: joined pins stay joined."""
    x, y = pins[..., 0], pins[..., 1]
    k = 2 * np.pi / wavelength
    return pins + amplitude * np.stack([np.sin(1.3 * k * y + 0.4), np.cos(0.9 * k * x + 1.1)],
                                       axis=-1)


def perturbed_ring(n=12, *, amplitude=0.5, radii=(40.0, 100.0), straight=False):
    """A Hoberman ring bent by a smooth deformation: closed at t = 0 but no longer mobile.

    Its shapes are the exact ring's envelope polylines at t = 0 and t = 1.
    """
    exact = hoberman_ring(n, radii=radii)
    env = exact.topology.envelope
    source = Curve(exact.pins.reshape(-1, 2)[env], True)
    target = Curve(hoberman_pins(n, 30.0, radii[1]).reshape(-1, 2)[env], True)
    ring = hoberman_ring(n, radii=radii, straight=straight)
    bent = ring.with_pins(_bump(ring.pins, amplitude, 2 * radii[0]))
    return replace(bent, source=source, target=target)


def _edge_midpoint_polygon(points: np.ndarray) -> Curve:
    """Vertices between consecutive points, pushed out 2 %: the points then lie near edge
    middles, where the distance to the curve is smooth."""
    mid = (points + np.roll(points, -1, axis=0)) / 2
    c = points.mean(axis=0)
    return Curve(c + 1.02 * (mid - c), True)


def _polished(obj, g, x):
    batch = obj.solve_poses(g, x)
    for _ in range(3):
        batch = obj.solve_poses(g, batch.x)
    return batch


@pytest.mark.parametrize("straight, weight", [(False, 1e-4), (True, 0.1)])
def test_objective_gradient_matches_central_differences(straight, weight):
    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0), straight=straight)
    ring = replace(ring, source=_edge_midpoint_polygon(ring.source.points),
                   target=_edge_midpoint_polygon(ring.target.points))
    obj = DeploymentObjective(ring, samples=10, weight=weight, straight_arms=straight,
                              smoothing=1e-3)
    g = obj.initial_geometry()
    v, _ = obj.local_pins(g)
    layout = ring.with_pins(v + obj.pivot0[:, None])
    dep = simulate(layout, times=obj.times)
    assert dep.success
    batch = _polished(obj, g, obj.pose_from_deployment(dep.angles, dep.offsets))
    parts = obj.value(batch)
    # both terms weigh in: deflection and shape within a factor of 10 of each other
    assert 0.1 < parts["E_conn"] / (obj.weight * parts["E_shape_smooth"]) < 10
    grad = obj.gradient(g, batch)
    h = 1e-4
    fd = np.empty_like(g)
    for i in range(len(g)):
        step = np.zeros_like(g)
        step[i] = h
        up = obj.value(_polished(obj, g + step, batch.x))["E"]
        down = obj.value(_polished(obj, g - step, batch.x))["E"]
        fd[i] = (up - down) / (2 * h)
    assert np.abs(grad - fd).max() <= 1e-6 * np.abs(fd).max()


def test_gradient_of_deflection_term_alone_is_exact_on_unsmoothed_shapes():
    # The shapes here have the pins on their vertices (kinks): weight 0 isolates E_conn.
    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0))
    obj = DeploymentObjective(ring, samples=8, weight=0.0, straight_arms=False,
                              smoothing=1e-3)
    g = obj.initial_geometry()
    dep = simulate(ring, times=obj.times)
    batch = _polished(obj, g, obj.pose_from_deployment(dep.angles, dep.offsets))
    grad = obj.gradient(g, batch)
    rng = np.random.default_rng(3)
    direction = rng.standard_normal(len(g))
    h = 1e-4
    up = obj.value(_polished(obj, g + h * direction, batch.x))["E"]
    down = obj.value(_polished(obj, g - h * direction, batch.x))["E"]
    assert grad @ direction == pytest.approx((up - down) / (2 * h), rel=1e-7)


def test_optimised_closed_ring_is_confirmed_by_the_plain_simulator():
    ring = perturbed_ring(12)
    result = optimize(ring)
    assert result.valid and result.status in (0, 1)
    check = simulate(result.structure, samples=1001)
    assert check.success and not check.locks
    target = closure_bar(result.structure)
    assert check.D_max <= target < result.before.D_max
    assert result.after.D_max == pytest.approx(check.D_max, rel=1e-6, abs=1e-9)
    assert result.after.E_shape < result.before.E_shape
    assert result.after.E_overall < result.before.E_overall
    # the history starts at the input and ends at the result, decreasing on each grid
    h = result.history
    for grid in np.unique(h.samples):
        assert np.all(np.diff(h.E[h.samples == grid]) < 0)
    assert len(h.E) == result.iterations + 1


def test_straight_arm_mode_keeps_every_arm_exactly_straight():
    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0), straight=True)
    bent_input = sum(not ring.arm(k).is_straight(tol=1e-9) for k in range(ring.n_arms))
    assert bent_input > 0  # the deformation bent them: the optimiser must straighten
    result = optimize(ring, straight_arms=True, samples=20)
    assert result.valid
    out = result.structure
    l, o, r = out.pins[:, 0], out.pins[:, 1], out.pins[:, 2]
    d = r - l
    off_line = np.abs(d[:, 0] * (o - l)[:, 1] - d[:, 1] * (o - l)[:, 0]) / np.hypot(*d.T)
    assert off_line.max() <= 1e-9
    # o lies between l and r: phi = pi, not a folded arm
    assert np.all(((o - l) * d).sum(axis=1) > 0) and np.all(((r - o) * d).sum(axis=1) > 0)
    assert result.after.E_overall < result.before.E_overall


def test_jamming_ring_is_never_returned_as_valid():
    ring = hoberman_ring(12, straight=True, radii=(40.0, 60.0))
    assert simulate(ring, samples=1001).locks  # the input jams half way
    env = ring.topology.envelope
    ring = replace(ring, source=Curve(ring.pins.reshape(-1, 2)[env], True))
    result = optimize(ring, samples=20, max_iterations=10)
    if result.valid:
        check = simulate(result.structure, samples=1001)
        assert check.success and not check.locks
    else:
        assert result.status == 3 and not result.success
        assert "jam" in result.message or "lock" in result.message


def test_an_invalid_optimum_falls_back_to_the_valid_input(monkeypatch):
    ring = perturbed_ring(12)
    jamming = hoberman_ring(12, straight=True, radii=(40.0, 60.0))
    real_fast = optimize_module._fast

    def fast_that_breaks_the_ring(obj, g, batch, lo, hi, *, path, **kw):
        g, batch, it, ok, why = real_fast(obj, g, batch, lo, hi, path=path, **kw)
        pins = np.broadcast_to(jamming.pins, batch.pins.shape)
        path[:] = [(jamming.pins,) + tuple(p[1:]) for p in path]   # every iterate jams
        return g, replace(batch, pins=pins), it, ok, why

    monkeypatch.setattr(optimize_module, "_fast", fast_that_breaks_the_ring)
    result = optimize(ring, samples=20)
    assert result.status == 2 and not result.success and result.valid
    assert result.structure is ring
    assert "returned the input" in result.message


def test_an_invalid_optimum_falls_back_to_the_last_valid_iterate(monkeypatch):
    ring = perturbed_ring(12)
    jamming = hoberman_ring(12, straight=True, radii=(40.0, 60.0))
    real_fast = optimize_module._fast
    kept = {}

    def fast_whose_last_iterates_jam(obj, g, batch, lo, hi, *, path, **kw):
        g, batch, it, ok, why = real_fast(obj, g, batch, lo, hi, path=path, **kw)
        kept["path"] = [p[0].copy() for p in path]
        path[-2:] = [(jamming.pins,) + tuple(p[1:]) for p in path[-2:]]
        return g, replace(batch, pins=np.broadcast_to(jamming.pins, batch.pins.shape)), \
            it, ok, why

    monkeypatch.setattr(optimize_module, "_fast", fast_whose_last_iterates_jam)
    result = optimize(ring, samples=20)
    n = result.iterations
    assert n >= 4
    assert result.status == 1 and result.valid and not result.success
    assert f"returned iterate {n - 2} of {n}" in result.message
    assert np.array_equal(result.structure.pins, kept["path"][n - 3])
    check = simulate(result.structure, samples=1001)
    assert check.success and not check.locks
    assert result.after.D_max < result.before.D_max


def _ring_fitted_to_its_own_ends(n=8, shift=0.05):
    """A bent ring whose shapes are its own envelope at t = 0 and t = 1, shifted a little:
    closing it moves the envelope off the shapes."""
    ring = perturbed_ring(n, amplitude=0.5, radii=(40.0, 45.0))
    dep = simulate(ring, samples=21)
    env = ring.topology.envelope
    p0 = ring.pins.reshape(-1, 2)[env]
    p1 = dep.arm_pins(ring.pins, len(dep.times) - 1).reshape(-1, 2)[env]
    return replace(ring, source=Curve(p0 + [0.0, shift], True),
                   target=Curve(p1 + [shift, 0.0], True))


def test_a_result_never_fits_its_shapes_worse_than_the_input():
    # weight 0: only the closure counts, and it moves the envelope well off the shapes
    ring = _ring_fitted_to_its_own_ends()
    seen = []
    result = optimize(ring, samples=20, weight=0.0, max_iterations=12,
                      progress=lambda *a: seen.append(a))
    assert len(seen) > 1  # the optimiser did move
    assert "E_shape" in result.message and "worse than the input" in result.message
    assert result.valid and not result.success
    assert result.after.E_shape <= result.before.E_shape
    assert result.after.D_max <= result.before.D_max
    # with a little weight the shapes hold and the ring closes: a real result
    weighted = optimize(ring, samples=20, weight=1e-8, max_iterations=40)
    assert weighted.valid and weighted.status in (0, 1)
    assert weighted.after.E_shape <= weighted.before.E_shape
    assert weighted.after.D_max < 1e-3 * weighted.before.D_max


def test_the_optimiser_stops_once_no_recent_iterate_could_be_returned():
    # weight 0: every iterate after the first few fits the shapes worse than the input, so
    # none of them could be the result; the loop stops instead of running to its limit
    ring = _ring_fitted_to_its_own_ends()
    seen = []
    result = optimize(ring, samples=20, weight=0.0, max_iterations=200,
                      progress=lambda it, e, d: seen.append(e))
    assert "fits or closes as well as the input" in result.message
    assert result.iterations < 200 and len(seen) == result.iterations + 1
    assert result.valid and result.after.E_shape <= result.before.E_shape
    assert result.after.D_max <= result.before.D_max


def test_a_last_iterate_that_closes_worse_than_the_input_is_not_returned(monkeypatch):
    ring = perturbed_ring(12)
    worse = perturbed_ring(12, amplitude=0.8)  # same topology, bent further: D_max larger
    assert measure(worse, samples=20)[0].D_max > measure(ring, samples=20)[0].D_max
    real_fast = optimize_module._fast

    def fast_ending_worse(obj, g, batch, lo, hi, *, path, **kw):
        g, batch, it, ok, why = real_fast(obj, g, batch, lo, hi, path=path, **kw)
        path[-1] = (worse.pins,) + tuple(path[-1][1:])
        return g, replace(batch, pins=np.broadcast_to(worse.pins, batch.pins.shape)), \
            it, ok, why

    monkeypatch.setattr(optimize_module, "_fast", fast_ending_worse)
    result = optimize(ring, samples=20)
    assert result.valid and result.status in (0, 1)
    assert "D_max" in result.message and "the best that is no worse" in result.message
    assert result.after.D_max <= result.before.D_max
    assert result.after.E_shape <= result.before.E_shape
    check = simulate(result.structure, samples=1001)
    assert check.success and check.D_max == pytest.approx(result.after.D_max, rel=1e-6)
    assert not np.array_equal(result.structure.pins, ring.pins)


def test_open_structure_keeps_zero_deflection_and_fits_its_shapes_better():
    tong = lazy_tong(8)
    env = tong.topology.envelope
    source = Curve(tong.pins.reshape(-1, 2)[env] + [0.0, 1.0], False)
    target = Curve(lazy_tong_pins(8, 30.0, 20.0).reshape(-1, 2)[env] + [0.0, -1.0], False)
    bent = replace(tong.with_pins(_bump(tong.pins, 0.3, 80.0)), source=source, target=target)
    result = optimize(bent)
    assert result.valid
    check = simulate(result.structure, samples=1001)
    assert check.success and check.D_max <= 1e-9 * result.structure.max_arm_length
    assert result.after.E_shape < 0.5 * result.before.E_shape


def test_an_open_structure_deflecting_by_rounding_is_no_worse_than_its_input():
    # An open chain closes nothing: its D_max is solver rounding (1e-10 .. 1e-8 mm), and a
    # straight-arm result at 2e-9 mm against an input at 9e-10 mm was refused as worse.
    tong = lazy_tong(8)
    row = measure(tong, samples=20)[0]
    rounding = deflection_rounding(tong)
    assert rounding == pytest.approx(1e-9 * tong.max_arm_length)
    assert row.D_max < rounding
    noisy = replace(row, D_max=row.D_max + 0.5 * rounding)
    assert never_worse_problems(noisy, row, rounding=rounding) == []
    assert "D_max" in never_worse_problems(noisy, row)[0]
    # a real deflection is still worse
    bent = replace(row, D_max=2 * rounding)
    assert "D_max" in never_worse_problems(bent, row, rounding=rounding)[0]
    # a closed ring has no rounding allowance: its D_max is the quantity optimised
    assert deflection_rounding(hoberman_ring(12)) == 0.0


def test_beams_stay_above_the_minimum():
    ring = perturbed_ring(12)
    shortest = float(ring.beam_lengths.min())
    result = optimize(ring, min_beam=shortest, samples=20)
    assert result.valid
    assert result.structure.beam_lengths.min() >= shortest * (1 - TOL.relative)


def test_progress_and_time_limit_report_honestly():
    ring = perturbed_ring(12)
    seen = []
    result = optimize(ring, time_limit=1e-6, samples=20,
                      progress=lambda i, e, d: seen.append((i, e, d)))
    assert result.status == 1 and not result.success and result.valid
    assert "not converged" in result.message and "time limit" in result.message
    assert seen and seen[0][0] == 0 and seen[0][1] == pytest.approx(result.history.E[0])


def test_paper_baseline_decreases_the_same_objective():
    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0))
    result = optimize(ring, optimizer="paper", samples=10, max_iterations=2)
    assert result.optimizer == "paper" and result.valid and result.iterations == 2
    assert result.history.E[-1] < result.history.E[0]
    assert result.status == 1  # capped, honestly not converged


def test_the_paper_baseline_stops_inside_an_iteration_when_time_is_up(monkeypatch):
    # A finite-difference gradient is one simulation per parameter (48 here): the deadline
    # is checked before each, not only when BFGS ends an iteration.
    import scissorfab.core.optimisation.paper_baseline as paper

    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0))
    obj = DeploymentObjective(ring, samples=10, weight=1e-3, straight_arms=False,
                              smoothing=1e-2)
    g = obj.initial_geometry()
    lo, hi = obj.bounds(np.full((ring.n_arms, 2), 1.0))
    calls = []
    real = paper.paper_value
    clock = {"left": 5}

    def counted(*args):
        calls.append(1)
        clock["left"] -= 1
        return real(*args)

    monkeypatch.setattr(paper, "paper_value", counted)
    # the deadline passes after five evaluations, in the middle of the first gradient
    monkeypatch.setattr(paper.time, "perf_counter",
                        lambda: 0.0 if clock["left"] > 0 else 1.0)
    g_end, batch, iterations, converged, reason = paper.run_paper(
        obj, ring, g, lo, hi, max_iterations=30, deadline=0.5, record=lambda *a: None)
    assert len(calls) == 5 < obj.n_geo
    assert iterations == 0 and not converged and reason == "time limit reached"
    np.testing.assert_allclose(g_end, np.clip(g, lo, hi))


def test_the_paper_method_keeps_its_time_limit_on_the_real_clock():
    # One finite-difference gradient of this ring is 96 simulations of 101 samples (about
    # 2.7 s here), so waiting for BFGS to end its first iteration overshoots 0.5 s fivefold.
    import time

    ring = perturbed_ring(16)
    limit = 0.5
    t0 = time.perf_counter()
    result = optimize(ring, optimizer="paper", time_limit=limit)
    elapsed = time.perf_counter() - t0
    assert elapsed < 3 * limit
    assert result.status == 1 and not result.success and result.valid
    assert "time limit" in result.message and result.iterations == 0
    # the best iterate so far is the start, reported with the input's own figures
    np.testing.assert_array_equal(result.structure.pins, ring.pins)
    assert result.after.D_max == result.before.D_max
    assert len(result.history.E) == 1


def test_structure_without_shapes_only_closes():
    ring = replace(perturbed_ring(12), source=None, target=None)
    result = optimize(ring, samples=20)
    assert result.valid and result.after.E_shape == 0.0
    assert result.after.E_conn < 1e-3 * result.before.E_conn


@pytest.mark.parametrize("key, value", [("samples", 1), ("samples", 2.5), ("weight", -1.0),
                                        ("weight", math.nan), ("optimizer", "newton"),
                                        ("max_iterations", -1), ("time_limit", 0),
                                        ("min_beam", -2.0), ("progress", 3),
                                        ("separation", -1.0), ("separation", math.inf)])
def test_bad_options_name_the_key(key, value):
    with pytest.raises(DesignError, match=f"optimize.{key}"):
        optimize(hoberman_ring(6, radii=(40.0, 60.0)), **{key: value})


def test_table2_report_has_the_paper_columns_and_plain_json_values():
    ring = hoberman_ring(12, straight=True, radii=(40.0, 60.0))
    row, dep = measure(ring)
    assert dep.locks and not math.isfinite(row.E_conn)
    report = table2_report(row, row)
    assert report["columns"] == ["units", "iterations", "time_ms", "L_max_arm", "E_overall",
                                 "D_max", "E_shape", "E_conn"]
    for side in ("topology", "optimized"):
        assert set(report["columns"]) <= set(report[side])
        assert report[side]["E_conn"] is None and report[side]["locks"]


def test_steps_that_leave_the_shape_are_refused():
    # the long fuzz find: the free optimum of this open pair left 16.8 % of the source
    # uncovered; the envelope guard now holds on every iterate, not only on the result
    from pathlib import Path

    from scissorfab.core.model.metrics import coverage
    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import construct_design

    design = read_design(Path(__file__).parent / "fixtures" / "fuzz-open-coverage.toml")
    structure = construct_design(design).structure
    source = structure.source
    assert coverage(structure, structure.pins, source) <= ENVELOPE_COVERAGE * source.diagonal
    res = optimize(structure, samples=20, max_iterations=3)
    assert res.valid and res.status in (0, 1)
    assert res.iterations >= 1 and res.after.E_shape < res.before.E_shape
    out = res.structure
    assert coverage(out, out.pins, source) <= (ENVELOPE_COVERAGE * source.diagonal
                                               * (1 + TOL.relative))
    check = simulate(out, samples=1001)
    end = check.arm_pins(out.pins, len(check.times) - 1)
    target = out.target
    assert coverage(out, end, target) <= max(
        ENVELOPE_COVERAGE * target.diagonal,
        coverage(structure, simulate(structure, samples=1001).arm_pins(structure.pins, 1000),
                 target)) * (1 + TOL.relative)


def test_the_optimiser_and_the_build_hold_the_envelope_to_one_bar():
    from scissorfab.acceptance import COVER_BAR, SHAPE_BAR
    from scissorfab.core.optimisation.validity import envelope_limits

    # an input well inside the bar may worsen up to the build's own bar, and no further
    inside = {(end, what): 0.001 for end in (0, 1) for what in ("E_shape", "coverage")}
    assert envelope_limits(inside) == {(end, what): SHAPE_BAR if what == "E_shape" else COVER_BAR
                                       for end, what in inside}
    # an input already outside it may not get worse than it is
    assert envelope_limits({(1, "coverage"): 3 * COVER_BAR}) == {(1, "coverage"): 3 * COVER_BAR}


def _closest_same_layer(structure, samples=1001):
    from scissorfab.core.optimisation.separation import SameLayerPairs, deployed_pins

    dep = simulate(structure, samples=samples)
    assert dep.success and len(dep.times) == samples
    pins = deployed_pins(structure.pins, dep.angles, dep.offsets)
    _, dist = SameLayerPairs(structure.topology).distances(pins, 100.0)
    return float(dist.min())


def test_separation_keeps_same_layer_arms_apart_where_the_free_optimum_would_not():
    ring = perturbed_ring(12)
    free = optimize(ring, samples=20)
    d_input, d_free = _closest_same_layer(ring), _closest_same_layer(free.structure)
    separation = 5.0
    # the unconstrained optimum brings two same-layer arms closer than the separation,
    # which the input keeps
    assert d_free < separation < d_input
    kept = optimize(ring, samples=20, separation=separation)
    assert kept.valid and kept.status in (0, 1)
    assert _closest_same_layer(kept.structure) >= separation * (1 - TOL.relative)
    # and it still improves on the input, though less than the free optimum (it stops where
    # the separation binds)
    assert kept.after.E_overall < 0.1 * kept.before.E_overall
    assert kept.after.D_max < kept.before.D_max


def test_segment_distance_matches_dense_sampling():
    from scissorfab.core.optimisation.separation import segment_distance

    rng = np.random.default_rng(11)
    p1, q1, p2, q2 = rng.uniform(-5, 5, (4, 200, 2))
    q2[:20] = p2[:20]                       # points against segments
    q1[20:40] = p1[20:40] + 0.5 * (q2[20:40] - p2[20:40])   # parallel segments
    d = segment_distance(p1, q1, p2, q2)
    # Dense points along the first segment, each at its exact distance from the second
    # (the clamped projection): within the points' spacing of the true distance.
    s = np.linspace(0, 1, 801)
    a = p1[:, None] + s[None, :, None] * (q1 - p1)[:, None]
    e = (q2 - p2)[:, None]
    length2 = np.maximum((e * e).sum(-1), 1e-300)
    u = np.clip(((a - p2[:, None]) * e).sum(-1) / length2, 0.0, 1.0)
    brute = np.linalg.norm(a - (p2[:, None] + u[..., None] * e), axis=-1).min(axis=1)
    assert np.all(d <= brute + 1e-12)
    assert np.all(brute - d <= 2e-2)    # the grid's spacing bounds its error


def test_separation_distance_rows_match_finite_differences():
    from scissorfab.core.optimisation.separation import SeparationRule, segment_distance

    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0))
    obj = DeploymentObjective(ring, samples=6, weight=1e-3, straight_arms=False,
                              smoothing=1e-3)
    g = obj.initial_geometry()
    dep = simulate(ring, times=obj.times)
    batch = _polished(obj, g, obj.pose_from_deployment(dep.angles, dep.offsets))
    rule = SeparationRule(ring.topology, 0.0, batch.pins)
    a, _ = rule.approach(batch.pins, 60.0)   # every same-layer pair within 60 mm
    assert len(a.dist) >= 4
    arms = a.pairs[:, [0, 0, 1, 1]]

    def dist(pins, sample):
        w = pins[sample[:, None], arms, a.pins]          # (P, 4, 2) the same beams
        return segment_distance(w[:, 0], w[:, 1], w[:, 2], w[:, 3])

    assert np.allclose(dist(batch.pins, a.sample), a.dist, rtol=0, atol=1e-12)
    rng = np.random.default_rng(5)
    direction = rng.standard_normal(len(g))
    h = 1e-5
    up = _polished(obj, g + h * direction, batch.x).pins
    down = _polished(obj, g - h * direction, batch.x).pins
    # the distances at their closest sample, and (the rows are linear in the pins' world
    # positions) the same weights applied at every other sample
    rows = obj.distance_rows(g, batch, a.sample, arms, a.pins, a.weights)
    fd = (dist(up, a.sample) - dist(down, a.sample)) / (2 * h)
    assert np.abs(rows @ direction - fd).max() <= 1e-6 * np.abs(fd).max()
    sample = np.arange(len(a.dist)) % obj.n_samples
    rows = obj.distance_rows(g, batch, sample, arms, a.pins, a.weights)

    def linear(pins):
        return (pins[sample[:, None], arms, a.pins] * a.weights).sum(axis=(1, 2))

    fd = (linear(up) - linear(down)) / (2 * h)
    assert np.abs(rows @ direction - fd).max() <= 1e-6 * np.abs(fd).max()


def test_pairs_the_input_has_too_close_do_not_freeze_the_optimiser():
    ring = perturbed_ring(12)
    d_input = _closest_same_layer(ring)
    # the input already has pairs closer than the separation: flooring them at their
    # input distance refused nearly every step; they may now come down to the contact
    separation, contact = d_input + 1.0, d_input - 0.5
    kept = optimize(ring, samples=20, separation=separation, contact=contact)
    assert kept.valid and kept.status in (0, 1)
    assert kept.iterations > 3
    assert kept.after.E_overall < 0.1 * kept.before.E_overall
    assert kept.after.D_max < 0.1 * kept.before.D_max
    assert _closest_same_layer(kept.structure) >= contact * (1 - TOL.relative)
    # a pair the input has closer than the contact collides already: it is left out
    # (the clearance check's business), and the result says so
    loose = optimize(ring, samples=20, separation=separation, contact=d_input + 0.5,
                     max_iterations=2)
    assert "already collide in the input" in loose.message


def test_separation_search_among_candidates_matches_the_full_search():
    from scissorfab.core.optimisation.separation import SeparationRule

    ring = perturbed_ring(12)
    dep = simulate(ring, samples=21)
    pins = deployed_pins_of(ring, dep)
    # input pins spread far apart: every pair's floor is the separation
    rule = SeparationRule(ring.topology, 20.0, 10 * pins)
    extra = 4.0
    near = rule.pairs.near(pins, 20.0 + 1.0 + extra)
    rng = np.random.default_rng(2)
    moved = pins + rng.uniform(-1, 1, pins.shape) * (0.5 * extra / np.sqrt(2))
    full, floor_full = rule.approach(moved, 1.0)
    some, floor_some = rule.approach(moved, 1.0, near)
    assert len(full.dist) > 10
    for x, y in zip((full.pairs, full.sample, full.pins, full.weights, full.dist, floor_full),
                    (some.pairs, some.sample, some.pins, some.weights, some.dist, floor_some)):
        assert np.array_equal(x, y)


def deployed_pins_of(structure, dep):
    from scissorfab.core.optimisation.separation import deployed_pins

    return deployed_pins(structure.pins, dep.angles, dep.offsets)


def test_a_measured_input_is_not_simulated_again_and_the_result_carries_its_deployment(
        monkeypatch):
    import scissorfab.core.optimisation.optimize as opt
    import scissorfab.core.optimisation.table2 as table2

    ring = perturbed_ring(12)
    plain = opt.optimize(ring, samples=10, max_iterations=3)
    measured = opt.measure(ring, samples=10, weight=1e-3)
    calls = []
    real = table2.simulate
    monkeypatch.setattr(table2, "simulate", lambda s, **kw: calls.append(s) or real(s, **kw))
    reused = opt.optimize(ring, samples=10, max_iterations=3, measured=measured)
    assert not any(s is ring for s in calls)
    assert reused.message == plain.message
    assert np.array_equal(reused.structure.pins, plain.structure.pins)
    assert not np.array_equal(reused.structure.pins, ring.pins)   # it did optimise
    # The deployment the result carries is the one its figures were measured on.
    again = opt.measure(reused.structure, samples=10, weight=1e-3)[1]
    assert np.array_equal(reused.deployment.times, again.times)
    assert np.array_equal(reused.deployment.deflections, again.deflections)
    assert reused.deployment.D_max == reused.after.D_max
    with pytest.raises(DesignError, match="optimize.measured"):
        opt.optimize(ring, samples=7, max_iterations=1, measured=measured)   # other times
    with pytest.raises(DesignError, match="optimize.measured"):
        opt.optimize(ring, samples=10, max_iterations=1, measured=measured[1])


def test_a_worse_result_is_never_said_to_be_worse_than_the_same_number():
    from scissorfab.core.optimisation.validity import distinct_digits

    assert distinct_digits(1.607351, 1.6073501) == ("1.607351", "1.60735")
    assert distinct_digits(2.5, 1.25) == ("2.5", "1.25")
    a, b = distinct_digits(1.0 + 1e-12, 1.0)
    assert a != b and float(a) > float(b)


def test_the_dense_grid_search_by_blocks_finds_the_pairs_of_one_search_per_sample():
    """The block search (a tree per ten samples, then exact distances only where the arms'
    motion in the block can bring a pair within reach) loses no beam pair."""
    from scissorfab.core.optimisation.separation import SameLayerPairs

    ring = perturbed_ring(12)
    dep = simulate(ring, samples=301)
    pins = deployed_pins_of(ring, dep)
    pairs = SameLayerPairs(ring.topology)
    assert len(pins) > pairs.chunk
    for reach in (12.0, 20.0, 50.0):
        blocks = pairs.near(pins, reach)
        each = [pairs._near(pins[k: k + 1], reach, k) for k in range(len(pins))]
        one = tuple(np.concatenate(col) for col in zip(*each))
        assert len(one[0]) > 0
        key = lambda near: set(zip(*(near[i].tolist() for i in range(5))))  # noqa: E731
        assert key(blocks) == key(one)
        # and the same distances
        a = pairs.reduce(blocks)
        b = pairs.reduce(one)
        np.testing.assert_array_equal(a.pairs, b.pairs)
        np.testing.assert_allclose(a.dist, b.dist, rtol=0, atol=1e-12)
