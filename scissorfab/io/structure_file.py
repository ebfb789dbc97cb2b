"""Read and write ``scissorfab/structure@1`` files (docs/formats.md §2).

Reading audits the whole file and reports every problem it finds; the error's message is
one line naming the file, the key and the rule broken. The writer is
:mod:`scissorfab.structure_json` (fab writes structure files too, and does not import io);
its names are re-exported here.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.model.geometry import Curve
from ..core.model.structure import PIN_INDEX, PIN_NAMES, Structure, Topology
from ..core.model.tolerance import TOL
from ..core.construction.topology import MAX_UNITS
from ..errors import Code, Problem, ScissorfabError, StructureError
from ..structure_json import FORMAT, dumps_structure, structure_to_dict, write_structure
from .audit import Audit
from .input_files import read_input_bytes

#: What an arm id may be: it is engraved on the arm and names objects in 3MF and STEP.
ARM_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,31}")

__all__ = ["FORMAT", "structure_to_dict", "structure_from_dict", "read_structure",
           "write_structure", "dumps_structure"]

#: The keys a structure file must have.
REQUIRED_KEYS = ("closed", "arms", "connections", "anchor")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _point(audit: Audit, key: str, v):
    if (not isinstance(v, list) or len(v) != 2 or not all(_is_number(x) for x in v)):
        audit.add(key, "must be [x, y] with two finite numbers")
        return None
    return [float(v[0]), float(v[1])]


def _ref(audit: Audit, key: str, v, n_arms: int):
    if (not isinstance(v, list) or len(v) != 2 or isinstance(v[0], bool)
            or not isinstance(v[0], int) or not isinstance(v[1], str)):
        audit.add(key, 'must be [arm index, pin] with pin one of "l", "o", "r"', Code.INDEX)
        return None
    arm, pin = v
    if pin not in PIN_INDEX:
        audit.add(key, f'pin must be one of "l", "o", "r", got {pin!r}', Code.INDEX)
        return None
    if not 0 <= arm < n_arms:
        audit.add(key, f"arm index {arm} is out of range 0..{n_arms - 1}", Code.INDEX)
        return None
    return 3 * arm + PIN_INDEX[pin]


def _check_closed(audit: Audit, n_arms: int, pairs, revolute) -> None:
    """A ring marked ``closed`` must be one: every unit joined to two others."""
    unit_of = np.full(n_arms, -1)
    for u, (i, j) in enumerate(revolute):
        unit_of[i] = unit_of[j] = u
    neighbours: list[set] = [set() for _ in revolute]
    for i, j in pairs:
        a, b = unit_of[i // 3], unit_of[j // 3]
        if a >= 0 and b >= 0 and a != b:
            neighbours[a].add(b)
            neighbours[b].add(a)
    ends = [u for u, nb in enumerate(neighbours) if len(nb) < 2]
    if len(revolute) >= 3 and ends:
        audit.add("closed", f"is true, but the chain is open: unit{'s' * (len(ends) > 1)} "
                            f"{', '.join(map(str, ends[:4]))} join{'s' * (len(ends) == 1)} "
                            "fewer than two others", Code.LINKAGE)


def _curve(audit: Audit, key: str, v):
    if v is None:
        return None
    if not isinstance(v, dict) or not isinstance(v.get("points"), list):
        audit.add(key, 'must be an object with "points" and "closed"')
        return None
    pts = [_point(audit, f"{key}.points[{i}]", p) for i, p in enumerate(v["points"])]
    closed = v.get("closed", False)
    if not isinstance(closed, bool):
        audit.add(f"{key}.closed", "must be true or false")
        return None
    if any(p is None for p in pts) or len(pts) < 2:
        if len(pts) < 2:
            audit.add(f"{key}.points", "needs at least 2 points", Code.SHAPE)
        return None
    return Curve(np.array(pts), closed)


class _Arms(NamedTuple):
    """What the ``arms`` list gives, for ``A`` arms."""

    pins: np.ndarray        # (A, 3, 2): l, o, r
    segment: np.ndarray     # (A,) int
    unit: np.ndarray        # (A,) int
    side: np.ndarray        # (A,) int: 1 (A1) or 2 (A2)
    ids: list               # (A,) str, or None where the file gives none
    described: bool         # every arm gives its segment, unit and arm


class _Anchor(NamedTuple):
    a: int | None           # pin indices of the anchor pins
    b: int | None
    t0: list | None         # their positions at t = 0 and t = 1, two [x, y] each
    t1: list | None


def structure_from_dict(data, *, name: str = "structure") -> Structure:
    """Build a :class:`Structure` from a parsed structure file, auditing every key.

    Raises
    ------
    StructureError
        Its message the first problem (``name: key: rule``) and how many more there are;
        ``.problems`` every :class:`~scissorfab.errors.Problem` found, each with its code.
    """
    audit = Audit(name, error=StructureError, one_line=False)
    _check_header(audit, data)
    audit.raise_if_any()
    closed = data["closed"]
    if not isinstance(closed, bool):
        audit.add("closed", "must be true or false")
    n = _check_arm_count(audit, data["arms"])
    if not n:
        audit.raise_if_any()
    arms = _read_arms(audit, data["arms"])
    pairs = _read_connections(audit, data["connections"], n)
    anchor = _read_anchor(audit, data["anchor"], n)
    envelope = [p for e, ref in enumerate(data.get("envelope", []) or [])
                if (p := _ref(audit, f"envelope[{e}]", ref, n)) is not None]
    source = _curve(audit, "source", data.get("source"))
    target = _curve(audit, "target", data.get("target"))
    for key in ("fabrication", "metrics"):
        if key in data and data[key] is not None and not isinstance(data[key], dict):
            audit.add(key, "must be an object")
    audit.raise_if_any()
    a, b, t0, t1 = anchor
    assert a is not None and t0 is not None and t1 is not None     # else the audit has raised
    _check_sizes(audit, arms.pins, np.array([t0, t1]))
    audit.raise_if_any()
    for key, ends in (("t0", t0), ("t1", t1)):
        if math.dist(*ends) <= TOL.zero_edge:
            audit.add(f"anchor.{key}", "its two pins coincide: the anchor unit line must "
                                       "have a length")
    _check_linkage(audit, n, pairs, a)
    audit.raise_if_any()
    revolute = [(i // 3, j // 3) for i, j in pairs if i % 3 == 1 and j % 3 == 1]
    if closed is True:
        _check_closed(audit, n, pairs, revolute)
        audit.raise_if_any()
    try:
        topology = _topology(arms, pairs, revolute, closed=bool(closed), anchor=(a, b),
                             envelope=envelope)
        return Structure(topology=topology, pins=arms.pins, anchor_t0=np.array(t0),
                         anchor_t1=np.array(t1), source=source, target=target,
                         fabrication=data.get("fabrication") or {},
                         metrics=data.get("metrics") or {})
    except ScissorfabError as exc:
        problems = [p.located(name) for p in exc.problems]
        raise StructureError(f"{name}: {exc}", problems) from None


def _check_header(audit: Audit, data) -> None:
    """A JSON object of this format, in millimetres, with every required key."""
    if not isinstance(data, dict):
        audit.add("(top level)", "must be a JSON object")
        audit.raise_if_any()
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        audit.add("format", f"must be {FORMAT!r}, got {fmt!r}")
    if data.get("units", "mm") != "mm":
        audit.add("units", 'must be "mm"')
    for key in REQUIRED_KEYS:
        if key not in data:
            audit.add(key, "missing required key", Code.MISSING)


def _check_arm_count(audit: Audit, arms) -> int:
    """How many arms there are (0 when ``arms`` is no list of them, which is reported)."""
    if not isinstance(arms, list) or len(arms) < 2:
        audit.add("arms", "must be a list of at least 2 arms")
        return 0
    if len(arms) > 2 * MAX_UNITS:
        # The construction's own limit: past it a simulation would take minutes.
        audit.add("arms", f"{len(arms):,} arms, more than the {2 * MAX_UNITS:,} of "
                          f"{MAX_UNITS:,} units a structure may have", Code.TOO_MANY_UNITS)
        return 0
    return len(arms)


def _read_arms(audit: Audit, arms: list) -> _Arms:
    """Every arm's pins, place in the structure and id."""
    n = len(arms)
    out = _Arms(pins=np.zeros((n, 3, 2)), segment=np.zeros(n, int), unit=np.zeros(n, int),
                side=np.zeros(n, int), ids=[None] * n, described=True)
    given: dict = {}                       # id -> the arm that has it
    described = True
    for k, arm in enumerate(arms):
        if not isinstance(arm, dict):
            audit.add(f"arms[{k}]", "must be an object with l, o, r")
            continue
        _read_pins(audit, k, arm, out.pins)
        described &= _read_place(audit, k, arm, out)
        _read_id(audit, k, arm, out.ids, given)
    return out._replace(described=described)


