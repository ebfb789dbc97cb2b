"""Every printed arm is identifiable: its id, its part name or a tally (issue 20 item 2)."""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import numpy as np
import pytest

from scissorfab.core.model.examples import lazy_tong
from scissorfab.core.model.structure import Arm
from scissorfab.fab.bom import write_bom
from scissorfab.fab.cells import compact_ids
from scissorfab.fab.clearance import segment_distances
from scissorfab.fab.cutlist import group_parts
from scissorfab.fab.marks import (BAR_WIDTH, DOT, MIN_MARK_HEIGHT, Mark, choose_mark,
                                  code_counts, mark_polygons, plan_marks)
from scissorfab.fab.params import WALL, FabricationParams
from scissorfab.fab.solids import (arm_footprint, build_arms, marked_arm, unmarked_warnings)
from scissorfab.fab.wood.wood import write_wood_outputs
from test_cutlist_bom import tapered_tong

PRINT = FabricationParams()
PLAIN = FabricationParams(engrave_depth=0.0)


def three_kinds():
    """Six arms in three parts: long ones carry their id, middling ones P2, short ones a
    tally of 3 (P3)."""
    return tapered_tong([30, 20, 12, 8], span=12)


def expand(cell: str) -> list:
    """Inverse of compact_ids: ``S01U02A1/2`` -> S01U02A1, S01U02A2."""
    out = []
    for run in cell.split():
        head, *tails = run.split("/")
        out += [head] + [head[:-1] + t for t in tails]
    return out


def shoelace(p) -> float:
    q = np.roll(p, -1, axis=0)
    return float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]) / 2)


def clearance_to_holes(polygons, pins) -> float:
    """Least distance from a pin centre to the pocket polygons' edges (mm)."""
    best = math.inf
    for poly in polygons:
        a, b = poly, np.roll(poly, -1, axis=0)
        for c in np.asarray(pins):
            cc = np.broadcast_to(c, a.shape)
            best = min(best, float(segment_distances(cc, cc, a, b).min()))
    return best


def test_every_arm_of_a_small_print_is_marked_and_its_mark_is_cut_into_the_top():
    structure = three_kinds()
    arms = build_arms(structure, PRINT)
    plain = build_arms(structure, PLAIN)
    assert [p.mark.kind for p in arms] == ["id", "id", "part", "part", "code", "code"]
    assert [p.part for p in arms] == ["P1", "P1", "P2", "P2", "P3", "P3"]
    for p, q in zip(arms, plain):
        removed = q.volume - p.volume
        top = p.solid.slice(PRINT.thickness - 0.1).area()
        below = p.solid.slice(PRINT.thickness - PRINT.engrave_depth - 0.1).area()
        assert removed == pytest.approx((below - top) * PRINT.engrave_depth, rel=1e-6), p.id
        assert removed > 1.0, p.id                     # at least a dimple's worth
        assert p.solid.genus() == 3 and p.solid.status().name == "NoError", p.id
    assert unmarked_warnings(arms) == []
    assert [p.label for p in arms] == ["S01U01A1", "S01U01A2", "P2", "P2", "", ""]


@pytest.mark.parametrize("k", range(6))
def test_no_mark_reaches_into_a_hole_or_its_wall(k):
    structure = three_kinds()
    pins = structure.pins[k]
    mark = choose_mark(pins, structure.topology.ids[k], f"P{k // 2 + 1}", PRINT)
    polygons, _ = mark_polygons(pins, mark, PRINT)
    assert polygons
    keep = PRINT.hole_diameter / 2 + WALL
    assert clearance_to_holes(polygons, pins) >= keep - 1e-9
    footprint = arm_footprint(pins, PRINT)
    import manifold3d as m3d
    assert (m3d.CrossSection(polygons) - footprint).is_empty()


