"""Few distinct parts: arms snapped to shared shapes, and optimised with the shapes tied."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from scissorfab.core.optimisation.objective import DeploymentObjective
from scissorfab.core.optimisation.optimize import measure, optimize
from scissorfab.core.optimisation.sharing import shape_coordinates, share_shapes
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.optimisation.tied import ShapeTie, TiedObjective
from scissorfab.errors import Code, DesignError, StructureError
from test_optimize import _edge_midpoint_polygon, _polished, perturbed_ring


def _arm(b_l, b_r, phi, *, heading=0.0, side=1.0, o=(0.0, 0.0)):
    o = np.asarray(o, dtype=float)
    a, b = heading, heading + side * phi
    return np.array([o + b_l * np.array([np.cos(a), np.sin(a)]), o,
                     o + b_r * np.array([np.cos(b), np.sin(b)])])


def test_arms_within_the_tolerance_get_one_shape_and_others_keep_theirs():
    pins = np.stack([_arm(10.0, 12.0, 2.5), _arm(10.05, 11.97, 2.5, heading=1.0),
                     _arm(12.02, 10.0, 2.5, heading=-2.0),  # the same part end for end
                     _arm(10.0, 12.0, 2.5, side=-1.0),      # its mirror image
                     _arm(10.0, 14.0, 2.5)])
    shared = share_shapes(pins, tol=0.1)
    assert shared.labels.tolist() == [0, 0, 0, 0, 1]
    coords = shape_coordinates(shared.pins)
    np.testing.assert_allclose(coords[:4], coords[[0]].repeat(4, axis=0), atol=1e-12)
    # the fifth arm is alone, so it is not changed at all
    np.testing.assert_allclose(shared.pins[4], pins[4], atol=1e-12)
    # each snapped arm sits where the old one was, on the same side and end for end
    assert shared.moved < 0.1
    assert np.linalg.norm(shared.pins[2, 0] - shared.pins[2, 1]) > 11.9


def test_a_straight_arm_stays_straight_and_is_never_merged_with_a_bent_one():
    pins = np.stack([_arm(10.0, 12.0, np.pi), _arm(10.02, 12.0, np.pi, heading=0.3),
                     _arm(10.0, 12.0, np.pi - 1e-3)])
    shared = share_shapes(pins, tol=0.5)
    assert shared.labels.tolist() == [0, 0, 1]
    assert np.all(shape_coordinates(shared.pins)[:2, 2] <= 1e-9)


def test_the_bend_coordinate_bounds_how_far_a_pin_moves():
    # near straight, a 0.1 mm change of the l-r chord would allow a 5 degree bend; the
    # bend coordinate (pi - phi) x long beam keeps the far pin within the tolerance
    pins = np.stack([_arm(20.0, 22.0, np.pi - 0.004), _arm(20.0, 22.0, np.pi - 0.0085)])
    shared = share_shapes(pins, tol=0.1)
    assert shared.n_shapes == 1 and shared.moved <= 0.1


@pytest.mark.parametrize("tol", [-1.0, float("nan"), "0.1"])
def test_a_bad_tolerance_is_refused_by_name(tol):
    with pytest.raises(StructureError, match="^tol:"):
        share_shapes(np.stack([_arm(10.0, 12.0, 2.5)] * 2), tol=tol)


def _tied_ring():
    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0))
    ring = replace(ring, source=_edge_midpoint_polygon(ring.source.points),
                   target=_edge_midpoint_polygon(ring.target.points))
    shared = share_shapes(ring.pins, tol=0.6)
    snapped = ring.with_pins(shared.pins)
    obj = DeploymentObjective(snapped, samples=10, weight=1e-4, straight_arms=False,
                              smoothing=1e-3)
    g = obj.initial_geometry()
    tie = ShapeTie.of(obj, g, shared.labels)
    return snapped, obj, g, tie


def test_a_tie_reproduces_the_geometry_of_arms_that_already_share_shapes():
    _, obj, g, tie = _tied_ring()
    assert tie.n_h == 3 * (int(tie.labels.max()) + 1) < obj.n_geo
    np.testing.assert_allclose(tie.expand(tie.reduce(g)), g, atol=1e-9)
    # every row follows exactly one shared parameter
    assert np.all((tie.matrix != 0).sum(axis=1) == 1)


def test_tied_gradient_matches_central_differences_in_the_shared_parameters():
    snapped, obj, g, tie = _tied_ring()
    tied = TiedObjective(obj, tie)
    h = tie.reduce(g)
    dep = simulate(snapped, times=obj.times)
    batch = _polished(obj, g, obj.pose_from_deployment(dep.angles, dep.offsets))
    model = tied.least_squares_model(h, batch)
    grad = model.jac.T @ model.f
    rng = np.random.default_rng(7)
    direction = rng.standard_normal(tie.n_h)
    step = 1e-4
    up = obj.value(_polished(obj, tie.expand(h + step * direction), batch.x))["E"]
    down = obj.value(_polished(obj, tie.expand(h - step * direction), batch.x))["E"]
    assert grad @ direction == pytest.approx((up - down) / (2 * step), rel=1e-6)


def test_tied_optimisation_keeps_the_shared_shapes_and_closes_the_ring():
    ring = perturbed_ring(12)
    shared = share_shapes(ring.pins, tol=0.6)
    groups = shared.n_shapes
    assert groups < ring.n_arms
    before, _ = measure(ring)
    # from the untied ring and its own poses: the arms move onto their group's shapes
    result = optimize(ring, shapes=shared.labels)
    assert result.valid
    assert result.after.D_max < 0.5 * before.D_max
    coords = shape_coordinates(result.structure.pins)
    for g in range(groups):
        members = coords[shared.labels == g]
        np.testing.assert_allclose(members, members[[0]].repeat(len(members), axis=0),
                                   atol=1e-7)


def test_shared_shapes_need_the_fast_optimizer():
    ring = perturbed_ring(8, amplitude=0.3, radii=(40.0, 45.0))
    with pytest.raises(DesignError, match="optimize.shapes"):
        optimize(ring, shapes=np.zeros(ring.n_arms, dtype=int), optimizer="paper")


def test_shared_shapes_of_an_open_straight_structure_need_the_kept_start():
    # "auto" would also try the fitted start, which changes every beam: it used to drop
    # the shapes silently and return an untied result
    from scissorfab.core.model.examples import lazy_tong

    tong = lazy_tong(6)
    shapes = np.zeros(tong.n_arms, dtype=int)
    with pytest.raises(DesignError, match="optimize.shapes: .*start='kept'") as info:
        optimize(tong, straight_arms=True, shapes=shapes)
    assert info.value.code == Code.VALUE
    with pytest.raises(DesignError, match="optimize.shapes"):
        optimize(tong, straight_arms=True, shapes=shapes, start="auto")


def _design(**optimize_keys):
    from types import SimpleNamespace

    from scissorfab.fab.params import FabricationParams

    return SimpleNamespace(optimize=dict(optimize_keys), fabrication=FabricationParams())


@pytest.fixture(scope="module")
def optimised_ring():
    ring = perturbed_ring(12)
    result = optimize(ring)
    assert result.valid
    return result


def test_the_build_shares_shapes_when_the_fit_and_the_closure_hold(optimised_ring):
    from scissorfab.fab.cutlist import group_parts
    from scissorfab.part_sharing import PLAY_SHARE, share_parts

    r = optimised_ring
    outcome = share_parts(_design(part_tolerance=1.0, part_slack=0.1), r.structure, r.after,
                          r.deployment, optimize_options={})
    assert outcome.parts_before == group_parts(r.structure).n_distinct > 8
    assert outcome.tolerance > 0 and outcome.parts_after < outcome.parts_before
    assert group_parts(outcome.structure).n_distinct == outcome.parts_after
    assert outcome.after.D_max <= PLAY_SHARE * 0.25
    diagonal = r.structure.target.diagonal
    assert outcome.after.E_shape <= max(1.1 * r.after.E_shape, r.after.E_shape + 5e-4 * diagonal)
    assert outcome.message.startswith(f"parts: {outcome.parts_before} distinct arms -> "
                                      f"{outcome.parts_after} (shapes shared within")
    # the structure kept deploys as its record says
    again = simulate(outcome.structure, samples=1001)
    assert again.success and again.D_max == pytest.approx(outcome.after.D_max, rel=1e-6)


def test_no_sharing_when_turned_off_or_when_the_fit_would_suffer(optimised_ring):
    from scissorfab.part_sharing import share_parts

    r = optimised_ring
    off = share_parts(_design(part_tolerance=0.0), r.structure, r.after, r.deployment,
                      optimize_options={})
    assert off.structure is r.structure and off.parts_after == off.parts_before
    assert off.message.endswith("(shapes not shared)")
    # a tolerance so large that every arm would share one shape cannot keep the fit: the
    # untied structure is kept, and the note says what each try broke
    strict = share_parts(_design(part_tolerance=50.0, part_slack=0.0), r.structure, r.after,
                         r.deployment, optimize_options={})
    assert strict.structure is r.structure and strict.tolerance == 0.0
    assert "sharing shapes did not keep the fit (50 mm:" in strict.message


def test_the_tolerances_tried_at_once_keep_what_one_after_another_keeps(optimised_ring):
    """The tied runs of the tolerances run in parallel processes; the kept outcome is
    the serial one, to the bit (a strict design, where every try fails, and the note's
    list of what each broke, too)."""
    from scissorfab.part_sharing import share_parts

    r = optimised_ring
    for keys in (dict(part_tolerance=1.0, part_slack=0.1),
                 dict(part_tolerance=50.0, part_slack=0.0)):
        serial, parallel = (share_parts(_design(**keys), r.structure, r.after, r.deployment,
                                        optimize_options={}, workers=w) for w in (1, 2))
        assert parallel.tolerance == serial.tolerance
        assert parallel.parts_after == serial.parts_after
        np.testing.assert_array_equal(parallel.structure.pins, serial.structure.pins)
        cut = (lambda m: m.split(" (shapes shared")[0] + m.split(" s;")[-1]) if \
            serial.tolerance else (lambda m: m)
        assert cut(parallel.message) == cut(serial.message)


def test_a_shared_beam_respects_the_floor_of_every_member():
    from types import SimpleNamespace

    obj = SimpleNamespace(n_arms=3, n_per_arm=3, ell=np.array([10.0, 10.0, 10.0]))
    # arms 0 and 1 share a shape; arm 1 is stored end for end and mirrored
    g = np.array([3.6, 12.0, 2.5 * 10.0,
                  12.2, 3.4, (2 * np.pi - 2.5) * 10.0,
                  8.0, 9.0, 3.0 * 10.0])
    tie = ShapeTie.of(obj, g, np.array([0, 0, 1]))
    lo = np.array([3.6, 5.0, 0.5, 5.0, 3.4, 0.5, 5.0, 5.0, 0.5])
    hi = np.full(9, np.inf)
    hi[2::3] = 2 * np.pi * 10.0 - 0.5
    lo_h, hi_h = tie.bounds(lo, hi)
    # the short beam of group 0 is at least 3.6 (arm 0's floor), not the mean 3.5
    assert lo_h[0] == pytest.approx(3.6) and lo_h[1] == pytest.approx(5.0)
    h0 = np.clip(tie.reduce(g), lo_h, hi_h)
    expanded = tie.expand(h0).reshape(3, 3)
    assert expanded[0, 0] == pytest.approx(3.6) and expanded[1, 1] == pytest.approx(3.6)
    assert np.all(tie.expand(h0) >= lo - 1e-12) and np.all(tie.expand(h0) <= hi + 1e-12)
    # the bend is shared as a mirror image
    assert expanded[0, 2] + expanded[1, 2] == pytest.approx(2 * np.pi * 10.0)


@pytest.fixture(scope="module")
def default_untied():
    """The default design optimised with no sharing, and its construction."""
    import types

    from scissorfab.pipeline import default_design_path, design_structure
    from scissorfab.io.design_file import read_design

    design = read_design(default_design_path())
    off = replace(design, optimize=types.MappingProxyType(
        {**design.optimize, "part_tolerance": 0.0}))
    return design, design_structure(off)


def test_the_construction_shapes_are_kept_when_the_slack_allows_them(default_untied):
    """The optimiser makes every arm of the default design different; the construction's
    few shapes, tied and optimised from the constructed geometry, close the ring as well
    and fit worse. With the default slack they are refused, and the note says which
    part_slack keeps them; with that slack they are kept. (A part_tolerance of 1 um
    shares nothing else, so the construction's shapes are the only try: at the default
    tolerance, shapes shared within 0.5 mm may fit well enough and be kept first.)"""
    from scissorfab.part_sharing import share_parts
    from scissorfab.pipeline import optimizer_separation

    design, out = default_untied
    con = out.construction
    options = dict(samples=100, weight=1e-3, **optimizer_separation(design, con.structure))

    def share(slack):
        d = replace(design, optimize={**design.optimize, "part_slack": slack,
                                      "part_fit": None, "part_tolerance": 1e-3})
        return share_parts(d, out.structure, out.optimization.after, out.deployment,
                           optimize_options=options, constructed=con.structure)

    strict = share(0.1)
    said = strict.message.split("the construction's ")[1]
    assert strict.tolerance == 0.0 and said.split(" shapes:")[0] == "4"
    slack = float(said.split("part_slack = ")[1].split(" ")[0])
    kept = share(slack)
    assert kept.parts_after == 4 < kept.parts_before
    assert kept.message.split("(")[1].startswith("the construction's 4 shapes, optimised")
    assert kept.after.D_max <= 0.2 * design.fabrication.hole_clearance
    assert kept.after.E_shape <= (1 + slack) * out.optimization.after.E_shape + 1e-9


def test_with_part_fit_the_construction_shapes_are_kept_without_the_untied_optimiser(
        default_untied):
    """The default design sets part_fit: the build tries the construction's shapes, tied,
    before anything else, and keeps them without optimising every arm on its own. The
    structure is the one sharing keeps after the untied optimisation on the same terms,
    pin for pin; only the seconds of the untied optimisation are saved."""
    from scissorfab.part_sharing import share_parts
    from scissorfab.pipeline import design_structure, optimizer_separation

    design, untied = default_untied
    con = untied.construction
    assert design.optimize["part_fit"] == 2.0
    options = dict(samples=100, weight=1e-3, **optimizer_separation(design, con.structure))
    after_untied = share_parts(design, untied.structure, untied.optimization.after,
                               untied.deployment, optimize_options=options,
                               constructed=con.structure)
    assert after_untied.parts_after == 4
    first = design_structure(design)
    assert np.array_equal(first.structure.pins, after_untied.structure.pins)
    assert "within part_fit = 2 mm" in first.report["parts"]["message"]
    assert first.optimization.iterations <= 30 < untied.optimization.iterations
    assert first.report["optimized"]["E_shape"] <= 2.0
    assert first.report["optimized"]["D_max"] <= 0.2 * design.fabrication.hole_clearance


def test_a_construction_run_outside_part_fit_is_left_to_the_usual_sharing(default_untied):
    """The tied run of the construction's shapes is kept only within the design's own
    budget; outside it the build optimises untied (keep_constructed gives None), and
    without part_fit the run is not made at all."""
    from scissorfab.part_sharing import keep_constructed, run_constructed
    from scissorfab.pipeline import optimizer_separation

    design, untied = default_untied
    con = untied.construction
    structure0 = con.structure.with_records(fabrication=design.fabrication.to_dict())
    options = dict(samples=100, weight=1e-3, **optimizer_separation(design, structure0))
    before, dep0 = measure(structure0, samples=100, weight=1e-3)
    run = run_constructed(design, structure0, optimize_options=options)
    assert run is not None and run[0].valid

    def with_fit(fit):
        return replace(design, optimize={**design.optimize, "part_fit": fit})

    assert keep_constructed(with_fit(2.0), structure0, before, dep0, run,
                            optimize_options=options) is not None
    assert keep_constructed(with_fit(0.5), structure0, before, dep0, run,
                            optimize_options=options) is None
    assert run_constructed(with_fit(None), structure0, optimize_options=options) is None


def test_workers_stopped_early_end_without_a_traceback(capfd):
    """When an early tolerance passes, the tries still running are stopped; under the
    command line's signal handlers (SIGTERM raises KeyboardInterrupt, inherited by the
    fork) they end silently."""
    import signal
    import time

    from scissorfab.part_sharing import _pool

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        pool = _pool(1)
        job = pool.apply_async(time.sleep, (60,))
        time.sleep(1.0)                 # the worker is in its task
        pool.terminate()
        pool.join()
    finally:
        signal.signal(signal.SIGTERM, old)
    assert not job.ready()
    assert "Traceback" not in capfd.readouterr().err
