"""Checks shared by the design-file reader: an auditor and the rules values must follow.

Every check reports ``key: rule`` to an :class:`Audit` and returns the converted value,
or None when the rule is broken, so that one reading reports every problem.
"""

from __future__ import annotations

import difflib
import math

from ..core.optimisation import OPTIMIZERS
from ..errors import Code
from .audit import Audit

__all__ = ["Audit", "check_value", "unknown_keys", "table_of", "show", "type_name",
           "is_number", "finite", "REQUIRED", "WRONG", "OPTIMIZERS", "METHODS", "MAX_SAMPLES",
           "MAX_COUNT"]

#: ``[topology] method``: the paper's construction (§5), or straight units solved onto a
#: line and an open polyline (:mod:`scissorfab.core.construction.line_chain`).
METHODS = ("scissor", "line-chain")
MAX_SAMPLES = 10_000
MAX_COUNT = 10**9  # any whole-number key
#: Default of a key that must be given.
REQUIRED = object()

# Likely slips that difflib would not catch.
HINTS = {"translate": "offset", "move": "offset", "shift": "offset", "rotation": "rotate",
         "angle_deg": "rotate_degrees", "n": "vertices", "sides": "vertices",
         "segments": "vertices", "points_count": "vertices", "path": "svg", "file": "svg",
         "id": "svg_id", "tolerance": "svg_tolerance", "r": "radius", "type": "shape",
         "kind": "shape", "iterations": "max_iterations", "maxiter": "max_iterations",
         "timeout": "time_limit", "lambda": "weight", "straight": "straight_arms"}


def show(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def type_name(v) -> str:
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


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def finite(v) -> bool:
    """Finite as a float: TOML integers may be too large for one."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _check_number(audit: Audit, key: str, rule: str, v):
    if not is_number(v):
        audit.add(key, f"must be a number, got {type_name(v)} ({show(v)})")
    elif not finite(v):
        audit.add(key, f"must be a finite number, got {show(v)}")
    elif rule == "length" and v <= 0:
        audit.add(key, f"must be positive, got {v:g}")
    elif rule == "nonnegative" and v < 0:
        audit.add(key, f"must be zero or positive, got {v:g}")
    else:
        return float(v)
    return None


def _check_count(audit: Audit, key: str, rule: str, v):
    least = 2 if rule == "samples" else int(rule[5:])
    if isinstance(v, bool) or not isinstance(v, int):
        audit.add(key, f"must be a whole number, got {type_name(v)} ({show(v)})")
    elif v < least:
        audit.add(key, f"must be at least {least}, got {show(v)}")
    elif v > (most := MAX_SAMPLES if rule == "samples" else MAX_COUNT):
        audit.add(key, f"must be at most {most}, got {show(v)}")
    else:
        return v
    return None


def check_value(audit: Audit, key: str, rule: str, v):
    """``v`` converted for ``rule``, or None after reporting the broken rule."""
    if rule in ("length", "nonnegative", "angle"):
        return _check_number(audit, key, rule, v)
    if rule.startswith("count") or rule == "samples":
        return _check_count(audit, key, rule, v)
    if rule == "bool":
        if isinstance(v, bool):
            return v
        audit.add(key, f"must be true or false, got {type_name(v)} ({show(v)})")
        return None
    if rule in ("optimizer", "method"):
        choices = OPTIMIZERS if rule == "optimizer" else METHODS
        if v in choices:
            return v
        close = difflib.get_close_matches(str(v), choices, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        audit.add(key, f"must be one of {', '.join(map(repr, choices))}, got {show(v)}{hint}")
        return None
    if rule == "string":
        if isinstance(v, str) and v.strip():
            return v
        audit.add(key, f"must be a non-empty string, got {type_name(v)} ({show(v)})")
        return None
    raise AssertionError(rule)


def unknown_keys(audit: Audit, prefix: str, table: dict, known, context: str = "",
                 elsewhere: str = "", other=()) -> None:
    """Report keys not in ``known``, with the nearest known key as a suggestion.

    ``elsewhere`` is added for keys in ``other``, keys that belong to another table (say,
    a shape key at the top level).
    """
    known = tuple(known)
    for key in table:
        if key in known:
            continue
        close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
        guess = close[0] if close else HINTS.get(key.lower())
        if guess not in known:
            guess = None
        where = f"; {elsewhere}" if elsewhere and key in other else ""
        if guess:
            rule = f"unknown key{context}; did you mean {guess!r}?{where}"
        elif where:
            rule = f"unknown key{context}{where}"
        else:
            rule = f"unknown key{context} (known: {', '.join(sorted(known))})"
        audit.add(f"{prefix}{key}", rule, Code.UNKNOWN_KEY)


#: What :func:`table_of` returns for a value that is not a table (already reported).
WRONG = object()


def table_of(audit: Audit, data: dict, key: str):
    """``data[key]`` if a table, None if absent, ``WRONG`` (reported) otherwise."""
    v = data.get(key)
    if v is None or isinstance(v, dict):
        return v
    audit.add(key, f"must be a table ([{key}]), got {type_name(v)}")
    return WRONG
