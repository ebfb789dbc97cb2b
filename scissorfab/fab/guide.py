"""``assembly.pdf``: a printed guide to put the arms together, for either process.

:func:`plan_assembly` decides the order of assembly from the structure alone: unit by
unit along the chain (segment by segment, each segment's units in order), each unit's two
arms pinned at their revolute joint and then to the units already built; every joint is
numbered in that order, 1, 2, ... . :func:`guide_pages` turns the plan into pages (pure
data, :mod:`scissorfab.fab.pdf` primitives): an overview with the parts, the layers, the
hardware and the order, then the structure at t = 0 (the compact state, as built) drawn
segment by segment, or a few units at a time, with every arm and joint labelled and the
steps as text beside it. :func:`write_assembly_guide` writes them.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.model.structure import PIN_NAMES, Structure
from .cutlist import PartGroups, group_parts
from .guide_drawing import (BOTTOM_COLOR, TOP_COLOR, chunk_extent, draw_chunk, draw_overview,
                            flow_text)
from .layers import arm_layers
from .params import FabricationParams
from .pdf import A4_LANDSCAPE, Line, Page, Style, Text, write_pdf

__all__ = ["GUIDE_NAME", "UNITS_PER_PAGE", "Joint", "Step", "AssemblyPlan", "plan_assembly",
           "guide_pages", "write_assembly_guide"]

GUIDE_NAME = "assembly.pdf"
#: Units drawn on one page at most: a longer segment is split into nearly equal runs, so
#: that each page's arms are drawn large enough to label (circle-flower: 6 units a page).
UNITS_PER_PAGE = 6


@dataclass(frozen=True, slots=True)
class Joint:
    """One joint (a connection: a pin, or a screw, through two arms).

    Attributes
    ----------
    number : int
        1-based, in the order of assembly.
    connection : int
        Row of ``topology.connections``.
    upper, lower : tuple of (int, str)
        The upper and the lower arm's (arm number, pin name "l", "o" or "r").
    position : ndarray, shape (2,)
        Where the joint is at t = 0 (mm).
    hardware : str
        What makes it, e.g. ``"printed pin + cap"`` or ``"M3x16 socket screw, 2 washers,
        lock nut"``.
    """

    number: int
    connection: int
    upper: tuple
    lower: tuple
    position: np.ndarray
    hardware: str


@dataclass(frozen=True, slots=True)
class Step:
    """Step ``number`` (1-based): unit ``unit``'s arms (A1, A2) and the joints it makes."""

    number: int
    unit: int
    arms: tuple
    joints: tuple


@dataclass(frozen=True, slots=True)
class AssemblyPlan:
    """Everything the guide says.

    Attributes
    ----------
    name : str
    structure : Structure
    params : FabricationParams
    groups : PartGroups
    parts : tuple of str, length A
        Part type ("P1", ...) of every arm.
    layers : ndarray of int, shape (A,)
        Layer of every arm, 0 the bottom.
    joints : tuple of Joint
        In the order of assembly (``joints[k].number == k + 1``).
    steps : tuple of Step
        One per unit, in the order of assembly.
    pages : tuple of (int, tuple of int)
        Every drawing page's segment and the steps (indices into ``steps``) it shows.
    """

    name: str
    structure: Structure
    params: FabricationParams
    groups: PartGroups
    parts: tuple
    layers: np.ndarray
    joints: tuple
    steps: tuple
    pages: tuple

    def unit_name(self, step: Step, *, short: bool = False) -> str:
        """A step's unit as its arms' ids name it: ``"S01U03"`` (``short``: ``"U03"``)."""
        ident = self.structure.topology.ids[step.arms[0]]
        if ident[-2:] in ("A1", "A2"):
            ident = ident[:-2]
        if short and ident.startswith("S") and "U" in ident:
            ident = "U" + ident.split("U", 1)[1]
        return ident

    def label(self, arm: int) -> str:
        """An arm's label in the drawings: id and part type (and layer, with 4 layers)."""
        text = f"{self.structure.topology.ids[arm]} {self.parts[arm]}"
        return text + (f" L{self.layers[arm] + 1}" if self.params.layers > 2 else "")


