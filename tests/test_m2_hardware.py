"""M2 hardware (fabrication.pin_kind = "m2"): the rules, the screw length, the solids,
the clearance check's pieces, the bill of materials and the files of a print."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from scissorfab.core.model.examples import lazy_tong
from scissorfab.core.model.geometry import Curve
from scissorfab.core.construction.topology import construct
from scissorfab.errors import FabricationError
from scissorfab.fab.bom import write_bom
from scissorfab.fab.clearance import check_clearance
from scissorfab.fab.hardware import M2, M2_LENGTHS, select_hardware
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.pins import joint_parts, pin_solids, plan_pins
from scissorfab.fab.printed.print_job import fabricate_print
from scissorfab.fab.sizing import CLEAR_MARGIN, measure_size_need

M2_PRINT = FabricationParams.from_mapping({"pin_kind": "m2", "arm_width": 4.1})
NUT_DIAGONAL = 4.0 / math.cos(math.pi / 6)          # an M2 nut's corners, 4 mm across flats


def test_m2_screws_take_their_own_2_mm_pin_and_the_narrowest_arm_that_holds_its_hole():
    params = FabricationParams.from_mapping({"pin_kind": "m2"})
    assert (params.pin_diameter, params.hole_diameter) == (2.0, 2.5)
    assert M2_PRINT.arm_width == 4.1                    # 2.5 mm hole + two 0.8 mm walls


@pytest.mark.parametrize("values, match", [
    ({"pin_kind": "m2", "pin_diameter": 3.0},
     r'^fabrication\.pin_diameter: must be 2 mm for pin_kind "m2" \(M2 screws\), got 3$'),
    ({"pin_kind": "m3", "pin_diameter": 2.0},
     r'^fabrication\.pin_diameter: must be 3 mm for pin_kind "m3" \(M3 screws\), got 2$'),
    ({"pin_kind": "m2", "arm_width": 4.0},
     r"^fabrication\.pin_diameter: a hole of 2\.5 mm .* needs an arm_width of at least "
     r"4\.1 mm, got 4$"),
    ({"pin_kind": "m2", "process": "wood", "layers": 4, "arm_width": 12.0, "thickness": 6.0},
     r"^fabrication\.layers: 4 layers are built from wood with M3 hardware .* pin_kind "
     r"'m2'$"),
    ({"pin_kind": "m4"}, r"^fabrication\.pin_kind: must be one of 'printed', 'snap', 'm3', "
                         r"'m2', got 'm4'$"),
])
def test_m2_parameters_that_cannot_work_are_refused_naming_the_key(values, match):
    with pytest.raises(FabricationError, match=match):
        FabricationParams.from_mapping(values)


@pytest.mark.parametrize("thickness, length", [(2.0, 8.0), (3.0, 10.0), (5.0, 16.0)])
def test_m2_screw_is_the_shortest_stocked_length_through_both_washers_and_the_nut(
        thickness, length):
    params = FabricationParams(pin_kind="m2", pin_diameter=2.0, arm_width=4.1,
                               thickness=thickness)
    hw = select_hardware(params)
    assert hw.needed == pytest.approx(params.stack_height + 2 * 0.3 + 1.6)
    assert hw.screw_length == length in M2_LENGTHS
    assert all(x < hw.needed for x in M2_LENGTHS if x < length)


def test_a_stack_too_thick_for_the_longest_m2_screw_is_refused():
    params = FabricationParams(pin_kind="m2", pin_diameter=2.0, arm_width=4.1, thickness=9.0)
    with pytest.raises(FabricationError, match=r"^fabrication\.thickness: joints need M2 "
                       r"screws of at least 20\.5 mm, longer than the longest stocked 20 mm"):
        select_hardware(params)


def test_m2_joint_solids_are_manifold_and_have_the_catalogue_sizes():
    solids = pin_solids(M2_PRINT)
    assert set(solids) == {"screw", "washer", "nut"}
    for solid in solids.values():
        assert solid.status().name == "NoError"
    screw, washer, nut = solids["screw"], solids["washer"], solids["nut"]
    assert (screw.genus(), washer.genus(), nut.genus()) == (0, 1, 1)
    box = np.array(screw.bounding_box())
    assert box[5] - box[2] == pytest.approx(10.0 + M2.head[1])
    assert box[3] - box[0] == pytest.approx(M2.head[0], abs=0.02)
    box = np.array(washer.bounding_box())
    assert box[3] - box[0] == pytest.approx(4.5, abs=0.02) and box[5] == pytest.approx(0.3)
    box = np.array(nut.bounding_box())
    assert sorted([box[3] - box[0], box[4] - box[1]]) == pytest.approx([4.0, NUT_DIAGONAL])
    assert box[5] == pytest.approx(1.6)
    inner = 2.2 / 2
    assert washer.volume() == pytest.approx(math.pi * (2.25 ** 2 - inner ** 2) * 0.3, rel=0.01)


def test_m2_joints_place_a_washer_each_side_and_the_nut_under_the_stack():
    tong = lazy_tong(2)
    plan = plan_pins(tong, M2_PRINT)
    assert plan.ok and plan.kind == "m2" and plan.screw_length == 10.0
    assert set(plan.nuts) == {"hex"} and set(plan.heads) == {"socket"}
    parts = joint_parts(plan, M2_PRINT)
    assert len(parts) == 4 * plan.n_joints and not any(p.printed for p in parts)
    stack = M2_PRINT.stack_height
    for part in parts[:4]:
        z0, z1 = part.placed().bounding_box()[2], part.placed().bounding_box()[5]
        if part.kind == "screw":
            assert z1 == pytest.approx(stack + 0.3 + 2.0)      # washer, then the head
            assert z0 <= -0.3 - 1.6                              # through the whole nut
        elif part.kind == "nut":
            assert (z0, z1) == pytest.approx((-0.3 - 1.6, -0.3))
    # the clearance check's pieces: the nut's corners under the stack, washer over it
    rows = plan.zones[plan.zones[:, 2] > 1.0]
    assert rows[:, 2] == pytest.approx([NUT_DIAGONAL / 2, 2.25])


def test_m2_nuts_collide_where_printed_pin_heads_clear():
    # the end joints of a lazy tong's unit lines close to 4.4 mm apart at t = 1
    tong = lazy_tong(2, lines=(40.0, 4.4))
    printed = FabricationParams(pin_diameter=2.0, arm_width=4.1, head_diameter=3.5)
    assert check_clearance(tong, printed, samples=11).success
    got = check_clearance(tong, M2_PRINT, samples=11)
    assert got.status == 1
    (hit,) = got.collisions
    assert (hit.a, hit.b, hit.kind, hit.t) == ("J003", "J004", "pin-pin", 1.0)
    assert hit.depth == pytest.approx(NUT_DIAGONAL - 4.4, abs=1e-6)
    need = measure_size_need(tong, M2_PRINT)
    assert need.scale == pytest.approx((NUT_DIAGONAL + CLEAR_MARGIN) / 4.4, rel=1e-6)
    assert need.limit.startswith("J003 and J004 come within 4.4 mm")


def test_m2_screws_lower_what_a_desk_size_closed_pair_needs_of_its_size():
    a = math.pi / 4 + 2 * math.pi * np.arange(4) / 4
    square = Curve(np.stack([70 * np.cos(a), 70 * np.sin(a)], axis=1), True)
    a = 2 * math.pi * np.arange(12) / 12
    circle = Curve(np.stack([130 * np.cos(a), 130 * np.sin(a)], axis=1), True)
    structure = construct(square, circle).structure
    m3 = FabricationParams(pin_kind="m3", arm_width=5.1)      # M3's narrowest arm
    needs = {name: measure_size_need(structure, p).scale
             for name, p in (("printed", FabricationParams()), ("m3", m3), ("m2", M2_PRINT))}
    assert needs["m2"] < 0.8 * min(needs["printed"], needs["m3"])


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_m2_bill_of_materials_lists_screws_nuts_and_small_washers(tmp_path):
    tong = lazy_tong(3)
    bom = write_bom(tong, M2_PRINT, tmp_path, name="tong")
    n = bom.n_joints
    assert (bom.n_screws, bom.n_nuts, bom.n_washers, bom.n_pins) == (n, n, 2 * n, 0)
    rows = {r["item"]: r for r in _rows(tmp_path / "bom.csv")}
    assert rows["screw"]["size"] == "M2 x 10 socket head cap screw, ISO 4762"
    assert rows["screw"]["note"] == "needs >= 8.5 mm: stack 6.3 + 2 washers 0.3 + nut 1.6"
    assert rows["nut"]["size"] == "M2 hex nut, ISO 4032"
    assert "threadlocker" in rows["nut"]["note"]
    assert rows["washer"]["size"] == "M2 flat washer 2.2 x 4.5 x 0.3, ISO 7092"
    assert [rows[k]["qty"] for k in ("screw", "nut", "washer")] == [str(n), str(n), str(2 * n)]
    assert "pins of" not in rows["material"]["note"]       # bought, not printed


def test_m2_hardware_is_in_the_assembly_but_not_on_the_plate(tmp_path):
    import build123d
    import trimesh

    tong = lazy_tong(2)
    result = fabricate_print(tong, M2_PRINT, tmp_path, samples=3)
    assert result.success
    scene = trimesh.load(tmp_path / "plate.3mf", force="scene")
    assert len(scene.geometry) == tong.n_arms
    solids = build123d.import_step(str(tmp_path / "assembly.step")).solids()
    assert len(solids) == tong.n_arms + 4 * result.plan.n_joints


def _points(p) -> str:
    return "[" + ", ".join(f"[{x:.3f}, {y:.3f}]" for x, y in p) + "]"


def test_a_desk_pair_on_m2_screws_is_refused_with_its_scale_and_builds_there(tmp_path):
    from scissorfab.errors import SizeError
    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import build

    a = math.pi / 4 + 2 * math.pi * np.arange(4) / 4
    square = np.stack([70 * np.cos(a), 70 * np.sin(a)], axis=1)
    path = tmp_path / "square-circle.toml"
    path.write_text(f"[source]\nclosed = true\npoints = {_points(square)}\n\n[target]\n"
                    'shape = "circle"\nradius = 130\nvertices = 12\n\n[fabrication]\n'
                    'pin_kind = "m2"\narm_width = 4.1\n')
    design = read_design(path)
    with pytest.raises(SizeError, match=r"too small for the 4\.1 mm arms on 2 mm pins .* it "
                       r"builds at 1\.\dx this size"):
        build(design, out=tmp_path / "drawn", optimize=False, pictures=False,
              slice_plates=False)
    result = build(design, out=tmp_path / "fit", optimize=False, pictures=False,
                   slice_plates=False, fit=True)
    assert result.metrics["collisions"] == 0
    assert any(w.startswith("--fit: built at 1.") for w in result.warnings)
    n = len(result.structure.topology.connections)
    assert (result.bom.n_screws, result.bom.n_nuts, result.bom.n_washers) == (n, n, 2 * n)
    rows = {r["item"]: r for r in _rows(tmp_path / "fit" / "bom.csv")}
    assert rows["screw"]["size"].startswith("M2 x ") and rows["nut"]["qty"] == str(n)
