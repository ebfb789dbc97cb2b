"""Candidates of a design sweep: which keys vary, over which values, and each candidate's
self-contained design text.

A varied key is named as in the design file, ``table.key`` (``topology.u0``,
``fabrication.arm_width``, ``target.scale``), or ``scale``, which multiplies the scale of
both shapes. Its values are ``START:STOP:COUNT`` (evenly spaced, ends included) or a
comma-separated list of TOML values (``2,2.5,3``, ``"print","wood"``, or one TOML array
``[[220,220],[256,256]]``).
"""

from __future__ import annotations

import copy
import datetime
import difflib
import hashlib
import math
import sys
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..errors import Code, DesignError, Problem

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["Vary", "Candidate", "MAX_CANDIDATES", "parse_vary", "grid_candidates",
           "random_candidates", "design_data", "candidate_text", "toml_text", "known_keys"]

#: A sweep larger than this is almost certainly a mistake in a ``--vary`` range.
MAX_CANDIDATES = 10_000
SHAPE_TABLES = ("source", "target")


@dataclass(frozen=True, slots=True)
class Vary:
    """One varied key.

    Attributes
    ----------
    key : str
        ``table.key`` or ``scale``.
    values : tuple
        The grid's values, in order.
    span : tuple of (float, float) or None
        ``(start, stop)`` of a ``START:STOP:COUNT`` range (for random sampling), else None.
    integer : bool
        A range written with whole numbers whose values are all whole: values are ints.
    """

    key: str
    values: tuple
    span: tuple | None = None
    integer: bool = False


@dataclass(frozen=True, slots=True)
class Candidate:
    """One point of the sweep.

    Attributes
    ----------
    index : int
        Its number, from 1, in the sweep's order.
    values : dict
        Varied key -> value.
    text : str
        The whole design as TOML, with the values applied and SVG paths absolute, so that
        it can be built anywhere the SVG files can be read.
    """

    index: int
    values: dict
    text: str

    @property
    def key(self) -> str:
        """A task key unique to this candidate's index and text."""
        digest = hashlib.sha256(self.text.encode()).hexdigest()[:16]
        return f"scissorfab-candidate-{self.index:05d}-{digest}"


def known_keys() -> dict:
    """Table -> the keys a design file may give there."""
    from ..fab.params import FabricationParams
    from ..io.design_file import OPTIMIZE_KEYS, TOPOLOGY_KEYS
    from ..io.design_shapes import SHAPE_KEYS

    shape = tuple(sorted(SHAPE_KEYS))
    return {"source": shape, "target": shape, "topology": tuple(TOPOLOGY_KEYS),
            "optimize": tuple(OPTIMIZE_KEYS),
            "fabrication": tuple(f.name for f in fields(FabricationParams))}


def _check_key(key: str, flag: str) -> None:
    if key == "scale":
        return
    tables = known_keys()
    table, dot, name = key.partition(".")
    if not dot or table not in tables:
        near = difflib.get_close_matches(key, [f"{t}.{k}" for t, ks in tables.items()
                                               for k in ks] + ["scale"], n=1)
        hint = f" (did you mean {near[0]}?)" if near else ""
        raise DesignError(Problem(
            flag, f"{key!r} is not a design key: name it table.key, with "
                  f"table one of {', '.join(tables)}, or 'scale'{hint}", Code.UNKNOWN_KEY))
    if name not in tables[table]:
        near = difflib.get_close_matches(name, tables[table], n=1, cutoff=0.5)
        hint = (f" (did you mean {table}.{near[0]}?)" if near
                else f" (known: {', '.join(sorted(tables[table]))})")
        raise DesignError(Problem(flag, f"[{table}] has no key {name!r}{hint}", Code.UNKNOWN_KEY))


def _holds_time(value) -> bool:
    """Whether a TOML value is or holds a date or time (no design key takes one)."""
    if isinstance(value, (datetime.date, datetime.time)):
        return True
    if isinstance(value, dict):
        value = list(value.values())
    return isinstance(value, list) and any(map(_holds_time, value))


def _toml_value(text: str, flag: str):
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text and all(c.isalnum() or c in "-_" for c in text):
            return text                     # a bare word: a string such as print or wood
        raise DesignError(Problem(flag, f"{text!r} is not a TOML value (quote strings, write "
                                        "numbers as 2.5, arrays as [1, 2])", Code.VALUE)) from None
    if _holds_time(value):
        # refused here: a candidate's design file could not be written with it
        raise DesignError(Problem(flag, f"{text!r} is or holds a date or time, which no "
                                        "design key takes", Code.VALUE))
    return value


