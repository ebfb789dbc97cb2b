"""The woodwork DXF read back with ezdxf: outlines, holes, kerf, layers, layout, rendering."""

from __future__ import annotations

import os
import shutil
import subprocess

import ezdxf
import numpy as np
import pytest
from ezdxf import bbox
from ezdxf.math import bulge_to_arc
from hypothesis import given, settings
from hypothesis import strategies as st

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.errors import FabricationError
from scissorfab.fab.wood.nesting import nest_rectangles
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.wood.wood import plan_wood, write_wood_outputs

WOOD = dict(process="wood", material="birch plywood", density=0.68)


def _params(**kw) -> FabricationParams:
    return FabricationParams(**{**WOOD, **kw})


def _structures():
    return {"lazy tong": lazy_tong(8), "straight ring": hoberman_ring(12, straight=True)}


def _write(tmp_path, structure, params):
    paths = write_wood_outputs(structure, params, tmp_path, name="test")
    doc = ezdxf.readfile(paths[0])
    return paths, doc, plan_wood(structure, params)


def _expected_centres(structure, plan, params, k):
    """Arm k's pins in model space: along the bar from l, through the layout transform."""
    l, o, r = structure.pins[k]
    g = params.arm_width + params.kerf
    local = np.array([[0.0, 0.0], [np.hypot(*(o - l)), 0.0], [np.hypot(*(r - l)), 0.0]])
    return plan.layout.to_model(k, local + g / 2)


def _on(doc, layer, kind=None):
    return [e for e in doc.modelspace()
            if e.dxf.layer == layer and (kind is None or e.dxftype() == kind)]


