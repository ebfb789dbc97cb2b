"""Bill of materials for either process: arms, joint hardware, material, joints.

Every count comes from the structure: one arm per arm record, one pin (or screw, nut and
two washers) per connection, since each connection joins one top arm to one bottom arm
through the stack of both layers (paper §7, docs/paper-notes.md §1). Four wooden layers give every
joint its own hardware (:func:`scissorfab.fab.pins.plan_pins`): socket screws and lock
nuts on the stack's outer faces, countersunk screws and thin nuts set flush inside it,
and spacer sleeves through the layers a joint passes.
"""

from __future__ import annotations

import csv
import io
import textwrap
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..core.model.geometry import cross2
from ..core.model.structure import Structure
from .cells import compact_ids, csv_cell, md_cell
from .cutlist import GROUP_TOL, group_parts
from .hardware import (COUNTERSUNK_SCREW, M3, M3_THIN_NUT, NUT_POCKET, SCREWS, SOCKET_SCREW,
                       SPACER_ID, SPACER_OD, THIN_NUT, WASHERS_PER_JOINT, Hardware,
                       select_hardware, stock_length)
from .marks import plan_marks
from .params import FabricationParams

__all__ = ["BomLine", "BomResult", "printed_pin_volume", "arm_areas", "make_bom", "write_bom"]

CSV_COLUMNS = ("item", "size", "qty", "unit", "note", "mark", "arms")
TABLE_WIDTH = 100               # the printed table wraps a part's arm ids at this width


@dataclass(frozen=True, slots=True)
class BomLine:
    """One row of the bill: ``qty`` of ``item`` of ``size``, in ``unit``.

    A part's row also says how its arms are marked (``mark``) and which they are
    (``arms``, their ids: ``qty`` of them).
    """

    item: str
    size: str
    qty: float
    unit: str
    note: str = ""
    mark: str = ""
    arms: tuple = ()


@dataclass(frozen=True, slots=True)
class BomResult:
    """The bill of materials, its files, and its counts as numbers.

    Attributes
    ----------
    process : str
    n_arms, n_distinct_arms : int
        Arms in total, and distinct parts among them (grouped within ``tol``).
    parts : tuple of (str, int)
        Every part's name and quantity.
    part_arms : tuple of (str, tuple of str)
        Every part's name and the ids of its arms, in arm order.
    n_joints, n_revolute : int
        Connections, and those that are a unit's revolute joint (o with o).
    n_pins, n_screws, n_nuts, n_washers : int
        Joint hardware (printed pins, or M3 or M2 screws, nuts and washers).
    hardware : Hardware
    volume_mm3, mass_g : float
        Material of the arms (holes removed) and, for prints, of the printed pins; mass
        at ``density`` g/cm^3.
    stock_length_mm : float or None
        Wood: length of arm_width x thickness strip, one kerf per part included.
    n_sheets : int or None
        Wood: sheets of the DXF layout.
    lines : tuple of BomLine
    table : str
        Plain-text table for the command to print.
    paths : tuple of Path
        ``bom.csv`` and ``bom.md``.
    """

    process: str
    n_arms: int
    n_distinct_arms: int
    parts: tuple
    n_joints: int
    n_revolute: int
    n_pins: int
    n_screws: int
    n_nuts: int
    n_washers: int
    hardware: Hardware
    volume_mm3: float
    mass_g: float
    stock_length_mm: float | None
    n_sheets: int | None
    lines: tuple
    table: str
    paths: tuple
    part_arms: tuple = ()


def printed_pin_volume(params: FabricationParams) -> float:
    """One printed joint: a shank through the stack and a ``head_diameter`` x
    ``head_height`` head on each side (the pin's head below, the cap above); mm^3.

    This is the pin and cap of :func:`scissorfab.fab.pins.pin_solids` without the shaft
    tip's small chamfer.
    """
    return float(np.pi * (params.pin_diameter / 2) ** 2 * params.stack_height
                 + 2 * np.pi * (params.head_diameter / 2) ** 2 * params.head_height)


def _snap_line(params: FabricationParams, hw: Hardware, n_pins: int) -> BomLine:
    """The bill's line for snap pins (:mod:`scissorfab.fab.snap`)."""
    from .snap import snap_geometry

    g = snap_geometry(params)
    return BomLine("snap pin", f"printed snap-fit pin, shank {params.pin_diameter:g} mm, grip "
                   f"{hw.grip:g} mm, head {params.head_diameter:g} x {params.head_height:g} "
                   f"mm, barb {2 * g.barb_radius:g} mm", n_pins, "pcs",
                   "one push per joint, no caps")


