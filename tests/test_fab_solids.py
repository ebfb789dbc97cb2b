"""Printed arm solids, pins and hardware (issue 5 items 1-3)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.model.structure import Arm, Topology
from scissorfab.errors import Code, FabricationError
from scissorfab.fab.clearance import segment_distances
from scissorfab.fab.printed.coupon import coupon_parts
from scissorfab.fab.printed.mesh_export import to_trimesh
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.pins import joint_parts, pin_solids, plan_pins
from scissorfab.fab.solids import arm_solid, build_arms, circle_segments

PLAIN = FabricationParams(engrave_depth=0.0)


def analytic_area(arm: Arm, params: FabricationParams) -> float:
    """Union of the two stadiums about the beams, less three holes (mm^2).

    Two strips 2h wide along the beams, a half disc at each far end, the outer sector of
    angle tau = pi - phi at o, less the kite where the strips overlap inside the bend,
    h^2 tan(tau / 2).
    """
    h = params.arm_width / 2
    tau = math.pi - arm.phi
    r = params.hole_diameter / 2
    return (2 * h * (arm.b_l + arm.b_r) + math.pi * h * h + h * h * tau / 2
            - h * h * math.tan(tau / 2) - 3 * math.pi * r * r)


def mid_slice_loops(solid, thickness):
    mesh = to_trimesh(solid)
    section = mesh.section(plane_origin=[0, 0, thickness / 2], plane_normal=[0, 0, 1])
    return [np.asarray(loop)[:, :2] for loop in section.discrete]


def hole_radii(loop, centre):
    """Inscribed radius (nearest edge) and circumradius (farthest vertex) about centre."""
    a, b = loop, np.roll(loop, -1, axis=0)
    c = np.broadcast_to(np.asarray(centre, dtype=float), a.shape)
    inner = segment_distances(c, c, a, b).min()
    return float(inner), float(np.hypot(*(loop - centre).T).max())


@pytest.mark.parametrize("structure", [hoberman_ring(12), lazy_tong(3)],
                         ids=["bent", "straight"])
def test_arm_solids_are_watertight_with_three_holes(structure):
    for part in build_arms(structure, FabricationParams()):
        assert part.solid.genus() == 3, part.id
        mesh = to_trimesh(part.solid)
        assert mesh.is_watertight and mesh.is_winding_consistent, part.id
        assert mesh.volume > 0
        assert part.label == part.id            # the id was engraved


@settings(max_examples=25, deadline=None)
@given(b_l=st.floats(12, 60), b_r=st.floats(12, 60), phi=st.floats(math.radians(110), math.pi),
       heading=st.floats(-math.pi, math.pi), bend=st.sampled_from([1, -1]),
       width=st.floats(5.2, 9.0))
def test_arm_volume_is_within_one_percent_of_the_analytic_value(b_l, b_r, phi, heading, bend,
                                                                width):
    arm = Arm.from_beams(b_l, phi, b_r, heading=heading, bend=bend)
    params = replace(PLAIN, arm_width=width)
    solid, _, _ = arm_solid(arm.pins, params)
    exact = analytic_area(arm, params) * params.thickness
    # inscribed outer arcs and circumscribed holes: never more than the exact solid
    assert solid.volume() <= exact * (1 + 1e-9)
    assert solid.volume() == pytest.approx(exact, rel=0.01)
    assert solid.genus() == 3


def test_engraving_removes_its_text_area_to_its_depth_and_keeps_the_genus():
    structure = hoberman_ring(12)
    pins = structure.pins[0]
    params = FabricationParams(engrave_depth=0.4)
    plain, text0, _ = arm_solid(pins, PLAIN, label="S01U01A1")
    engraved, text, _ = arm_solid(pins, params, label="S01U01A1")
    assert text0 == "" and text == "S01U01A1"
    removed = plain.volume() - engraved.volume()
    top = engraved.slice(params.thickness - 0.2).area()      # inside the engraving
    below = engraved.slice(params.thickness - 0.6).area()    # under it
    assert removed == pytest.approx((below - top) * 0.4, rel=1e-6)
    assert removed > 1.0                                     # several mm^2 of strokes
    assert engraved.genus() == 3


def test_an_id_too_long_for_a_short_beam_is_left_off():
    arm = Arm.from_beams(9.0, math.pi, 9.0)
    solid, text, _ = arm_solid(arm.pins, FabricationParams(), label="S01U01A1")
    assert text == "" and solid.genus() == 3


@pytest.mark.parametrize("clearance", [0.0, 0.25])
def test_hole_diameters_on_a_mid_thickness_slice(clearance):
    structure = hoberman_ring(12)
    params = FabricationParams(hole_clearance=clearance)
    solid, _, _ = arm_solid(structure.pins[3], params, label="S01U02A2")
    loops = mid_slice_loops(solid, params.thickness)
    assert len(loops) == 4                                   # outline and three holes
    r = params.pin_diameter / 2 + clearance
    n = circle_segments(r)
    for centre in structure.pins[3]:
        loop = min(loops, key=lambda lp: np.hypot(*(lp.mean(axis=0) - centre)))
        inner, outer = hole_radii(loop, centre)
        # the polygon's inscribed circle is the hole: a pin of pin_diameter turns in it
        # with hole_clearance all round
        assert inner == pytest.approx(r, abs=1e-6)
        assert outer == pytest.approx(r / math.cos(math.pi / n), abs=1e-6)


def test_coupon_holes_step_by_the_clearance_step_and_are_labelled():
    params = FabricationParams(hole_clearance=0.25)
    bar, pin, cap = coupon_parts(params, steps=5, step=0.05)
    assert bar.label == "0.15 0.20 0.25 0.30 0.35"
    loops = mid_slice_loops(bar.solid, params.thickness)
    holes = sorted((lp for lp in loops if np.ptp(lp[:, 0]) < 5), key=lambda lp: lp[:, 0].mean())
    assert len(holes) == 5 and bar.solid.genus() == 5
    for loop, c in zip(holes, (0.15, 0.20, 0.25, 0.30, 0.35)):
        inner, _ = hole_radii(loop, (loop.min(axis=0) + loop.max(axis=0)) / 2)
        assert inner == pytest.approx(params.pin_diameter / 2 + c, abs=1e-3)
    assert pin.solid.genus() == 0 and cap.solid.genus() == 1


def test_top_layer_sits_above_the_bottom_layer_with_the_gap_between():
    structure = lazy_tong(3)
    params = FabricationParams(layer_gap=0.3, thickness=3.0)
    arms = build_arms(structure, params)
    boxes = {p.id: p.placed().bounding_box() for p in arms}
    top = [boxes[i] for i, s in zip(structure.topology.ids, structure.topology.arm_side) if s == 1]
    bottom = [boxes[i] for i, s in zip(structure.topology.ids, structure.topology.arm_side)
              if s == 2]
    assert min(b[2] for b in top) == pytest.approx(3.3)
    assert max(b[5] for b in top) == pytest.approx(6.3)
    assert min(b[2] for b in bottom) == pytest.approx(0.0)
    assert max(b[5] for b in bottom) == pytest.approx(3.0)
    # placed arms lie where the structure puts them, whichever face was printed up
    for part, pins in zip(arms, structure.pins):
        x0, y0, _, x1, y1, _ = part.placed().bounding_box()
        assert x0 <= pins[:, 0].min() and x1 >= pins[:, 0].max()
        assert y0 <= pins[:, 1].min() and y1 >= pins[:, 1].max()
    # pin heads below the bottom layer, caps above the top one
    for part in joint_parts(plan_pins(structure, params), params):
        z0, z1 = part.placed().bounding_box()[2], part.placed().bounding_box()[5]
        if part.kind == "pin":
            assert (z0, z1) == pytest.approx((-params.head_height, 6.3 + params.head_height))
        else:
            assert (z0, z1) == pytest.approx((6.3, 6.3 + params.head_height))


def test_every_joint_of_a_chain_joins_a_top_and_a_bottom_arm():
    structure = hoberman_ring(12)
    plan = plan_pins(structure, FabricationParams())
    assert plan.ok and plan.n_joints == len(structure.topology.connections)
    assert (structure.topology.arm_side[plan.top] == 1).all()
    assert (structure.topology.arm_side[plan.bottom] == 2).all()


def _rewired(structure, connections):
    top = structure.topology
    topo = Topology(top.n_arms, connections, top.closed, top.anchor, top.envelope, top.units,
                    top.arm_segment, top.arm_unit, top.arm_side, top.ids)
    return replace(structure, topology=topo)


def test_a_joint_of_two_top_arms_and_a_pin_in_two_joints_are_reported():
    structure = lazy_tong(3)
    conn = structure.topology.connections.copy()
    ids = structure.topology.ids
    # unit 0's A1.r joined to unit 1's A1.l (both top) instead of A2.l
    k = int(np.flatnonzero(conn[:, 0] == 2)[0])
    conn[k, 1] = 3 * 2 + 0
    conn = np.vstack([conn, [[3 * 1 + 0, 3 * 4 + 1]]])      # unit 2's A1.o used again
    plan = plan_pins(_rewired(structure, conn), FabricationParams())
    assert not plan.ok
    assert any(f"J{k + 1:03d}" in p and "two top-layer arms" in p for p in plan.problems)
    assert any(p.startswith(f"pin {ids[4]}.o is in 2 joints") for p in plan.problems)
    assert {p.code for p in plan.problems} == {Code.JOINT}
    assert plan.bottom[k] == -1


def test_m3_screw_length_follows_the_stack_height():
    structure = lazy_tong(2)
    for thickness, length in ((3.0, 12.0), (5.0, 16.0)):
        params = FabricationParams(pin_kind="m3", thickness=thickness)
        plan = plan_pins(structure, params)
        assert plan.screw_length == length
        parts = joint_parts(plan, params)
        assert {p.kind for p in parts} == {"screw", "washer", "nut"}
        assert not any(p.printed for p in parts)
        stack = params.stack_height
        screws = [p for p in parts if p.kind == "screw"]
        z0, z1 = screws[0].placed().bounding_box()[2], screws[0].placed().bounding_box()[5]
        assert z1 == pytest.approx(stack + 0.5 + 3.0)         # washer and head on top
        assert z0 == pytest.approx(stack + 0.5 - length)
        # the shank reaches through the washer and the whole lock nut below
        assert z0 <= -0.5 - 4.0


def test_printed_pin_spans_the_stack_and_fits_its_hole():
    params = FabricationParams()
    solids = pin_solids(params)
    pin, cap = solids["pin"], solids["cap"]
    assert pin.bounding_box()[5] == pytest.approx(params.stack_height + 2 * params.head_height)
    mid = pin.slice(params.head_height + params.stack_height / 2)
    radius = math.sqrt(mid.area() / math.pi)
    assert radius <= params.pin_diameter / 2 < params.hole_diameter / 2
    assert cap.genus() == 1 and pin.genus() == 0


def test_a_beam_too_short_for_its_holes_is_refused_naming_the_arm():
    structure = lazy_tong(2)
    pins = structure.pins.copy()
    pins[0, 0] = pins[0, 1] + (pins[0, 0] - pins[0, 1]) * 0.1      # a 3 mm beam
    short = structure.with_pins(pins)
    with pytest.raises(FabricationError, match=r"beam o-l of arm S01U01A1 is 3 mm"):
        build_arms(short, FabricationParams())


@pytest.mark.parametrize("values, key", [
    ({"arm_width": 4.0}, "pin_diameter"),
    ({"head_diameter": 4.0}, "head_diameter"),
    ({"pin_kind": "m3", "pin_diameter": 4.0, "arm_width": 8.0}, "pin_diameter"),
    ({"engrave_depth": 2.0}, "engrave_depth"),
])
def test_parameters_that_cannot_work_are_refused_with_their_key(values, key):
    with pytest.raises(FabricationError, match=rf"^fabrication\.{key}:"):
        FabricationParams.from_mapping(values)


def test_sizes_that_meet_a_rule_exactly_in_decimal_millimetres_are_accepted():
    # 2 mm pin + 2 x 0.1 mm play + 2 x 0.8 mm walls is 3.8 mm, though 2.2 + 1.6 > 3.8 in
    # binary floating point.
    exact = FabricationParams.from_mapping({"arm_width": 3.8, "pin_diameter": 2.0,
                                            "hole_clearance": 0.1, "head_diameter": 3.2})
    assert exact.problems() == []
    with pytest.raises(FabricationError, match=r"^fabrication\.pin_diameter:"):
        FabricationParams.from_mapping({"arm_width": 3.79, "pin_diameter": 2.0,
                                        "hole_clearance": 0.1})
