"""A small vector PDF 1.4 writer: pages of lines, polylines, circles, polygons and text.

Everything is in millimetres with the origin at the page's lower left corner, y up (each
page's content starts by scaling mm to points). Text is set in the standard Type 1 fonts
Helvetica and Helvetica-Bold (WinAnsiEncoding), which every PDF reader has, so nothing is
embedded and the text stays text (``pdftotext`` reads it). Content streams are
zlib-compressed. No date is written, so the same pages give the same bytes.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

from ..atomic import write_bytes

__all__ = ["A4_LANDSCAPE", "PT", "Style", "Line", "Polyline", "Circle", "Polygon", "Text",
           "Clip", "Page", "text_width", "pdf_bytes", "write_pdf"]

A4_LANDSCAPE = (297.0, 210.0)      # mm
PT = 72.0 / 25.4                   # points per mm
FONTS = {"regular": "Helvetica", "bold": "Helvetica-Bold"}

# Advance widths (1/1000 em) of ASCII 32..126 in the standard fonts' AFM files.
_HELVETICA = (
    278, 278, 355, 556, 556, 889, 667, 191, 333, 333, 389, 584, 278, 333, 278, 278,
    556, 556, 556, 556, 556, 556, 556, 556, 556, 556, 278, 278, 584, 584, 584, 556,
    1015, 667, 667, 722, 722, 667, 611, 778, 722, 278, 500, 667, 556, 833, 722, 778,
    667, 778, 722, 667, 611, 722, 667, 944, 667, 667, 611, 278, 278, 278, 469, 556,
    333, 556, 556, 500, 556, 556, 278, 556, 556, 222, 222, 500, 222, 833, 556, 556,
    556, 556, 333, 500, 278, 556, 500, 722, 500, 500, 500, 334, 260, 334, 584)
_HELVETICA_BOLD = (
    278, 333, 474, 556, 556, 889, 722, 238, 333, 333, 389, 584, 278, 333, 278, 278,
    556, 556, 556, 556, 556, 556, 556, 556, 556, 556, 333, 333, 584, 584, 584, 611,
    975, 722, 722, 722, 722, 667, 611, 778, 722, 278, 556, 722, 611, 833, 722, 778,
    667, 778, 722, 667, 611, 722, 667, 944, 667, 667, 611, 333, 278, 333, 584, 556,
    333, 556, 611, 556, 611, 556, 333, 611, 611, 278, 278, 556, 278, 889, 611, 611,
    611, 611, 389, 556, 333, 611, 556, 778, 556, 556, 500, 389, 280, 389, 584)
_WIDTHS = {"regular": _HELVETICA, "bold": _HELVETICA_BOLD}
_KAPPA = 0.5522847498          # Bezier control distance of a quarter circle, per radius


@dataclass(frozen=True, slots=True)
class Style:
    """How a shape is drawn.

    Attributes
    ----------
    stroke : tuple of 3 float or None
        RGB in [0, 1]; None draws no outline.
    fill : tuple of 3 float or None
    width : float
        Line width (mm).
    dash : tuple of float
        Dash pattern (mm); empty for a solid line.
    """

    stroke: tuple | None = (0.0, 0.0, 0.0)
    fill: tuple | None = None
    width: float = 0.3
    dash: tuple = ()


@dataclass(frozen=True, slots=True)
class Line:
    a: tuple
    b: tuple
    style: Style = Style()


@dataclass(frozen=True, slots=True)
class Polyline:
    """An open polyline through ``points`` (sequence of (x, y), mm)."""

    points: tuple
    style: Style = Style()


@dataclass(frozen=True, slots=True)
class Circle:
    centre: tuple
    radius: float
    style: Style = Style()


@dataclass(frozen=True, slots=True)
class Polygon:
    """A closed polygon, filled and/or outlined as ``style`` says."""

    points: tuple
    style: Style = Style(stroke=None, fill=(0.0, 0.0, 0.0))


@dataclass(frozen=True, slots=True)
class Text:
    """One line of text whose baseline starts at ``at`` (``align`` "left"), or is centred
    on it ("centre") or ends there ("right"). ``size`` in points."""

    at: tuple
    text: str
    size: float = 9.0
    font: str = "regular"
    color: tuple = (0.0, 0.0, 0.0)
    align: str = "left"


@dataclass(frozen=True, slots=True)
class Clip:
    """Draw ``items`` clipped to the rectangle ``box`` = (x0, y0, x1, y1) mm."""

    box: tuple
    items: tuple


@dataclass(frozen=True, slots=True)
class Page:
    """One page: its size (width, height) in mm and what is drawn on it, in order."""

    items: tuple
    size: tuple = A4_LANDSCAPE


def _encode(text: str) -> bytes:
    return str(text).encode("cp1252", errors="replace")


def text_width(text: str, size: float, font: str = "regular") -> float:
    """Width of ``text`` set at ``size`` points, in mm."""
    table = _WIDTHS[font]
    units = sum(table[c - 32] if 32 <= c <= 126 else 556 for c in _encode(text))
    return units / 1000.0 * size / PT


def _num(x: float) -> str:
    s = f"{float(x):.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _pdf_string(text: str) -> bytes:
    raw = _encode(text)
    return b"(" + raw.replace(b"\\", b"\\\\").replace(b"(", b"\\(").replace(b")", b"\\)") + b")"


def _style_ops(style: Style) -> list:
    ops = [f"{_num(style.width)} w"]
    ops.append("[" + " ".join(_num(d) for d in style.dash) + "] 0 d")
    if style.stroke is not None:
        ops.append(" ".join(_num(c) for c in style.stroke) + " RG")
    if style.fill is not None:
        ops.append(" ".join(_num(c) for c in style.fill) + " rg")
    return ops


def _paint(style: Style, closed: bool) -> str:
    if style.fill is not None and closed:
        return "B" if style.stroke is not None else "f"
    return "S" if style.stroke is not None else "n"


def _path(points, closed: bool) -> list:
    pts = [tuple(map(float, p)) for p in points]
    ops = [f"{_num(pts[0][0])} {_num(pts[0][1])} m"]
    ops += [f"{_num(x)} {_num(y)} l" for x, y in pts[1:]]
    if closed:
        ops.append("h")
    return ops


def _circle(cx: float, cy: float, r: float) -> list:
    k = _KAPPA * r
    quarters = [((cx + r, cy + k), (cx + k, cy + r), (cx, cy + r)),
                ((cx - k, cy + r), (cx - r, cy + k), (cx - r, cy)),
                ((cx - r, cy - k), (cx - k, cy - r), (cx, cy - r)),
                ((cx + k, cy - r), (cx + r, cy - k), (cx + r, cy))]
    ops = [f"{_num(cx + r)} {_num(cy)} m"]
    ops += [" ".join(f"{_num(x)} {_num(y)}" for x, y in q) + " c" for q in quarters]
    return ops + ["h"]


def _item_ops(item) -> list:
    if isinstance(item, Clip):
        x0, y0, x1, y1 = map(float, item.box)
        ops = ["q", f"{_num(x0)} {_num(y0)} {_num(x1 - x0)} {_num(y1 - y0)} re W n"]
        for sub in item.items:
            ops += _item_ops(sub)
        return ops + ["Q"]
    if isinstance(item, Text):
        font = "/F2" if item.font == "bold" else "/F1"
        x, y = map(float, item.at)
        shift = {"left": 0.0, "centre": 0.5, "right": 1.0}[item.align]
        x -= shift * text_width(item.text, item.size, item.font)
        size = item.size / PT
        color = " ".join(_num(c) for c in item.color)
        return [f"{color} rg", "BT", f"{font} {_num(size)} Tf", f"{_num(x)} {_num(y)} Td",
                _pdf_string(item.text).decode("latin-1") + " Tj", "ET"]
    if isinstance(item, Line):
        return _style_ops(item.style) + _path([item.a, item.b], False) + [
            _paint(item.style, False)]
    if isinstance(item, Polyline):
        return _style_ops(item.style) + _path(item.points, False) + [
            _paint(item.style, False)]
    if isinstance(item, Polygon):
        return _style_ops(item.style) + _path(item.points, True) + [
            _paint(item.style, True)]
    if isinstance(item, Circle):
        cx, cy = map(float, item.centre)
        return _style_ops(item.style) + _circle(cx, cy, float(item.radius)) + [
            _paint(item.style, True)]
    raise TypeError(f"cannot draw {type(item).__name__}")


def _content(page: Page) -> bytes:
    ops = [f"{_num(PT)} 0 0 {_num(PT)} 0 0 cm", "1 J", "1 j"]
    for item in page.items:
        ops += _item_ops(item)
    return ("\n".join(ops) + "\n").encode("latin-1")


def pdf_bytes(pages, *, title: str = "", compress: bool = True) -> bytes:
    """The PDF document of ``pages`` (sequence of :class:`Page`).

    Objects: 1 catalog, 2 page tree, 3 and 4 the fonts, 5 the document information, then
    a page and its content stream for every page.
    """
    pages = list(pages)
    if not pages:
        raise ValueError("a PDF needs at least one page")
    first = 6
    kids = " ".join(f"{first + 2 * k} 0 R" for k in range(len(pages)))
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        f"<< /Type /Pages /Kids [{kids}] /Count {len(pages)} >>".encode(),
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica-Bold "
        b"/Encoding /WinAnsiEncoding >>",
        b"<< /Producer (scissorfab) /Title " + _pdf_string(title) + b" >>",
    ]
    for k, page in enumerate(pages):
        w, h = (float(v) * PT for v in page.size)
        objects.append(
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {_num(w)} {_num(h)}] "
            f"/Resources << /Font << /F1 3 0 R /F2 4 0 R >> >> "
            f"/Contents {first + 2 * k + 1} 0 R >>".encode())
        data = _content(page)
        if compress:
            data = zlib.compress(data, 9)
            head = b"<< /Filter /FlateDecode /Length %d" % len(data)
        else:
            head = b"<< /Length %d" % len(data)
        objects.append(head + b" >>\nstream\n" + data + b"\nendstream")
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for n, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += b"%d 0 obj\n" % n + body + b"\nendobj\n"
    xref = len(out)
    out += b"xref\n0 %d\n0000000000 65535 f \n" % (len(objects) + 1)
    out += b"".join(b"%010d 00000 n \n" % off for off in offsets)
    out += (b"trailer\n<< /Size %d /Root 1 0 R /Info 5 0 R >>\nstartxref\n%d\n%%%%EOF\n"
            % (len(objects) + 1, xref))
    return bytes(out)


def write_pdf(path, pages, *, title: str = "", compress: bool = True) -> Path:
    """Write ``pages`` to ``path`` atomically; returns the path."""
    return write_bytes(path, pdf_bytes(pages, title=title, compress=compress))