def parse_vary(spec: str) -> Vary:
    """One ``--vary KEY=VALUES`` option.

    Raises
    ------
    DesignError
        Naming the option, when the key is unknown or the values cannot be read.
    """
    flag = f"--vary {spec}"
    key, eq, values = (part.strip() for part in spec.partition("="))
    if not eq or not key or not values:
        raise DesignError(Problem(
            flag, "must be KEY=START:STOP:COUNT or KEY=V1,V2,...", Code.VALUE))
    _check_key(key, flag)
    if values.count(":") == 2 and not values.startswith(("[", '"', "'")):
        start, stop, count = (v.strip() for v in values.split(":"))
        try:
            a, b = float(start), float(stop)
            n = int(count)
        except ValueError:
            raise DesignError(Problem(flag, "START and STOP must be numbers and COUNT a whole "
                                            "number", Code.VALUE)) from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise DesignError(Problem(flag, "START and STOP must be finite numbers", Code.VALUE))
        if n < 1 or n > MAX_CANDIDATES:
            raise DesignError(Problem(
                flag, f"COUNT must be 1 to {MAX_CANDIDATES}, got {n}", Code.VALUE))
        grid = np.linspace(a, b, n) if n > 1 else np.array([a])
        whole = all(s.lstrip("+-").isdigit() for s in (start, stop))
        integer = whole and bool(np.all(grid == np.round(grid)))
        vals = tuple(int(round(v)) for v in grid) if integer else tuple(float(v) for v in grid)
        return Vary(key, vals, span=(a, b), integer=integer)
    if values.startswith("["):
        parsed = _toml_value(values, flag)
        items = tuple(parsed) if isinstance(parsed, list) else (parsed,)
    else:
        items = tuple(_toml_value(v.strip(), flag) for v in values.split(","))
    if not items or len(items) > MAX_CANDIDATES:
        raise DesignError(Problem(flag, f"give 1 to {MAX_CANDIDATES} values", Code.VALUE))
    return Vary(key, items)


def design_data(path) -> dict:
    """A design file's TOML data, with every ``svg`` path made absolute."""
    from ..io.design_file import read_design

    path = Path(path)
    # The design reader refuses what is not a design (a FIFO, a huge file, bad TOML or
    # keys) in its own words; only a valid design is varied.
    read_design(path)
    data = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    for table in SHAPE_TABLES:
        shape = data.get(table)
        if isinstance(shape, dict) and isinstance(shape.get("svg"), str):
            shape["svg"] = str((path.parent / shape["svg"]).resolve())
    data.setdefault("name", path.stem)
    return data


def _apply(data: dict, values: dict) -> dict:
    out = copy.deepcopy(data)
    for key, value in values.items():
        if key == "scale":
            for table in SHAPE_TABLES:
                shape = out.setdefault(table, {})
                shape["scale"] = float(shape.get("scale", 1.0)) * float(value)
            continue
        table, _, name = key.partition(".")
        out.setdefault(table, {})[name] = value
    return out


def candidate_text(data: dict, values: dict, *, name: str | None = None) -> str:
    """The design ``data`` with ``values`` applied, as TOML."""
    applied = _apply(data, values)
    if name is not None:
        applied["name"] = name
    return toml_text(applied)


def _product(varies) -> list:
    combos: list[dict] = [{}]
    for v in varies:
        combos = [{**c, v.key: value} for c in combos for value in v.values]
    return combos


def _count(varies) -> int:
    return math.prod(len(v.values) for v in varies)


def _candidates(data: dict, combos: list) -> list:
    base = str(data.get("name", "design"))
    return [Candidate(k + 1, combo, candidate_text(data, combo, name=f"{base}-{k + 1:03d}"))
            for k, combo in enumerate(combos)]


def grid_candidates(data: dict, varies) -> list:
    """Every combination of the ``varies``' values (the last key varies fastest)."""
    varies = list(varies)
    if not varies:
        raise DesignError(Problem("--vary", "give at least one key to vary", Code.VALUE))
    if len({v.key for v in varies}) < len(varies):
        raise DesignError(Problem("--vary", "a key is varied twice", Code.VALUE))
    if _count(varies) > MAX_CANDIDATES:
        raise DesignError(Problem(
            "--vary", f"{_count(varies):,} candidates, more than "
                      f"{MAX_CANDIDATES:,}: use fewer values or --samples", Code.VALUE))
    return _candidates(data, _product(varies))


def random_candidates(data: dict, varies, n: int, *, seed: int = 0) -> list:
    """``n`` random points: uniform within each range, a random choice from each list."""
    varies = list(varies)
    if not varies:
        raise DesignError(Problem("--vary", "give at least one key to vary", Code.VALUE))
    if not 1 <= n <= MAX_CANDIDATES:
        raise DesignError(Problem(
            "--samples", f"must be 1 to {MAX_CANDIDATES}, got {n}", Code.VALUE))
    rng = np.random.default_rng(seed)
    combos = []
    for _ in range(n):
        combo = {}
        for v in varies:
            if v.span is None:
                combo[v.key] = v.values[int(rng.integers(len(v.values)))]
            elif v.integer:
                lo, hi = sorted(int(round(x)) for x in v.span)
                combo[v.key] = int(rng.integers(lo, hi + 1))
            else:
                combo[v.key] = float(rng.uniform(*v.span))
        combos.append(combo)
    return _candidates(data, combos)


# --- a small TOML writer: design files hold strings, numbers, booleans, arrays, tables ---

def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_bare(k)} = {_scalar(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _string(s: str) -> str:
    out = []
    for c in s:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _bare(key: str) -> str:
    ok = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if ok else _string(key)


def toml_text(data: dict) -> str:
    """``data`` (top-level values, then one level of tables) as TOML text."""
    lines = [f"{_bare(k)} = {_scalar(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{_bare(k)}]"] + [f"{_bare(kk)} = {_scalar(vv)}"
                                              for kk, vv in v.items()]
    return "\n".join(lines) + "\n"