def test_a_short_arm_carries_its_part_name_at_least_3_mm_tall():
    arm = Arm.from_beams(12.5, math.pi, 13.4)        # the default design's P2
    solid, mark, _ = marked_arm(arm.pins, PRINT, ident="S01U02A1", part="P2")
    assert mark.kind == "part" and mark.text == "P2"
    assert mark.height >= MIN_MARK_HEIGHT
    plain, none, _ = marked_arm(arm.pins, PLAIN, ident="S01U02A1", part="P2")
    assert not none.marked and none.reason == "engrave_depth is 0"
    assert solid.volume() < plain.volume()


@pytest.mark.parametrize("number", [1, 2, 3, 5, 7, 12])
def test_a_tally_has_a_bar_per_five_and_a_dimple_per_one(number):
    arm = Arm.from_beams(11.0, math.pi, 11.0)
    mark = Mark("code", f"P{number}")
    polygons, _ = mark_polygons(arm.pins, mark, PRINT)
    areas = sorted(abs(shoelace(p)) for p in polygons)
    bars, dots = code_counts(number)
    assert (bars, dots) == divmod(number, 5)
    assert len(polygons) == bars + dots
    dot_area = DOT ** 2 / 4 * 16 * math.sin(2 * math.pi / 16) / 2
    bar_area = BAR_WIDTH * PRINT.arm_width / 2
    assert areas == pytest.approx([dot_area] * dots + [bar_area] * bars)
    text = mark.describe()
    assert (f"{bars} bar" in text) == bool(bars) and (f"{dots} dimple" in text) == bool(dots)


def test_an_arm_too_short_for_any_mark_is_named_with_the_reason():
    structure = tapered_tong([12, 9, 7], span=7.5)
    arms = build_arms(structure, PRINT)
    assert [p.mark.kind for p in arms] == ["code", "code", "none", "none"]
    (warning,) = unmarked_warnings(arms)
    assert warning.startswith("marking: 2 arm(s) carry neither")
    assert "S01U02A1 P2, S01U02A2 P2" in warning
    assert "1.07 mm of its longer beam lies between the hole walls" in warning
    assert "needs 1.20 mm" in warning