def arm_areas(pins: np.ndarray, params: FabricationParams) -> np.ndarray:
    """Face area of every arm, holes removed (mm^2); shape (A,).

    A rounded arm is the union of two stadiums of half-width w = arm_width / 2 about its
    beams. Turning by tau at o adds the outer sector w^2 |tau| / 2 and the two strips
    overlap in a kite of area w^2 tan(|tau| / 2) on the inside, so

        area = 2 w (b_l + b_r) + pi w^2 + w^2 |tau| / 2 - w^2 tan(|tau| / 2).

    That holds while the inner corner stays on both beams and each end cap clears the
    other beam; sharper arms are measured on manifold3d cross-sections instead. Square
    ends (wood) give a rectangle of the bar's length. The engraved id is not subtracted.
    """
    pins = np.asarray(pins, dtype=float)
    w = params.arm_width / 2
    holes = 3 * np.pi * (params.hole_diameter / 2) ** 2
    u = pins[:, 1] - pins[:, 0]
    v = pins[:, 2] - pins[:, 1]
    b_l, b_r = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    if params.process == "wood" and params.square_ends:
        return (b_l + b_r + 2 * w) * 2 * w - holes
    tau = np.abs(np.arctan2(cross2(u, v), np.einsum("ij,ij->i", u, v)))
    half = tau / 2
    area = 2 * w * (b_l + b_r) + np.pi * w ** 2 + w ** 2 * tau / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = w ** 2 * np.tan(half)
        ok = (w * np.sin(half) <= np.minimum(b_l, b_r) * np.cos(half)) & (
            _clearance(pins, w))
    area = np.where(ok, area - inner, np.nan)
    for k in np.flatnonzero(~ok):
        area[k] = _union_area(pins[k], w)
    return area - holes


def _clearance(pins: np.ndarray, w: float) -> np.ndarray:
    """Each end cap at least 2 w from the other beam, so caps add a plain half-disc."""
    def seg_dist(p, a, b):
        d = b - a
        t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.einsum("ij,ij->i", d, d), 0, 1)
        return np.linalg.norm(p - (a + t[:, None] * d), axis=1)
    l, o, r = pins[:, 0], pins[:, 1], pins[:, 2]
    return (seg_dist(l, o, r) >= 2 * w) & (seg_dist(r, o, l) >= 2 * w)


def _union_area(pins: np.ndarray, w: float) -> float:
    import manifold3d as m3d

    segments = 720  # area error below (2 pi / 720)^2 / 6, about 1e-5 relative

    def disc(p):
        return m3d.CrossSection.circle(w, segments).translate((float(p[0]), float(p[1])))
    l, o, r = (disc(p) for p in pins)
    return float((m3d.CrossSection.batch_hull([l, o])
                  + m3d.CrossSection.batch_hull([o, r])).area())


def _fmt(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}f}"


def _part_size(part, params: FabricationParams) -> tuple:
    a, b = part.beams
    w, t = params.arm_width, params.thickness
    if params.process == "wood":
        return (f"{_fmt(a + b + w)} x {_fmt(w)} x {_fmt(t)} mm",
                "holes " + " / ".join(_fmt(x) for x in part.holes_from_end(w))
                + " mm from one end")
    cos_phi = np.clip((a * a + b * b - part.chord ** 2) / (2 * a * b), -1.0, 1.0)
    return (f"beams {_fmt(a)} + {_fmt(b)} mm, bend {np.degrees(np.arccos(cos_phi)):.1f} deg, "
            f"{_fmt(w)} x {_fmt(t)} mm", "")


def write_bom(structure: Structure, params: FabricationParams, out_dir, *,
              name: str = "scissorfab", tol: float = GROUP_TOL,
              pin_volume: float | None = None, extra_lines=()) -> BomResult:
    """Write ``bom.csv`` and ``bom.md`` of :func:`make_bom` into ``out_dir`` and return
    the bill, with the two paths."""
    bom = make_bom(structure, params, name=name, tol=tol, pin_volume=pin_volume,
                   extra_lines=extra_lines)
    out_dir = Path(out_dir)
    paths = (write_text(out_dir / "bom.csv", _csv(list(bom.lines))),
             write_text(out_dir / "bom.md", _markdown(list(bom.lines), name, params)))
    return replace(bom, paths=paths)


