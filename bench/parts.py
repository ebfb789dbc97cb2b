"""Benchmark: distinct parts before and after shape sharing, for every shipped design.

Runs the design step of ``scissorfab build`` (construction, optimiser, shape sharing,
checks) on the default design and every ``designs/*.toml``, and prints per design the
distinct arms the optimiser left, the distinct arms after sharing, the tolerance kept,
E_shape and D_max of the structure kept, and the wall time of the whole step. Prints
figures, asserts nothing; ``--json PATH`` also writes them as JSON.

    python bench/parts.py [--only NAME ...] [--json bench-parts.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from scissorfab.errors import ScissorfabError
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import default_design_path, design_structure

ROOT = Path(__file__).resolve().parent.parent


def design_paths(only) -> list:
    paths = [default_design_path()] + sorted((ROOT / "designs").glob("*.toml"))
    if only:
        paths = [p for p in paths if read_design(p).name in only or p.stem in only]
    return paths


def measure_design(path: Path) -> dict:
    design = read_design(path)
    clock = time.perf_counter()
    try:
        outcome = design_structure(design)
    except ScissorfabError as err:
        return {"design": design.name, "error": str(err),
                "seconds": time.perf_counter() - clock}
    seconds = time.perf_counter() - clock
    parts = outcome.report.get("parts") or {}
    metrics = outcome.structure.metrics
    return {"design": design.name, "units": outcome.structure.n_units,
            "arms": outcome.structure.n_arms, "closed": outcome.structure.closed,
            "parts_before": parts.get("before"), "parts_after": parts.get("after"),
            "tolerance_mm": parts.get("tolerance_mm"), "E_shape": metrics["E_shape"],
            "D_max": metrics["D_max"], "seconds": seconds,
            "note": parts.get("message", "not optimised: no sharing")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="design names or stems")
    parser.add_argument("--json", default=None, help="also write the figures here")
    args = parser.parse_args()
    rows = []
    print(f"{'design':<18} {'units':>5} {'arms':>5} {'parts':>13} {'tol mm':>7} "
          f"{'E_shape mm':>10} {'D_max mm':>9} {'time s':>7}")
    for path in design_paths(args.only):
        row = measure_design(path)
        rows.append(row)
        if "error" in row:
            print(f"{row['design']:<18} refused after {row['seconds']:.1f} s: "
                  f"{row['error'][:100]}")
            continue
        before, after = row["parts_before"], row["parts_after"]
        parts = "-" if before is None else f"{before} -> {after}"
        print(f"{row['design']:<18} {row['units']:5d} {row['arms']:5d} {parts:>13} "
              f"{row['tolerance_mm'] or 0:7.2g} {row['E_shape']:10.4g} {row['D_max']:9.3g} "
              f"{row['seconds']:7.1f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