def _read_pins(audit: Audit, k: int, arm: dict, pins: np.ndarray) -> None:
    for m, pin in enumerate(PIN_NAMES):
        if pin not in arm:
            audit.add(f"arms[{k}].{pin}", "missing required key", Code.MISSING)
            continue
        p = _point(audit, f"arms[{k}].{pin}", arm[pin])
        if p is not None:
            pins[k, m] = p


def _read_place(audit: Audit, k: int, arm: dict, out: _Arms) -> bool:
    """Segment, unit, arm (1 or 2) and layer of arm ``k``; False when one is left out."""
    described = True
    for key, dest in (("segment", out.segment), ("unit", out.unit), ("arm", out.side)):
        v = arm.get(key)
        if v is None:
            described = False
        elif isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**31:
            audit.add(f"arms[{k}].{key}", "must be a non-negative integer below 2^31")
        else:
            dest[k] = v
    if "arm" in arm and arm.get("arm") not in (1, 2):
        audit.add(f"arms[{k}].arm", "must be 1 or 2")
    layer = arm.get("layer")
    if layer is not None and layer not in ("top", "bottom"):
        audit.add(f"arms[{k}].layer", 'must be "top" or "bottom"')
    elif layer is not None and arm.get("arm") in (1, 2) and \
            layer != ("top" if arm["arm"] == 1 else "bottom"):
        audit.add(f"arms[{k}].layer", 'must be "top" for arm 1 and "bottom" for arm 2')
    return described


