"""assembly.pdf: the PDF writer, the order of assembly, and the guide as a reader sees it."""

from __future__ import annotations

from dataclasses import replace

import re
import shutil
import subprocess
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.fab.guide import GUIDE_NAME, guide_pages, plan_assembly, write_assembly_guide
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.pdf import (Circle, Clip, Line, Page, Polygon, Polyline, Style, Text,
                                pdf_bytes, text_width, write_pdf)
from scissorfab.fab.pins import plan_pins
from scissorfab.io.output_paths import BUILD_OUTPUTS

ROOT = Path(__file__).resolve().parent.parent
PRINT = FabricationParams()
WOOD = FabricationParams.from_mapping({"pin_kind": "m3"}, process="wood")
WOOD4 = FabricationParams(process="wood", pin_kind="m3", arm_width=12.0, thickness=6.0,
                          layers=4)
DPI = 50

needs_poppler = pytest.mark.skipif(
    not (shutil.which("pdftoppm") and shutil.which("pdftotext") and shutil.which("pdfinfo")),
    reason="poppler (pdftoppm, pdftotext, pdfinfo) is not installed")


def _run(*args) -> str:
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Error" not in done.stderr and "Syntax Warning" not in done.stderr, done.stderr
    return done.stdout


def _pages_ink(pdf: Path, tmp_path: Path) -> list:
    """Fraction of non-white pixels of every page, rendered at DPI."""
    from PIL import Image

    _run("pdftoppm", "-r", str(DPI), "-gray", "-png", str(pdf), str(tmp_path / "page"))
    out = []
    for png in sorted(tmp_path.glob("page-*.png")):
        pixels = np.asarray(Image.open(png).convert("L"), dtype=float)
        out.append(float(np.mean(pixels < 200)))
    return out


# -- the PDF writer ------------------------------------------------------------------------

def _sample_pages():
    return [Page((Text((20, 190), "Hello (world) \\ S01U02A1", size=14, font="bold"),
                  Line((10, 10), (100, 100), Style(width=1, dash=(3, 2))),
                  Circle((150, 100), 20, Style(fill=(1, 0.8, 0.8))),
                  Polyline(((10, 150), (40, 170), (70, 150))),
                  Polygon(((200, 20), (250, 20), (225, 60))))),
            Page((Text((148, 105), "second page", align="centre"),), size=(210, 297))]


@pytest.mark.parametrize("compress", [True, False])
def test_the_xref_table_points_at_every_object_and_startxref_at_the_table(compress):
    data = pdf_bytes(_sample_pages(), title="t", compress=compress)
    assert data.startswith(b"%PDF-1.4\n")
    start = int(re.search(rb"startxref\n(\d+)\n%%EOF\n$", data).group(1))
    assert data[start:start + 5] == b"xref\n"
    head = re.match(rb"xref\n0 (\d+)\n", data[start:])
    count = int(head.group(1))
    table = data[start + head.end():].split(b"trailer")[0]
    rows = [table[k:k + 20] for k in range(0, len(table), 20)]
    assert len(rows) == count and all(len(r) == 20 and r.endswith(b" \n") for r in rows)
    assert rows[0] == b"0000000000 65535 f \n"
    for n, row in enumerate(rows[1:], start=1):
        offset = int(row[:10])
        assert data[offset:].startswith(b"%d 0 obj\n" % n)
    assert re.search(rb"/Size %d\b" % count, data)
    # each stream's /Length is its byte count
    for m in re.finditer(rb"/Length (\d+) >>\nstream\n", data):
        body = data[m.end():m.end() + int(m.group(1))]
        assert data[m.end() + int(m.group(1)):].startswith(b"\nendstream")
        text = zlib.decompress(body) if compress else body
        assert text.startswith(b"2.835 0 0 2.835 0 0 cm")


@pytest.mark.external
@needs_poppler
def test_poppler_reads_the_pages_sizes_and_text(tmp_path):
    path = write_pdf(tmp_path / "x.pdf", _sample_pages(), title="sample")
    info = _run("pdfinfo", str(path))
    assert re.search(r"Pages:\s+2\n", info) and "sample" in info
    assert re.search(r"Page size:\s+841.89 x 595.27\d? pts", info)
    text = _run("pdftotext", str(path), "-")
    assert "Hello (world) \\ S01U02A1" in text and "second page" in text
    ink = _pages_ink(path, tmp_path)
    assert ink[0] > 0.02 and 0 < ink[1] < ink[0]