def make_bom(structure: Structure, params: FabricationParams, *, name: str = "scissorfab",
             tol: float = GROUP_TOL, pin_volume: float | None = None,
             extra_lines=()) -> BomResult:
    """The bill of materials of ``structure`` made with ``params`` (no file written:
    ``paths`` is empty).

    Parameters
    ----------
    structure : Structure
    params : FabricationParams
        ``params.process`` chooses the material lines; wood needs straight arms.
    name : str
        The design's name, for the table's title.
    tol : float
        Arms identical within ``tol`` mm count as one part.
    pin_volume : float, optional
        Volume of one printed pin (mm^3) from its solid; by default
        :func:`printed_pin_volume`. Printed pins enter the material total.
    extra_lines : sequence of BomLine
        Rows added at the end, such as the slicer's print estimate
        (:func:`scissorfab.fab.printed.slicer.estimate_lines`).
    """
    params.check()
    conn = structure.topology.connections
    groups = group_parts(structure, tol=tol)
    hw = select_hardware(params)
    n_joints = int(conn.shape[0])
    n_revolute = int(np.count_nonzero((conn[:, 0] % 3 == 1) & (conn[:, 1] % 3 == 1)))
    lines = _arm_lines(structure, params, groups)
    joint_lines, (n_pins, n_screws, n_nuts, n_washers) = _joint_lines(structure, params, hw,
                                                                      n_joints)
    lines += joint_lines
    lines.append(BomLine("joints", "connections", n_joints, "pcs",
                         f"{n_revolute} revolute (o-o), {n_joints - n_revolute} between units"))
    stock_lines, stock, sheets = _stock_lines(structure, params, tol)
    lines += stock_lines
    volume, what = _material_volume(structure, params, hw, n_pins, pin_volume)
    mass = volume / 1000.0 * params.density
    lines.append(BomLine("material", f"{params.material} volume",
                         round(volume / 1000.0, 3), "cm3", what))
    lines.append(BomLine("material", f"{params.material} mass at {params.density:g} g/cm3",
                         round(mass, 2), "g", ""))
    lines += list(extra_lines)
    return BomResult(process=params.process, n_arms=groups.n_arms,
                     n_distinct_arms=groups.n_distinct,
                     parts=tuple((p.name, p.qty) for p in groups.parts), n_joints=n_joints,
                     n_revolute=n_revolute, n_pins=n_pins, n_screws=n_screws, n_nuts=n_nuts,
                     n_washers=n_washers, hardware=hw, volume_mm3=volume, mass_g=mass,
                     stock_length_mm=stock, n_sheets=sheets, lines=tuple(lines),
                     table=_table(lines, name, params), paths=(),
                     part_arms=tuple((p.name, p.ids) for p in groups.parts))


def _joint_lines(structure, params, hw, n_joints: int) -> tuple:
    """The rows of the joints' pins or hardware, and ``(pins, screws, nuts, washers)``."""
    if hw.kind == "snap":
        return [_snap_line(params, hw, n_joints)], (n_joints, 0, 0, 0)
    if hw.kind == "printed":
        if params.process == "print":
            line = BomLine("pin", f"printed pin and cap, shank {params.pin_diameter:g} "
                           f"mm, grip {hw.grip:g} mm, heads {params.head_diameter:g} x "
                           f"{params.head_height:g} mm", n_joints, "sets",
                           "one per joint: pin head below, cap pressed on above")
        else:
            line = BomLine("pin", f"pin {params.pin_diameter:g} mm (dowel, clevis pin "
                           f"or rivet), grip {hw.grip:g} mm", n_joints, "pcs",
                           "one per joint, held on each side")
        return [line], (n_joints, 0, 0, 0)
    if params.layers > 2:
        stacked, (n_screws, n_nuts, n_washers) = _stacked_hardware(structure, params)
        return stacked, (0, n_screws, n_nuts, n_washers)
    screws = SCREWS[hw.kind]
    n_washers = WASHERS_PER_JOINT * n_joints
    return [
        BomLine("screw", screws.screw_label(hw.screw_length), n_joints, "pcs",
                f"needs >= {hw.needed:g} mm: stack {hw.grip:g} + {WASHERS_PER_JOINT} "
                f"washers {screws.washer[2]:g} + nut {screws.nut[1]:g}"),
        BomLine("nut", screws.nut_label, n_joints, "pcs", screws.nut_note),
        BomLine("washer", screws.washer_label, n_washers, "pcs",
                f"{WASHERS_PER_JOINT} per joint"),
    ], (0, n_joints, n_joints, n_washers)


