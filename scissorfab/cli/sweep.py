"""``scissorfab sweep DESIGN.toml --vary KEY=VALUES ...``: build many candidates on Dask."""

from __future__ import annotations

import argparse
import sys
import time

EXAMPLES = """examples:
  scissorfab sweep designs/circle-star.toml --vary topology.u0=8:20:7 --vary topology.ratio=2,2.5,3
  scissorfab sweep designs/line-chair.toml --vary fabrication.arm_width=20,25,30 --workers 2
  scissorfab sweep d.toml --vary scale=1:3:9 --vary fabrication.pin_diameter=2,3 --samples 20
  scissorfab sweep d.toml --vary topology.u0=8:20:7 --scheduler tcp://10.0.0.5:8786

KEY is a design-file key, table.key ([source], [target], [topology], [optimize],
[fabrication]), or scale (both shapes' scale). VALUES is START:STOP:COUNT, evenly spaced
with both ends, or a comma-separated list of TOML values. The grid is every combination
(at most 10,000); --samples N draws N random points in the ranges and lists instead.
Every candidate is built as 'scissorfab build' builds it, in a temporary folder; the
sweep writes sweep.csv (every candidate), pareto.svg (fit, distinct parts and deployed
size, the Pareto front marked) and best-1.toml ... (the front's best fits, ready for
'scissorfab build'). Ctrl-C stops the sweep and writes what finished.
"""


def register(sub) -> None:
    p = sub.add_parser("sweep", help="build many variants of a design on Dask, and compare",
                       description="Vary design keys over a grid and build every candidate "
                                   "for real (construction, optimisation, acceptance checks, "
                                   "clearance), on a local Dask cluster or a given one.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("design", help="the design TOML file to vary")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=VALUES",
                   help="a key and its values (repeat for more keys)")
    p.add_argument("--samples", type=int, metavar="N",
                   help="N random candidates in the ranges instead of the whole grid")
    p.add_argument("--seed", type=int, default=0, help="seed of --samples (default 0)")
    p.add_argument("--out", help="output folder (default output/<design name>-sweep/)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int,
                       help="worker processes of the local cluster (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://HOST:8786")
    p.add_argument("--best", type=int, default=3,
                   help="design files to write from the Pareto front (default 3)")
    p.add_argument("--no-optimize", action="store_true",
                   help="skip each candidate's geometry optimisation")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=run)


class _Bar:
    """Candidates done, refused and running, on one line of stderr."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.start = time.perf_counter()
        self.tty = sys.stderr.isatty()

    def __call__(self, done, refused, running, total):
        if self.quiet:
            return
        width = 30
        filled = width * done // max(total, 1)
        line = (f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} done, {refused} "
                f"refused, {running} running, {time.perf_counter() - self.start:.0f} s")
        end = "\r" if self.tty and done < total else "\n"
        print(line, file=sys.stderr, end=end, flush=True)


def run(args) -> int:
    from pathlib import Path

    from ..errors import Code, DesignError, Problem, summary
    from ..io.design_file import parse_design
    from ..io.output_paths import SWEEP_OUTPUTS, check_default_folder, check_output_folder
    from ..io.staging import move_in, staging_folder
    from ..sweep import (design_data, grid_candidates, parse_vary, random_candidates,
                         run_sweep, write_sweep)

    if args.best < 0:
        raise DesignError(Problem("--best", f"must be zero or more, got {args.best}", Code.VALUE))
    data = design_data(args.design)
    varies = [parse_vary(v) for v in args.vary]
    candidates = (random_candidates(data, varies, args.samples, seed=args.seed)
                  if args.samples is not None else grid_candidates(data, varies))
    keys = [v.key for v in varies]
    # Refuse a sweep whose every candidate breaks a design rule before starting a cluster.
    problems = []
    for c in candidates:
        try:
            parse_design(c.text)
        except DesignError as exc:
            problems.append((c, exc))
    if len(problems) == len(candidates):
        c, first = problems[0]
        values = ", ".join(f"{k} = {c.values[k]!r}" for k in keys)
        # A candidate is text, not a file: its problems without their place.
        unplaced = [p.restated(where="") if isinstance(p, Problem) else p
                    for p in first.problems]
        raise DesignError(Problem(
            "", f"no candidate is a valid design; candidate {c.index} ({values}): "
                f"{summary(unplaced, noun='problem')}", Code.VALUE, where=str(args.design)))
    name = str(data.get("name", Path(args.design).stem))
    inputs = [Path(args.design)] + [Path(data[t]["svg"]) for t in ("source", "target")
                                    if isinstance(data.get(t), dict) and "svg" in data[t]]
    out_dir = check_output_folder(
        Path(args.out) if args.out else check_default_folder(f"{name}-sweep"),
        flag="--out" if args.out else "", outputs=SWEEP_OUTPUTS, inputs=inputs)
    if not args.quiet:
        print(f"sweep of {args.design}: {len(candidates)} candidates over "
              f"{', '.join(keys)}", file=sys.stderr)
    result = run_sweep(candidates, workers=args.workers, scheduler=args.scheduler,
                       optimize=not args.no_optimize, progress=_Bar(args.quiet))
    with staging_folder(out_dir) as stage:
        files = write_sweep(stage, candidates, result.records, keys,
                            title=f"{name}: {len(result.records)} candidates", best=args.best)
        paths = move_in(stage, out_dir, files)
    built = sum(r["status"] == "built" for r in result.records.values())
    rate = len(result.records) / result.seconds * 60 if result.seconds > 0 else 0.0
    print(f"{len(result.records)} of {len(candidates)} candidates in {result.seconds:.1f} s "
          f"on {result.workers} worker(s) ({result.where}): {built} built, "
          f"{len(result.records) - built} refused; {rate:.1f} candidates per minute")
    print("files:")
    for p in paths:
        print(f"  {p}")
    if result.interrupted:
        print("scissorfab sweep: interrupted; the candidates that finished are written",
              file=sys.stderr)
        return 130
    return 0
