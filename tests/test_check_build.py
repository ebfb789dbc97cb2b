"""The build's gates as one call (``acceptance.check_build``) and the public hooks a
study of four-layer prints uses instead of patching the package."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from scissorfab.acceptance import COVER_BAR, END_DEFLECTION, SHAPE_BAR
from scissorfab.core.model.examples import lazy_tong
from scissorfab.core.optimisation.validity import closure_bar
from scissorfab.errors import FabricationError
from scissorfab.fab.clearance import check_clearance, sample_times
from scissorfab.fab.params import FabricationParams, any_process_layers
from scissorfab.fab.pins import plan_pins, stacked_joints_made_by
from scissorfab.io.design_file import parse_design, read_design
from scissorfab.pipeline import check_build, construct_design

ROOT = Path(__file__).resolve().parent.parent
SMALL = (Path(__file__).parent / "fixtures" / "too-small.toml").read_text()


def _constructed(design):
    return construct_design(design).structure


def test_a_shipped_design_passes_every_gate_with_its_figures():
    design = read_design(ROOT / "designs" / "circle-star.toml")
    s = _constructed(design)
    gates = check_build(s, design.fabrication)
    assert gates.passed and gates.deploys and gates.envelope and gates.clears
    assert gates.missed == ()
    np.testing.assert_array_equal(gates.times, sample_times(51))
    assert len(gates.deployment.times) == 53
    for end, curve in ((0, s.source), (1, s.target)):
        assert 0 <= gates.E_shape[end] <= SHAPE_BAR * curve.diagonal
        assert 0 <= gates.coverage[end] <= COVER_BAR * curve.diagonal
    # the clearance figures are the clearance check's over the same deployment
    direct = check_clearance(s, design.fabrication, times=gates.times,
                             deployment=gates.deployment)
    assert gates.clearance.min_gap == direct.min_gap > 0
    assert gates.D_max == gates.deployment.D_max
    assert gates.closes == (gates.D_max <= closure_bar(s))


def test_parts_that_collide_fail_the_clearance_gate_only():
    design = parse_design(SMALL)
    gates = check_build(_constructed(design), design.fabrication)
    assert gates.deploys and gates.envelope
    assert gates.clears is False and not gates.passed
    assert len(gates.clearance.collisions) > 0 and gates.clearance.min_gap < 0


def test_without_parts_no_clearance_is_checked():
    design = parse_design(SMALL)
    gates = check_build(_constructed(design))
    assert gates.passed and gates.clears is None and gates.clearance is None


def test_an_envelope_off_its_target_fails_at_t1_and_stops_there():
    design = read_design(ROOT / "designs" / "circle-star.toml")
    s = _constructed(design)
    far = replace(s.target, points=s.target.points + 0.5 * s.target.diagonal)
    gates = check_build(replace(s, target=far), design.fabrication)
    assert gates.deploys and gates.envelope is False and gates.missed == (1,)
    assert gates.E_shape[1] > SHAPE_BAR * far.diagonal
    assert gates.clears is None and gates.clearance is None and not gates.passed


def test_a_deployment_that_does_not_reach_t1_fails_the_first_gate():
    tong = lazy_tong(4)
    short = check_build(tong, samples=5)
    assert short.deploys and short.closes       # open: D = 0 up to rounding
    assert short.D_max <= END_DEFLECTION
    from scissorfab.core.kinematics.simulate import simulate

    part = simulate(tong, times=sample_times(5)[:4])
    gates = check_build(tong, samples=5, deployment=part)
    assert gates.deploys is False and gates.envelope is None and not gates.passed


def test_bad_parts_are_an_error_not_a_failed_gate():
    design = parse_design(SMALL)
    with pytest.raises(FabricationError, match="fabrication.pin_diameter"):
        check_build(_constructed(design), replace(design.fabrication, pin_diameter=5.8))


def test_four_printed_layers_are_accepted_only_inside_the_study_block():
    four = FabricationParams(layers=4)
    assert [p.key for p in four.problems()] == ["layers"]
    with any_process_layers(4):
        assert four.problems() == []
        four.check()
        # a bad material is still refused
        assert [p.key for p in replace(four, material="").problems()] == ["material"]
    assert [p.key for p in four.problems()] == ["layers"]


def test_the_stacked_joints_come_from_the_study_maker_inside_its_block():
    tong = lazy_tong(4)
    wood4 = FabricationParams(process="wood", pin_kind="m3", arm_width=12.0, thickness=6.0,
                              layers=4)
    made = []

    def make(layer, params):
        made.append(layer.copy())
        c = len(layer)
        zones = np.zeros((c, 1, 3))
        zones[:, 0] = [0.0, params.stack_height, 0.5]
        return zones, ("printed",) * c, ("printed",) * c, np.full(c, np.nan), np.zeros(c)

    hardware = plan_pins(tong, wood4)
    with stacked_joints_made_by(make):
        studied = plan_pins(tong, wood4)
    after = plan_pins(tong, wood4)
    assert len(made) == 1
    np.testing.assert_array_equal(made[0], studied.layers)
    assert studied.heads == ("printed",) * len(studied.ids)
    assert "socket" in hardware.heads and after.heads == hardware.heads
    np.testing.assert_array_equal(after.joint_zones, hardware.joint_zones)
