"""The shapes of a design file: ``[source]`` and ``[target]`` (docs/formats.md §1).

A shape comes from exactly one of

- ``points = [[x, y], ...]`` with ``closed = true|false`` (required; a closed curve may
  repeat its first point at the end, the repeat is dropped);
- ``svg = "file.svg"`` (relative to the design file) with optional ``svg_id``,
  ``svg_subpath``, ``svg_tolerance`` (mm, default 0.1) and ``closed`` (overrides the
  path's own ``Z``); see :mod:`scissorfab.io.svg` for units and axes;
- ``shape = "circle"`` and the parameters in ``PRIMITIVES``;

and may then be moved: ``recenter`` (bounding-box centre to the origin), ``scale``,
``rotate`` (radians) or ``rotate_degrees``, ``offset = [dx, dy]``, applied in that order
about the origin. Indices of vertices and edges are 0-based; edge ``k`` runs from vertex
``k`` to vertex ``k + 1``.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path

import numpy as np

from ..core.model import shapes
from ..core.model.geometry import Curve, cross2, curve_issue
from ..core.model.tolerance import TOL
from ..errors import Code, DesignError
from .design_rules import (REQUIRED, WRONG, Audit, check_value, finite, is_number, show,
                           type_name, unknown_keys)
from .svg import SVGError, read_svg_curve

__all__ = ["read_shape", "PRIMITIVES", "SHAPE_KEYS", "MAX_VERTICES", "MAX_COORDINATE",
           "MIN_SIZE", "SVG_TOLERANCE", "MIN_SVG_TOLERANCE"]

#: A curve with more vertices would need thousands of units (and quadratic-time checks).
MAX_VERTICES = 1000
#: Coordinates farther from the origin, or shapes smaller across, are a units mistake.
MAX_COORDINATE = 1e6
MIN_SIZE = 0.01
SVG_TOLERANCE = 0.1
MIN_SVG_TOLERANCE = 0.001  # mm; finer flattening only makes more vertices

TRANSFORM_KEYS = ("scale", "rotate", "rotate_degrees", "offset", "recenter")
KIND_KEYS = {
    "points": ("points", "closed"),
    "svg": ("svg", "svg_id", "svg_subpath", "svg_tolerance", "closed"),
    "shape": ("shape",),
}

# name -> (parameter -> (rule, default)), rules as in design_rules.check_value.
PRIMITIVES = {
    "circle": {"radius": ("length", REQUIRED), "vertices": ("count3", 12)},
    "ellipse": {"rx": ("length", REQUIRED), "ry": ("length", REQUIRED),
                "vertices": ("count3", 12)},
    "polygon": {"vertices": ("count3", REQUIRED), "radius": ("length", REQUIRED)},
    "star": {"tips": ("count3", 5), "outer": ("length", REQUIRED),
             "inner": ("length", REQUIRED)},
    "rectangle": {"width": ("length", REQUIRED), "height": ("length", REQUIRED)},
    "line": {"length": ("length", REQUIRED), "vertices": ("count2", 8)},
    "arc": {"radius": ("length", REQUIRED), "angle": ("angle", REQUIRED),
            "vertices": ("count2", 8)},
}
_BUILD = {
    "circle": lambda p: shapes.circle(p["radius"], n=p["vertices"]),
    "ellipse": lambda p: shapes.ellipse(p["rx"], p["ry"], n=p["vertices"]),
    "polygon": lambda p: shapes.regular_polygon(p["vertices"], p["radius"]),
    "star": lambda p: shapes.star(p["tips"], p["outer"], p["inner"]),
    "rectangle": lambda p: shapes.rectangle(p["width"], p["height"]),
    "line": lambda p: shapes.line(p["length"], n=p["vertices"]),
    "arc": lambda p: shapes.arc(p["radius"], p["angle"], n=p["vertices"]),
}

#: Every key a shape table may hold, whatever its kind.
SHAPE_KEYS = frozenset(TRANSFORM_KEYS).union(*KIND_KEYS.values(), *PRIMITIVES.values())


def _points(audit: Audit, key: str, v):
    if not isinstance(v, list):
        audit.add(key, f"must be an array of [x, y] pairs, got {type_name(v)}")
        return None
    bad = False
    for k, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 2 or not all(is_number(x) for x in p):
            audit.add(f"{key}[{k}]", f"must be [x, y], two numbers, got {show(p)}")
            bad = True
        elif not all(finite(x) for x in p):
            audit.add(f"{key}[{k}]", f"coordinates must be finite numbers, got {show(p)}")
            bad = True
        if bad:
            return None  # one bad point says enough; the rest are likely the same slip
    return np.array(v, dtype=float).reshape(-1, 2)


def _too_many(n: int, note: str = "") -> str:
    return (f"{show(n)} vertices{note}: at most {MAX_VERTICES}, since each vertex becomes a "
            "segment of the structure")


def _curve_rules(audit: Audit, key: str, pts: np.ndarray, closed: bool, note: str = "",
                 count_key: str | None = None):
    """Report the first rule the polyline breaks; True when it is a valid curve."""
    with np.errstate(over="ignore", invalid="ignore"):
        reach = float(np.abs(pts).max(initial=0.0))
        size = float(np.linalg.norm(np.ptp(pts, axis=0))) if len(pts) else 0.0
    if not reach <= MAX_COORDINATE:
        audit.add(key, f"coordinates reach {reach:.3g} mm: at most {MAX_COORDINATE:g} mm from "
                       "the origin (lengths are in mm: check the units and scale)")
        return False
    if len(pts) > 1 and size < MIN_SIZE:
        audit.add(key, f"the shape is only {size:.3g} mm across: at least {MIN_SIZE:g} mm "
                       "(lengths are in mm: check the units and scale)")
        return False
    if len(pts) > MAX_VERTICES:
        audit.add(count_key or key, _too_many(len(pts), note))
        return False
    need = 3 if closed else 2
    if len(pts) >= need:
        from scipy.spatial import cKDTree

        pairs = sorted(cKDTree(pts).query_pairs(TOL.zero_edge))
        n = len(pts)
        far = [(i, j) for i, j in pairs if j - i > 1 and not (closed and (i, j) == (0, n - 1))]
        if far:
            i, j = far[0]
            audit.add(key, f"vertices {i} and {j} are the same point{note}: the curve must "
                           "not touch itself")
            return False
    issue = curve_issue(pts, closed, tol=TOL.zero_edge)
    if issue is None:
        return True
    rule = issue.message
    if issue.edges is not None:
        i, j = issue.edges
        q = np.roll(pts, -1, axis=0)
        u, v, w = q[i] - pts[i], q[j] - pts[j], pts[j] - pts[i]
        scale = float(np.linalg.norm(u) * (np.linalg.norm(v) + np.linalg.norm(w)))
        if abs(cross2(u, v)) <= 1e-9 * scale and abs(cross2(u, w)) <= 1e-9 * scale:
            rule = (f"edges {i} and {j} overlap: the curve runs back along itself "
                    "(a duplicated edge)")
    audit.add(key, rule + note)
    return False


def _transform(audit: Audit, prefix: str, table: dict, pts: np.ndarray) -> np.ndarray | None:
    scale: float | None = 1.0
    rotate: float | None = 0.0
    if "scale" in table:
        scale = check_value(audit, prefix + "scale", "length", table["scale"])
    if "rotate" in table and "rotate_degrees" in table:
        audit.add(prefix + "rotate_degrees", "give rotate (radians) or rotate_degrees, not both")
    elif "rotate" in table:
        rotate = check_value(audit, prefix + "rotate", "angle", table["rotate"])
    elif "rotate_degrees" in table:
        deg = check_value(audit, prefix + "rotate_degrees", "angle", table["rotate_degrees"])
        rotate = None if deg is None else math.radians(deg)
    offset: np.ndarray | None = np.zeros(2)
    if "offset" in table:
        o = table["offset"]
        if (not isinstance(o, list) or len(o) != 2 or not all(is_number(x) for x in o)
                or not all(finite(x) for x in o)):
            audit.add(prefix + "offset", f"must be [dx, dy], two finite numbers, got {show(o)}")
            offset = None
        else:
            offset = np.array(o, dtype=float)
    recenter = check_value(audit, prefix + "recenter", "bool", table.get("recenter", False))
    if scale is None or rotate is None or offset is None or recenter is None:
        return None
    if recenter:
        pts = pts - (pts.max(0) + pts.min(0)) / 2
    return shapes.transform_points(pts, scale=scale, rotate=rotate, offset=offset)


def _closed_flag(audit: Audit, key: str, table: dict, required: bool):
    if "closed" not in table:
        if required:
            audit.add(key, "missing: say closed = true (the last point joins the first) "
                           "or closed = false (an open polyline)", Code.MISSING)
        return None
    return check_value(audit, key, "bool", table["closed"])


def read_shape(audit: Audit, which: str, table, base: Path | None):
    """The Curve of ``[source]`` or ``[target]``, or None after reporting."""
    if table is WRONG:
        return None
    if table is None:
        audit.add(which, f"missing: a design needs a [{which}] table, the shape at "
                         f"t = {0 if which == 'source' else 1}", Code.MISSING)
        return None
    pre = f"{which}."
    kinds = [k for k in KIND_KEYS if k in table]
    if len(kinds) != 1:
        unknown_keys(audit, pre, table, SHAPE_KEYS)
        if kinds:
            audit.add(which, f"give exactly one of points, svg or shape, got {' and '.join(kinds)}")
        else:
            audit.add(which, 'needs points = [[x, y], ...], svg = "file.svg" or a built-in '
                             f'shape = "circle" (or one of {", ".join(PRIMITIVES)})')
        return None
    read = {"points": _from_points, "svg": _from_svg, "shape": _from_primitive}[kinds[0]]
    got = read(audit, pre, table, base)
    if got is None:
        return None
    pts, closed, key, note, count_key = got
    pts = _transform(audit, pre, table, pts)
    if pts is None or not _curve_rules(audit, key, pts, closed, note, count_key):
        return None
    return Curve(pts, closed)


# Each reader returns (points, closed, key, note, count_key), or None after reporting.

def _from_points(audit: Audit, pre: str, table: dict, base):
    unknown_keys(audit, pre, table, KIND_KEYS["points"] + TRANSFORM_KEYS,
                 " for a shape given by points")
    pts = _points(audit, pre + "points", table["points"])
    closed = _closed_flag(audit, pre + "closed", table, required=True)
    if pts is None or closed is None:
        return None
    if len(pts) >= 3 and np.linalg.norm(pts[-1] - pts[0]) <= TOL.zero_edge:
        if not closed:
            audit.add(pre + "closed", "is false, but the last point repeats the first: "
                                      "the curve is closed, so say closed = true")
            return None
        pts = pts[:-1]  # a closed curve's repeated first point is implied, not an edge
    return pts, closed, pre + "points", "", None


def _from_svg(audit: Audit, pre: str, table: dict, base):
    unknown_keys(audit, pre, table, KIND_KEYS["svg"] + TRANSFORM_KEYS,
                 " for a shape read from an SVG")
    curve = _svg_curve(audit, pre, table, base)
    closed = _closed_flag(audit, pre + "closed", table, required=False)
    if curve is None or (closed is None and "closed" in table):
        return None
    # An explicit closed key overrides the path: true joins its ends, false drops the Z.
    closed = curve.closed if closed is None else closed
    return (curve.points, closed, pre + "svg", " (vertices counted after flattening the SVG)",
            None)


def _from_primitive(audit: Audit, pre: str, table: dict, base):
    name = table["shape"]
    if name not in PRIMITIVES:
        close = difflib.get_close_matches(str(name), PRIMITIVES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        audit.add(pre + "shape", f"unknown shape {show(name)}{hint} "
                                 f"(known: {', '.join(PRIMITIVES)})")
        return None
    spec = PRIMITIVES[name]
    if "closed" in table:
        always = "always open" if name in ("line", "arc") else "always closed"
        audit.add(pre + "closed", f"not used with shape = {name!r}: a {name} is {always}; "
                                  "remove the key")
        return None
    unknown_keys(audit, pre, table, KIND_KEYS["shape"] + TRANSFORM_KEYS + tuple(spec),
                 f" for shape = {name!r}")
    params, ok = {}, True
    for p, (rule, default) in spec.items():
        if p in table:
            params[p] = check_value(audit, pre + p, rule, table[p])
            ok &= params[p] is not None
        elif default is REQUIRED:
            audit.add(pre + p, f"missing: shape = {name!r} needs {p}", Code.MISSING)
            ok = False
        else:
            params[p] = default
    count_key = pre + next((k for k in ("vertices", "tips") if k in spec), "shape")
    if ok and (n := params.get("vertices") or 2 * params.get("tips", 2)) > MAX_VERTICES:
        audit.add(count_key, _too_many(n))  # refused before building it
        ok = False
    if not ok:
        return None
    try:
        curve = _BUILD[name](params)
    except DesignError as exc:  # rules between parameters, e.g. a star's inner < outer
        problem = exc.problems[0]
        audit.add(pre + problem.key, problem.rule, problem.code)
        return None
    return curve.points, curve.closed, pre + "shape", "", count_key


def _svg_curve(audit: Audit, pre: str, table: dict, base: Path | None):
    svg = check_value(audit, pre + "svg", "string", table["svg"])
    tol = check_value(audit, pre + "svg_tolerance", "length",
                      table.get("svg_tolerance", SVG_TOLERANCE))
    if tol is not None and tol < MIN_SVG_TOLERANCE:
        audit.add(pre + "svg_tolerance", f"must be at least {MIN_SVG_TOLERANCE:g} mm, got {tol:g}")
        tol = None
    element_id = None
    if "svg_id" in table:
        element_id = check_value(audit, pre + "svg_id", "string", table["svg_id"])
    subpath, sub_ok = None, True
    if "svg_subpath" in table:
        subpath = check_value(audit, pre + "svg_subpath", "count0", table["svg_subpath"])
        sub_ok = subpath is not None
    if svg is None or tol is None or not sub_ok or ("svg_id" in table and element_id is None):
        return None
    file = Path(svg)
    try:
        file = file.expanduser()
    except RuntimeError:  # ~user that does not exist: reported as a missing file
        pass
    if not file.is_absolute() and base is not None:
        file = base / file
    try:
        return read_svg_curve(file, tolerance=tol, element_id=element_id, subpath=subpath)
    except SVGError as exc:
        audit.add(pre + exc.key, str(exc), exc.code or Code.VALUE)
    return None
