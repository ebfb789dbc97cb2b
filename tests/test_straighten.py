"""Straight arms fitted to a constructed open chain (core/optimisation/straighten.py) and the
optimiser's choice between the two straight starts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.optimisation.objective import DeploymentObjective, layout_of
from scissorfab.core.optimisation.optimize import measure, optimize
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.core.optimisation.straighten import fit_straight_arms
from scissorfab.core.optimisation.validity import ends
from scissorfab.errors import DesignError
from scissorfab.pipeline import construct_design, design_structure

from design_tools import load_tool, paper_design

DESIGNS = Path(__file__).resolve().parent.parent / "designs"


def _end_pins(structure):
    return ends(structure, simulate(structure, samples=20))


def test_a_chain_that_is_straight_already_is_fitted_as_it_is():
    tong = lazy_tong(6)
    fit = fit_straight_arms(tong, _end_pins(tong), floor=np.zeros((tong.n_arms, 2)))
    np.testing.assert_allclose(fit.beams, tong.beam_lengths, atol=1e-6)
    assert fit.miss.max() < 1e-6


def _star_shelf_scissor():
    """The star shelf as the paper's construction builds it (the committed file, before
    session 7 made it a line chain): 50 units, u0 0.8 and e0 0.1 x the source edge."""
    return paper_design("line_star_shelf", scissor=True, diagonal=None, shrink=0.3, u0=0.8,
                        e0=0.1, at=(0.0, 0.0))


def test_the_fitted_start_keeps_the_star_shelf_where_the_construction_put_it():
    # Straightening in place turns every joint unit, and the anchored chain swings round
    # (its shape term several times the construction's); the fit keeps both ends close.
    con = construct_design(_star_shelf_scissor()).structure
    obj = DeploymentObjective(con, samples=20, weight=1e-3, straight_arms=True,
                              smoothing=1.0)
    fitted = fit_straight_arms(con, _end_pins(con), floor=np.zeros((con.n_arms, 2)))
    kept = layout_of(obj, con, obj.initial_geometry())
    fit = layout_of(obj, con, fitted.beams.reshape(-1))
    e_con = measure(con, samples=20)[0].E_shape
    e_kept = measure(kept, samples=20)[0].E_shape
    e_fit = measure(fit, samples=20)[0].E_shape
    assert all(fit.arm(k).is_straight() for k in range(fit.n_arms))
    assert e_kept > 5 * e_con
    assert e_fit < 0.3 * e_kept and e_fit < 3 * e_con


def test_a_closed_ring_is_not_fitted():
    ring = hoberman_ring(12)
    with pytest.raises(ValueError, match="open"):
        fit_straight_arms(ring, _end_pins(ring), floor=0.0)


@pytest.mark.parametrize("kwargs, match", [
    ({"start": "sideways", "straight_arms": True}, "optimize.start: must be one of"),
    ({"start": "fitted"}, "needs straight_arms"),
])
def test_a_start_the_optimiser_cannot_use_is_refused_by_name(kwargs, match):
    with pytest.raises(DesignError, match=match):
        optimize(lazy_tong(4), samples=4, **kwargs)


def _chair_scissor():
    """The chair as the paper's construction builds it (the committed file until session 7
    made it a line chain): make_paper_designs' SIZING entry, 18 units."""
    from dataclasses import asdict

    sizing = asdict(load_tool("make_paper_designs").SIZING["line-chair"])
    return paper_design("line_chair", scissor=True, **sizing)


def test_a_fitted_start_whose_slats_touch_loses_to_the_kept_one():
    # On the chair the fitted start fits far better but brings neighbouring slats within
    # an arm width of each other; the build must keep the start whose slats clear.
    outcome = design_structure(_chair_scissor())
    message = outcome.optimization.message
    assert "straight start beam lengths kept" in message
    assert "same-layer pairs touching" in message


def test_the_two_straight_starts_report_progress_as_one_count():
    # Two runs numbered from 0 each would show a progress count jumping back mid-build.
    seen = []
    result = optimize(lazy_tong(6), samples=8, straight_arms=True,
                      progress=lambda it, e, d: seen.append(it))
    assert result.valid
    assert len(seen) >= 2 and seen == list(range(len(seen)))


@pytest.mark.slow
def test_the_star_shelf_has_an_exact_straight_chain_whose_slats_still_collide():
    # designs/README, session 6: pins on both shapes, rigid to 2e-4 mm, deploying to the
    # solved star; what refuses the shelf is its same-layer neighbours, not the fit.
    from scissorfab.core.optimisation.separation import SameLayerPairs, deployed_pins
    from scissorfab.io.design_file import read_design

    study = load_tool("straight_chain_study")
    d = read_design(DESIGNS / "line-star-shelf.toml")
    chain = study.Chain(d.source.points, d.target.points, 2, u0=100.0, u1=35.0,
                        min_line=26.0, min_pitch=25.0, separation=0.0)
    x = study.solve(chain)
    assert np.abs(chain.rigidity(x)).max() < 1e-3
    structure, pins_t1 = chain.structure(x, d.source, d.target)
    dep = simulate(structure, samples=101)
    assert dep.success
    pins = deployed_pins(structure.pins, dep.angles, dep.offsets)
    assert np.abs(pins[-1] - pins_t1).max() < 0.1
    assert measure(structure, samples=20)[0].E_shape < 0.1
    closest = SameLayerPairs(structure.topology).approach(pins, 40.0).dist.min()
    assert closest < d.fabrication.arm_width


def test_a_straight_design_whose_construction_locks_gets_the_kept_start_alone():
    # With e0 half the shortest source edge, the constructed chain jams at once (unit 2
    # would flip), so there is no chain at t = 1 to fit the straight arms to.
    design = paper_design("line_star_shelf", scissor=True, diagonal=787.0, shrink=0.5,
                          u0=2.0, e0=0.5, ratio=3.0, at=(0.0, 0.0))
    con = construct_design(design).structure
    measured = measure(con, samples=20)
    assert measured[1].times[-1] < 1.0
    with pytest.raises(DesignError, match="'fitted' fits the chain at t = 1"):
        optimize(con, samples=20, straight_arms=True, start="fitted", measured=measured)
    auto = optimize(con, samples=20, straight_arms=True, max_iterations=3,
                    measured=measured)
    assert "no chain at t = 1 to fit" in auto.message
    assert not auto.valid
