"""What each printed arm carries so that a maker can tell it apart.

Every mark is a pocket cut ``engrave_depth`` into the arm's outer face, on its longer beam
between the walls of the pin holes, so it changes neither the footprint (the clearance
check) nor a hole wall. In order of preference:

1. ``"id"``: the arm's full id, at least ``MIN_TEXT_HEIGHT`` tall (the arm's own name).
2. ``"part"``: its part name (``P2``: congruent arms share one, see
   :func:`scissorfab.fab.cutlist.group_parts`), at least ``MIN_MARK_HEIGHT`` tall.
3. ``"code"``: the part number as a tally a finger or eye counts on a short beam: one
   bar across the beam for every five, one round dimple for every one left over
   (P7 = one bar, two dimples), the dimples in pairs across the beam where two fit.
   Bars are ``BAR_WIDTH`` wide and dimples ``DOT`` across, ``CODE_GAP`` apart: two nozzle
   widths or more of a 0.4 mm nozzle each.
4. ``"part"`` again, smaller, down to ``MIN_TEXT_HEIGHT``, when the tally is too long.
5. ``"none"``, with the reason, when not even that fits.

Each keeps the wall's distance from every hole, the shorter beam's end hole included
(a sharp bend brings it over the longer beam).

Only arithmetic here (no solids), so the bill of materials can say how every arm is
marked without building it; :func:`scissorfab.fab.solids.arm_solid` cuts the pockets.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..core.model.geometry import perp
from .font import CELL_HEIGHT, text_polygons, text_width
from .params import FIT, MM, WALL, FabricationParams

__all__ = ["MIN_TEXT_HEIGHT", "MIN_MARK_HEIGHT", "TEXT_STROKE", "DOT", "BAR_WIDTH",
           "CODE_GAP", "Mark", "beam_room", "label_frame", "code_counts", "code_length",
           "choose_mark", "mark_polygons", "plan_marks"]

MIN_TEXT_HEIGHT = 1.5 * MM   # below this an engraved id is not legible on FDM prints
MIN_MARK_HEIGHT = 3.0 * MM   # a part name this tall reads at a glance (0.5 mm strokes)
TEXT_STROKE = 0.5 * MM       # about one nozzle width and a bit
TEXT_OVERHANG = math.sqrt(2) * TEXT_STROKE   # strokes beyond the grid box, both ends
DOT = 1.2 * MM               # tally dimple: three 0.4 mm extrusions across
BAR_WIDTH = 0.8 * MM         # tally bar: two extrusions wide
CODE_GAP = 0.8 * MM          # ridge left between two tally marks
CODE_BAR = 5                 # a bar counts this many dimples
DOT_SIDES = 16
_PART_NAME = re.compile(r"P([1-9][0-9]*)")


@dataclass(frozen=True, slots=True)
class Mark:
    """How one arm is marked.

    Attributes
    ----------
    kind : str
        ``"id"``, ``"part"``, ``"code"`` or ``"none"``.
    text : str
        The engraved text (the id or the part name); for ``"code"`` the part name the
        tally counts; ``""`` for ``"none"``.
    height : float
        Height of the engraved text (mm); 0 for a tally or no mark.
    reason : str
        Why the arm carries no mark (``"none"`` only).
    """

    kind: str
    text: str = ""
    height: float = 0.0
    reason: str = ""

    @property
    def marked(self) -> bool:
        return self.kind != "none"

    def describe(self) -> str:
        """The mark in words, for the bill of materials."""
        if self.kind == "id":
            return "id engraved"
        if self.kind == "part":
            return f"{self.text} engraved"
        if self.kind == "code":
            bars, dots = code_counts(_coded_number(self.text))
            words = ([f"{bars} bar{'s' * (bars != 1)}"] if bars else []) + (
                [f"{dots} dimple{'s' * (dots != 1)}"] if dots else [])
            return f"{' + '.join(words)} ({self.text})"
        return "no mark"


def _part_number(name: str) -> int | None:
    m = _PART_NAME.fullmatch(name or "")
    return int(m.group(1)) if m else None


def _coded_number(name: str) -> int:
    number = _part_number(name)
    assert number is not None           # a code mark is only given to a part name
    return number


def beam_room(pins, params: FabricationParams):
    """The longer beam and the length of it clear of both hole walls.

    Returns
    -------
    (o, d, keep, span)
        Centre pin o (2,), unit vector from o along the beam (2,), distance from a hole
        centre to the end of its wall (mm), and the length between the two walls (mm,
        negative when the walls overlap).
    """
    l, o, r = np.asarray(pins, dtype=float)
    lengths = np.hypot(*(l - o)), np.hypot(*(r - o))
    end = l if lengths[0] >= lengths[1] else r
    b = max(lengths)
    keep = params.hole_diameter / 2 + WALL
    return o, (end - o) / b, keep, b - 2 * keep


def _reading_angle(d) -> float:
    angle = math.atan2(d[1], d[0])
    if d[0] < -1e-12 or (abs(d[0]) <= 1e-12 and d[1] < 0):
        angle += math.pi     # read left to right
    return angle


def label_frame(pins, text: str, params: FabricationParams, *,
                min_height: float = MIN_TEXT_HEIGHT):
    """Where ``text`` fits on the longer beam, between the hole walls.

    Returns
    -------
    (height, centre, angle) or None
        Text height (mm), centre (2,), baseline direction (rad, reading left to right in
        the plane of ``pins``); None when it would be smaller than ``min_height``.
    """
    o, d, keep, span = beam_room(pins, params)
    # a square cap's corner lies stroke / sqrt(2) from the end of its stroke, so the
    # strokes stay that close to the glyphs' grid box and no closer to a wall
    room = span - TEXT_OVERHANG
    across = params.arm_width - 2 * WALL - TEXT_OVERHANG
    height = min(0.6 * params.arm_width, across,
                 room * CELL_HEIGHT / max(text_width(len(text)), 1e-9))
    if not text or height < min_height:
        return None
    centre = o + d * (keep + span / 2)
    return height, centre, _reading_angle(d)


def code_counts(number: int) -> tuple:
    """Bars and dimples of the tally for part ``number``: ``divmod(number, CODE_BAR)``."""
    return divmod(int(number), CODE_BAR)


def _dot_rows(params: FabricationParams) -> int:
    """Dimples side by side across the beam: two (in pairs, as on a domino) when they fit."""
    return 2 if 2 * DOT + CODE_GAP <= params.arm_width - 2 * WALL + FIT else 1


def _code_columns(number: int, params: FabricationParams) -> list:
    """Width along the beam and dimples across of each column of the tally."""
    bars, dots = code_counts(number)
    rows = _dot_rows(params)
    cols = [(BAR_WIDTH, 0)] * bars
    while dots > 0:
        cols.append((DOT, min(rows, dots)))
        dots -= rows
    return cols


def code_length(number: int, params: FabricationParams) -> float:
    """Length of the tally for part ``number`` along the beam (mm)."""
    cols = _code_columns(number, params)
    return sum(w for w, _ in cols) + max(len(cols) - 1, 0) * CODE_GAP


def _bar_length(params: FabricationParams) -> float:
    return min(0.5 * params.arm_width, params.arm_width - 2 * WALL)


def _code_across(number: int, params: FabricationParams) -> float:
    """Width of the tally across the beam (mm)."""
    bars, _ = code_counts(number)
    rows = max((n for _, n in _code_columns(number, params)), default=0)
    dots = rows * DOT + max(rows - 1, 0) * CODE_GAP
    return max(_bar_length(params) if bars else 0.0, dots)


def _candidates(pins, ident: str, part: str, params: FabricationParams) -> list:
    """Marks that fit between the hole walls of the longer beam, best first, each with
    its length along the beam and its width across it (mm)."""
    out = []

    def text(kind, what, least):
        frame = label_frame(pins, what, params, min_height=least)
        if frame is not None:
            h = frame[0]
            out.append((Mark(kind, what, h),
                        text_width(len(what)) * h / CELL_HEIGHT + TEXT_OVERHANG,
                        h + TEXT_OVERHANG))

    text("id", ident, MIN_TEXT_HEIGHT)
    if part:
        text("part", part, MIN_MARK_HEIGHT)
    number = _part_number(part)
    if (number is not None and code_length(number, params) <= beam_room(pins, params)[3]
            and DOT <= params.arm_width - 2 * WALL + FIT):
        out.append((Mark("code", part), code_length(number, params),
                    _code_across(number, params)))
    if part:
        text("part", part, MIN_TEXT_HEIGHT)
    return out


def _clear_of_the_far_hole(pins, params: FabricationParams, along: float,
                           across: float) -> bool:
    """Whether a mark ``along`` x ``across`` mm, centred between the walls of the longer
    beam, keeps clear of the wall of the shorter beam's end hole (a sharp bend brings it
    over the longer beam)."""
    l, _, r = np.asarray(pins, dtype=float)
    o, d, keep, span = beam_room(pins, params)
    far = r if np.hypot(*(l - o)) >= np.hypot(*(r - o)) else l     # as beam_room chose
    q = far - o
    u = float(q @ d) - (keep + span / 2)
    v = float(q @ perp(d))
    gap = math.hypot(max(abs(u) - along / 2, 0.0), max(abs(v) - across / 2, 0.0))
    return gap >= keep - FIT


def choose_mark(pins, ident: str, part: str, params: FabricationParams) -> Mark:
    """The most telling mark that fits arm ``pins`` (see the module docstring).

    Parameters
    ----------
    pins : ndarray, shape (3, 2)
        l, o, r (mm).
    ident : str
        The arm's id.
    part : str
        Its part name (``"P3"``), or ``""`` when unknown.
    """
    if params.engrave_depth <= 0:
        return Mark("none", reason="engrave_depth is 0")
    if params.arm_width - 2 * WALL + FIT < min(DOT, MIN_TEXT_HEIGHT + TEXT_OVERHANG):
        return Mark("none", reason=f"{params.arm_width:g} mm arms leave "
                    f"{params.arm_width - 2 * WALL:.2f} mm between their edge walls, too "
                    f"narrow for a {DOT:g} mm dimple or {MIN_TEXT_HEIGHT:g} mm text")
    candidates = _candidates(pins, ident, part, params)
    for mark, along, across in candidates:
        if _clear_of_the_far_hole(pins, params, along, across):
            return mark
    if candidates:
        return Mark("none", reason="its bend brings the end hole of its shorter beam over "
                    "its longer beam, where the mark would go")
    span = beam_room(pins, params)[3]
    number = _part_number(part)
    need = MIN_TEXT_HEIGHT * text_width(len(part or ident)) / CELL_HEIGHT + TEXT_OVERHANG
    if number is not None:
        need = min(need, code_length(number, params))
    return Mark("none", reason=f"{max(span, 0.0):.2f} mm of its longer beam lies between "
                f"the hole walls; the smallest mark of {part or ident} needs {need:.2f} mm")


def _code_polygons(number: int, params: FabricationParams) -> list:
    """The tally along +x, centred on the origin; counter-clockwise polygons (mm)."""
    x = -code_length(number, params) / 2
    half_bar = _bar_length(params) / 2
    a = 2 * math.pi * np.arange(DOT_SIDES) / DOT_SIDES
    ring = DOT / 2 * np.column_stack([np.cos(a), np.sin(a)])
    pitch = DOT + CODE_GAP
    out = []
    for w, dots in _code_columns(number, params):
        c = x + w / 2
        if dots == 0:
            out.append(np.array([[c - w / 2, -half_bar], [c + w / 2, -half_bar],
                                 [c + w / 2, half_bar], [c - w / 2, half_bar]]))
        for i in range(dots):
            out.append(ring + np.array([c, (i - (dots - 1) / 2) * pitch]))
        x += w + CODE_GAP
    return out


def mark_polygons(pins, mark: Mark, params: FabricationParams):
    """The pockets of ``mark`` on arm ``pins``, in the plane of ``pins``.

    Returns
    -------
    (list of ndarray, float)
        Counter-clockwise polygons, each shape (n, 2) (mm), to be united; and the
        direction the mark reads along (rad). No polygons for ``"none"``.
    """
    if mark.kind in ("id", "part"):
        frame = label_frame(pins, mark.text, params, min_height=0.0)
        height, centre, angle = frame
        rects = text_polygons(mark.text, height=min(height, mark.height), stroke=TEXT_STROKE,
                              centre=centre, angle=angle)
        return list(rects), angle
    if mark.kind == "code":
        o, d, keep, span = beam_room(pins, params)
        angle = _reading_angle(d)
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, -s], [s, c]])
        centre = o + d * (keep + span / 2)
        polygons = _code_polygons(_coded_number(mark.text), params)
        return [p @ rot.T + centre for p in polygons], angle
    return [], 0.0


def plan_marks(structure, params: FabricationParams, groups=None) -> tuple:
    """Every arm's :class:`Mark`, in arm order.

    ``groups`` (:class:`scissorfab.fab.cutlist.PartGroups`) names the parts; by default
    :func:`~scissorfab.fab.cutlist.group_parts` at its default tolerance, as the bill of
    materials groups them.
    """
    if groups is None:
        from .cutlist import group_parts
        groups = group_parts(structure)
    ids = structure.topology.ids
    return tuple(choose_mark(structure.pins[k], ids[k], groups.parts[g].name, params)
                 for k, g in enumerate(groups.part_of))
