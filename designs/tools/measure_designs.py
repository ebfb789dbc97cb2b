#!/usr/bin/env python3
"""Measure the designs in designs/ and print the table of designs/README.md.

Usage::

    python designs/tools/measure_designs.py                  # topology construction only
    python designs/tools/measure_designs.py --optimize       # and geometry optimisation
    python designs/tools/measure_designs.py --json out.json circle-star s-g

For every ``designs/*.toml`` it runs :func:`scissorfab.pipeline.design_structure`, the
design step of ``scissorfab build``: topology construction with the file's ``[topology]``
keys, the paper's Table 2 columns over K = 100 samples (D_max over the 1,001-sample dense
grid) and, with ``--optimize`` (or ``straight_arms = true``), geometry optimisation with the
file's ``[optimize]`` keys. Times are wall-clock on whatever machine runs this: figures to
compare, not limits.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

DESIGNS = Path(__file__).resolve().parent.parent


def _num(v, fmt="{:.3g}"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def measure_design(path: Path, *, optimise: bool) -> dict:
    from scissorfab.core.optimisation.optimize import measure
    from scissorfab.core.construction.topology import construct
    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import DENSE_SAMPLES, BuildError, construct_design, design_structure

    d = read_design(path)
    top, opt = dict(d.topology), dict(d.optimize)
    t0 = time.perf_counter()
    if top["method"] == "line-chain":
        con = construct_design(d)
    else:
        con = construct(d.source, d.target, correspondence=top["correspondence"],
                        u0=top.get("u0"), e0=top.get("e0"), ratio=top["ratio"])
    build_ms = 1000 * (time.perf_counter() - t0)
    before, _ = measure(con.structure, samples=opt["samples"], weight=opt["weight"],
                        dense=DENSE_SAMPLES, time_ms=build_ms)
    row = {"name": d.name, "file": path.name,
           "source": "closed" if d.source.closed else "open",
           "target": "closed" if d.target.closed else "open",
           "vertices": (len(d.target.points) if con.correspondence is None
                        else int(con.correspondence.n_vertices)),
           "arms": con.structure.topology.n_arms,
           "build_ms": build_ms, "target_scale": float(con.target_scale),
           "E_shape_t0": float(con.quality["E_shape_t0"]),
           "E_shape_t1": float(con.quality["E_shape_t1"]),
           "diagonal_t1": float(con.quality.get("diagonal_t1", d.target.diagonal)),
           "straight_arms": bool(opt["straight_arms"]), "top": before.to_dict(), "opt": None}
    if optimise:
        t0 = time.perf_counter()
        try:
            out = design_structure(path, optimize=True)
        except BuildError as exc:
            row["opt_error"] = str(exc)
        else:
            row["opt"] = out.report["optimized"]
            row["optimizer"] = out.report.get("optimizer")
        row["opt_wall_s"] = time.perf_counter() - t0
    return row


def table(rows: list) -> str:
    head = ("| design | source -> target | units | arms | build (ms) | L_max^arm (mm) | "
            "E_shape t=0 / t=1 (mm) | E_shape (mm) | D_max (mm) | E_conn (mm^2) | locks | "
            "D_max opt (mm) | E_shape opt (mm) | opt time (s) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        t = r["top"]
        o = r.get("opt")
        lines.append(
            f"| `{r['file']}` | {r['source']} -> {r['target']} | {t['units']} | {r['arms']} | "
            f"{r['build_ms']:.0f} | {_num(t['L_max_arm'], '{:.1f}')} | "
            f"{r['E_shape_t0']:.2f} / {r['E_shape_t1']:.2f} | {_num(t['E_shape'], '{:.2f}')} | "
            f"{_num(t['D_max'])} | {_num(t['E_conn'])} | {len(t['locks'])} | "
            + (f"{_num(o['D_max'])} | {_num(o['E_shape'], '{:.2f}')} | "
               f"{o['time_ms'] / 1000:.1f} |" if o else
               "failed (see below) | - | - |" if "opt_error" in r else
               "not run | not run | not run |"))
    failed = [r for r in rows if "opt_error" in r]
    if failed:
        lines.append("")
        lines += [f"- `{r['file']}`: {r['opt_error']}" for r in failed]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="design names (default: every designs/*.toml)")
    ap.add_argument("--optimize", action="store_true", help="also run geometry optimisation")
    ap.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    paths = sorted(DESIGNS.glob("*.toml"))
    if args.names:
        paths = [p for p in paths if p.stem in args.names]
    rows = []
    for p in paths:
        print(f"measuring {p.name} ...", file=sys.stderr, flush=True)
        rows.append(measure_design(p, optimise=args.optimize))
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
