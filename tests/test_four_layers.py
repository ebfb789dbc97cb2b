"""Four wooden layers (fabrication.layers = 4): layer assignment, joints, clearance and
the files a carpenter works from; the star shelf (paper Fig. 15b) built with no option."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from scissorfab.cli import main
from scissorfab.core.model.examples import lazy_tong
from scissorfab.errors import FabricationError
from scissorfab.fab.clearance import check_clearance
from scissorfab.fab.hardware import COUNTERSINK, NUT_POCKET, NUT_SEAT
from scissorfab.fab.layers import arm_layers, layer_bottoms
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.pins import MIN_ENGAGED, flush_features, plan_pins
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import design_structure

ROOT = Path(__file__).resolve().parent.parent
STAR = ROOT / "designs" / "line-star-shelf.toml"
WOOD4 = FabricationParams(process="wood", pin_kind="m3", arm_width=12.0, thickness=6.0,
                          layers=4)


def test_neighbouring_units_take_turns_on_the_two_pairs_of_layers():
    tong = lazy_tong(6)
    layer = arm_layers(tong, 4)
    for k, (a1, a2) in enumerate(tong.topology.units):
        assert (layer[a2], layer[a1]) == ((0, 1) if k % 2 == 0 else (2, 3))
    np.testing.assert_array_equal(arm_layers(tong, 2), tong.topology.arm_side == 1)
    np.testing.assert_allclose(layer_bottoms(WOOD4), [0.0, 6.3, 12.6, 18.9])


def test_every_joint_spans_its_own_layers_and_stands_out_only_on_outer_faces():
    tong = lazy_tong(6)
    plan = plan_pins(tong, WOOD4)
    assert plan.ok
    t, g = WOOD4.thickness, WOOD4.layer_gap
    for k, (la, lb) in enumerate(plan.layers):
        zones = plan.joint_zones[k]
        zones = zones[zones[:, 2] > 0]
        shaft = zones[np.isclose(zones[:, 2], WOOD4.pin_diameter / 2)][0]
        assert shaft[0] == pytest.approx(la * (t + g))
        assert shaft[1] == pytest.approx(lb * (t + g) + t)
        inside = (zones[:, 0] > -1e-9) & (zones[:, 1] < WOOD4.stack_height + 1e-9)
        # hardware outside the stack only on a face that is outer for this joint
        assert np.all(inside | ((zones[:, 1] <= 1e-9) & (la == 0))
                      | ((zones[:, 0] >= WOOD4.stack_height - 1e-9) & (lb == 3)))
        assert plan.heads[k] == ("socket" if lb == 3 else "countersunk")
        assert plan.nuts[k] == ("lock" if la == 0 else "thin")
        assert (plan.spacers[k] > 0) == (lb > la + 1)
        if plan.nuts[k] == "thin":
            # ends inside the lower arm, holding at least MIN_ENGAGED of the pressed-in nut
            reach = lb * (t + g) + t - la * (t + g) + (0.5 if plan.heads[k] == "socket" else 0)
            tip = reach - plan.screw_lengths[k]            # above the lower arm's lower face
            assert NUT_POCKET[1] - 1.8 - 1e-9 <= tip <= NUT_POCKET[1] - MIN_ENGAGED + 1e-9
    seats = flush_features(tong, plan, WOOD4)
    assert (seats == COUNTERSINK).sum() == plan.heads.count("countersunk")
    assert (seats == NUT_SEAT).sum() == plan.nuts.count("thin")


@pytest.mark.parametrize("values, match", [
    ({"layers": 3}, "layers: must be one of 2, 4"),
    ({"layers": 4.0, "process": "wood", "pin_kind": "m3"}, "layers: must be one of 2, 4"),
    ({"layers": 4}, "layers: 4 layers are built from wood with M3 hardware"),
    ({"layers": 4, "process": "wood"}, "pin_kind 'printed'"),
    ({"layers": 4, "process": "wood", "pin_kind": "m3", "arm_width": 12.0, "thickness": 3.0},
     "thickness: 4 layers seat flush nuts and heads 2 mm deep in the arms, with 1.5 mm under "
     "them: at least 3.5 mm, got 3"),
    ({"layers": 4, "process": "wood", "pin_kind": "m3", "arm_width": 8.0, "thickness": 6.0},
     "arm_width: 4 layers countersink M3 heads 7.02 mm wide into the arms, with 0.8 mm walls: "
     "at least 8.62 mm, got 8"),
])
def test_a_layer_count_the_build_cannot_make_is_refused(values, match):
    with pytest.raises(FabricationError, match=match):
        FabricationParams.from_mapping(values)


def test_spacers_that_cross_another_units_arm_are_collisions():
    # Two units per star edge put the spacers of the joints through the middle layers in
    # the way of the neighbouring units' slats there.
    d = read_design(STAR)
    design = replace(d, topology={**d.topology, "units_per_edge": 2, "u0": 100.0,
                                  "ratio": 100.0 / 35.0})
    s = design_structure(design).structure
    plan = plan_pins(s, d.fabrication)
    clear = check_clearance(s, d.fabrication, samples=25, plan=plan)
    spacer_joints = {plan.ids[k] for k in np.flatnonzero(plan.spacers > 0)}
    hits = {c.b for c in clear.collisions if c.kind == "arm-pin"}
    assert hits and hits <= spacer_joints


def test_the_star_shelf_builds_on_four_layers_with_no_option(tmp_path):
    out = tmp_path / "star"
    assert main(["build", str(STAR), "--out", str(out), "--quiet"]) == 0
    clearance = json.loads((out / "clearance.json").read_text())
    assert clearance["success"] and clearance["collisions"] == []
    s = json.loads((out / "structure.json").read_text())
    assert s["fabrication"]["layers"] == 4
    assert s["metrics"]["units"] == 10 and s["metrics"]["E_shape"] < 1e-6
    bom = (out / "bom.csv").read_text()
    for needle in ("countersunk screw, ISO 10642", "thin nut, ISO 4035", "spacer sleeve",
                   "lock nut"):
        assert needle in bom
    import ezdxf

    layers = {e.dxf.layer for e in ezdxf.readfile(out / "cutlist.dxf").modelspace()}
    assert {"COUNTERSINK", "NUT_POCKET", "CUT", "DRILL"} <= layers
    for picture in ("deployment.svg", "viewer.html"):
        assert "A1 (upper of a pair)" in (out / picture).read_text()
    md = (out / "cutlist.md").read_text()
    assert "## Layers and seats (4 layers)" in md
    assert "for an M3 thin nut" in md and "| S01U01A1 | P1 | 2 |" in md