def _read_id(audit: Audit, k: int, arm: dict, ids: list, given: dict) -> None:
    if arm.get("id") is None:
        return
    if not isinstance(arm["id"], str) or not ARM_ID.fullmatch(arm["id"]):
        audit.add(f"arms[{k}].id", "must be 1 to 32 letters, digits, '-', '_' or "
                                   "'.', starting with a letter or digit (ids are "
                                   "engraved and name files' objects)")
    elif arm["id"] in given:
        audit.add(f"arms[{k}].id", f"{arm['id']!r} is also the id of arm "
                                   f"{given[arm['id']]}: ids must be unique")
    else:
        ids[k] = arm["id"]
        given[arm["id"]] = k


def _read_connections(audit: Audit, conns, n: int) -> list:
    """The joints as pairs of pin indices (``3 * arm + pin``)."""
    pairs: list = []
    if not isinstance(conns, list) or not conns:
        audit.add("connections", "must be a non-empty list of pin pairs")
        return pairs
    for c, pair in enumerate(conns):
        if not isinstance(pair, list) or len(pair) != 2:
            audit.add(f"connections[{c}]", "must be a pair [[arm, pin], [arm, pin]]",
                      Code.INDEX)
            continue
        i = _ref(audit, f"connections[{c}][0]", pair[0], n)
        j = _ref(audit, f"connections[{c}][1]", pair[1], n)
        if i is not None and j is not None:
            if i // 3 == j // 3:
                audit.add(f"connections[{c}]", f"joins arm {i // 3} to itself", Code.LINKAGE)
            pairs.append((i, j))
    return pairs


def _read_anchor(audit: Audit, anchor, n: int) -> _Anchor:
    """The anchor pins and where they are at t = 0 and t = 1."""
    if not isinstance(anchor, dict):
        audit.add("anchor", "must be an object with a, b, t0, t1")
        return _Anchor(None, None, None, None)
    for key in ("a", "b", "t0", "t1"):
        if key not in anchor:
            audit.add(f"anchor.{key}", "missing required key", Code.MISSING)
    a = _ref(audit, "anchor.a", anchor["a"], n) if "a" in anchor else None
    b = _ref(audit, "anchor.b", anchor["b"], n) if "b" in anchor else None
    ends = {}
    for key in ("t0", "t1"):
        v = anchor.get(key)
        if key not in anchor:
            continue
        if not isinstance(v, list) or len(v) != 2:
            audit.add(f"anchor.{key}", "must be two [x, y] points")
            continue
        pts = [_point(audit, f"anchor.{key}[{i}]", p) for i, p in enumerate(v)]
        if all(p is not None for p in pts):
            ends[key] = pts
    return _Anchor(a, b, ends.get("t0"), ends.get("t1"))


def _topology(arms: _Arms, pairs: list, revolute: list, *, closed: bool, anchor: tuple,
              envelope: list) -> Topology:
    """The topology of a file that passed the audit; an arm's place in the structure, when
    the file does not give every arm's, follows from the revolute joints."""
    n = len(arms.ids)
    seg, unit, side = arms.segment, arms.unit, arms.side
    connections = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    units = np.array(revolute, dtype=np.int64).reshape(-1, 2)
    if not arms.described:
        seg[:] = 0
        side[:] = 1
        for u, (i, j) in enumerate(revolute):
            unit[i] = unit[j] = u
            side[j] = 2
    elif units.size:
        # Keep A1 first in every unit, as the layers require.
        swap = side[units[:, 0]] == 2
        units[swap] = units[swap][:, ::-1]
    ids = [v if v is not None else f"S{seg[k] + 1:02d}U{unit[k] + 1:02d}A{side[k]}"
           for k, v in enumerate(arms.ids)]
    if len(set(ids)) != n:
        ids = [f"{v}.{k}" for k, v in enumerate(ids)]
    return Topology(n_arms=n, connections=connections, closed=closed,
                    anchor=np.array(anchor), envelope=np.array(envelope, dtype=np.int64),
                    units=units, arm_segment=seg, arm_unit=unit, arm_side=side,
                    ids=tuple(ids))


