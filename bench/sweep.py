"""Benchmark: design sweeps on Dask, candidates per minute with 1 and 2 workers.

One run sweeps 12 candidates of a shipped design three ways: a local cluster with one
worker, a local cluster with two, and two worker processes behind a started scheduler
(``scissorfab sweep --scheduler``). It prints candidates per minute for each and whether
the three give the same records (every field but the build time), and writes the figures
as JSON beside the table.

    python bench/sweep.py [--design designs/line-chair.toml] [--json bench-sweep.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from scissorfab.sweep import design_data, grid_candidates, parse_vary, run_sweep
from scissorfab.sweep.processes import local_processes

ROOT = Path(__file__).resolve().parents[1]
#: 12 candidates of the wooden chair: three slat widths by four unit sizes.
VARIES = ("fabrication.arm_width=16,20,24", "topology.u0=150:300:4")


def _results(run) -> dict:
    return {k: {f: v for f, v in r.items() if f != "build_time_s"}
            for k, r in sorted(run.records.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", type=Path, default=ROOT / "designs" / "line-chair.toml")
    ap.add_argument("--vary", action="append", help=f"instead of {' '.join(VARIES)}")
    ap.add_argument("--json", type=Path, default=Path("bench-sweep.json"))
    args = ap.parse_args()
    varies = [parse_vary(v) for v in (args.vary or VARIES)]
    candidates = grid_candidates(design_data(args.design), varies)
    print(f"{args.design.name}: {len(candidates)} candidates over "
          f"{', '.join(v.key for v in varies)}")
    rows, results = [], {}
    setups = [("local, 1 worker", dict(workers=1)), ("local, 2 workers", dict(workers=2)),
              ("scheduler, 2 worker processes", None)]
    for label, kwargs in setups:
        start = time.perf_counter()
        if kwargs is None:
            with local_processes(2) as address:
                run = run_sweep(candidates, scheduler=address)
        else:
            run = run_sweep(candidates, **kwargs)
        wall = time.perf_counter() - start
        built = sum(r["status"] == "built" for r in run.records.values())
        per_minute = len(run.records) / run.seconds * 60
        rows.append({"setup": label, "workers": run.workers, "candidates": len(run.records),
                     "built": built, "sweep_s": round(run.seconds, 2),
                     "wall_s_with_cluster_start": round(wall, 2),
                     "candidates_per_minute": round(per_minute, 1)})
        results[label] = _results(run)
        print(f"  {label:32s} {len(run.records):3d} candidates ({built} built) in "
              f"{run.seconds:6.1f} s ({wall:5.1f} s with the cluster's start): "
              f"{per_minute:6.1f} candidates per minute")
    same = all(r == results[setups[0][0]] for r in results.values())
    speedup = rows[1]["candidates_per_minute"] / rows[0]["candidates_per_minute"]
    print(f"  2 workers / 1 worker: {speedup:.2f}x; records identical across the three: {same}")
    args.json.write_text(json.dumps({"design": str(args.design), "varies": list(args.vary or
                                     VARIES), "runs": rows, "speedup_2_workers": speedup,
                                     "identical_records": same}, indent=1) + "\n")
    print(f"  wrote {args.json}")


if __name__ == "__main__":
    main()
