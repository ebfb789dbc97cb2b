"""DXF cut list of straight arms for a laser cutter or CNC router (ezdxf, R2010, mm).

Layers follow the usual laser convention: CUT red (closed outlines), DRILL green (true
circles, cut first), ENGRAVE blue (labels and grain arrows), ANNOTATION grey (sheet border
and title, never cut). Each arm is one closed LWPOLYLINE of lines and bulge arcs; outlines
are offset outward and holes inward by kerf / 2 so the finished part has its nominal size.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ...atomic import atomic_path, source_date
from ...errors import Code, GeometryError, Problem
from ..params import MM, FabricationParams

__all__ = ["LAYERS", "BarFrames", "bar_frames", "part_size", "bar_outline", "hole_radius",
           "write_dxf"]

# name: (AutoCAD colour index, what a laser operator does with it)
LAYERS = {
    "CUT": (1, "cut through: closed outlines"),
    "DRILL": (3, "pin holes: cut or drill first"),
    "ENGRAVE": (5, "score: part labels and grain arrows"),
    "ANNOTATION": (8, "sheet border and title: never cut"),
}
#: Added when joints are set flush (four wooden layers, :func:`..pins.flush_features`).
SEAT_LAYERS = {
    "COUNTERSINK": (6, "countersink 90 deg for an M3 countersunk head, on the engraved face"),
    "NUT_POCKET": (4, "hex pocket {0:g} mm across flats, {1:g} mm deep, for an M3 thin nut "
                      "pressed in, on the back face"),
}
TEXT_WIDTH = 0.9      # advance of a capital in the standard font, per unit of text height
LABEL_MARGIN = 0.5 * MM
MIN_TEXT = 0.8 * MM
TITLE_HEIGHT = 7.0 * MM  # LibreCAD 2.2 draws a stray arc in 'sc' at 5-6 mm
# The title starts this far in from the sheet's left edge: LibreCAD's dxf2pdf draws a small
# circle over text that starts exactly at the drawing's left extent.
TITLE_INSET = 5.0 * MM


@dataclass(frozen=True, slots=True)
class BarFrames:
    """Straight arms in their part frames: the bar axis along x.

    Attributes
    ----------
    axis : ndarray, shape (A, 2)
        Unit vector of every arm's axis in the structure's coordinates (l towards r).
    x : ndarray, shape (A, 3)
        Positions of l, o and r along the axis, measured from the first pin (mm), so
        min(x) = 0 for every arm.
    span : ndarray, shape (A,)
        Distance between the outermost pins (mm).
    """

    axis: np.ndarray
    x: np.ndarray
    span: np.ndarray


def bar_frames(pins: np.ndarray) -> BarFrames:
    """Part frames of straight arms, ``pins`` of shape (A, 3, 2)."""
    pins = np.asarray(pins, dtype=float)
    d = pins[:, 2] - pins[:, 0]
    n = np.linalg.norm(d, axis=1)
    # An arm with l = r still has an axis if o lies elsewhere.
    d = np.where((n == 0)[:, None], pins[:, 1] - pins[:, 0], d)
    n = np.linalg.norm(d, axis=1)
    if np.any(n == 0):
        raise GeometryError(Problem("", "an arm has all three pins at one point", Code.VALUE))
    axis = d / n[:, None]
    s = np.einsum("akj,aj->ak", pins - pins[:, :1], axis)
    x = s - s.min(axis=1, keepdims=True)
    return BarFrames(axis=axis, x=x, span=x.max(axis=1))


def part_size(span, params: FabricationParams) -> np.ndarray:
    """Bounding boxes (L, W) of the kerf-compensated outlines; shape (A, 2)."""
    span = np.asarray(span, dtype=float)
    g = params.arm_width + params.kerf
    return np.column_stack([span + g, np.full(span.shape, g)])


def bar_outline(span: float, params: FabricationParams) -> tuple:
    """Cut path of one bar in its part frame, as LWPOLYLINE vertices and bulges.

    The frame's box is [0, span + g] x [0, g] with g = arm_width + kerf; the pins lie on
    y = g / 2 from x = g / 2. Rounded ends are semicircles (bulge 1), so a straight arm is
    a stadium of four vertices; square ends make a rectangle. Counter-clockwise.

    Returns
    -------
    points : ndarray, shape (4, 2)
    bulges : ndarray, shape (4,)
    """
    g = params.arm_width + params.kerf
    R = g / 2
    if params.square_ends:
        pts = np.array([[0.0, 0.0], [span + g, 0.0], [span + g, g], [0.0, g]])
        return pts, np.zeros(4)
    pts = np.array([[R, 0.0], [R + span, 0.0], [R + span, g], [R, g]])
    return pts, np.array([0.0, 1.0, 0.0, 1.0])


def hole_radius(params: FabricationParams) -> float:
    """Radius of the drawn hole: nominal hole radius less kerf / 2 (mm)."""
    return params.hole_diameter / 2 - params.kerf / 2


def _label_and_arrow(x: np.ndarray, params: FabricationParams, label: str):
    """Where the label and the grain arrow go in the part frame, and the text height.

    The label goes in the longest gap between holes, the arrow in the next one; when that
    is too short for an arrow, the arrow shares the longest gap, after the label.
    """
    g = params.arm_width + params.kerf
    holes = np.sort(x) + g / 2
    gaps = np.diff(holes)
    order = np.argsort(gaps)[::-1]
    room = gaps - params.hole_diameter - 2 * LABEL_MARGIN
    big, other = int(order[0]), int(order[1])
    longest = 4.0 * params.arm_width
    height = min(0.45 * params.arm_width, room[big] / (TEXT_WIDTH * len(label)))
    start = holes[big] + params.hole_diameter / 2 + LABEL_MARGIN
    label_at = np.array([start + room[big] / 2, g / 2])
    arrow = None
    if min(room[other], longest) >= params.arm_width:
        length = min(room[other], longest)
        c = (holes[other] + holes[other + 1]) / 2
        arrow = np.array([[c - length / 2, g / 2], [c + length / 2, g / 2]])
    else:
        text_len = TEXT_WIDTH * height * len(label)
        spare = room[big] - text_len - 2 * LABEL_MARGIN
        if spare >= params.arm_width:
            length = min(0.8 * spare, longest)
            label_at[0] = start + text_len / 2
            c = start + text_len + 2 * LABEL_MARGIN + spare / 2
            arrow = np.array([[c - length / 2, g / 2], [c + length / 2, g / 2]])
    return label_at, max(height, MIN_TEXT), arrow


def _arrow_entities(msp, to_model, shaft: np.ndarray, size: float, layer: str) -> None:
    a, b = shaft
    head = np.array([[b[0] - size, b[1] + size / 2], b, [b[0] - size, b[1] - size / 2]])
    msp.add_line(tuple(to_model(a)), tuple(to_model(b)), dxfattribs={"layer": layer})
    msp.add_lwpolyline([tuple(p) for p in to_model(head)], format="xy",
                       dxfattribs={"layer": layer})


def _new_document(*, has_seats: bool):
    """An empty R2010 drawing in millimetres with the :data:`LAYERS` (and the
    :data:`SEAT_LAYERS` when ``has_seats``)."""
    import ezdxf

    from ..hardware import NUT_POCKET

    doc = ezdxf.new("R2010", setup=True)
    doc.units = ezdxf.units.MM
    doc.header["$MEASUREMENT"] = 1
    for name, (colour, description) in {**LAYERS, **(SEAT_LAYERS if has_seats else {})}.items():
        layer = doc.layers.add(name, color=colour)
        layer.description = description.format(*NUT_POCKET)
    return doc


def _seat_entities(msp, centre: np.ndarray, seat: int, angle_deg: float) -> None:
    """The outer circle of a flush-hardware seat at one pin (nothing for a plain pin)."""
    from ..hardware import (COUNTERSINK, COUNTERSINK_CLEARANCE, M3_COUNTERSUNK_HEAD, NUT_POCKET,
                           NUT_SEAT)
    from ..solids import circle_points

    if seat == COUNTERSINK:
        radius = (M3_COUNTERSUNK_HEAD[0] + COUNTERSINK_CLEARANCE) / 2
        msp.add_circle((float(centre[0]), float(centre[1])), radius,
                       dxfattribs={"layer": "COUNTERSINK"})
    elif seat == NUT_SEAT:
        # corners along the bar and flats across it, so the pocket is only its
        # across-flats size wide and leaves the most wood beside it
        hexagon = circle_points(centre, NUT_POCKET[0] / 2, outside=True, n=6,
                                start=float(np.radians(angle_deg)))
        msp.add_lwpolyline([tuple(map(float, q)) for q in hexagon], close=True,
                           dxfattribs={"layer": "NUT_POCKET"})


def _arm_entities(msp, k: int, *, frames: BarFrames, layout, params: FabricationParams,
                  label: str, seats: np.ndarray | None) -> None:
    """Arm ``k``: its outline (CUT), holes (DRILL), seats, label and grain arrow (ENGRAVE).

    ``seats`` is the arm's row of seat codes, shape (3,), or None without flush hardware.
    """
    from ezdxf.enums import TextEntityAlignment

    def to_model(p):
        return layout.to_model(k, p)

    g = params.arm_width + params.kerf
    deg = float(np.degrees(layout.angle[k]))
    pts, bulges = bar_outline(float(frames.span[k]), params)
    world = to_model(pts)
    msp.add_lwpolyline([(float(x), float(y), float(b)) for (x, y), b in zip(world, bulges)],
                       format="xyb", close=True, dxfattribs={"layer": "CUT"})
    centres = to_model(np.column_stack([frames.x[k] + g / 2, np.full(3, g / 2)]))
    r_hole = hole_radius(params)
    for i, c in enumerate(centres):
        msp.add_circle((float(c[0]), float(c[1])), r_hole, dxfattribs={"layer": "DRILL"})
        if seats is not None:
            _seat_entities(msp, c, int(seats[i]), deg)
    at, height, arrow = _label_and_arrow(frames.x[k], params, label)
    text = msp.add_text(label, height=height, dxfattribs={"layer": "ENGRAVE", "rotation": deg})
    text.set_placement(tuple(to_model(at)), align=TextEntityAlignment.MIDDLE_CENTER)
    if params.grain and arrow is not None:
        _arrow_entities(msp, to_model, arrow, 0.35 * params.arm_width, "ENGRAVE")


def _sheet_entities(msp, s: int, *, layout, params: FabricationParams, title: str) -> None:
    """Sheet ``s``'s border, two-line title and grain arrow (ANNOTATION)."""
    from ezdxf.enums import TextEntityAlignment

    w, h = layout.sheet_size
    off = layout.sheet_offset(s)
    corners = off + np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    msp.add_lwpolyline([tuple(c) for c in corners], close=True,
                       dxfattribs={"layer": "ANNOTATION"})
    lines = [f"{title} - sheet {s + 1} of {layout.n_sheets}",
             f"{params.stock}, sheet {w:g} x {h:g} mm, "
             f"kerf {params.kerf:g} mm (outlines +kerf/2, holes -kerf/2), units mm"]
    for i, line in enumerate(lines):
        y = h + TITLE_HEIGHT * (0.8 + 1.6 * (len(lines) - 1 - i))
        msp.add_text(line, height=TITLE_HEIGHT * (1.0 if i == 0 else 0.6),
                     dxfattribs={"layer": "ANNOTATION"}).set_placement(
                         (float(off[0] + TITLE_INSET), float(off[1] + y)))
    if params.grain:
        y0 = off[1] - 1.2 * TITLE_HEIGHT
        shaft = np.array([[off[0], y0], [off[0] + 50 * MM, y0]])
        _arrow_entities(msp, np.asarray, shaft, 0.8 * TITLE_HEIGHT, "ANNOTATION")
        msp.add_text("grain", height=TITLE_HEIGHT * 0.6,
                     dxfattribs={"layer": "ANNOTATION"}).set_placement(
                         (float(off[0] + 55 * MM), float(y0)),
                         align=TextEntityAlignment.MIDDLE_LEFT)


