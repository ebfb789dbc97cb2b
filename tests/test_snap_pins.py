"""One-piece printed snap-fit pins (``pin_kind = "snap"``): the solid, the build, the coupon."""

from __future__ import annotations

import dataclasses

import manifold3d as m3d
import numpy as np
import pytest
import trimesh

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.errors import FabricationError
from scissorfab.fab.bom import write_bom
from scissorfab.fab.clearance import check_clearance
from scissorfab.fab.printed.coupon import NOTCH, coupon_parts, write_coupon
from scissorfab.fab.params import WALL, FabricationParams
from scissorfab.fab.pins import pin_solids, plan_pins, snap_pin_solid
from scissorfab.fab.printed.print_job import fabricate_print
from scissorfab.fab.snap import (SNAP_MIN_DIAMETER, SNAP_PLAY, SNAP_STRAIN_MAX, SNAP_WALL_MAX,
                                 snap_geometry, snap_print_frame, snap_slot)

SNAP = FabricationParams(pin_kind="snap")


def _y_extent(section: m3d.CrossSection) -> float:
    pts = np.concatenate([np.asarray(p) for p in section.to_polygons()])
    return float(np.abs(pts[:, 1]).max())


def test_snap_pin_is_one_valid_solid_whose_shank_fits_the_hole_and_barb_overlaps_it():
    g = snap_geometry(SNAP)
    pin = snap_pin_solid(SNAP, g)
    assert pin.status() == m3d.Error.NoError
    assert pin.genus() == 0 and len(pin.decompose()) == 1
    printed = pin_solids(SNAP)["snap"]
    assert printed.volume() == pytest.approx(pin.volume(), rel=1e-9)
    shank = pin.slice(SNAP.stack_height / 2)
    assert _y_extent(shank) == pytest.approx(SNAP.pin_diameter / 2, abs=1e-9)
    assert SNAP.hole_diameter / 2 - _y_extent(shank) == pytest.approx(SNAP.hole_clearance)
    barb = pin.slice((g.seat + g.land) / 2)
    assert _y_extent(barb) - SNAP.hole_diameter / 2 == pytest.approx(0.4, abs=1e-9)
    # the seat stands a little above the top layer, so the barb does not clamp the stack
    assert g.seat - SNAP.stack_height == pytest.approx(SNAP_PLAY) and SNAP_PLAY > 0
    lo, hi = pin.bounding_box()[2], pin.bounding_box()[5]
    assert lo == pytest.approx(-SNAP.head_height) and hi == pytest.approx(g.tip)
    assert _y_extent(pin.slice(g.tip - 1e-3)) < SNAP.pin_diameter / 2     # the lead-in


def test_the_slot_splits_the_tip_into_two_prongs_and_stops_inside_the_stack():
    g = snap_geometry(SNAP)
    pin = snap_pin_solid(SNAP, g)
    for z in (g.seat - 0.1, (g.seat + g.land) / 2, (g.land + g.tip) / 2):
        prongs = pin.slice(z).decompose()
        assert len(prongs) == 2, z
        inner = sorted(min(float(np.abs(np.asarray(q)[:, 1]).min()) for q in c.to_polygons())
                       for c in prongs)
        assert inner == pytest.approx([g.slot / 2] * 2, abs=1e-9)
    assert len(pin.slice(g.root - g.slot / 2 - 0.05).decompose()) == 1
    assert 0 < g.root - g.slot / 2 and g.root < SNAP.thickness        # root in the bottom arm


def test_the_closed_barb_passes_the_hole_exactly():
    g = snap_geometry(SNAP)
    pin = snap_pin_solid(SNAP, g)
    for z in ((g.seat + g.land) / 2, (g.land + g.tip) / 2):
        for poly in pin.slice(z).to_polygons():
            pts = np.asarray(poly, dtype=float)
            pts[:, 1] -= np.sign(pts[:, 1].mean()) * g.interference   # a prong closed by i
            assert np.hypot(*pts.T).max() <= g.hole_radius + 1e-9
    # closing by i leaves the prongs apart: the slot is wider than twice the interference
    assert g.slot - 2 * g.interference >= 0.2 - 1e-12


def test_the_sizes_suit_fdm_pla_with_a_04_mm_nozzle():
    g = snap_geometry(SNAP)
    assert g.slot >= 0.8 and g.wall >= 0.8 and 0.3 <= g.interference <= 0.5
    assert g.tip_radius < g.radius                                   # a tip that finds the hole
    assert g.strain <= 0.025
    assert SNAP_MIN_DIAMETER == pytest.approx(snap_slot() + 2 * WALL)
    # a thick pin gets a wider slot, not stiffer prongs
    thick = snap_geometry(dataclasses.replace(SNAP, pin_diameter=4.0, arm_width=8.0,
                                              head_diameter=6.5))
    assert thick.wall == pytest.approx(SNAP_WALL_MAX) and thick.slot == pytest.approx(1.6)
    assert thick.strain <= SNAP_STRAIN_MAX