def test_bom_lists_every_arm_once_under_its_part_with_its_mark(tmp_path):
    structure = three_kinds()
    bom = write_bom(structure, PRINT, tmp_path)
    with open(tmp_path / "bom.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["item"].startswith("arm ")]
    listed = [i for r in rows for i in r["arms"].split()]
    assert sorted(listed) == sorted(structure.topology.ids)       # each exactly once
    assert all(int(r["qty"]) == len(r["arms"].split()) for r in rows)
    assert [r["mark"] for r in rows] == ["id engraved", "P2 engraved", "3 dimples (P3)"]
    md_rows = [ln.split(" | ") for ln in (tmp_path / "bom.md").read_text().splitlines()
               if ln.startswith("| arm P")]
    md_ids = [i for cells in md_rows for i in expand(cells[-1].rstrip(" |"))]
    assert sorted(md_ids) == sorted(structure.topology.ids)
    assert [int(c[2]) for c in md_rows] == [2, 2, 2]
    assert dict(bom.part_arms) == {r["item"][4:]: tuple(r["arms"].split()) for r in rows}
    assert "S01U01A1/2" in bom.table                 # the printed bill lists them too


def test_wood_cut_list_and_bom_agree_on_every_parts_arms(tmp_path):
    structure = tapered_tong([40, 35, 30, 25, 20, 15])
    params = FabricationParams(process="wood")
    write_bom(structure, params, tmp_path)
    write_wood_outputs(structure, params, tmp_path)
    with open(tmp_path / "bom.csv", newline="") as fh:
        bom = {r["item"][4:]: r for r in csv.DictReader(fh) if r["item"].startswith("arm ")}
    with open(tmp_path / "cutlist.csv", newline="") as fh:
        cut = {r["part"]: r for r in csv.DictReader(fh)}
    assert {k: v["arms"] for k, v in bom.items()} == {k: v["arms"] for k, v in cut.items()}
    assert {k: v["qty"] for k, v in bom.items()} == {k: v["qty"] for k, v in cut.items()}
    md = [ln for ln in (tmp_path / "cutlist.md").read_text().splitlines()
          if ln.startswith("| P")]
    shown = [i for ln in md for i in expand(ln.rstrip(" |").rsplit(" | ", 1)[1])]
    assert sorted(shown) == sorted(structure.topology.ids)


def test_compact_ids_merge_runs_that_differ_in_the_last_character_only():
    ids = ["S01U02A1", "S01U02A2", "S01U05A1", "X", "Y", "S01U10A1", "S01U10A2", "S01U10A3"]
    assert compact_ids(ids) == "S01U02A1/2 S01U05A1 X Y S01U10A1/2/3"
    assert expand(compact_ids(ids)) == ids


def test_the_bills_parts_are_the_parts_the_arms_are_marked_with():
    structure = lazy_tong(3)
    groups = group_parts(structure)
    short = replace(PRINT, arm_width=6.0)
    marks = plan_marks(structure, short, groups)
    assert len(marks) == structure.n_arms and all(m.marked for m in marks)
    names = [p.part for p in build_arms(structure, short)]
    assert names == [groups.parts[g].name for g in groups.part_of]


def test_marks_of_random_arms_stay_inside_the_arm_and_clear_of_every_hole_wall():
    import manifold3d as m3d

    rng = np.random.default_rng(20)
    keep = PRINT.hole_diameter / 2 + WALL
    kinds = set()
    for _ in range(80):
        b_l, b_r = rng.uniform(4.3, 24.0, 2)
        arm = Arm.from_beams(b_l, rng.uniform(math.radians(30), math.pi), b_r,
                             heading=rng.uniform(-math.pi, math.pi), bend=rng.choice([1, -1]))
        part = f"P{rng.integers(1, 15)}"
        solid, mark, _ = marked_arm(arm.pins, PRINT, ident="S01U01A1", part=part)
        kinds.add(mark.kind)
        assert solid.status().name == "NoError" and solid.genus() == 3
        polygons, _ = mark_polygons(arm.pins, mark, PRINT)
        assert bool(polygons) == mark.marked
        if polygons:
            assert clearance_to_holes(polygons, arm.pins) >= keep - 1e-9, mark
            assert (m3d.CrossSection(polygons) - arm_footprint(arm.pins, PRINT)).is_empty()
        else:
            assert "between the hole walls" in mark.reason or "its bend" in mark.reason
    assert kinds == {"id", "part", "code", "none"}


def test_an_arm_too_narrow_for_a_dimple_says_so_whatever_its_length():
    narrow = FabricationParams(pin_diameter=0.6, arm_width=2.4, hole_clearance=0.1)
    arm = Arm.from_beams(20.0, math.pi, 20.0)
    mark = choose_mark(arm.pins, "S01U01A1", "P3", narrow)
    assert not mark.marked and "too narrow for a 1.2 mm dimple" in mark.reason
    wider = replace(narrow, pin_diameter=0.8, arm_width=2.8)   # 1.2 mm between the walls
    assert choose_mark(arm.pins, "S01U01A1", "P3", wider).kind == "code"


def test_a_sharp_bend_keeps_the_mark_off_the_shorter_beams_end_hole():
    # at 28 degrees the 6 mm beam's end hole lies beside the 20 mm beam: the id and the
    # part name would reach its wall, the narrower tally does not
    keep = PRINT.hole_diameter / 2 + WALL
    arm = Arm.from_beams(6.0, math.radians(28), 20.0)
    mark = choose_mark(arm.pins, "S01U01A1", "P12", PRINT)
    assert mark.kind == "code"
    polygons, _ = mark_polygons(arm.pins, mark, PRINT)
    assert clearance_to_holes(polygons, arm.pins) >= keep - 1e-9
    solid, built, _ = marked_arm(arm.pins, PRINT, ident="S01U01A1", part="P12")
    assert built == mark and solid.genus() == 3
    sharper = Arm.from_beams(8.0, math.radians(25), 20.0)
    none = choose_mark(sharper.pins, "S01U01A1", "P12", PRINT)
    assert not none.marked and "its bend brings the end hole" in none.reason