def _bulge_area(vertices) -> float:
    """Exact area of a closed bulge polyline: the polygon plus a circular segment per arc."""
    p = np.array([v[:2] for v in vertices])
    b = np.array([v[2] for v in vertices])
    q = np.roll(p, -1, axis=0)
    area = 0.5 * np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])
    theta = 4 * np.arctan(b)
    chord = np.linalg.norm(q - p, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(b != 0, chord / (2 * np.abs(np.sin(theta / 2))), 0.0)
    segments = np.sign(theta) * r ** 2 / 2 * (np.abs(theta) - np.sin(np.abs(theta)))
    return float(area + np.sum(segments))


@pytest.mark.parametrize("name", ["lazy tong", "straight ring"])
def test_one_closed_outline_and_three_true_circles_per_arm_where_the_layout_puts_them(
        tmp_path, name):
    structure = _structures()[name]
    params = _params(kerf=0.2)
    _, doc, plan = _write(tmp_path, structure, params)
    outlines = _on(doc, "CUT")
    circles = _on(doc, "DRILL")
    assert len(outlines) == structure.n_arms
    assert all(e.dxftype() == "LWPOLYLINE" and e.closed for e in outlines)
    assert len(circles) == 3 * structure.n_arms
    assert all(e.dxftype() == "CIRCLE" for e in circles)
    centres = np.array([(c.dxf.center.x, c.dxf.center.y) for c in circles])
    used = np.zeros(len(circles), bool)
    R = (params.arm_width + params.kerf) / 2
    for k in range(structure.n_arms):
        want = _expected_centres(structure, plan, params, k)
        for p in want:
            d = np.linalg.norm(centres - p, axis=1)
            j = int(np.argmin(d))
            assert d[j] < 1e-6 and not used[j]
            used[j] = True
        # The arm's outline is the stadium about its end holes, of radius (W + kerf) / 2.
        lo, hi = want.min(axis=0) - R, want.max(axis=0) + R
        boxes = [bbox.extents([e]) for e in outlines]
        hits = [e for e, b in zip(outlines, boxes)
                if np.allclose([b.extmin.x, b.extmin.y, b.extmax.x, b.extmax.y],
                               [*lo, *hi], atol=1e-6)]
        assert len(hits) == 1
    assert used.all()


def test_outlines_are_arcs_and_lines_offset_outward_and_holes_inward_by_half_the_kerf(tmp_path):
    structure = lazy_tong(4)
    w, kerf, hole = 6.0, 0.4, FabricationParams().hole_diameter
    areas, radii = {}, {}
    for k in (0.0, kerf):
        sub = tmp_path / f"k{k}"
        _, doc, plan = _write(sub, structure, _params(kerf=k))
        outline = _on(doc, "CUT")[0]
        v = outline.get_points("xyb")
        assert len(v) == 4 and [b for *_, b in v] == [0.0, 1.0, 0.0, 1.0]
        for i in (1, 3):
            start, end = v[i][:2], v[(i + 1) % 4][:2]
            centre, _, _, radius = bulge_to_arc(start, end, v[i][2])
            assert radius == pytest.approx(w / 2 + k / 2, abs=1e-9)
        areas[k] = _bulge_area(v)
        radii[k] = np.array([c.dxf.radius for c in _on(doc, "DRILL")])
    span = 60.0  # lazy tong arm: l to r
    stadium = span * (w + kerf) + np.pi * ((w + kerf) / 2) ** 2
    assert areas[kerf] == pytest.approx(stadium, rel=1e-12)
    assert areas[kerf] > areas[0.0]
    assert np.allclose(radii[0.0], hole / 2, rtol=0, atol=1e-12)
    assert np.allclose(radii[kerf], hole / 2 - kerf / 2, rtol=0, atol=1e-12)


def test_square_ends_give_rectangles_reaching_half_a_width_past_the_end_holes(tmp_path):
    structure = lazy_tong(3)
    params = _params(kerf=0.2, square_ends=True)
    _, doc, plan = _write(tmp_path, structure, params)
    g = params.arm_width + params.kerf
    for e in _on(doc, "CUT"):
        v = e.get_points("xyb")
        assert len(v) == 4 and all(b == 0 for *_, b in v)
    for k in range(structure.n_arms):
        want = _expected_centres(structure, plan, params, k)
        lo, hi = want.min(axis=0) - g / 2, want.max(axis=0) + g / 2
        assert any(np.allclose([b.extmin.x, b.extmin.y, b.extmax.x, b.extmax.y], [*lo, *hi])
                   for b in (bbox.extents([e]) for e in _on(doc, "CUT")))


def test_layers_units_version_and_audit(tmp_path):
    _, doc, _ = _write(tmp_path, lazy_tong(5), _params())
    assert doc.dxfversion == "AC1024"  # R2010
    assert doc.header["$INSUNITS"] == 4 and doc.units == ezdxf.units.MM
    colours = {name: doc.layers.get(name).color
               for name in ("CUT", "DRILL", "ENGRAVE", "ANNOTATION")}
    assert colours["CUT"] == 1 and colours["ENGRAVE"] == 5  # red cut, blue engrave
    assert colours["ANNOTATION"] == 8  # grey: never cut
    assert len(set(colours.values())) == 4
    kinds = {}
    for e in doc.modelspace():
        kinds.setdefault(e.dxf.layer, set()).add(e.dxftype())
    assert kinds["CUT"] == {"LWPOLYLINE"} and kinds["DRILL"] == {"CIRCLE"}
    assert "TEXT" in kinds["ENGRAVE"] and "TEXT" in kinds["ANNOTATION"]
    assert set(kinds) == {"CUT", "DRILL", "ENGRAVE", "ANNOTATION"}
    auditor = doc.audit()
    assert len(auditor.errors) == 0


def test_every_part_carries_its_id_inside_its_outline(tmp_path):
    structure = hoberman_ring(8, radii=(40.0, 70.0), straight=True)
    params = _params()
    _, doc, plan = _write(tmp_path, structure, params)
    labels = {t.dxf.text.split()[0]: t for t in _on(doc, "ENGRAVE", "TEXT")}
    assert sorted(labels) == sorted(structure.topology.ids)
    for k, arm_id in enumerate(structure.topology.ids):
        want = _expected_centres(structure, plan, params, k)
        at = np.array(labels[arm_id].dxf.align_point)[:2]
        # On the bar's axis, between its outermost holes.
        axis = want[-1] - want[0]
        s = (at - want[0]) @ axis / (axis @ axis)
        assert 0 < s < 1
        assert abs((at - want[0]) @ np.array([-axis[1], axis[0]])) < 1e-6 * np.hypot(*axis)


@pytest.mark.parametrize("name", ["lazy tong", "straight ring"])
def test_grain_arrows_run_along_each_part_and_along_the_sheet_x_clear_of_holes(tmp_path, name):
    structure = _structures()[name]
    params = _params(grain=True)
    _, doc, plan = _write(tmp_path, structure, params)
    shafts = _on(doc, "ENGRAVE", "LINE")
    assert len(shafts) == structure.n_arms
    centres = np.array([(c.dxf.center.x, c.dxf.center.y) for c in _on(doc, "DRILL")])
    for line in shafts:
        a, b = np.array(line.dxf.start)[:2], np.array(line.dxf.end)[:2]
        assert b[0] - a[0] >= params.arm_width and abs(b[1] - a[1]) < 1e-9
        # Sample the shaft: no point of it within a hole.
        pts = a + np.linspace(0, 1, 50)[:, None] * (b - a)
        d = np.linalg.norm(pts[:, None] - centres[None], axis=2)
        assert d.min() > params.hole_diameter / 2
    assert not _on(_write(tmp_path / "nograin", structure, _params(grain=False))[1],
                   "ENGRAVE", "LINE")


def test_parts_span_several_sheets_and_stay_inside_their_borders(tmp_path):
    structure = lazy_tong(8)
    params = _params(sheet=(150.0, 60.0), spacing=4.0)
    _, doc, plan = _write(tmp_path, structure, params)
    assert plan.layout.n_sheets > 1
    borders = [bbox.extents([e]) for e in _on(doc, "ANNOTATION", "LWPOLYLINE") if e.closed]
    assert len(borders) == plan.layout.n_sheets
    for e in _on(doc, "CUT"):
        b = bbox.extents([e])
        inside = [s for s in borders
                  if b.extmin.x >= s.extmin.x + params.spacing - 1e-9
                  and b.extmax.x <= s.extmax.x - params.spacing + 1e-9
                  and b.extmin.y >= s.extmin.y + params.spacing - 1e-9
                  and b.extmax.y <= s.extmax.y - params.spacing + 1e-9]
        assert len(inside) == 1


def test_without_grain_parts_run_along_the_longer_side_of_a_tall_sheet(tmp_path):
    structure = lazy_tong(4)
    _, doc, plan = _write(tmp_path, structure, _params(sheet=(80.0, 300.0), grain=False))
    for e in _on(doc, "CUT"):
        b = bbox.extents([e])
        assert b.size.y > b.size.x
    with pytest.raises(FabricationError, match="grain = false"):
        plan_wood(structure, _params(sheet=(50.0, 300.0), grain=True))


@settings(max_examples=60, deadline=None)
@given(lengths=st.lists(st.floats(5.0, 135.0), min_size=1, max_size=60),
       widths=st.lists(st.floats(2.0, 12.0), min_size=60, max_size=60),
       spacing=st.floats(0.5, 6.0), grain=st.booleans(),
       sheet=st.tuples(st.floats(150.0, 400.0), st.floats(150.0, 400.0)))
def test_nesting_never_overlaps_and_keeps_the_spacing(lengths, widths, spacing, grain, sheet):
    sizes = np.column_stack([lengths, widths[:len(lengths)]])
    layout = nest_rectangles(sizes, sheet=sheet, spacing=spacing, grain=grain)
    boxes = layout.boxes()
    w, h = sheet
    assert np.all(boxes[:, 0] >= spacing - 1e-9)
    assert np.all(boxes[:, 1] <= np.array([w, h]) - spacing + 1e-9)
    got = np.sort(boxes[:, 1] - boxes[:, 0], axis=1)
    assert np.allclose(got, np.sort(sizes, axis=1))
    if grain:
        assert np.allclose(boxes[:, 1, 0] - boxes[:, 0, 0], sizes.max(axis=1))
    for s in range(layout.n_sheets):
        b = boxes[layout.sheet == s]
        lo, hi = b[:, 0], b[:, 1]
        # Separated by at least the spacing along x or along y.
        gap_x = np.maximum(lo[:, None, 0] - hi[None, :, 0], lo[None, :, 0] - hi[:, None, 0])
        gap_y = np.maximum(lo[:, None, 1] - hi[None, :, 1], lo[None, :, 1] - hi[:, None, 1])
        gap = np.maximum(gap_x, gap_y)
        np.fill_diagonal(gap, np.inf)
        assert np.all(gap >= spacing - 1e-9)
    assert set(np.unique(layout.sheet)) == set(range(layout.n_sheets))


def test_bent_arms_are_refused_with_their_ids_and_the_fix(tmp_path):
    ring = hoberman_ring(12)
    with pytest.raises(FabricationError) as err:
        write_wood_outputs(ring, _params(), tmp_path / "out")
    msg = str(err.value)
    assert "24 of 24" in msg and "S01U01A1" in msg and "and 19 more" in msg
    assert "straight_arms = true" in msg and "[optimize]" in msg and "\n" not in msg
    assert not (tmp_path / "out").exists()


def test_one_bent_arm_among_straight_ones_is_named(tmp_path):
    tong = lazy_tong(4)
    pins = tong.pins.copy()
    pins[5, 1, 1] += 1e-5  # o of arm 5 (S01U03A2) off the line l-r by 1e-5 mm
    with pytest.raises(FabricationError, match=r"1 of 8 are bent: S01U03A2;"):
        write_wood_outputs(tong.with_pins(pins), _params(), tmp_path)
    pins[5, 1, 1] = tong.pins[5, 1, 1] + 1e-7  # within 1e-6 mm: straight
    assert len(write_wood_outputs(tong.with_pins(pins), _params(), tmp_path)) == 3


@pytest.mark.external
def test_librecad_renders_the_dxf_to_a_pdf_that_is_not_blank(tmp_path):
    if shutil.which("librecad") is None or shutil.which("pdftoppm") is None:
        pytest.skip("librecad or pdftoppm is not installed (apt-get install librecad "
                    "poppler-utils)")
    from PIL import Image

    paths = write_wood_outputs(hoberman_ring(12, straight=True), _params(sheet=(300.0, 150.0)),
                               tmp_path / "out")
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    proc = subprocess.run(["librecad", "dxf2pdf", "-a", "-t", str(tmp_path / "pdf"),
                           str(paths[0])], env=env, capture_output=True, text=True,
                          timeout=120)
    pdf = tmp_path / "pdf" / "cutlist.pdf"
    assert proc.returncode == 0 and pdf.exists(), proc.stderr
    assert pdf.stat().st_size > 10_000
    subprocess.run(["pdftoppm", "-png", "-r", "50", "-f", "1", "-l", "1", str(pdf),
                    str(tmp_path / "page")], check=True, timeout=120)
    png = next(tmp_path.glob("page*.png"))
    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    ink = np.any(rgb < 200, axis=2)
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 100) & (rgb[..., 2] < 100)
    assert ink.mean() > 0.002   # drawn, not a blank page
    assert red.sum() > 100      # the CUT layer came through in red
    # Nothing above the sheet's top border at the page's left edge: LibreCAD drew a small
    # circle over a title that started exactly at the drawing's left extent.
    border = int(np.argmax(ink[: ink.shape[0] // 2].sum(axis=1)))
    assert ink[:border].sum(axis=1).max() > 20   # the title is there
    assert not ink[: border - 1, : max(2, int(0.012 * ink.shape[1]))].any()


_WRITE_CUT_LIST = """
import sys
from scissorfab.core.model.examples import lazy_tong
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.wood.wood import write_wood_outputs
params = FabricationParams(process="wood", material="birch plywood", density=0.68)
write_wood_outputs(lazy_tong(6), params, sys.argv[1], name="test")
"""


def test_a_cut_list_written_twice_with_source_date_epoch_is_the_same_bytes(tmp_path):
    """Two processes with different string hashing write the same DXF when
    SOURCE_DATE_EPOCH is set: no time of writing, no random GUID, the CLASSES in one
    order. Without it the header keeps the time of writing."""
    import sys

    def write(out, seed, epoch):
        env = {k: v for k, v in os.environ.items() if k != "SOURCE_DATE_EPOCH"}
        env["PYTHONHASHSEED"] = seed
        if epoch:
            env["SOURCE_DATE_EPOCH"] = "1700000000"
        subprocess.run([sys.executable, "-c", _WRITE_CUT_LIST, str(out)], check=True, env=env)
        return (out / "cutlist.dxf").read_bytes()

    a = write(tmp_path / "a", "1", True)
    b = write(tmp_path / "b", "2", True)
    assert a == b
    now = write(tmp_path / "c", "3", False)
    assert now != a
    # ezdxf's fixed metadata only while this file is written
    assert not ezdxf.options.write_fixed_meta_data_for_testing
    # the header's dates are the epoch's, local and UTC; without it, the UTC ones are now
    # too (ezdxf's template has them in 2019)
    from datetime import datetime, timezone

    from ezdxf.tools import juliandate

    def dates(path):
        # read from the text: loading the file with ezdxf sets $TDCREATE to its own now
        lines = path.read_text().split("ENDSEC", 1)[0].splitlines()
        return [float(lines[lines.index(k) + 2])
                for k in ("$TDCREATE", "$TDUPDATE", "$TDUCREATE", "$TDUUPDATE")]

    epoch = juliandate(datetime.fromtimestamp(1700000000, timezone.utc).replace(tzinfo=None))
    assert dates(tmp_path / "a" / "cutlist.dxf") == pytest.approx([epoch] * 4, abs=1e-9)
    today = juliandate(datetime.now(timezone.utc).replace(tzinfo=None))
    assert dates(tmp_path / "c" / "cutlist.dxf")[2:] == pytest.approx([today] * 2, abs=0.01)
