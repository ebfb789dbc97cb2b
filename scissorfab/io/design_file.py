"""Read design files (TOML, FORMATS.md §1): two shapes and the options to join them.

Reading audits the whole file and reports every problem it finds; the error's message is
one line, ``FILE: KEY: RULE``, and ``.problems`` holds every such line. Indices of
vertices and edges are 0-based; edge ``k`` runs from vertex ``k`` to vertex ``k + 1``.

A shape (``[source]``, ``[target]``) comes from exactly one of

- ``points = [[x, y], ...]`` with ``closed = true|false`` (required; a closed curve may
  repeat its first point at the end, the repeat is dropped);
- ``svg = "file.svg"`` (relative to the design file) with optional ``svg_id``,
  ``svg_subpath``, ``svg_tolerance`` (mm, default 0.1) and ``closed`` (overrides the
  path's own ``Z``); see :mod:`scissorfab.io.svg` for units and axes;
- ``shape = "circle"`` and the parameters in ``PRIMITIVES``;

and may then be moved: ``recenter`` (bounding-box centre to the origin), ``scale``,
``rotate`` (radians) or ``rotate_degrees``, ``offset = [dx, dy]``, applied in that order
about the origin. The other tables' keys, rules and defaults are ``TOPOLOGY_KEYS`` and
``OPTIMIZE_KEYS`` below; ``[fabrication]`` is :class:`FabricationParams`.
"""

from __future__ import annotations

import difflib
import math
import re
import sys
import types
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Mapping

import numpy as np

from ..core import shapes
from ..core.geometry import Curve, cross2, curve_problems
from ..core.tolerance import TOL
from ..errors import DesignError, FabricationError
from ..fab.params import FabricationParams
from .svg import SVGError, read_svg_curve

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Design", "read_design", "parse_design", "MAX_VERTICES", "PRIMITIVES",
           "TOPOLOGY_KEYS", "OPTIMIZE_KEYS", "OPTIMIZERS"]

#: A curve with more vertices would need thousands of units (and quadratic-time checks).
MAX_VERTICES = 1000
#: Coordinates farther from the origin, or shapes smaller across, are a units mistake.
MAX_COORDINATE = 1e6
MIN_SIZE = 0.01
MAX_COUNT = 10**9  # any whole-number key
OPTIMIZERS = ("fast", "paper")
REQUIRED = object()

TOP_KEYS = ("name", "description", "source", "target", "topology", "optimize", "fabrication")
TRANSFORM_KEYS = ("scale", "rotate", "rotate_degrees", "offset", "recenter")
KIND_KEYS = {
    "points": ("points", "closed"),
    "svg": ("svg", "svg_id", "svg_subpath", "svg_tolerance", "closed"),
    "shape": ("shape",),
}
SVG_TOLERANCE = 0.1
MIN_SVG_TOLERANCE = 0.001  # mm; finer flattening only makes more vertices

# name -> (parameter -> (rule, default)), rules as in _check_value.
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

TOPOLOGY_KEYS = {"correspondence": ("correspondence", "auto"), "u0": ("length", None),
                 "e0": ("length", None), "ratio": ("length", 2.0)}
OPTIMIZE_KEYS = {"samples": ("samples", 100), "weight": ("nonnegative", 0.001),
                 "straight_arms": ("bool", False), "optimizer": ("optimizer", "fast"),
                 "max_iterations": ("count1", 200), "time_limit": ("length", 300.0)}
MAX_SAMPLES = 10_000

# Likely slips that difflib would not catch.
_HINTS = {"translate": "offset", "move": "offset", "shift": "offset", "rotation": "rotate",
          "angle_deg": "rotate_degrees", "n": "vertices", "sides": "vertices",
          "segments": "vertices", "points_count": "vertices", "path": "svg", "file": "svg",
          "id": "svg_id", "tolerance": "svg_tolerance", "r": "radius", "type": "shape",
          "kind": "shape", "iterations": "max_iterations", "maxiter": "max_iterations",
          "timeout": "time_limit", "lambda": "weight", "straight": "straight_arms"}