def write_dxf(path, *, pins: np.ndarray, ids, parts, layout, params: FabricationParams,
              title: str, seats: np.ndarray | None = None) -> Path:
    """Write the laid-out arms to ``path`` (R2010, millimetres), audited, atomically.

    Parameters
    ----------
    pins : ndarray, shape (A, 3, 2)
        Straight arms at t = 0.
    ids, parts : sequence of str, length A
        Every arm's id and the cut-list part it belongs to (engraved on it).
    layout : SheetLayout
        From :func:`scissorfab.fab.wood.nesting.nest_rectangles` on :func:`part_size`.
    title : str
        First line of every sheet's title.
    seats : ndarray of int, shape (A, 3), optional
        Seats for flush hardware at every pin (:func:`scissorfab.fab.pins.flush_features`),
        drawn as their outer circles on the :data:`SEAT_LAYERS`.
    """
    frames = bar_frames(pins)
    has_seats = seats is not None and bool(np.any(seats))
    doc = _new_document(has_seats=has_seats)
    msp = doc.modelspace()
    for k in range(len(ids)):
        _arm_entities(msp, k, frames=frames, layout=layout, params=params,
                      label=f"{ids[k]} {parts[k]}",
                      seats=seats[k] if has_seats and seats is not None else None)
    for s in range(layout.n_sheets):
        _sheet_entities(msp, s, layout=layout, params=params, title=title)
    auditor = doc.audit()
    if auditor.has_errors:
        raise GeometryError(Problem(
            "", f"ezdxf audit found {len(auditor.errors)} error(s) in the cut "
                f"list DXF: {auditor.errors[0].message}", Code.KERNEL))
    path = Path(path)
    with atomic_path(path) as tmp:
        _save_reproducibly(doc, tmp)
    return path


