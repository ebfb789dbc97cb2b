"""One sweep candidate, built for real: the task every worker runs.

:func:`evaluate_candidate` is pure in the sense Dask needs: design text and options in,
one flat record out, the same on any machine. It runs :func:`scissorfab.pipeline.build`,
the function ``scissorfab build`` runs (construction, optimisation, the dense deployment
check, the acceptance bars and the clearance check over the deployment), into a temporary
folder that it removes, and keeps only the figures.
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    from ..core.model.structure import Structure
    from ..fab.bom import BomResult

__all__ = ["RECORD_FIELDS", "evaluate_candidate"]

#: The figures of a record, in the order sweep.csv gives them.
RECORD_FIELDS = ("status", "units", "arms", "distinct_parts", "E_shape", "D_max",
                 "L_max_arm", "diagonal", "least_gap", "collisions", "reason",
                 "build_time_s")


def _diagonal(curve) -> float | None:
    if curve is None:
        return None
    pts = curve.points
    return float(math.hypot(*(pts.max(axis=0) - pts.min(axis=0))))


def evaluate_candidate(text: str, *, optimize: bool = True, samples: int = 51) -> dict:
    """Build one candidate design and return its figures.

    Parameters
    ----------
    text : str
        A whole design file (TOML).
    optimize : bool
        Run the geometry optimiser, as ``build`` does by default.
    samples : int
        Interior times of the clearance check (``build --samples``).

    Returns
    -------
    dict
        :data:`RECORD_FIELDS`. ``status`` is ``"built"`` (every check passed),
        ``"refused"`` (a check failed, or the design's values break a rule; ``reason`` is
        the line ``build`` would print) or ``"failed"`` (an internal error; ``reason``
        names it). Never raises for a design it cannot build.
    """
    from ..errors import ScissorfabError
    from ..io.design_file import parse_design
    from ..pipeline import build

    record = dict.fromkeys(RECORD_FIELDS)
    start = time.perf_counter()
    try:
        design = parse_design(text)
        with tempfile.TemporaryDirectory(prefix="scissorfab-sweep-") as folder:
            out = Path(folder) / "out"
            result = build(design, out=out, optimize=optimize, samples=samples,
                           pictures=False, slice_plates=False)
            clearance = json.loads((out / "clearance.json").read_text())
    except ScissorfabError as exc:
        record.update(status="refused", reason=str(exc).splitlines()[0])
    except Exception as exc:  # noqa: BLE001 - one bad candidate must not end the sweep
        record.update(status="failed",
                      reason=f"internal error: {type(exc).__name__}: {exc}".splitlines()[0])
    else:
        structure, bom = cast("Structure", result.structure), cast("BomResult", result.bom)
        m = structure.metrics
        record.update(status="built", units=int(structure.n_units),
                      arms=int(structure.n_arms),
                      distinct_parts=int(bom.n_distinct_arms),
                      E_shape=float(m["E_shape"]), D_max=float(m["D_max"]),
                      L_max_arm=float(m["L_max_arm"]),
                      diagonal=_diagonal(structure.target),
                      least_gap=clearance.get("min_gap"),
                      collisions=len(clearance.get("collisions", ())), reason="")
    record["build_time_s"] = round(time.perf_counter() - start, 3)
    return record
