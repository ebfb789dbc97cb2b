"""Cut-list grouping on structures with known repeats, and BOM counts against the file."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scissorfab.core.model.assembly import assemble
from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.errors import FabricationError
from scissorfab.fab.bom import arm_areas, write_bom
from scissorfab.fab.cutlist import arm_signatures, group_parts, write_cutlist
from scissorfab.fab.hardware import M3_LENGTHS
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.wood.wood import write_wood_outputs
from scissorfab.io.structure_file import read_structure

WOOD = dict(process="wood", material="birch plywood", density=0.68)


def tapered_tong(lines, *, span=40.0):
    """Open tong of straight arms whose unit lines (vertical, centred on y = 0) have the
    given lengths; unit i joins line i to line i + 1 over ``span`` mm.

    The arms of a unit are mirror images, crossing where they divide each other in the
    ratio of the two lines. A unit from a to b and one from b to a have the same arms
    reversed end for end.
    """
    lines = np.asarray(lines, float)
    units = []
    for i in range(len(lines) - 1):
        x0, a, b = i * span, lines[i] / 2, lines[i + 1] / 2
        t = a / (a + b)
        o = [x0 + t * span, 0.0]
        units.append([[[x0, a], o, [x0 + span, -b]], [[x0, -a], o, [x0 + span, b]]])
    t1 = [[0.0, lines[0] / 4], [0.0, -lines[0] / 4]]
    return assemble([np.array(units)], closed=False, anchor_t1=t1)


def _csv_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_lazy_tong_arm_is_one_part(tmp_path):
    tong = lazy_tong(8)
    groups = group_parts(tong)
    assert groups.n_distinct == 1 and groups.parts[0].qty == 16
    write_cutlist(groups, FabricationParams(**WOOD), tmp_path, name="tong")
    rows = _csv_rows(tmp_path / "cutlist.csv")
    assert len(rows) == 1
    row = rows[0]
    assert (row["part"], row["qty"], row["L_mm"], row["W_mm"], row["T_mm"]) == (
        "P1", "16", "66.00", "6.00", "3.00")
    assert row["holes_from_end_mm"] == "3.00 / 33.00 / 63.00"
    assert row["material"] == "birch plywood"
    assert sorted(row["arms"].split()) == sorted(tong.topology.ids)
    md = (tmp_path / "cutlist.md").read_text()
    assert "16 arms in **1 distinct part**" in md and "| P1 | 16 | 66.00 × 6.00 × 3.00 |" in md


def test_an_arm_and_its_reverse_are_one_part():
    ring = hoberman_ring(12, straight=True)
    b = ring.beam_lengths
    # A1 runs outer pin -> inner pin and A2 inner -> outer: the same bar turned round.
    assert b[0, 0] != pytest.approx(b[0, 1], abs=1.0)
    assert np.allclose(b[0], b[1][::-1])
    groups = group_parts(ring)
    assert groups.n_distinct == 1 and groups.parts[0].qty == 24


def test_tapered_tong_has_one_part_per_distinct_pair_of_lines():
    tong = tapered_tong([40, 35, 30, 25])
    groups = group_parts(tong)
    assert groups.n_distinct == 3
    assert [p.qty for p in groups.parts] == [2, 2, 2]
    assert all(len(set(groups.part_of[2 * u: 2 * u + 2])) == 1 for u in range(3))
    # 40->30 and 30->40 are the same arms reversed: four units, one part.
    zigzag = group_parts(tapered_tong([40, 30, 40, 30, 40]))
    assert zigzag.n_distinct == 1 and zigzag.parts[0].qty == 8


def test_grouping_tolerance_default_is_a_tenth_of_a_millimetre(tmp_path):
    tong = lazy_tong(4)
    pins = tong.pins.copy()
    l, r = pins[3, 0], pins[3, 2]
    axis = (r - l) / np.hypot(*(r - l))
    near = pins.copy()
    near[3, 2] = r + 0.05 * axis  # 0.05 mm longer: same part
    far = pins.copy()
    far[3, 2] = r + 0.25 * axis   # 0.25 mm longer: a part of its own
    assert group_parts(tong.with_pins(near)).n_distinct == 1
    g = group_parts(tong.with_pins(far))
    assert g.n_distinct == 2
    assert sorted(p.qty for p in g.parts) == [1, 7]
    assert g.parts[g.part_of[3]].ids == (tong.topology.ids[3],)
    assert group_parts(tong.with_pins(far), tol=0.3).n_distinct == 1
    write_wood_outputs(tong.with_pins(far), FabricationParams(**WOOD), tmp_path, name="x")
    assert "8 arms in **2 distinct parts**" in (tmp_path / "cutlist.md").read_text()
    assert [r["qty"] for r in _csv_rows(tmp_path / "cutlist.csv")] == ["7", "1"]


@settings(max_examples=40, deadline=None)
@given(noise=st.lists(st.floats(-0.3, 0.3), min_size=24, max_size=24),
       tol=st.sampled_from([0.05, 0.1, 0.2]))
def test_every_member_is_within_tol_of_its_row_and_rows_are_apart(noise, tol):
    tong = lazy_tong(6)
    pins = tong.pins.copy()
    l, r = pins[:, 0], pins[:, 2]
    axis = (r - l) / np.linalg.norm(r - l, axis=1)[:, None]
    n = np.array(noise).reshape(12, 2)
    pins[:, 0] -= n[:, :1] * axis
    pins[:, 2] += n[:, 1:] * axis
    s = tong.with_pins(pins)
    groups = group_parts(s, tol=tol)
    sig = arm_signatures(s.pins)
    assert sum(p.qty for p in groups.parts) == s.n_arms
    reps = []
    for p in groups.parts:
        rep = np.array([*p.beams, p.chord])
        assert np.all(np.abs(sig[p.arms] - rep) <= tol + 1e-12)
        reps.append(rep)
    reps = np.array(reps)
    for i in range(len(reps)):
        for j in range(i):
            assert np.max(np.abs(reps[i] - reps[j])) > tol


def _file_counts(path):
    data = json.loads(path.read_text())
    conns = data["connections"]
    revolute = sum(1 for a, b in conns if a[1] == "o" and b[1] == "o")
    return len(data["arms"]), len(conns), revolute


def _bom_csv(path):
    rows = _csv_rows(path)
    return {(r["item"], r["size"]): r for r in rows}, rows


def test_wood_bom_with_m3_hardware_agrees_with_the_structure_file(tmp_path, repo_root):
    path = repo_root / "designs" / "lazy-tong.structure.json"
    n_arms, n_conn, n_rev = _file_counts(path)
    structure = read_structure(path)
    params = FabricationParams.from_mapping({"process": "wood", "pin_kind": "m3"})
    bom = write_bom(structure, params, tmp_path, name="lazy-tong")
    assert (bom.n_arms, bom.n_joints, bom.n_revolute) == (n_arms, n_conn, n_rev)
    assert sum(q for _, q in bom.parts) == n_arms
    assert (bom.n_screws, bom.n_nuts, bom.n_washers, bom.n_pins) == (n_conn, n_conn,
                                                                      2 * n_conn, 0)
    # Shortest standard length covering stack + 2 washers (0.5) + lock nut (4.0).
    need = params.stack_height + 2 * 0.5 + 4.0
    length = bom.hardware.screw_length
    assert length in M3_LENGTHS and length >= need
    assert all(x < need for x in M3_LENGTHS if x < length)
    by_item, rows = _bom_csv(tmp_path / "bom.csv")
    qty = {r["item"]: r["qty"] for r in rows}
    assert qty["screw"] == str(n_conn) and qty["nut"] == str(n_conn)
    assert qty["washer"] == str(2 * n_conn) and qty["joints"] == str(n_conn)
    assert qty["arms"] == str(n_arms)
    assert f"M3 x {length:g}" in bom.table and "joints" in bom.table
    assert (tmp_path / "bom.md").read_text().count("| arm P") == bom.n_distinct_arms


def test_wood_bom_material_is_the_stock_of_its_bars(tmp_path):
    tong = tapered_tong([40, 35, 30, 25])
    params = FabricationParams(**WOOD, kerf=0.25)
    bom = write_bom(tong, params, tmp_path)
    chords = np.linalg.norm(tong.pins[:, 2] - tong.pins[:, 0], axis=1)
    w, t = params.arm_width, params.thickness
    assert bom.stock_length_mm == pytest.approx(np.sum(chords + w + params.kerf))
    face = chords * w + np.pi * (w / 2) ** 2 - 3 * np.pi * (params.hole_diameter / 2) ** 2
    assert bom.volume_mm3 == pytest.approx(face.sum() * t, rel=1e-12)
    assert bom.mass_g == pytest.approx(bom.volume_mm3 / 1000 * 0.68)
    assert bom.n_sheets == 1 and bom.n_distinct_arms == 3
    square = write_bom(tong, FabricationParams(**WOOD, square_ends=True), tmp_path / "sq")
    assert square.volume_mm3 - bom.volume_mm3 == pytest.approx(
        tong.n_arms * (w * w - np.pi * (w / 2) ** 2) * t)


def test_print_bom_of_the_bent_ring_counts_printed_pins(tmp_path, repo_root):
    path = repo_root / "designs" / "hoberman-ring.structure.json"
    n_arms, n_conn, n_rev = _file_counts(path)
    ring = read_structure(path)
    params = FabricationParams()
    bom = write_bom(ring, params, tmp_path)
    assert (bom.process, bom.n_arms, bom.n_joints, bom.n_revolute) == ("print", n_arms,
                                                                         n_conn, n_rev)
    assert (bom.n_pins, bom.n_screws, bom.n_nuts, bom.n_washers) == (n_conn, 0, 0, 0)
    assert bom.stock_length_mm is None and bom.n_sheets is None
    assert bom.mass_g == pytest.approx(bom.volume_mm3 / 1000 * params.density)
    arms = arm_areas(ring.pins, params).sum() * params.thickness
    pin = (np.pi * 1.5 ** 2 * params.stack_height
           + 2 * np.pi * (params.head_diameter / 2) ** 2 * params.head_height)
    assert bom.volume_mm3 == pytest.approx(arms + n_conn * pin, rel=1e-12)
    with_pins = write_bom(ring, params, tmp_path / "p", pin_volume=80.0)
    assert with_pins.volume_mm3 == pytest.approx(arms + 80.0 * n_conn, rel=1e-12)
    wood = write_bom(read_structure(path.parent / "lazy-tong.structure.json"),
                     FabricationParams(**WOOD), tmp_path / "w")
    assert wood.volume_mm3 == pytest.approx(
        arm_areas(lazy_tong(8).pins, FabricationParams(**WOOD)).sum() * 3.0)


def _manifold_face(pins, w, segments=2048):
    import manifold3d as m3d

    def disc(p):
        return m3d.CrossSection.circle(w, segments).translate((float(p[0]), float(p[1])))
    a, b, c = (disc(p) for p in pins)
    return (m3d.CrossSection.batch_hull([a, b]) + m3d.CrossSection.batch_hull([b, c])).area()


@settings(max_examples=30, deadline=None)
@given(b_l=st.floats(8.0, 60.0), b_r=st.floats(8.0, 60.0), phi=st.floats(0.3, np.pi),
       heading=st.floats(0, 2 * np.pi), flip=st.booleans())
def test_bent_arm_area_matches_a_manifold_union_of_hulls(b_l, b_r, phi, heading, flip):
    params = FabricationParams()
    w = params.arm_width / 2
    turn = -phi if flip else phi
    o = np.array([5.0, -3.0])
    l = o + b_l * np.array([np.cos(heading), np.sin(heading)])
    r = o + b_r * np.array([np.cos(heading + turn), np.sin(heading + turn)])
    pins = np.array([[l, o, r]])
    holes = 3 * np.pi * (params.hole_diameter / 2) ** 2
    want = _manifold_face(pins[0], w) - holes
    assert arm_areas(pins, params)[0] == pytest.approx(want, rel=2e-5)


def test_wood_bom_refuses_bent_arms(tmp_path):
    with pytest.raises(FabricationError, match="straight_arms = true"):
        write_bom(hoberman_ring(12), FabricationParams(**WOOD), tmp_path)


def test_m3_hardware_needs_a_3_mm_pin(tmp_path):
    with pytest.raises(FabricationError, match="pin_diameter"):
        write_bom(lazy_tong(3), FabricationParams(pin_kind="m3", pin_diameter=4.0,
                                                  arm_width=8.0), tmp_path)


def test_wood_parameters_default_to_plywood_and_refuse_merging_cuts():
    p = FabricationParams.from_mapping({"process": "wood"})
    assert (p.material, p.density) == ("birch plywood", 0.68)
    assert FabricationParams.from_mapping({"process": "print"}).material == "PLA"
    with pytest.raises(FabricationError, match="spacing"):
        FabricationParams.from_mapping({"process": "wood", "spacing": 0.1, "kerf": 0.2})


def test_printed_pin_volume_matches_the_print_solids_of_one_joint():
    from scissorfab.fab import pins
    from scissorfab.fab.bom import printed_pin_volume

    params = FabricationParams()
    solids = pins.pin_solids(params)
    # Polygonal circles and the shaft tip's chamfer make the solids a little smaller.
    assert sum(m.volume() for m in solids.values()) == pytest.approx(
        printed_pin_volume(params), rel=0.02)


def test_user_text_in_csv_and_markdown_cannot_run_or_break_the_table(tmp_path):
    """A material named like a formula is text in every CSV; a '|' stays inside its cell."""
    import csv as csv_module

    from scissorfab.core.model.examples import lazy_tong
    from scissorfab.fab.bom import write_bom
    from scissorfab.fab.cutlist import group_parts, write_cutlist
    from scissorfab.fab.params import FabricationParams

    structure = lazy_tong(3)
    params = FabricationParams(process="wood", material="=HYPERLINK(\"x\")|oak")
    bom = write_bom(structure, params, tmp_path, name="tong")
    write_cutlist(group_parts(structure), params, tmp_path, name="tong")
    for name in ("bom.csv", "cutlist.csv"):
        cells = [c for row in csv_module.reader((tmp_path / name).read_text().splitlines())
                 for c in row]
        assert not [c for c in cells if c.startswith(("=", "+", "@"))], name
        assert any(c.startswith("'=HYPERLINK") or "=HYPERLINK" in c for c in cells), name
    for name in ("bom.md", "cutlist.md"):
        rows = [ln for ln in (tmp_path / name).read_text().splitlines() if ln.startswith("|")]
        widths = {len(ln.replace("\\|", "").split("|")) for ln in rows}
        assert len(widths) == 1, (name, widths)       # every row has the header's cells
    assert bom.paths


@pytest.mark.parametrize("material", ["birch\nplywood", "x" * 61, ""])
def test_a_material_that_is_not_one_short_line_is_refused(material):
    from scissorfab.errors import FabricationError
    from scissorfab.fab.params import FabricationParams

    with pytest.raises(FabricationError, match="material"):
        FabricationParams.from_mapping({"material": material})


def test_the_thickness_is_said_once_and_a_cut_list_of_distinct_arms_says_so(tmp_path):
    from dataclasses import replace

    import ezdxf

    from scissorfab.core.model.examples import lazy_tong
    from scissorfab.fab.cutlist import group_parts
    from scissorfab.fab.params import FabricationParams
    from scissorfab.fab.wood.wood import write_wood_outputs

    params = FabricationParams(process="wood", material="birch plywood 6 mm", thickness=6.0,
                               arm_width=20.0, pin_diameter=6.0, head_diameter=9.0)
    assert params.stock == "birch plywood 6 mm"
    assert replace(params, material="oak").stock == "oak 6 mm"
    tong = lazy_tong(2)
    pins = tong.pins.copy()
    # Lengthen every arm's right beam by its own amount (the left pins, the anchor's, stay):
    # no two arms alike.
    k = np.arange(len(pins))[:, None]
    pins[:, 2] = pins[:, 1] + (pins[:, 2] - pins[:, 1]) * (1 + 0.05 * k)
    distinct = replace(tong, pins=pins)
    groups = group_parts(distinct)
    assert groups.n_distinct == groups.n_arms
    write_wood_outputs(distinct, params, tmp_path, name="tong")
    text = (tmp_path / "cutlist.md").read_text()
    assert "no two arms are alike" in text and "instead of" not in text
    assert "birch plywood 6 mm." in text and "6 mm 6 mm" not in text
    titles = [e.dxf.text for e in ezdxf.readfile(tmp_path / "cutlist.dxf").modelspace()
              if e.dxftype() == "TEXT"]
    assert any("birch plywood 6 mm, sheet" in t for t in titles)
    assert not any("6 mm 6 mm" in t for t in titles)