def test_text_is_measured_with_the_helvetica_widths():
    # Helvetica: "M" 833 and "i" 222 thousandths of an em; 10 pt = 3.528 mm
    assert text_width("M", 10) == pytest.approx(0.833 * 10 * 25.4 / 72)
    assert text_width("ii", 10) == pytest.approx(2 * 0.222 * 10 * 25.4 / 72)
    assert text_width("M", 10, "bold") == pytest.approx(text_width("M", 10))
    assert text_width("b", 10, "bold") == pytest.approx(0.611 * 10 * 25.4 / 72)


# -- the order of assembly -----------------------------------------------------------------

@pytest.mark.parametrize("structure", [hoberman_ring(12), lazy_tong(5)], ids=["ring", "tong"])
def test_every_joint_is_numbered_once_in_the_order_its_arms_are_placed(structure):
    plan = plan_assembly(structure, PRINT)
    conn = structure.topology.connections
    assert [j.number for j in plan.joints] == list(range(1, len(conn) + 1))
    assert sorted(j.connection for j in plan.joints) == list(range(len(conn)))
    placed = set()
    for step in plan.steps:
        placed |= set(step.arms)
        first = plan.joints[step.joints[0] - 1]
        assert {first.upper, first.lower} == {(step.arms[0], "o"), (step.arms[1], "o")}
        for n in step.joints:
            j = plan.joints[n - 1]
            assert {j.upper[0], j.lower[0]} <= placed
            # the upper arm is the top-layer A1 arm
            assert structure.topology.arm_side[j.upper[0]] == 1
    assert [n for s in plan.steps for n in s.joints] == list(range(1, len(conn) + 1))
    # a closed ring's last unit also closes onto the first: 1 + 2 + 2 joints
    assert len(plan.steps[-1].joints) == (5 if structure.closed else 3)


def test_long_segments_are_split_into_pages_of_at_most_six_units():
    plan = plan_assembly(lazy_tong(14), PRINT)
    sizes = [len(chunk) for _, chunk in plan.pages]
    assert sizes == [5, 5, 4]
    assert [k for _, chunk in plan.pages for k in chunk] == list(range(14))


def test_units_past_99_keep_their_whole_name():
    plan = plan_assembly(lazy_tong(101), PRINT)
    assert plan.unit_name(plan.steps[100]) == "S01U101"
    assert plan.unit_name(plan.steps[100], short=True) == "U101"
    assert plan.unit_name(plan.steps[0], short=True) == "U01"


def test_four_layer_joints_take_the_hardware_the_pin_plan_chose():
    tong = lazy_tong(6)
    plan = plan_assembly(tong, WOOD4)
    pins = plan_pins(tong, WOOD4)
    for j in plan.joints:
        head = pins.heads[j.connection]
        assert ("countersunk" in j.hardware) == (head == "countersunk")
        assert ("thin nut" in j.hardware) == (pins.nuts[j.connection] == "thin")
        assert ("spacer" in j.hardware) == (pins.spacers[j.connection] > 0)
    assert {plan.label(a).split()[-1] for a in range(tong.n_arms)} == {"L1", "L2", "L3", "L4"}


def _texts(items):
    for item in items:
        if isinstance(item, Clip):
            yield from _texts(item.items)
        elif isinstance(item, Text):
            yield item


@pytest.mark.parametrize("structure, params", [(hoberman_ring(12), PRINT),
                                               (lazy_tong(14), WOOD)], ids=["ring", "tong"])
def test_every_arm_and_joint_is_drawn_and_labelled_on_exactly_one_page(structure, params):
    plan = plan_assembly(structure, params)
    pages = guide_pages(plan)
    drawings = pages[-len(plan.pages):]
    assert len(pages) > len(plan.pages) and all(p.size == (297.0, 210.0) for p in pages)
    labels = Counter(t.text for p in drawings for t in _texts(p.items))
    assert all(labels[plan.label(a)] == 1 for a in range(structure.n_arms))
    markers = Counter(t.text for p in drawings for t in _texts(p.items) if t.font == "bold"
                      and t.text.isdigit())
    assert markers == Counter(str(n) for n in range(1, len(plan.joints) + 1))
    for page in pages:          # nothing is drawn off the page
        for t in _texts(page.items):
            assert 0 <= t.at[0] <= 297 and 0 <= t.at[1] <= 210


