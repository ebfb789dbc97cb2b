"""Write ``scissorfab/structure@1`` files (docs/formats.md §2).

:mod:`scissorfab.io.structure_file` reads and audits them. The writer sits below every
subpackage but core, so that the fabrication stage records its structure without
importing io.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .atomic import write_text
from .core.model.geometry import Curve
from .core.model.structure import PIN_NAMES, Structure

__all__ = ["FORMAT", "structure_to_dict", "dumps_structure", "write_structure"]

FORMAT = "scissorfab/structure@1"


def _pin_ref(index: int) -> list:
    return [int(index) // 3, PIN_NAMES[int(index) % 3]]


def _points(a: np.ndarray) -> list:
    return [[float(x), float(y)] for x, y in np.asarray(a).reshape(-1, 2)]


def _curve_dict(c: Curve) -> dict:
    return {"points": _points(c.points), "closed": bool(c.closed)}


def structure_to_dict(structure: Structure) -> dict:
    """The JSON object of ``structure``, with every key of the contract."""
    top = structure.topology
    arms = []
    for k in range(top.n_arms):
        l, o, r = structure.pins[k]
        arms.append({"id": top.ids[k], "segment": int(top.arm_segment[k]),
                     "unit": int(top.arm_unit[k]), "arm": int(top.arm_side[k]),
                     "layer": top.layers[k],
                     "l": [float(l[0]), float(l[1])], "o": [float(o[0]), float(o[1])],
                     "r": [float(r[0]), float(r[1])]})
    out = {
        "format": FORMAT,
        "units": "mm",
        "closed": bool(top.closed),
        "source": _curve_dict(structure.source) if structure.source is not None else None,
        "target": _curve_dict(structure.target) if structure.target is not None else None,
        "arms": arms,
        "connections": [[_pin_ref(i), _pin_ref(j)] for i, j in top.connections],
        "anchor": {"a": _pin_ref(top.anchor[0]), "b": _pin_ref(top.anchor[1]),
                   "t0": _points(structure.anchor_t0), "t1": _points(structure.anchor_t1)},
        "envelope": [_pin_ref(p) for p in top.envelope],
        "fabrication": _plain(dict(structure.fabrication)),
        "metrics": _plain(dict(structure.metrics)),
    }
    if out["source"] is None:
        del out["source"]
    if out["target"] is None:
        del out["target"]
    return out


def _plain(value):
    """Mappings, arrays and numpy scalars as plain JSON values; a non-finite number (say
    E_conn of a deployment that stopped early) as null, since JSON has no NaN or inf."""
    if isinstance(value, dict) or hasattr(value, "items"):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def dumps_structure(structure: Structure) -> str:
    """The structure file's text: deterministic, with floats written exactly."""
    return json.dumps(structure_to_dict(structure), indent=1, allow_nan=False) + "\n"


def write_structure(structure: Structure, path) -> Path:
    """Write ``structure`` to ``path`` atomically."""
    return write_text(path, dumps_structure(structure))