def _hardware(plan, k: int, params: FabricationParams) -> str:
    """What makes joint ``k`` of a :class:`~scissorfab.fab.pins.PinPlan`."""
    from .hardware import stock_length

    if params.pin_kind == "snap":
        return "snap pin"
    if params.pin_kind == "printed":
        if params.process == "print":
            return "printed pin + cap"
        return f"{params.pin_diameter:g} mm pin, held on both sides"
    if params.layers == 2:
        nut = "lock nut" if plan.nuts[k] == "lock" else "nut"
        return f"{params.pin_kind.upper()}x{plan.screw_length:g} socket screw, 2 washers, {nut}"
    length = float(plan.screw_lengths[k])
    stock = stock_length(length)
    if plan.heads[k] == "socket":
        text = f"M3x{stock:g} socket screw + washer"
    else:
        text = f"M3x{stock:g} countersunk screw"
    if abs(stock - length) > 1e-6:
        text += f" cut to {length:.1f} mm"
    text += ", washer + lock nut" if plan.nuts[k] == "lock" else ", thin nut in pocket"
    if plan.spacers[k] > 0:
        text += f", spacer {plan.spacers[k]:.1f} mm"
    return text


def _chain_order(structure: Structure) -> list:
    """Units along the chain: segment by segment, each in order along its segment."""
    order = [int(u) for j in range(structure.topology.n_segments)
             for u in structure.segment_units(j)]
    seen = set(order)
    return order + [u for u in range(structure.n_units) if u not in seen]


