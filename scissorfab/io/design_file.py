"""Read design files (TOML, docs/formats.md §1): two shapes and the options to join them.

Reading audits the whole file and reports every problem it finds; the error's message is
one line, ``FILE: KEY: RULE``, and ``.problems`` holds every such line.

``[source]`` and ``[target]`` are read by :mod:`scissorfab.io.design_shapes`; the other
tables' keys, rules and defaults are ``TOPOLOGY_KEYS`` and ``OPTIMIZE_KEYS`` below;
``[fabrication]`` is :class:`~scissorfab.fab.params.FabricationParams`.
"""

from __future__ import annotations

import re
import sys
import types
import unicodedata
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Mapping

from ..core.model.geometry import Curve
from ..errors import Code, DesignError, FabricationError, Problem
from ..fab.params import FabricationParams
from .design_rules import (OPTIMIZERS, WRONG, Audit, check_value, finite, show, table_of,
                           unknown_keys)
from .design_shapes import MAX_VERTICES, PRIMITIVES, SHAPE_KEYS, read_shape
from .input_files import read_input_bytes

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Design", "read_design", "parse_design", "load_design", "default_design_path",
           "MAX_VERTICES", "PRIMITIVES", "TOPOLOGY_KEYS", "OPTIMIZE_KEYS", "OPTIMIZERS"]

TOP_KEYS = ("name", "description", "source", "target", "topology", "optimize", "fabrication")
# key -> (rule of design_rules.check_value, default)
TOPOLOGY_KEYS = {"correspondence": ("correspondence", "auto"), "u0": ("length", None),
                 "e0": ("length", None), "ratio": ("length", 2.0),
                 "method": ("method", "scissor"), "units_per_edge": ("count1", 1)}