@dataclass(frozen=True, slots=True)
class Design:
    """A validated design file.

    Attributes
    ----------
    name : str
        The ``name`` key, or the file's stem.
    path : Path or None
        Where the design was read from.
    source, target : Curve
        The compact shape (t = 0) and the deployed shape (t = 1), in mm.
    topology : Mapping
        ``correspondence`` (``"auto"`` or a tuple of ``(source_vertex, target_vertex)``
        int pairs), ``u0``, ``e0`` (float or None: the topology's default) and ``ratio``
        (float, default 2).
    optimize : Mapping
        ``samples`` (int), ``weight`` (float), ``straight_arms`` (bool), ``optimizer``
        (``"fast"`` or ``"paper"``), ``max_iterations`` (int), ``time_limit`` (float, s).
    fabrication : FabricationParams
    """

    name: str
    path: Path | None
    source: Curve
    target: Curve
    topology: Mapping
    optimize: Mapping
    fabrication: FabricationParams


class _Audit:
    """Collects ``file: key: rule`` lines (the ezdxf auditor pattern)."""

    def __init__(self, label: str):
        self.label = label
        self.problems: list = []

    def add(self, key: str, rule: str) -> None:
        rule = " ".join(str(rule).split())  # always one line
        self.problems.append(f"{self.label}: {key}: {rule}" if key else f"{self.label}: {rule}")

    def raise_if_any(self) -> None:
        if self.problems:
            more = len(self.problems) - 1
            msg = self.problems[0] + (f" (and {more} more problem{'s' * (more > 1)})"
                                      if more else "")
            raise DesignError(msg, self.problems)