def plan_assembly(structure: Structure, params: FabricationParams, *,
                  name: str = "scissorfab", units_per_page: int = UNITS_PER_PAGE
                  ) -> AssemblyPlan:
    """The order of assembly, the joints' numbers and hardware, and the pages' contents.

    A unit's joints are those that its arms complete with the arms already placed: its
    revolute joint first, then its joints to the units before (for a closed ring the last
    unit also closes onto the first), in connection order.
    """
    from .pins import plan_pins

    params.check()
    top = structure.topology
    pins = plan_pins(structure, params)
    layer = arm_layers(structure, params.layers)
    groups = group_parts(structure)
    parts = tuple(groups.parts[g].name for g in groups.part_of)
    conn = top.connections
    flat = structure.pin_positions
    placed = np.zeros(structure.n_arms, dtype=bool)
    done = np.zeros(len(conn), dtype=bool)
    joints: list = []
    steps: list = []
    step_of_unit: dict = {}
    for u in _chain_order(structure):
        arms = tuple(int(a) for a in top.units[u])
        placed[list(arms)] = True
        ready = np.flatnonzero(~done & placed[conn // 3].all(axis=1))
        revolute = (conn[ready] % 3 == 1).all(axis=1) & np.isin(conn[ready] // 3, arms).all(axis=1)
        mine = []
        for k in list(ready[revolute]) + list(ready[~revolute]):
            p, q = (int(v) for v in conn[k])
            if layer[p // 3] < layer[q // 3]:
                p, q = q, p
            joints.append(Joint(number=len(joints) + 1, connection=int(k),
                                upper=(p // 3, PIN_NAMES[p % 3]),
                                lower=(q // 3, PIN_NAMES[q % 3]),
                                position=(flat[p] + flat[q]) / 2,
                                hardware=_hardware(pins, int(k), params)))
            mine.append(len(joints))
        done[ready] = True
        step_of_unit[u] = len(steps)
        steps.append(Step(number=len(steps) + 1, unit=u, arms=arms, joints=tuple(mine)))
    pages = []
    for j in range(top.n_segments):
        units = [step_of_unit[int(u)] for u in structure.segment_units(j)]
        runs = -(-len(units) // max(1, units_per_page))
        for chunk in np.array_split(np.array(units, dtype=int), runs):
            pages.append((j, tuple(int(s) for s in chunk)))
    return AssemblyPlan(name=name, structure=structure, params=params, groups=groups,
                        parts=parts, layers=layer, joints=tuple(joints), steps=tuple(steps),
                        pages=tuple(pages))


def _part_text(part, params: FabricationParams) -> str:
    a, b = part.beams
    if params.process == "wood":
        holes = " / ".join(f"{x:.1f}" for x in part.holes_from_end(params.arm_width))
        shape = (f"straight, {part.length(params.arm_width):.1f} x {params.arm_width:g} mm, "
                 f"holes at {holes} mm from one end")
    else:
        cos_phi = np.clip((a * a + b * b - part.chord ** 2) / (2 * a * b), -1.0, 1.0)
        shape = f"beams {a:.2f} + {b:.2f} mm, bent {np.degrees(np.arccos(cos_phi)):.1f} deg"
    return f"{part.name} x {part.qty}: {shape}; arms " + ", ".join(part.ids)


def _layer_lines(plan: AssemblyPlan) -> list:
    if plan.params.layers == 2:
        return ["Two layers: every A1 arm lies on the top layer, every A2 arm on the bottom "
                "layer, so each joint joins a top arm over a bottom arm. In the drawings "
                "top-layer arms are solid dark blue, bottom-layer arms "
                "dashed orange."]
    return [f"{plan.params.layers} layers, L1 the bottom. In every unit A1 lies over A2; the "
            "1st, 3rd, 5th ... unit of the order below lie on L1 (A2) and L2 (A1), the 2nd, "
            "4th ... on L3 (A2) and L4 (A1), so neighbouring units never share a layer. Each "
            "arm's label ends with its layer. A joint inside the stack is set flush "
            "(countersunk head, thin nut pressed into a hex pocket; see cutlist.md). Drawn: "
            "A1 solid dark blue, A2 dashed orange."]


def _hardware_lines(plan: AssemblyPlan) -> list:
    params, n = plan.params, len(plan.joints)
    counts = Counter(j.hardware for j in plan.joints)
    if params.pin_kind == "printed" and params.process == "print":
        return [f"{n} printed pins and {n} caps, one set per joint (they print with the arms). "
                "At a joint push the pin up from below through the bottom arm's hole and the "
                "top arm's, then press the cap onto it from above; a drop of glue keeps it."]
    if params.pin_kind == "snap":
        return [f"{n} printed snap pins, one per joint (they print with the arms, lying on "
                "their side). At a joint push the pin up from below through the bottom arm's "
                "hole and the top arm's until its split tip snaps out above the top arm; no "
                "caps, no glue. Pull the prongs together to take it out again."]
    lines = [f"{q} joints: {hw}" for hw, q in sorted(counts.items())]
    if params.pin_kind == "m3" and params.layers == 2:
        lines.append("Each joint: the screw goes in from the top through a washer, the top "
                     "arm and the bottom arm, then a washer and the lock nut underneath. "
                     "Tighten until the joint turns freely without play.")
    elif params.pin_kind == "m2":
        lines.append("Each joint: the screw goes in from the top through a washer, the top "
                     "arm and the bottom arm, then a washer and the nut underneath, with a "
                     "drop of medium threadlocker on the thread. Turn the nut on until the "
                     "joint turns freely without play, and let the threadlocker set.")
    elif params.pin_kind == "m3":
        lines.append("Screws go in from above. A socket head sits on a washer and a lock nut "
                     "under one on the stack's outer faces; inside the stack a countersunk "
                     "head sits flush in its countersink and a thin nut is pressed into its "
                     "hex pocket (threadlocker on the screw). Tighten until the joint turns "
                     "freely without play.")
    return lines


def _order_lines(plan: AssemblyPlan, first_page: int) -> list:
    top = plan.structure.topology
    out = ["Build unit by unit in the order of the steps. For each unit lay its A2 arm, "
           "put its A1 arm over it and join their middle holes (o, the unit's revolute "
           "joint), then join it to the unit before at the two joints where their ends "
           "meet: the r end of each arm of the unit before to the l end of the other arm "
           "of this unit, the A1 arm over the A2 arm."
           + (" The last unit also closes the ring onto the first." if top.closed else ""),
           "Joints are numbered in this order on every page: joint 1 is made first."]
    for n, (seg, chunk) in enumerate(plan.pages):
        a, b = plan.steps[chunk[0]], plan.steps[chunk[-1]]
        ua, ub = (plan.unit_name(s) for s in (a, b))
        out.append(f"Page {n + first_page}: segment S{seg + 1:02d}, {ua}-{ub}, steps "
                   f"{a.number}-{b.number}, joints {a.joints[0] if a.joints else '-'}-"
                   f"{b.joints[-1] if b.joints else '-'}")
    return out


def _intro_lines(plan: AssemblyPlan, first_page: int) -> list:
    """The first page's text, as (text, size, font) lines."""
    s, p = plan.structure, plan.params
    out = [(f"{plan.name}: assembly guide", 16, "bold"),
           (f"{s.n_units} units, {s.n_arms} arms of {plan.groups.n_distinct} part types, "
            f"{len(plan.joints)} joints; {'closed ring' if s.closed else 'open chain'}. "
            f"Process {p.process}, {p.material}, arms {p.arm_width:g} mm wide and "
            f"{p.thickness:g} mm thick. Drawn as built, at t = 0 (the compact state). "
            "Lengths in mm.", 8, "regular")]
    for title, lines, size in (
            ("Parts", [_part_text(q, p) for q in plan.groups.parts], 7),
            ("Layers", _layer_lines(plan), 8), ("Hardware", _hardware_lines(plan), 8),
            ("Order of assembly", _order_lines(plan, first_page), 8)):
        out.append((title, 11, "bold"))
        out += [(line, size, "regular") for line in lines]
    return out


def _step_lines(plan: AssemblyPlan, chunk) -> list:
    ids = plan.structure.topology.ids
    out = []
    for s in (plan.steps[k] for k in chunk):
        a1, a2 = s.arms
        out.append((f"Step {s.number}: unit {plan.unit_name(s)}", 8, "bold"))
        up, down = ("top", "bottom") if plan.params.layers == 2 else ("upper", "lower")
        out.append((f"{plan.label(a1)} ({up}) over {plan.label(a2)} ({down})", 7, "regular"))
        for n in s.joints:
            j = plan.joints[n - 1]
            (ua, pa), (la, pb) = j.upper, j.lower
            out.append((f"joint {n}: {ids[ua]}.{pa} over {ids[la]}.{pb}: {j.hardware}",
                        7, "regular"))
    return out


def guide_pages(plan: AssemblyPlan) -> tuple:
    """The pages of the guide (:class:`~scissorfab.fab.pdf.Page`), first the overview."""
    w, h = A4_LANDSCAPE
    intro: list[list] = [[]]
    for _ in range(5):      # the page numbers in the text depend on the pages it takes
        n_intro = len(intro)
        intro = flow_text(_intro_lines(plan, n_intro + 1), first=[(10, 12, 145, h - 10)],
                          then=[(10, 12, 145, h - 10), (152, 12, w - 10, h - 10)])
        if len(intro) == n_intro:
            break
    overview = draw_overview(plan, box=(158, 20, w - 10, h - 20), labels=True)
    pages = [Page(tuple(intro[0]) + tuple(overview))] + [Page(tuple(p)) for p in intro[1:]]
    total = len(pages) + len(plan.pages)
    for seg, chunk in plan.pages:
        a, b = plan.steps[chunk[0]], plan.steps[chunk[-1]]
        title = (f"{plan.name}: segment S{seg + 1:02d}, units "
                 f"{plan.unit_name(a, short=True)}-{plan.unit_name(b, short=True)} "
                 f"(steps {a.number}-{b.number})")
        items = [Text((10, h - 12), title, size=12, font="bold"),
                 Text((w - 10, h - 12), f"page {len(pages) + 1} of {total}", size=8,
                      align="right")]
        items += _legend(10, h - 19, plan.params.layers)
        items += _chunk_page(plan, chunk, w, h)
        pages.append(Page(tuple(items)))
    return tuple(pages)


#: A segment page's two layouts: drawing box, step-text columns and overview box (mm).
#: Beside: the steps in a column on the right; below: a run of units much wider than
#: tall gets the page's width, and the steps go underneath.
LAYOUTS = {"beside": ((10, 10, 200, 186), [(206, 62, 289, 186)], (206, 10, 289, 58)),
           "below": ((10, 66, 287, 186), [(10, 6, 82, 62), (86, 6, 158, 62),
                                          (162, 6, 226, 62)], (230, 8, 287, 62))}


def _chunk_page(plan: AssemblyPlan, chunk, w: float, h: float) -> list:
    """A segment page's drawing, steps and overview, in the layout that draws it larger."""
    dx, dy = chunk_extent(plan, chunk)

    def scale(layout):
        x0, y0, x1, y1 = LAYOUTS[layout][0]
        return min((x1 - x0 - 16) / max(dx, 1e-9), (y1 - y0 - 16) / max(dy, 1e-9))

    layout = "below" if scale("below") > 1.15 * scale("beside") else "beside"
    drawing, columns, overview = LAYOUTS[layout]
    items = draw_chunk(plan, chunk, box=drawing)
    items += flow_text(_step_lines(plan, chunk), first=columns, then=[])[0]
    items += draw_overview(plan, box=overview, labels=False, highlight=chunk)
    return items


def _legend(x: float, y: float, layers: int) -> list:
    out: list = []
    up, down = (("top layer (A1)", "bottom layer (A2)") if layers == 2 else
                ("A1, upper arm of its unit", "A2, lower arm of its unit"))
    for dx, color, dash, text in ((0, TOP_COLOR, (), up), (45, BOTTOM_COLOR, (1.6, 1.0), down),
                                  (95, (0.72, 0.72, 0.72), (), "already built")):
        out.append(Line((x + dx, y + 1), (x + dx + 9, y + 1), Style(stroke=color, width=0.7,
                                                                  dash=dash)))
        out.append(Text((x + dx + 11, y), text, size=7))
    out.append(Text((x + 135, y), "(n) joint n, in the order of assembly", size=7))
    return out


def write_assembly_guide(structure: Structure, params: FabricationParams, out_dir, *,
                         name: str = "scissorfab") -> Path:
    """Write ``assembly.pdf`` into ``out_dir``; returns its path."""
    plan = plan_assembly(structure, params, name=name)
    return write_pdf(Path(out_dir) / GUIDE_NAME, guide_pages(plan),
                     title=f"{name}: assembly guide")