def test_the_least_thickness_named_in_the_refusal_is_enough():
    with pytest.raises(FabricationError, match=r"at least 2\.5 mm"):
        FabricationParams.from_mapping({"pin_kind": "snap", "thickness": 2.4})
    g = snap_geometry(FabricationParams.from_mapping({"pin_kind": "snap", "thickness": 2.5}))
    assert g.strain <= SNAP_STRAIN_MAX and g.root == pytest.approx(2.5 / 2)


def test_the_pin_is_printed_lying_on_a_flat_with_the_slot_upright():
    g = snap_geometry(SNAP)
    printed = pin_solids(SNAP)["snap"]
    x0, y0, z0, x1, y1, z1 = printed.bounding_box()
    assert z0 == pytest.approx(0.0) and z1 == pytest.approx(2 * g.flat)      # on a flat
    assert x1 - x0 == pytest.approx(SNAP.head_height + g.tip)               # axis along x
    frame = snap_print_frame(g)
    axis = frame[:3, :3] @ [0.0, 0.0, 1.0]
    slot_normal = frame[:3, :3] @ [0.0, 1.0, 0.0]
    assert axis[2] == 0 and slot_normal[2] == 0      # axis and prong bending lie in the layers
    assert np.isclose(np.linalg.det(frame[:3, :3]), 1.0)
    assert 2 * np.sqrt(g.radius ** 2 - g.flat ** 2) >= 1.4       # three lines and more
    smallest = dataclasses.replace(SNAP, pin_diameter=SNAP_MIN_DIAMETER)
    g = snap_geometry(smallest)
    assert 2 * np.sqrt(g.radius ** 2 - g.flat ** 2) >= 1.2


@pytest.mark.parametrize("values, match", [
    ({"pin_kind": "snap", "pin_diameter": 2.4},
     r"^fabrication\.pin_diameter: a snap pin \(fabrication\.pin_kind \"snap\"\) of 2\.4 mm "
     r"leaves prongs thinner than 0\.8 mm beside its 1 mm slot; use a pin_diameter of at "
     r"least 2\.6$"),
    ({"pin_kind": "snap", "thickness": 1.5},
     r"^fabrication\.thickness: snap pins \(fabrication\.pin_kind \"snap\"\) through 1\.5 mm "
     r"arms .* bend 6\.\d% to snap, more than the 3% PLA takes; use a thickness of at "
     r"least 2\.5 mm"),
    ({"pin_kind": "snap", "process": "wood"}, r"^fabrication\.pin_kind: snap pins are printed"),
    ({"pin_kind": "snap", "head_diameter": 4.0}, r"^fabrication\.head_diameter:"),
])
def test_a_snap_pin_that_cannot_work_is_refused_up_front_naming_the_key(values, match):
    with pytest.raises(FabricationError, match=match):
        FabricationParams.from_mapping(values)


def test_the_smallest_snap_pin_is_accepted_and_sizing_a_thinner_one_names_the_keys():
    smallest = FabricationParams.from_mapping({"pin_kind": "snap", "pin_diameter": 2.6,
                                               "arm_width": 4.7, "head_diameter": 4.1})
    assert snap_geometry(smallest).wall == pytest.approx(WALL)
    key = r"^fabrication\.pin_diameter: a snap pin \(fabrication\.pin_kind \"snap\"\)"
    with pytest.raises(FabricationError, match=key + r".*at least 2\.6"):
        snap_geometry(FabricationParams(pin_diameter=2.0))


@pytest.fixture(scope="module")
def tong(tmp_path_factory):
    structure = lazy_tong(2)
    out = tmp_path_factory.mktemp("snap-tong")
    return structure, out, fabricate_print(structure, SNAP, out, samples=5)


def test_a_snap_build_has_one_pin_per_joint_and_no_caps(tong):
    structure, out, result = tong
    assert result.success and result.clearance.success
    joints = [f"J{k + 1:03d}" for k in range(structure.topology.connections.shape[0])]
    objects = trimesh.load(str(out / "plate.3mf"), force="scene").geometry
    assert set(objects) == set(structure.topology.ids) | set(joints)
    pin = snap_pin_solid(SNAP)
    for j in joints:
        assert objects[j].is_watertight
        assert objects[j].volume == pytest.approx(pin.volume(), rel=1e-6)
    assert result.pin_volume == pytest.approx(pin.volume(), rel=1e-9)
    step = (out / "assembly.step").read_text()
    assert all(f"'{j}'" in step for j in joints) and "J001C" not in step
    assembly = trimesh.load(str(out / "assembly.stl"))
    g = snap_geometry(SNAP)
    assert assembly.bounds[:, 2] == pytest.approx([-SNAP.head_height, g.tip], abs=1e-5)