def _check_sizes(audit: Audit, pins: np.ndarray, anchor: np.ndarray) -> None:
    """Millimetres as a design file allows them (docs/formats.md: all lengths are mm), and no
    arm with a beam of zero length; far outside, the deflections lose their meaning."""
    from .design_shapes import MAX_COORDINATE, MIN_SIZE

    reach = max(float(np.abs(pins).max()), float(np.abs(anchor).max()))
    if not reach <= MAX_COORDINATE:
        k = int(np.argmax(np.abs(pins).reshape(len(pins), -1).max(axis=1)))
        audit.add(f"arms[{k}]" if np.abs(pins).max() >= reach else "anchor",
                  f"coordinates reach {reach:.3g} mm: at most {MAX_COORDINATE:g} mm from the "
                  "origin (lengths are in mm: check the units)")
        return
    size = float(np.hypot(*np.ptp(pins.reshape(-1, 2), axis=0)))
    if size < MIN_SIZE:
        audit.add("arms", f"the structure is only {size:.3g} mm across: at least {MIN_SIZE:g} "
                          "mm (lengths are in mm: check the units)")
        return
    beams = np.linalg.norm(np.diff(pins, axis=1), axis=2)          # (A, 2): l-o, o-r
    k, b = map(int, np.unravel_index(np.argmin(beams), beams.shape))
    if beams[k, b] <= TOL.zero_edge:
        ends = ("l", "o") if b == 0 else ("o", "r")
        audit.add(f"arms[{k}]", f"beam {ends[0]}-{ends[1]} has zero length: its {ends[0]} and "
                                f"{ends[1]} pins are the same point")


def _check_linkage(audit: Audit, n: int, pairs: list, anchor_pin: int) -> None:
    """Every arm is one of the two arms of one scissor unit, and joined to the anchor.

    The revolute joints (``o`` with ``o``) make the units; an index slip that drops or
    doubles one, or leaves an arm joined to nothing, makes a file the simulator cannot
    deploy as the designer meant.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    # A joint listed twice is the Topology audit's to report, not a second unit.
    ends = np.unique(np.sort(np.array(pairs, dtype=np.int64).reshape(-1, 2), axis=1), axis=0)
    revolute = ends[(ends[:, 0] % 3 == 1) & (ends[:, 1] % 3 == 1)] // 3
    partners = np.bincount(revolute.ravel(), minlength=n)
    for k in np.flatnonzero(partners != 1)[:1]:
        if partners[k] == 0:
            audit.add(f"arms[{k}].o", "is joined to no other arm's o: every arm is one of "
                                      "the two arms of a scissor unit (a connection "
                                      f"[[{k}, \"o\"], [partner, \"o\"]])", Code.LINKAGE)
        else:
            others = sorted(int(x) for x in revolute[(revolute == k).any(axis=1)].ravel()
                            if x != k)
            audit.add(f"arms[{k}].o", f"is joined to the o of {partners[k]} arms "
                                      f"({', '.join(map(str, others))}): an arm belongs to "
                                      "exactly one scissor unit", Code.LINKAGE)
    arms = ends // 3
    graph = coo_matrix((np.ones(len(arms)), (arms[:, 0], arms[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    apart = np.flatnonzero(labels != labels[anchor_pin // 3])
    if apart.size:
        audit.add("connections", f"arm {int(apart[0])} is not joined to the anchor arms, "
                                 "directly or through other arms"
                                 + (f" ({apart.size} arms are not)" if apart.size > 1 else ""),
                  Code.LINKAGE)


def _nonfinite(token: str) -> float:
    # JSON has no NaN or Infinity; parse them anyway so the audit can name the key.
    return float(token.replace("Infinity", "inf"))


def read_structure(path) -> Structure:
    """Read a structure file; raises :class:`StructureError` with one clear line."""
    path = Path(path)
    data = read_input_bytes(path, what="structure file", error=StructureError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StructureError(Problem("", "cannot be read (not UTF-8 text at byte "
                                         f"{exc.start})", Code.FILE, where=str(path))) from None
    try:
        data = json.loads(text, parse_constant=_nonfinite)
    except ValueError as exc:
        raise StructureError(Problem(
            "", f"not valid JSON: {exc}", Code.FILE, where=str(path))) from None
    except RecursionError:
        raise StructureError(Problem("", "not a structure file: arrays or objects nested too "
                                         "deep to read", Code.FILE, where=str(path))) from None
    return structure_from_dict(data, name=str(path))