def _show(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _type_name(v) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "a table"
    return "a date or time"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v) -> bool:
    """Finite as a float: TOML integers may be too large for one."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _check_value(audit: _Audit, key: str, rule: str, v):
    """``v`` converted for ``rule``, or None after reporting the broken rule."""
    if rule in ("length", "nonnegative", "angle"):
        if not _is_number(v):
            audit.add(key, f"must be a number, got {_type_name(v)} ({_show(v)})")
        elif not _finite(v):
            audit.add(key, f"must be a finite number, got {_show(v)}")
        elif rule == "length" and v <= 0:
            audit.add(key, f"must be positive, got {v:g}")
        elif rule == "nonnegative" and v < 0:
            audit.add(key, f"must be zero or positive, got {v:g}")
        else:
            return float(v)
        return None
    if rule.startswith("count") or rule == "samples":
        least = 2 if rule == "samples" else int(rule[5:])
        if isinstance(v, bool) or not isinstance(v, int):
            audit.add(key, f"must be a whole number, got {_type_name(v)} ({_show(v)})")
        elif v < least:
            audit.add(key, f"must be at least {least}, got {_show(v)}")
        elif v > (most := MAX_SAMPLES if rule == "samples" else MAX_COUNT):
            audit.add(key, f"must be at most {most}, got {_show(v)}")
        else:
            return v
        return None
    if rule == "bool":
        if isinstance(v, bool):
            return v
        audit.add(key, f"must be true or false, got {_type_name(v)} ({_show(v)})")
        return None
    if rule == "optimizer":
        if v in OPTIMIZERS:
            return v
        close = difflib.get_close_matches(str(v), OPTIMIZERS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        audit.add(key, f"must be one of {', '.join(map(repr, OPTIMIZERS))}, got {_show(v)}{hint}")
        return None
    if rule == "string":
        if isinstance(v, str) and v.strip():
            return v
        audit.add(key, f"must be a non-empty string, got {_type_name(v)} ({_show(v)})")
        return None
    raise AssertionError(rule)


def _unknown_keys(audit: _Audit, prefix: str, table: dict, known, context: str = "",
                  elsewhere: str = "") -> None:
    """Report keys not in ``known``, with the nearest known key as a suggestion.

    ``elsewhere`` is added for keys that belong to another table (say, a shape key at
    the top level).
    """
    known = tuple(known)
    other = set(TRANSFORM_KEYS).union(*KIND_KEYS.values(), *PRIMITIVES.values())
    for key in table:
        if key in known:
            continue
        close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
        guess = close[0] if close else _HINTS.get(key.lower())
        if guess not in known:
            guess = None
        where = f"; {elsewhere}" if elsewhere and key in other else ""
        if guess:
            audit.add(f"{prefix}{key}", f"unknown key{context}; did you mean {guess!r}?{where}")
        elif where:
            audit.add(f"{prefix}{key}", f"unknown key{context}{where}")
        else:
            audit.add(f"{prefix}{key}", f"unknown key{context} "
                                        f"(known: {', '.join(sorted(known))})")


_WRONG = object()


def _table(audit: _Audit, data: dict, key: str):
    """``data[key]`` if a table, None if absent, ``_WRONG`` (reported) otherwise."""
    v = data.get(key)
    if v is None or isinstance(v, dict):
        return v
    audit.add(key, f"must be a table ([{key}]), got {_type_name(v)}")
    return _WRONG


def _points(audit: _Audit, key: str, v):
    if not isinstance(v, list):
        audit.add(key, f"must be an array of [x, y] pairs, got {_type_name(v)}")
        return None
    bad = False
    for k, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 2 or not all(_is_number(x) for x in p):
            audit.add(f"{key}[{k}]", f"must be [x, y], two numbers, got {_show(p)}")
            bad = True
        elif not all(_finite(x) for x in p):
            audit.add(f"{key}[{k}]", f"coordinates must be finite numbers, got {_show(p)}")
            bad = True
        if bad:
            return None  # one bad point says enough; the rest are likely the same slip
    return np.array(v, dtype=float).reshape(-1, 2)


def _too_many(n: int, note: str = "") -> str:
    return (f"{_show(n)} vertices{note}: at most {MAX_VERTICES}, since each vertex becomes a "
            "segment of the structure")


def _curve_rules(audit: _Audit, key: str, pts: np.ndarray, closed: bool, note: str = "",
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
    problems = curve_problems(pts, closed, tol=TOL.zero_edge)
    if not problems:
        return True
    rule = problems[0]
    m = re.match(r"edges (\d+) and (\d+) cross", rule)
    if m:
        i, j = int(m[1]), int(m[2])
        q = np.roll(pts, -1, axis=0)
        u, v, w = q[i] - pts[i], q[j] - pts[j], pts[j] - pts[i]
        scale = float(np.linalg.norm(u) * (np.linalg.norm(v) + np.linalg.norm(w)))
        if abs(cross2(u, v)) <= 1e-9 * scale and abs(cross2(u, w)) <= 1e-9 * scale:
            rule = (f"edges {i} and {j} overlap: the curve runs back along itself "
                    "(a duplicated edge)")
    audit.add(key, rule + note)
    return False


def _transform(audit: _Audit, prefix: str, table: dict, pts: np.ndarray) -> np.ndarray:
    scale, rotate = 1.0, 0.0
    if "scale" in table:
        scale = _check_value(audit, prefix + "scale", "length", table["scale"])
    if "rotate" in table and "rotate_degrees" in table:
        audit.add(prefix + "rotate_degrees", "give rotate (radians) or rotate_degrees, not both")
    elif "rotate" in table:
        rotate = _check_value(audit, prefix + "rotate", "angle", table["rotate"])
    elif "rotate_degrees" in table:
        deg = _check_value(audit, prefix + "rotate_degrees", "angle", table["rotate_degrees"])
        rotate = None if deg is None else math.radians(deg)
    offset = np.zeros(2)
    if "offset" in table:
        o = table["offset"]
        if (not isinstance(o, list) or len(o) != 2 or not all(_is_number(x) for x in o)
                or not all(_finite(x) for x in o)):
            audit.add(prefix + "offset", f"must be [dx, dy], two finite numbers, got {_show(o)}")
            offset = None
        else:
            offset = np.array(o, dtype=float)
    recenter = _check_value(audit, prefix + "recenter", "bool", table.get("recenter", False))
    if scale is None or rotate is None or offset is None or recenter is None:
        return None
    if recenter:
        pts = pts - (pts.max(0) + pts.min(0)) / 2
    return shapes.transform_points(pts, scale=scale, rotate=rotate, offset=offset)


def _closed_flag(audit: _Audit, key: str, table: dict, required: bool):
    if "closed" not in table:
        if required:
            audit.add(key, "missing: say closed = true (the last point joins the first) "
                           "or closed = false (an open polyline)")
        return None
    return _check_value(audit, key, "bool", table["closed"])


def _shape(audit: _Audit, which: str, table, base: Path | None):
    """The Curve of ``[source]`` or ``[target]``, or None after reporting."""
    if table is _WRONG:
        return None
    if table is None:
        audit.add(which, f"missing: a design needs a [{which}] table, the shape at "
                         f"t = {0 if which == 'source' else 1}")
        return None
    pre = f"{which}."
    kinds = [k for k in KIND_KEYS if k in table]
    if len(kinds) != 1:
        every = set(TRANSFORM_KEYS).union(*KIND_KEYS.values(), *PRIMITIVES.values())
        _unknown_keys(audit, pre, table, every)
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

def _from_points(audit: _Audit, pre: str, table: dict, base):
    _unknown_keys(audit, pre, table, KIND_KEYS["points"] + TRANSFORM_KEYS,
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


def _from_svg(audit: _Audit, pre: str, table: dict, base):
    _unknown_keys(audit, pre, table, KIND_KEYS["svg"] + TRANSFORM_KEYS,
                  " for a shape read from an SVG")
    curve = _svg_curve(audit, pre, table, base)
    closed = _closed_flag(audit, pre + "closed", table, required=False)
    if curve is None or (closed is None and "closed" in table):
        return None
    # An explicit closed key overrides the path: true joins its ends, false drops the Z.
    closed = curve.closed if closed is None else closed
    return (curve.points, closed, pre + "svg", " (vertices counted after flattening the SVG)",
            None)


def _from_primitive(audit: _Audit, pre: str, table: dict, base):
    name = table["shape"]
    if name not in PRIMITIVES:
        close = difflib.get_close_matches(str(name), PRIMITIVES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        audit.add(pre + "shape", f"unknown shape {_show(name)}{hint} "
                                 f"(known: {', '.join(PRIMITIVES)})")
        return None
    spec = PRIMITIVES[name]
    if "closed" in table:
        always = "always open" if name in ("line", "arc") else "always closed"
        audit.add(pre + "closed", f"not used with shape = {name!r}: a {name} is {always}; "
                                  "remove the key")
        return None
    _unknown_keys(audit, pre, table, KIND_KEYS["shape"] + TRANSFORM_KEYS + tuple(spec),
                  f" for shape = {name!r}")
    params, ok = {}, True
    for p, (rule, default) in spec.items():
        if p in table:
            params[p] = _check_value(audit, pre + p, rule, table[p])
            ok &= params[p] is not None
        elif default is REQUIRED:
            audit.add(pre + p, f"missing: shape = {name!r} needs {p}")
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
        key, _, rule = str(exc).partition(": ")
        audit.add(pre + key, rule)
        return None
    return curve.points, curve.closed, pre + "shape", "", count_key


def _svg_curve(audit: _Audit, pre: str, table: dict, base: Path | None):
    svg = _check_value(audit, pre + "svg", "string", table["svg"])
    tol = _check_value(audit, pre + "svg_tolerance", "length",
                       table.get("svg_tolerance", SVG_TOLERANCE))
    if tol is not None and tol < MIN_SVG_TOLERANCE:
        audit.add(pre + "svg_tolerance", f"must be at least {MIN_SVG_TOLERANCE:g} mm, got {tol:g}")
        tol = None
    element_id = None
    if "svg_id" in table:
        element_id = _check_value(audit, pre + "svg_id", "string", table["svg_id"])
    subpath, sub_ok = None, True
    if "svg_subpath" in table:
        subpath = _check_value(audit, pre + "svg_subpath", "count0", table["svg_subpath"])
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
        audit.add(pre + exc.key, str(exc))
    return None


def _topology(audit: _Audit, table, source, target) -> dict:
    out = {k: default for k, (_, default) in TOPOLOGY_KEYS.items()}
    if not isinstance(table, dict):
        return out
    _unknown_keys(audit, "topology.", table, TOPOLOGY_KEYS)
    for k in ("u0", "e0", "ratio"):
        if k in table:
            out[k] = _check_value(audit, f"topology.{k}", "length", table[k])
    if "correspondence" in table:
        out["correspondence"] = _correspondence(audit, table["correspondence"], source, target)
    return out


def _correspondence(audit: _Audit, v, source, target):
    key = "topology.correspondence"
    if v == "auto":
        return "auto"
    if not isinstance(v, list):
        audit.add(key, f'must be "auto" or an array of [source_vertex, target_vertex] '
                       f"pairs, got {_show(v)}")
        return None
    pairs = []
    for k, p in enumerate(v):
        if (not isinstance(p, list) or len(p) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) for x in p)):
            audit.add(f"{key}[{k}]", f"must be [source_vertex, target_vertex], two whole "
                                     f"numbers, got {_show(p)}")
            return None
        pairs.append((p[0], p[1]))
    if not pairs:
        # One pair is enough: scissorfab.core.correspondence fills in the rest.
        audit.add(key, 'needs at least one [source_vertex, target_vertex] pair, got none '
                       '(or say "auto")')
        return None
    for side, curve, col in (("source", source, 0), ("target", target, 1)):
        if curve is None:
            continue
        n = len(curve.points)
        for k, p in enumerate(pairs):
            if not 0 <= p[col] < n:
                audit.add(f"{key}[{k}]", f"{side} vertex {p[col]} is out of range: the {side} "
                                         f"has {n} vertices, 0 to {n - 1}")
                return None
    return tuple(pairs)


def _optimize(audit: _Audit, table) -> dict:
    out = {k: default for k, (_, default) in OPTIMIZE_KEYS.items()}
    if not isinstance(table, dict):
        return out
    _unknown_keys(audit, "optimize.", table, OPTIMIZE_KEYS)
    for k, (rule, _) in OPTIMIZE_KEYS.items():
        if k in table:
            out[k] = _check_value(audit, f"optimize.{k}", rule, table[k])
    return out


def _fabrication(audit: _Audit, table):
    if table is _WRONG:
        return None
    if table is None:
        return FabricationParams()
    before = len(audit.problems)
    known = [f.name for f in fields(FabricationParams)]
    _unknown_keys(audit, "fabrication.", table, known)
    values = {k: v for k, v in table.items() if k in known}
    for k, v in values.items():
        if isinstance(v, int) and not _finite(v):
            audit.add(f"fabrication.{k}", f"must be a finite number, got {_show(v)}")
    if len(audit.problems) > before:
        return None
    try:
        return FabricationParams.from_mapping(values)
    except FabricationError as exc:
        for p in exc.problems:
            key, _, rule = p.partition(": ")
            audit.add(key, rule)
    except (TypeError, ValueError, ArithmeticError) as exc:
        audit.add("fabrication", f"cannot be used: {exc}")
    return None


def _syntax_error(audit: _Audit, exc, text: str) -> None:
    msg = str(exc)
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", msg)
    if m:
        where, msg = f"line {m[1]}, column {m[2]}", msg[: m.start()]
    elif msg.endswith("(at end of document)"):
        where = f"line {max(1, len(text.splitlines()))}, end of file"
        msg = msg[: -len("(at end of document)")].rstrip()
    else:
        where = "somewhere"
    msg = msg[:1].lower() + msg[1:]
    if msg.startswith("cannot overwrite a value") or msg.startswith("cannot declare"):
        msg += " (a key or table is given twice)"
    audit.add(where, f"TOML syntax error: {msg}")


def parse_design(text: str, *, path: Path | None = None) -> Design:
    """Validate a design file's text.

    Parameters
    ----------
    text : str
        TOML.
    path : Path, optional
        Where it came from: names the file in messages, gives the default ``name`` (its
        stem) and the folder that relative ``svg`` paths start from.

    Raises
    ------
    DesignError
        Naming the file, the key and the rule broken; ``.problems`` lists every problem.
    """
    path = Path(path) if path is not None else None
    audit = _Audit(str(path) if path is not None else "<design>")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        _syntax_error(audit, exc, text)
        audit.raise_if_any()
    _unknown_keys(audit, "", data, TOP_KEYS, " at the top level",
                  elsewhere="shape keys go under [source] or [target]")
    name = path.stem if path is not None else "design"
    if "name" in data:
        name = _check_value(audit, "name", "string", data["name"])
        if name is not None and (re.search(r"[/\\\x00-\x1f]", name) or len(name) > 120):
            audit.add("name", "must be at most 120 characters with no '/', '\\' or control "
                              "characters (it names output folders)")
    if "description" in data:
        _check_value(audit, "description", "string", data["description"])
    base = path.parent if path is not None else None
    source = _shape(audit, "source", _table(audit, data, "source"), base)
    target = _shape(audit, "target", _table(audit, data, "target"), base)
    topology = _topology(audit, _table(audit, data, "topology"), source, target)
    optimize = _optimize(audit, _table(audit, data, "optimize"))
    fabrication = _fabrication(audit, _table(audit, data, "fabrication"))
    audit.raise_if_any()
    return Design(name=name, path=path, source=source, target=target,
                  topology=types.MappingProxyType(topology),
                  optimize=types.MappingProxyType(optimize), fabrication=fabrication)


def read_design(path) -> Design:
    """Read and validate a design file; raises :class:`DesignError` with one clear line."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")  # -sig: Notepad's byte-order mark
    except FileNotFoundError:
        raise DesignError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise DesignError(f"{path}: is a folder, not a design file") from None
    except UnicodeDecodeError as exc:
        raise DesignError(f"{path}: not UTF-8 text (byte {exc.start}); save the design "
                          "file as UTF-8") from None
    except OSError as exc:
        raise DesignError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    return parse_design(text, path=path)