def test_the_snap_bom_has_one_line_of_pins_and_no_caps(tong, tmp_path):
    structure, _, result = tong
    bom = write_bom(structure, SNAP, tmp_path, pin_volume=result.pin_volume)
    (line,) = [x for x in bom.lines if x.item == "snap pin"]
    assert line.qty == structure.topology.connections.shape[0] == bom.n_pins
    assert line.note == "one push per joint, no caps" and line.unit == "pcs"
    assert not [x for x in bom.lines if x.item in ("pin", "screw", "nut", "washer")]
    assert "snap pin" in (tmp_path / "bom.csv").read_text()
    assert bom.n_screws == bom.n_nuts == bom.n_washers == 0


def test_the_clearance_check_tests_the_barbs_above_the_top_layer():
    structure = hoberman_ring(12)
    params = FabricationParams(arm_width=5.0, pin_diameter=2.6, head_diameter=4.5,
                               pin_kind="snap")
    plan = plan_pins(structure, params)
    g = snap_geometry(params)
    spacing = 5.4248                          # closest joints, compact (test_clearance)
    (barb,) = [z for z in plan.zones if z[0] >= params.stack_height - 1e-9]
    assert barb.tolist() == pytest.approx([params.stack_height, g.tip, g.barb_radius])
    assert 2 * g.barb_radius < params.head_diameter < spacing
    assert check_clearance(structure, params, samples=5).success
    big = 2.8                                  # barbs 5.6 mm across, over the spacing
    zones = np.array(plan.joint_zones)
    zones[:, 2, 2] = big
    crowded = dataclasses.replace(plan, joint_zones=zones)
    result = check_clearance(structure, params, samples=5, plan=crowded)
    barbs = [c for c in result.collisions if c.kind == "pin-pin"]
    assert len(barbs) == 12 and len(result.collisions) == 12
    assert all(c.depth == pytest.approx(2 * big - spacing, abs=1e-3) for c in barbs)


def test_a_snap_coupon_has_two_bars_and_one_notched_pin_per_hole(tmp_path):
    parts = coupon_parts(SNAP, steps=5, step=0.05)
    assert [p.id for p in parts] == ["coupon", "coupon-2", "snap-0.15", "snap-0.20",
                                     "snap-0.25", "snap-0.30", "snap-0.35"]
    for k, (part, c) in enumerate(zip(parts[2:], (0.15, 0.20, 0.25, 0.30, 0.35))):
        sized = dataclasses.replace(SNAP, hole_clearance=c)
        g = snap_geometry(sized)
        pin = part.solid.transform(np.linalg.inv(snap_print_frame(g))[:3])
        assert pin.genus() == 0 and len(pin.decompose()) == 1
        barb = pin.slice((g.seat + g.land) / 2)
        assert _y_extent(barb) == pytest.approx(SNAP.pin_diameter / 2 + c + 0.4, abs=1e-9)
        # k + 1 notches cut the head's underside into k + 2 pieces
        notched = pin.slice(-SNAP.head_height + NOTCH[2] / 2)
        assert len(notched.decompose()) == k + 2
    result = write_coupon(SNAP, tmp_path)
    names = set(trimesh.load(str(result.files[0]), force="scene").geometry)
    assert names == {p.id for p in parts}
    with pytest.raises(FabricationError, match=r"^steps: a snap-pin coupon"):
        coupon_parts(SNAP, steps=7)


def test_the_commands_take_snap_pins(tmp_path, capsys):
    from scissorfab.cli import main
    from scissorfab.io.structure_file import write_structure

    assert main(["coupon", "--out", str(tmp_path / "coupon"), "--pin-kind", "snap"]) == 0
    assert capsys.readouterr().out.startswith("coupon: snap pins 3 mm")
    path = write_structure(lazy_tong(2), tmp_path / "tong.json")
    assert main(["fabricate", str(path), "--out", str(tmp_path / "out"), "--pin-kind", "snap",
                 "--samples", "3"]) == 0
    out = capsys.readouterr().out
    assert "4 joints (snap pins)" in out and "one push per joint, no caps" in out
    bom = (tmp_path / "out" / "bom.csv").read_text()
    assert "snap pin" in bom and f"4 pins of {snap_pin_solid(SNAP).volume():.4g} mm3" in bom
