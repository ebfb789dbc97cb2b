"""Read one curve from an SVG file (svgelements), flattened to a polyline in millimetres.

Conventions, chosen to match what the user sees in Inkscape:

- **Units.** svgelements resolves every unit, the ``viewBox`` and every ``transform`` to
  CSS pixels at 96 px per inch; we convert those to millimetres (``25.4 / 96`` mm per px).
  An Inkscape document in mm therefore reads in mm, user units without a unit (px) at
  96 px per inch, inches at 25.4 mm.
- **Axis.** SVG's y axis points down; we negate y so the shape looks as drawn (the page's
  top-left corner becomes the origin and the page lies at negative y).
- **Which element.** The one whose ``id`` is ``element_id`` (for a group, layer or
  ``<use>`` clone: the first path inside it); otherwise the first ``<path>`` that draws
  something, in document order; if there is none, the first other shape (``<polygon>``,
  ``<polyline>``, ``<rect>``, ``<circle>``, ``<ellipse>``, ``<line>``). Hidden elements
  (``display:none``) and ``<defs>`` are ignored.
- **Subpaths.** A shape must be one curve: an element with several subpaths (pieces that
  start with their own ``M``) needs ``subpath`` to say which one.
- **Closed.** A subpath is closed when it ends with ``Z``, or when its end lies within the
  tolerance of its start (the repeated point is dropped).
- **Flattening.** Each element is flattened in its own coordinates and its whole
  transform (parents and viewBox included) is then applied to the points, with the
  tolerance divided by the transform's largest stretch; svgelements' own reification
  evaluates arcs under a shear from the wrong ellipse. Straight segments keep their end
  points. Curves (quadratic and cubic Béziers, elliptical arcs) are cut into ``n`` equal
  parameter steps, with ``n`` taken from the bound ``max|B''| h^2 / 8`` on a chord's
  distance from the curve so that every chord stays within ``tolerance / 2``. The polyline
  is then simplified (Douglas-Peucker at ``tolerance / 2``), which removes collinear and
  repeated points; the result lies within ``tolerance`` of the drawn curve. Coordinates are
  rounded to 1e-6 mm.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path
from xml.etree.ElementTree import ParseError

import numpy as np

from ..core.model.geometry import (Curve, douglas_peucker, douglas_peucker_closed,
                                   segment_distances)
from ..errors import Code, DesignError, Problem
from .input_files import read_input_bytes

__all__ = ["SVGError", "PX_PER_INCH", "MM_PER_PX", "read_svg_curve", "flatten_subpaths",
           "simplify_polyline"]

# What svgelements may raise on a malformed document (beyond XML syntax errors).
_LIBRARY_ERRORS = (OSError, ValueError, TypeError, AttributeError, IndexError, KeyError,
                   ZeroDivisionError, OverflowError, MemoryError)
MAX_CURVE_STEPS = 100_000
PX_PER_INCH = 96.0
MM_PER_PX = 25.4 / PX_PER_INCH
# svgelements turns mm and cm into px with 0.0393701 inches per mm, not 1 / 25.4; parsing
# at this ppi makes mm, cm and px documents read exactly (in, pt, pc are then 5e-7 large).
_PARSE_PPI = PX_PER_INCH / (25.4 * 0.0393701)


class SVGError(DesignError):
    """An SVG cannot give a curve. ``key`` names the design key at fault; a message that
    is not a :class:`~scissorfab.errors.Problem` is a sentence about the file, of ``code``."""

    def __init__(self, message: str, *, key: str = "svg", code: Code = Code.VALUE):
        super().__init__(message if isinstance(message, Problem) else Problem("", message, code))
        self.key = key


#: Elements a document may hold, and elements its ``<use>`` clones may add when expanded:
#: svgelements takes about a millisecond per element, and nested clones multiply (a
#: 1.6 KB file with ten clones per level over six levels would be a million).
MAX_ELEMENTS = 100_000
MAX_USE_CLONES = 5_000
_XLINK_HREF = "{http://www.w3.org/1999/xlink}href"


def check_expansion(data: bytes, name: str) -> None:
    """Refuse a document too large to parse once its ``<use>`` clones are expanded.

    Counts, without expanding, the elements each ``<use>`` would copy (the referenced
    element's subtree, its own clones included), memoised per element.
    """
    import xml.etree.ElementTree as ET

    root = ET.fromstring(data)
    elements = list(root.iter())
    if len(elements) > MAX_ELEMENTS:
        raise SVGError(f"{name} has {len(elements):,} elements, more than {MAX_ELEMENTS:,}",
                       code=Code.FILE)
    for e in elements:
        transform = e.get("transform")
        if transform is not None and not _finite_transform(transform):
            label = f"<{e.tag.rpartition('}')[2]}>" + (f" {e.get('id')!r}" if e.get("id")
                                                      else "")
            raise SVGError(f"{label} in {name} has a transform whose numbers are not all "
                           f"finite: {transform[:60]!r}")
    by_id = {e.get("id"): e for e in elements if e.get("id")}
    sizes: dict = {}

    def size(e, active) -> int:
        key = id(e)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise SVGError(Problem(
                "", "a <use> refers, directly or through others, to itself", Code.FILE, where=name))
        active.add(key)
        total = 1 + sum(size(child, active) for child in e)
        ref = (e.get(_XLINK_HREF) or e.get("href") or "") if e.tag.endswith("use") else ""
        if ref.startswith("#") and ref[1:] in by_id:
            total += size(by_id[ref[1:]], active)
        active.discard(key)
        sizes[key] = total
        if total - 1 > MAX_ELEMENTS + MAX_USE_CLONES:
            raise SVGError(Problem("", "its <use> clones expand to more than "
                                       f"{MAX_USE_CLONES:,} elements", Code.FILE, where=name))
        return total

    clones = size(root, set()) - len(elements)
    if clones > MAX_USE_CLONES:
        raise SVGError(Problem("", f"its <use> clones expand to {clones:,} elements, more than "
                                   f"{MAX_USE_CLONES:,}", Code.FILE, where=name))


_TRANSFORM_WORDS = re.compile(r"matrix|translate|scale|rotate|skewX|skewY")
_NUMBER = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")


def _finite_transform(text: str) -> bool:
    """No NaN, no infinity and no number too large for a float in a ``transform``."""
    rest = _TRANSFORM_WORDS.sub(" ", text)
    if re.search(r"[A-Za-z]", _NUMBER.sub(" ", rest)):     # nan, inf, Infinity, ...
        return False
    return all(math.isfinite(float(v)) for v in _NUMBER.findall(rest))


def _svgelements():
    import svgelements

    return svgelements


def _tag(element) -> str:
    values = getattr(element, "values", None) or {}
    return str(values.get("tag") or type(element).__name__.lower())


def _curve_steps(segment, tol: float, se) -> int:
    """Equal parameter steps so that each chord is within ``tol`` of the curve."""
    if isinstance(segment, se.QuadraticBezier):
        p0, p1, p2 = (np.array(segment.start), np.array(segment.control), np.array(segment.end))
        bound = 2.0 * np.linalg.norm(p0 - 2 * p1 + p2)
    elif isinstance(segment, se.CubicBezier):
        p0, p1, p2, p3 = (np.array(segment.start), np.array(segment.control1),
                          np.array(segment.control2), np.array(segment.end))
        # B'' is linear in the parameter, so its largest norm is at an end.
        bound = 6.0 * max(np.linalg.norm(p0 - 2 * p1 + p2), np.linalg.norm(p1 - 2 * p2 + p3))
    else:
        # An arc is c + a cos(t0 + s w) + b sin(t0 + s w) (svgelements' parametrisation, an
        # affine image of a circle), so |d2/ds2| <= w^2 sqrt(|a|^2 + |b|^2).
        c = np.array(segment.center)
        a, b = np.array(segment.prx) - c, np.array(segment.pry) - c
        bound = segment.sweep ** 2 * math.hypot(np.linalg.norm(a), np.linalg.norm(b))
    if not math.isfinite(bound):
        raise SVGError("a curve segment has coordinates that are not finite numbers")
    steps = max(1, math.ceil(math.sqrt(bound / (8.0 * tol))))
    if steps > MAX_CURVE_STEPS:
        raise SVGError(f"a curve segment would need {steps:.3g} points at this tolerance "
                       f"(at most {MAX_CURVE_STEPS}): raise svg_tolerance or check the "
                       "drawing's size")
    return steps


def flatten_subpaths(path, *, tolerance: float) -> list:
    """Polylines of an svgelements ``Path``, one per subpath, in its own coordinates
    (its ``transform`` is not applied).

    Returns
    -------
    list of (ndarray of shape (k, 2), bool)
        Vertices (not yet simplified) and whether the subpath ends with ``Z``.
    """
    se = _svgelements()
    out: list = []
    current, closed = None, False

    def finish():
        if current is not None and len(current) > 1:
            out.append((np.array(current, dtype=float), closed))

    for seg in path:
        if isinstance(seg, se.Move):
            finish()
            current, closed = [tuple(seg.end)], False
            continue
        if current is None or closed:
            # Drawing after Z without a new M starts a subpath at the closing point.
            finish()
            current, closed = [tuple(seg.start)], False
        if isinstance(seg, se.Close):
            current.append(tuple(seg.end))
            closed = True
        elif isinstance(seg, se.Linear):
            current.append(tuple(seg.end))
        elif isinstance(seg, (se.QuadraticBezier, se.CubicBezier, se.Arc)):
            n = _curve_steps(seg, tolerance, se)
            current.extend(map(tuple, np.asarray(seg.npoint(np.linspace(0.0, 1.0, n + 1)[1:]),
                                                 dtype=float)))
        else:  # pragma: no cover - svgelements has no other segment types
            raise SVGError(f"unsupported path segment {type(seg).__name__}")
    finish()
    return out


def simplify_polyline(points: np.ndarray, closed: bool, eps: float) -> np.ndarray:
    """Drop vertices within ``eps`` of the simplified polyline (collinear or repeated).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
    closed : bool
        For a closed curve vertex 0 survives unless it is itself within ``eps`` of the
        chord of its neighbours.
    eps : float

    Returns
    -------
    ndarray, shape (k, 2), k <= n
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < 3:
        return pts
    if not closed:
        return pts[douglas_peucker(pts, eps)]
    out = pts[douglas_peucker_closed(pts, eps)]
    if len(out) > 3 and segment_distances(out[:1], out[-1], out[1])[0] <= eps:
        out = out[1:]
    return out


def _page_pieces(element, tol_px: float, se) -> list:
    """The element's subpaths flattened in its own coordinates, then mapped to the page."""
    m = element.transform
    linear = np.array([[m.a, m.c], [m.b, m.d]], dtype=float)
    shift = np.array([m.e, m.f], dtype=float)
    stretch = float(np.linalg.norm(linear, 2))  # largest singular value
    if not (stretch > 0 and math.isfinite(stretch)):
        return []
    # An affine map stretches no distance by more than ``stretch``, so a local chord error
    # of tol / stretch stays within tol on the page.
    local = flatten_subpaths(se.Path(element), tolerance=tol_px / 2 / stretch)
    return [(p @ linear.T + shift, c) for p, c in local]


def _select(svg, name: str, element_id, se):
    """The element to read: by id, else the first drawing <path>, else the first shape."""
    elements = list(svg.elements())
    shapes = [e for e in elements if isinstance(e, se.Shape)]
    if element_id is not None:
        for e in elements:
            if getattr(e, "id", None) != element_id:
                continue
            if isinstance(e, se.Shape):
                return e
            if isinstance(e, (se.Group, se.Use)):
                # A layer, group or clone: its first path, as for the whole file.
                inner = _first_drawn([x for x in e.select() if isinstance(x, se.Shape)], se)
                if inner is not None:
                    return inner
                raise SVGError(f"element {element_id!r} in {name} is a <{_tag(e)}> that "
                               "holds no path", key="svg_id")
            hint = (" (convert text with Path > Object to Path)"
                    if isinstance(e, se.Text) else "")
            raise SVGError(f"element {element_id!r} in {name} is a <{_tag(e)}>, "
                           f"not a path{hint}", key="svg_id")
        ids = [e.id for e in shapes if getattr(e, "id", None)]
        ids = list(dict.fromkeys(ids))
        there = (f" (shape ids there: {', '.join(ids[:8])}{', ...' if len(ids) > 8 else ''})"
                 if ids else " (its shapes have no ids)")
        raise SVGError(f"no visible element with id {element_id!r} in {name}{there}",
                       key="svg_id")
    first = _first_drawn(shapes, se)
    if first is not None:
        return first
    if any(isinstance(e, se.Text) for e in elements):
        raise SVGError(f"{name} holds only text and no path: convert the text to a path "
                       "first (Inkscape: Path > Object to Path)")
    raise SVGError(f"{name} has no path element (nor any other shape) to read")


def _first_drawn(shapes: list, se):
    """The first ``<path>`` that draws something, else the first other shape, else None."""
    drawing = [e for e in shapes if _drawn(e, se)]
    paths = [e for e in drawing if isinstance(e, se.Path)]
    return (paths or drawing or [None])[0]


def _drawn(element, se) -> bool:
    try:
        return any(not isinstance(s, se.Move) for s in se.Path(element))
    except (TypeError, ValueError, AttributeError):
        return False


def read_svg_curve(path, *, tolerance: float = 0.1, element_id: str | None = None,
                   subpath: int | None = None, name: str | None = None) -> Curve:
    """One curve of an SVG file, in millimetres, y up.

    Parameters
    ----------
    path : path-like
        The SVG file.
    tolerance : float
        Largest distance between the drawn curve and the returned polyline (mm).
    element_id : str, optional
        ``id`` of the element to read; default: the first path (see the module notes).
    subpath : int, optional
        Which subpath of the element (0-based); needed only when it has several.
    name : str, optional
        How to call the file in messages (default ``str(path)``).

    Returns
    -------
    Curve
        Points of shape (n, 2) in mm; not yet checked for self-crossings.

    Raises
    ------
    SVGError
        With ``key`` ``"svg"``, ``"svg_id"`` or ``"svg_subpath"``.
    """
    se = _svgelements()
    path = Path(path)
    name = _printable(name or str(path))
    data = _svg_bytes(path, name)
    tol_px = tolerance / MM_PER_PX
    label, pieces = _element_pieces(data, name=name, element_id=element_id, tol_px=tol_px,
                                    se=se)
    points, closed = _one_subpath(pieces, label=label, name=name, element_id=element_id,
                                  subpath=subpath)
    if len(points) > 2 and np.linalg.norm(points[-1] - points[0]) <= tol_px:
        points, closed = points[:-1], True
    points = simplify_polyline(points, closed, tol_px / 2)
    mm = points * np.array([MM_PER_PX, -MM_PER_PX])
    # Rounded to 1 nm, far below any tolerance, so that unit conversions leave no
    # 19.999999999999375 in the files we write; + 0.0 turns -0.0 into 0.0.
    return Curve(np.round(mm, 6) + 0.0, closed)


def _printable(name: str) -> str:
    """``name`` as messages show it: quoted when it holds unprintable characters."""
    return name if name.isprintable() else repr(name)


def _svg_bytes(path: Path, name: str) -> bytes:
    """The file's bytes, within the input limits; SVGError when there is no such file."""
    try:
        path.stat()
    except (OSError, ValueError):  # missing, a name too long, or with a NUL in it
        raise SVGError(f"no such file {name} (svg paths are relative to the design "
                       "file)", code=Code.FILE) from None
    return read_input_bytes(path, what="SVG file", error=SVGError)


def _element_pieces(data: bytes, *, name: str, element_id: str | None, tol_px: float,
                    se) -> tuple:
    """The chosen element's label (``<path> 'id'``) and its flattened subpaths in page
    pixels, as ``(points of shape (n, 2), closed)`` pairs; every parser failure becomes
    one SVGError naming the file."""
    try:
        check_expansion(data, name)
        # Not reified: svgelements evaluates an arc under a shear or an unequal scale from
        # the wrong ellipse, so we flatten in the element's own coordinates and apply its
        # transform (which includes the viewBox and every parent's) to the points.
        svg = se.SVG.parse(io.BytesIO(data), reify=False, ppi=_PARSE_PPI)
        if not isinstance(svg, se.SVG):
            raise SVGError(f"{name} is not an SVG file (its root element is "
                           f"<{_tag(svg)}>, not <svg>)", code=Code.FILE)
        element = _select(svg, name, element_id, se)
        label = f"<{_tag(element)}>" + (f" {element.id!r}" if getattr(element, "id", None)
                                        else "")
        try:
            with np.errstate(all="ignore"):
                pieces = _page_pieces(element, tol_px, se)
        except SVGError as exc:
            raise SVGError(f"{label} in {name}: {exc}", key=exc.key,
                           code=exc.code or Code.VALUE) from None
    except SVGError:
        raise
    except ParseError as exc:
        raise SVGError(f"{name} is not a readable SVG file ({exc})", code=Code.FILE) from None
    except RecursionError:
        raise SVGError(f"{name} is not a readable SVG file (groups nested too deep, or a "
                       "<use> that refers to itself)", code=Code.FILE) from None
    except _LIBRARY_ERRORS as exc:
        raise SVGError(f"{name} is not a readable SVG file "
                       f"({exc.__class__.__name__}: {exc})", code=Code.FILE) from None
    return label, pieces


def _one_subpath(pieces: list, *, label: str, name: str, element_id: str | None,
                 subpath: int | None) -> tuple:
    """The subpath ``subpath`` of ``pieces`` (the only one when None) as ``(points,
    closed)``; SVGError when a coordinate is not finite, nothing is drawn, or the choice
    is missing or out of range."""
    if any(not np.all(np.isfinite(p)) for p, _ in pieces):
        raise SVGError(f"{label} in {name} has coordinates that are not finite numbers",
                       key="svg_id" if element_id else "svg")
    pieces = [(p, c) for p, c in pieces if np.ptp(p, axis=0).max() > 0]
    if not pieces:
        raise SVGError(f"{label} in {name} draws nothing", key="svg_id" if element_id else "svg",
                       code=Code.SHAPE)
    if subpath is None:
        if len(pieces) > 1:
            raise SVGError(f"{label} in {name} has {len(pieces)} subpaths (separate pieces); "
                           f"a shape must be one curve: choose one with svg_subpath = 0 to "
                           f"{len(pieces) - 1}, or give one path with svg_id", code=Code.SHAPE)
        subpath = 0
    elif subpath >= len(pieces):
        raise SVGError(f"{label} in {name} has {len(pieces)} subpath"
                       f"{'s' * (len(pieces) > 1)} (0 to {len(pieces) - 1}), got {subpath}",
                       key="svg_subpath")
    return pieces[subpath]