def _stock_lines(structure, params, tol: float) -> tuple:
    """Wood's strip and sheet rows, the strip length (mm) and the sheet count; no rows
    and None for a print."""
    if params.process != "wood":
        return [], None, None
    from .wood.wood import plan_wood

    plan = plan_wood(structure, params, tol=tol)
    stock = float((plan.frames.span + params.arm_width + params.kerf).sum())
    sheets = int(plan.layout.n_sheets)
    w, h = params.sheet
    return [BomLine("stock", f"strip {params.arm_width:g} x {params.thickness:g} mm "
                    f"{params.material}", round(stock, 1), "mm",
                    f"for hand cutting: parts end to end, one {params.kerf:g} mm kerf each"),
            BomLine("sheet", f"{w:g} x {h:g} x {params.thickness:g} mm "
                    f"{params.material}", sheets, "pcs", "for the DXF layout")], stock, sheets


def _material_volume(structure, params, hw, n_pins: int, pin_volume) -> tuple:
    """The material's volume (mm^3: the arms with their holes, and printed pins) and what
    it counts, in words."""
    volume = float(arm_areas(structure.pins, params).sum() * params.thickness)
    what = "arms with holes removed"
    if hw.kind in ("printed", "snap") and params.process == "print":
        if pin_volume is None and hw.kind == "snap":
            from .pins import snap_pin_solid

            pin_volume = snap_pin_solid(params).volume()
        one = printed_pin_volume(params) if pin_volume is None else float(pin_volume)
        volume += one * n_pins
        what += f", and {n_pins} pins of {one:.4g} mm3"
    return volume, what


def _part_marks(structure: Structure, params: FabricationParams, groups) -> list:
    """How the arms of each part are marked, in words (one string per part)."""
    if params.process == "wood":
        return ["id and part name scored (cutlist.dxf, ENGRAVE)"] * groups.n_distinct
    marks = plan_marks(structure, params, groups)
    out = []
    for part in groups.parts:
        said: dict = {}
        for k in part.arms:
            said[marks[k].describe()] = said.get(marks[k].describe(), 0) + 1
        out.append(next(iter(said)) if len(said) == 1 else
                   ", ".join(f"{what} on {n}" for what, n in said.items()))
    return out


def _arm_lines(structure: Structure, params: FabricationParams, groups) -> list:
    """A row per part (its size, mark and arms) and the total."""
    lines = []
    for part, mark in zip(groups.parts, _part_marks(structure, params, groups)):
        size, note = _part_size(part, params)
        lines.append(BomLine(f"arm {part.name}", size, part.qty, "pcs", note, mark, part.ids))
    lines.append(BomLine("arms", "total", groups.n_arms, "pcs",
                         f"{groups.n_distinct} distinct part(s), grouped within "
                         f"{groups.tol:g} mm"))
    return lines