def test_the_same_structure_gives_the_same_bytes(tmp_path):
    a = write_assembly_guide(hoberman_ring(12), PRINT, tmp_path / "a", name="ring")
    b = write_assembly_guide(hoberman_ring(12), PRINT, tmp_path / "b", name="ring")
    assert a.name == GUIDE_NAME and a.read_bytes() == b.read_bytes()
    assert BUILD_OUTPUTS.fullmatch(GUIDE_NAME)


# -- the guide as a reader sees it ---------------------------------------------------------

def _check_guide(path: Path, structure, params, tmp_path: Path) -> str:
    """Every page has ink, and the text names every arm and every joint's step line."""
    info = _run("pdfinfo", str(path))
    n_pages = int(re.search(r"Pages:\s+(\d+)", info).group(1))
    ink = _pages_ink(path, tmp_path)
    assert len(ink) == n_pages >= 2
    assert min(ink) > 0.01, ink                         # no blank page
    text = " ".join(_run("pdftotext", str(path), "-").split())
    ids = structure.topology.ids
    assert [i for i in ids if i not in text] == []
    plan = plan_assembly(structure, params)
    for j in plan.joints:
        (u, p), (lo, q) = j.upper, j.lower
        assert f"joint {j.number}: {ids[u]}.{p} over {ids[lo]}.{q}: {j.hardware}" in text
    return text


@pytest.mark.external
@needs_poppler
def test_a_printed_ring_guide_names_every_arm_joint_and_pin(tmp_path):
    ring = hoberman_ring(12)
    path = write_assembly_guide(ring, PRINT, tmp_path, name="ring")
    text = _check_guide(path, ring, PRINT, tmp_path)
    assert "printed pin + cap" in text
    assert "ring: assembly guide" in text and "P1 x" in text
    assert "A1 arm lies on the top layer" in text


@pytest.mark.external
@needs_poppler
def test_a_snap_pin_guide_says_one_push_per_joint_and_no_caps(tmp_path):
    ring = hoberman_ring(12)
    snap = replace(PRINT, pin_kind="snap")
    path = write_assembly_guide(ring, snap, tmp_path, name="ring")
    text = _check_guide(path, ring, snap, tmp_path)
    assert text.count(": snap pin") == len(ring.topology.connections)
    assert "snaps out above the top arm" in text and "pin + cap" not in text


@pytest.mark.external
@needs_poppler
def test_a_wooden_tong_guide_names_every_arm_joint_and_screw(tmp_path):
    tong = lazy_tong(8)
    path = write_assembly_guide(tong, WOOD, tmp_path, name="tong")
    screw = f"M3x{plan_pins(tong, WOOD).screw_length:g} socket screw, 2 washers, lock nut"
    text = _check_guide(path, tong, WOOD, tmp_path)
    assert text.count(screw) >= len(tong.topology.connections)
    assert "straight" in text


@pytest.mark.external
@needs_poppler
def test_a_four_layer_guide_gives_every_arm_its_layer(tmp_path):
    tong = lazy_tong(6)
    path = write_assembly_guide(tong, WOOD4, tmp_path, name="tong4")
    text = _check_guide(path, tong, WOOD4, tmp_path)
    assert re.search(r"S01U02A1 P1 L4", text) and re.search(r"S01U01A2 P1 L1", text)


@pytest.mark.slow
@pytest.mark.external
@needs_poppler
def test_building_the_line_chair_writes_its_assembly_guide(tmp_path):
    import scissorfab
    from scissorfab.io.output_paths import read_manifest

    result = scissorfab.build(ROOT / "designs" / "line-chair.toml", out=tmp_path / "out",
                              pictures=False)
    path = tmp_path / "out" / GUIDE_NAME
    assert path in result.paths and GUIDE_NAME in read_manifest(tmp_path / "out")
    text = _check_guide(path, result.structure, FabricationParams.from_mapping(
        dict(result.structure.fabrication)), tmp_path)
    assert "line-chair: assembly guide" in text and "M3x" in text


def test_fabricate_writes_the_guide_beside_the_cut_list(tmp_path, capsys):
    from scissorfab.cli import main
    from scissorfab.io.output_paths import read_manifest

    out = tmp_path / "out"
    code = main(["fabricate", str(ROOT / "designs" / "lazy-tong.structure.json"), "--out",
                 str(out), "--process", "wood"])
    assert code == 0
    assert {"cutlist.dxf", GUIDE_NAME} <= set(read_manifest(out))
    assert (out / GUIDE_NAME).read_bytes().startswith(b"%PDF-1.4")
    assert f"wrote {out / GUIDE_NAME}" in capsys.readouterr().out