def _save_reproducibly(doc, path) -> None:
    """Save ``doc``; the same drawing gives the same bytes when ``SOURCE_DATE_EPOCH`` is set.

    The CLASSES section is written in a fixed order (ezdxf's follows string hashing). With
    ``SOURCE_DATE_EPOCH`` (reproducible-builds.org), ezdxf's fixed metadata replace the
    random version GUIDs, and the header's four dates (created and updated, local and UTC)
    are the epoch's; without it they are the time of writing (ezdxf leaves the two UTC
    ones at its template's 2019 date).
    """
    import ezdxf
    from ezdxf.document import CONST_MARKER_STRING, CREATED_BY_EZDXF

    doc.classes.add_required_classes(doc.dxfversion)
    doc.classes.classes = dict(sorted(doc.classes.classes.items()))
    epoch = source_date()
    fixed = epoch is not None
    if fixed:
        # the time of ezdxf.new() is kept as metadata too
        doc.ezdxf_metadata()[CREATED_BY_EZDXF] = CONST_MARKER_STRING
    before = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = fixed or before
    try:
        doc.saveas(path)
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = before
    if fixed:
        # a reproducible build has no time zone: its epoch is every date
        _date_header(Path(path), local=epoch, utc=epoch)
    else:
        _date_header(Path(path), local=None, utc=datetime.now(timezone.utc))


#: The header's dates, each a Julian date (group code 40) on the line after its name:
#: $TDCREATE and $TDUPDATE in local time, $TDUCREATE and $TDUUPDATE in UTC.
_DATES = re.compile(rb"(\$TD(U?)(?:CREATE|UPDATE)\r?\n *40\r?\n)[^\r\n]*")


def _date_header(path: Path, *, local, utc) -> None:
    """Write the dates ``local`` and ``utc`` (datetimes, None to keep ezdxf's) into the
    header of the saved file ``path``."""
    from ezdxf.tools import juliandate

    def julian(when):
        return repr(float(juliandate(when.replace(tzinfo=None)))).encode()

    values = {b"": None if local is None else julian(local),
              b"U": None if utc is None else julian(utc)}

    def put(m):
        value = values[m.group(2)]
        return m.group(0) if value is None else m.group(1) + value

    data = path.read_bytes()
    head, sep, rest = data.partition(b"ENDSEC")
    path.write_bytes(_DATES.sub(put, head) + sep + rest)