def _stacked_hardware(structure: Structure, params: FabricationParams):
    """BOM lines of a stack of more than two layers, each joint's own hardware
    (:func:`scissorfab.fab.pins.plan_pins`), and the screw, nut and washer counts."""
    from .pins import plan_pins

    plan = plan_pins(structure, params)
    heads, nuts = np.array(plan.heads), np.array(plan.nuts)
    lengths = np.round(plan.screw_lengths, 1)
    lines = []
    kinds = {"socket": (SOCKET_SCREW, "head on the stack's top face"),
             "countersunk": (COUNTERSUNK_SCREW, "head flush in a countersink of the upper arm")}
    for head, (name, where) in kinds.items():
        for nut in ("lock", "thin"):
            mine = (heads == head) & (nuts == nut)
            for length in np.unique(lengths[mine]):
                n = int(np.count_nonzero(mine & (lengths == length)))
                stock = stock_length(length)
                end_note = ("through a lock nut under the stack" if nut == "lock" else
                            "ends inside the lower arm" if length == stock else
                            f"cut to {length:g} mm to end inside the lower arm")
                lines.append(BomLine("screw", M3.screw_label(stock, kind=name), n, "pcs",
                                     f"{where}; {end_note}"))
    socket = heads == "socket"
    n_lock = int(np.count_nonzero(nuts == "lock"))
    n_thin = int(np.count_nonzero(nuts == "thin"))
    if n_lock:
        lines.append(BomLine("nut", M3.nut_label, n_lock, "pcs",
                             f"under the bottom layer; {M3.nut_note}"))
    if n_thin:
        lines.append(BomLine("nut", f"{M3.name} {THIN_NUT} ({M3_THIN_NUT[1]:g} mm)", n_thin,
                             "pcs", f"pressed into a {NUT_POCKET[0]:g} mm hex pocket, "
                             f"{NUT_POCKET[1]:g} mm deep, of the lower arm; medium threadlocker "
                             "on the screw, turned in until the joint turns freely"))
    n_washers = int(np.count_nonzero(socket)) + n_lock
    lines.append(BomLine("washer", M3.washer_label, n_washers,
                         "pcs", "under each socket head and each lock nut"))
    spacers = np.round(plan.spacers[plan.spacers > 0], 1)
    for length in np.unique(spacers):
        lines.append(BomLine("spacer", f"{M3.name} spacer sleeve {SPACER_ID:g} x {SPACER_OD:g} x "
                                       f"{length:g} mm",
                             int(np.count_nonzero(spacers == length)), "pcs",
                             "between the two arms of a joint, through the layers between"))
    return lines, (len(plan.heads), len(plan.nuts), n_washers)


def _qty(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _csv(lines) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for ln in lines:
        writer.writerow([csv_cell(v) for v in (ln.item, ln.size, _qty(ln.qty), ln.unit,
                                               ln.note, ln.mark, " ".join(ln.arms))])
    return buf.getvalue()


def _table(lines, name: str, params: FabricationParams) -> str:
    def note(ln):
        return "; ".join(x for x in (ln.note, ln.mark and f"marked: {ln.mark}") if x)
    rows = [("item", "size", "qty", "note")] + [
        (ln.item, ln.size, f"{_qty(ln.qty)} {ln.unit}", note(ln)) for ln in lines]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    out = [f"Bill of materials: {name} (process {params.process})"]
    for r, ln in zip(rows, (None, *lines)):
        out.append("  ".join(c.ljust(wd) for c, wd in zip(r[:3], widths)) + "  " + r[3])
        if ln is not None and ln.arms:
            out += textwrap.wrap(compact_ids(ln.arms), TABLE_WIDTH, initial_indent="    arms ",
                                 subsequent_indent=" " * 9, break_on_hyphens=False)
    return "\n".join(s.rstrip() for s in out)


def _legend(lines, params: FabricationParams) -> list:
    """What the mark and arms columns of ``bom.md`` mean."""
    if not any(ln.arms for ln in lines):
        return []
    if params.process == "wood":
        said = "Every part is scored with its arm id and part name (cutlist.dxf, ENGRAVE). "
    else:
        said = ("Every arm is marked on its outer face: its id where it fits, otherwise its "
                "part name. ")
        if any("dimple" in ln.mark or " bar" in ln.mark for ln in lines):
            said += ("The shortest carry a tally of the part number: one bar across the arm "
                     "for five, one dimple for each one more, dimples in pairs across the "
                     "arm (P7: one bar, two dimples). ")
    return ["", said + "Arm ids are listed in order; `S01U02A1/2` stands for S01U02A1 and "
            "S01U02A2. bom.csv lists every id in full."]


def _markdown(lines, name: str, params: FabricationParams) -> str:
    out = [f"# Bill of materials: {name}", "",
           f"Process: {params.process}. Arms {params.arm_width:g} mm wide, "
           f"{params.thickness:g} mm thick; stack height {params.stack_height:g} mm "
           f"({params.layers} layers with {params.layer_gap:g} mm gaps); holes "
           f"{params.hole_diameter:g} mm.", "",
           "| item | size | qty | unit | note | mark | arms |", "|---|---|---:|---|---|---|---|"]
    out += [f"| {md_cell(ln.item)} | {md_cell(ln.size)} | {_qty(ln.qty)} | {md_cell(ln.unit)} "
            f"| {md_cell(ln.note)} | {md_cell(ln.mark)} | {md_cell(compact_ids(ln.arms))} |"
            for ln in lines]
    return "\n".join(out + _legend(lines, params)) + "\n"