#: Keys of the paper's construction that a line chain does not use.
_SCISSOR_ONLY = ("e0", "correspondence")
OPTIMIZE_KEYS = {"samples": ("samples", 100), "weight": ("nonnegative", 0.001),
                 "straight_arms": ("bool", False), "optimizer": ("optimizer", "fast"),
                 "max_iterations": ("count1", 200), "time_limit": ("length", 300.0),
                 "part_tolerance": ("nonnegative", 1.0), "part_slack": ("nonnegative", 0.1),
                 "part_play": ("nonnegative", None), "part_fit": ("length", None)}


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
        int pairs), ``u0``, ``e0`` (float or None: the topology's default), ``ratio``
        (float, default 2), ``method`` (``"scissor"``, the paper's construction, or
        ``"line-chain"``) and ``units_per_edge`` (int, line chains only, default 1).
    optimize : Mapping
        ``samples`` (int), ``weight`` (float), ``straight_arms`` (bool), ``optimizer``
        (``"fast"`` or ``"paper"``), ``max_iterations`` (int), ``time_limit`` (float, s),
        ``part_tolerance`` (float, mm: arms this alike share one shape; 0 for none),
        ``part_slack`` (float: how much worse, relative, the shared shapes may fit) and
        ``part_fit`` (float, mm, or None: a fit the shared shapes may always have; when
        set, the construction's own shapes are tried tied before any untied optimisation),
        ``part_play`` (float, mm, or None for a fifth of the hole clearance: the largest
        connection deflection shared shapes may have).
    fabrication : FabricationParams
    inputs : tuple of Path
        Every file read to make it: the design file and the SVG files of its shapes, so
        that no output of the run is written over one.
    scales : tuple of float
        The ``scale`` of ``[source]`` and of ``[target]`` as given (1 when left out),
        which ``source`` and ``target`` already include: advice to resize names them.
    topology_given : tuple of str
        The ``[topology]`` keys the file gives; the others hold defaults, which the build
        may choose otherwise for the parts (``ratio``, ``u0``).
    fabrication_given : tuple of str
        The ``[fabrication]`` keys the file gives: a print whose part sizes are all left
        to the defaults may be built with smaller ones (:mod:`scissorfab.fitting`).
    """

    name: str
    path: Path | None
    source: Curve
    target: Curve
    topology: Mapping
    optimize: Mapping
    fabrication: FabricationParams
    inputs: tuple = ()
    scales: tuple = (1.0, 1.0)
    topology_given: tuple = ()
    fabrication_given: tuple = ()


def _topology(audit: Audit, table, source, target) -> dict:
    out = {k: default for k, (_, default) in TOPOLOGY_KEYS.items()}
    if not isinstance(table, dict):
        return out
    unknown_keys(audit, "topology.", table, TOPOLOGY_KEYS)
    for k in ("u0", "e0", "ratio"):
        if k in table:
            out[k] = check_value(audit, f"topology.{k}", "length", table[k])
    for k in ("method", "units_per_edge"):
        if k in table:
            out[k] = check_value(audit, f"topology.{k}", TOPOLOGY_KEYS[k][0], table[k])
    if out["method"] == "line-chain":
        for k in _SCISSOR_ONLY:
            if k in table:
                audit.add(f"topology.{k}", "is not used by method = 'line-chain' (its units "
                                           "sit on the target's vertices): leave it out")
        _check_line_chain_shapes(audit, source, target)
        return out
    if "units_per_edge" in table:
        audit.add("topology.units_per_edge", "is only used by method = 'line-chain'")
    if "correspondence" in table:
        out["correspondence"] = _correspondence(audit, table["correspondence"], source, target)
    return out


def _check_line_chain_shapes(audit: Audit, source, target) -> None:
    if source is not None and source.closed:
        audit.add("source.closed", "method = 'line-chain' needs an open source (a line or "
                                   "any open polyline)")
    if target is not None and target.closed:
        audit.add("target.closed", "method = 'line-chain' needs an open target")


def _correspondence(audit: Audit, v, source, target):
    key = "topology.correspondence"
    if v == "auto":
        return "auto"
    if not isinstance(v, list):
        audit.add(key, f'must be "auto" or an array of [source_vertex, target_vertex] '
                       f"pairs, got {show(v)}")
        return None
    pairs = []
    for k, p in enumerate(v):
        if (not isinstance(p, list) or len(p) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) for x in p)):
            audit.add(f"{key}[{k}]", f"must be [source_vertex, target_vertex], two whole "
                                     f"numbers, got {show(p)}")
            return None
        pairs.append((p[0], p[1]))
    if not pairs:
        # One pair is enough: scissorfab.core.construction.correspondence fills in the rest.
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
    if source is not None and target is not None and not _pairs_once(audit, key, pairs,
                                                                    source, target):
        return None
    return tuple(pairs)


def _pairs_once(audit: Audit, key: str, pairs: list, source, target) -> bool:
    """Each vertex is paired once; only a closed curve's cut vertex may meet both ends of
    an open curve. (A pair given twice is harmless: the matcher reads it once.)"""
    distinct = list(dict.fromkeys(pairs))
    curves = (source, target)
    for col, side in ((0, "source"), (1, "target")):
        curve, other = curves[col], curves[1 - col]
        n = len(curve.points) + (curve.closed and not other.closed)
        if len(distinct) > n:
            audit.add(key, f"{len(distinct)} different pairs, but the {side} has only "
                           f"{len(curve.points)} vertices: each vertex is paired at most once")
            return False
    seen: dict = {}
    for p in distinct:
        k = pairs.index(p)
        for col, side in ((0, "source"), (1, "target")):
            curve, other = curves[col], curves[1 - col]
            q = seen.get((col, p[col]))
            ends = {0, len(other.points) - 1}
            if q is not None and not (curve.closed and not other.closed
                                      and {q[1 - col], p[1 - col]} == ends):
                audit.add(f"{key}[{k}]", f"{side} vertex {p[col]} is already paired, in "
                                         f"{list(q)}: each vertex is paired with one vertex "
                                         "of the other curve")
                return False
            seen[(col, p[col])] = p
    return True


def _optimize(audit: Audit, table) -> dict:
    out = {k: default for k, (_, default) in OPTIMIZE_KEYS.items()}
    if not isinstance(table, dict):
        return out
    unknown_keys(audit, "optimize.", table, OPTIMIZE_KEYS)
    for k, (rule, _) in OPTIMIZE_KEYS.items():
        if k in table:
            out[k] = check_value(audit, f"optimize.{k}", rule, table[k])
    return out


def _fabrication(audit: Audit, table):
    if table is WRONG:
        return None
    if table is None:
        return FabricationParams()
    before = len(audit.problems)
    known = [f.name for f in fields(FabricationParams)]
    unknown_keys(audit, "fabrication.", table, known)
    values = {k: v for k, v in table.items() if k in known}
    for k, v in values.items():
        if isinstance(v, int) and not finite(v):
            audit.add(f"fabrication.{k}", f"must be a finite number, got {show(v)}")
    if len(audit.problems) > before:
        return None
    try:
        return FabricationParams.from_mapping(values)
    except FabricationError as exc:
        for p in exc.problems:
            audit.add(p.key, p.rule, p.code)
    except (TypeError, ValueError, ArithmeticError) as exc:
        audit.add("fabrication", f"cannot be used: {exc}")
    return None


def _syntax_error(audit: Audit, exc, text: str) -> None:
    # tomllib names the place only at the end of its message (Python 3.14 also gives it
    # as attributes, but the message keeps the same form), so it is read from there.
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
    audit.add(where, f"TOML syntax error: {msg}", Code.SYNTAX)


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
    audit = Audit(str(path) if path is not None else "<design>")
    _check_key_lengths(audit, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        _syntax_error(audit, exc, text)
        audit.raise_if_any()
    except RecursionError:
        audit.add("(file)", "TOML syntax error: arrays or tables nested too deep to read",
                  Code.SYNTAX)
        audit.raise_if_any()
    unknown_keys(audit, "", data, TOP_KEYS, " at the top level",
                 elsewhere="shape keys go under [source] or [target]", other=SHAPE_KEYS)
    name = path.stem if path is not None else "design"
    if "name" in data:
        name = check_value(audit, "name", "string", data["name"])
        if name is not None and not _safe_folder_name(name):
            audit.add("name", "must be at most 120 characters, not '.' or '..', with no '/', "
                              "'\\', control, line-separator or text-direction characters "
                              "(it names output folders)")
    if "description" in data:
        check_value(audit, "description", "string", data["description"])
    base = path.parent if path is not None else None
    source = read_shape(audit, "source", table_of(audit, data, "source"), base)
    target = read_shape(audit, "target", table_of(audit, data, "target"), base)
    topology = _topology(audit, table_of(audit, data, "topology"), source, target)
    optimize = _optimize(audit, table_of(audit, data, "optimize"))
    fabrication = _fabrication(audit, table_of(audit, data, "fabrication"))
    audit.raise_if_any()
    inputs = ((path,) if path is not None else ()) + tuple(
        (base / data[t]["svg"]) if base is not None else Path(data[t]["svg"])
        for t in ("source", "target")
        if isinstance(data.get(t), dict) and isinstance(data[t].get("svg"), str))
    scales = tuple(float(data[t].get("scale", 1.0)) for t in ("source", "target"))
    given = {t: tuple(sorted(data[t])) if isinstance(data.get(t), dict) else ()
             for t in ("topology", "fabrication")}
    return Design(name=name, path=path, source=source, target=target,
                  topology=types.MappingProxyType(topology),
                  optimize=types.MappingProxyType(optimize), fabrication=fabrication,
                  inputs=inputs, scales=scales, topology_given=given["topology"],
                  fabrication_given=given["fabrication"])


#: Dotted keys longer than this are refused before parsing: TOML readers take time
#: quadratic in a key's parts (50,000 parts: minutes), and no design key has more than 2.
MAX_KEY_PARTS = 16


def _check_key_lengths(audit: Audit, text: str) -> None:
    for number, line in enumerate(text.splitlines(), start=1):
        s = line.lstrip()
        if re.match(r"\[\[?\s*[A-Za-z_\"']", s):       # a table header
            key = s.partition("]")[0]
        elif "=" in s and not s.startswith("#"):
            key = s.partition("=")[0]
        else:
            continue
        if key.count(".") >= MAX_KEY_PARTS:
            audit.add(f"line {number}", f"a dotted key of more than {MAX_KEY_PARTS} parts "
                                        "(design keys have at most two)")
            audit.raise_if_any()


def _safe_folder_name(name: str) -> bool:
    """A name that is one folder everywhere: no separators, no '.' or '..', and no
    character that is invisible or reorders text (controls, line separators, bidi)."""
    if not name or len(name) > 120 or name in (".", "..") or re.search(r"[/\\]", name):
        return False
    return not any(unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp", "Cs", "Co")
                   for c in name)


def read_design(path) -> Design:
    """Read and validate a design file; raises :class:`DesignError` with one clear line."""
    path = Path(path)
    data = read_input_bytes(path, what="design file", error=DesignError)
    try:
        text = data.decode("utf-8-sig")  # -sig: Notepad's byte-order mark
    except UnicodeDecodeError as exc:
        raise DesignError(Problem("", f"not UTF-8 text (byte {exc.start}); save the design "
                                      "file as UTF-8", Code.FILE, where=str(path))) from None
    return parse_design(text, path=path)


def default_design_path() -> Path:
    """The design that ``scissorfab build`` builds when given none."""
    return Path(__file__).resolve().parents[1] / "data" / "default.toml"


def load_design(design) -> "Design":
    """``design`` itself when it is a Design; else the design file it names (None: the
    shipped default)."""
    if isinstance(design, Design):
        return design
    return read_design(design if design is not None else default_design_path())
