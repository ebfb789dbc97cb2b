"""``scissorfab build [DESIGN.toml]``: from a design to every file needed to make it."""

from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    from ..fab.bom import BomResult

EXAMPLES = """examples:
  scissorfab build                                  # the default design, into output/<name>/
  scissorfab build designs/circle-star.toml
  scissorfab build designs/line-chair.toml --process wood --out output/chair
  scissorfab build designs/duck-bird.toml --no-optimize --allow-collisions
  scissorfab build my-small-pair.toml --fit         # scaled up until the parts fit
"""


def register(sub) -> None:
    p = sub.add_parser("build", help="design, optimise, simulate, fabricate and draw",
                       description="Run the whole job: topology construction, geometry "
                                   "optimisation, a dense deployment check, fabrication files "
                                   "(3D print or wood), the bill of materials and pictures.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("design", nargs="?", help="a design TOML file (default: the shipped example)")
    p.add_argument("--out", help="output folder (default output/<design name>/)")
    p.add_argument("--process", choices=("print", "wood"),
                   help="fabrication process (default: the design's [fabrication] process)")
    p.add_argument("--no-optimize", action="store_true", help="skip geometry optimisation")
    p.add_argument("--samples", type=int, default=51,
                   help="interior times of the clearance check (default 51)")
    p.add_argument("--allow-collisions", action="store_true",
                   help="write print files even when parts collide during deployment")
    p.add_argument("--no-slice", action="store_true",
                   help="do not slice the plates with PrusaSlicer for the BOM's print time "
                        "and filament (sliced when prusa-slicer is installed)")
    p.add_argument("--fit", action="store_true",
                   help="a printed design too small for its parts is built at the least "
                        "scale at which they fit (refused otherwise, with that scale)")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=run)


class _Progress:
    """Live progress lines on stderr: stage changes and optimiser iterations."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.start = time.perf_counter()
        self.last = None

    def __call__(self, stage, info=None):
        # Nothing before the topology is built: a design it refuses gets its one error line.
        if self.quiet or stage == "topology":
            return
        info = info or {}
        el = time.perf_counter() - self.start
        if stage == "iteration":
            line = (f"  optimise  iteration {info['iteration']:4d}  E {info['E']:.4g}  "
                    f"D_max {info['D_max']:.4g} mm")
        elif stage == "fabricate" and "stage" in info:
            line = f"  fabricate {info['stage']}"
        else:
            detail = ", ".join(f"{k} {v}" for k, v in info.items())
            line = f"[{el:6.1f} s] {stage}{': ' + detail if detail else ''}"
        print(line, file=sys.stderr, flush=True)


def _fmt(v, unit="") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}{unit}"
    return f"{v}{unit}"


def run(args) -> int:
    from ..errors import DesignError
    from ..pipeline import build
    from .limits import check_samples

    check_samples(args.samples, least=1, error=DesignError)
    t0 = time.perf_counter()
    result = build(args.design, out=args.out, process=args.process,
                   optimize=not args.no_optimize, samples=args.samples,
                   allow_collisions=args.allow_collisions, slice_plates=not args.no_slice,
                   fit=args.fit,
                   progress=_Progress(args.quiet))
    m = result.metrics
    rows = [("design", result.name), ("units", m.get("units")), ("arms", m.get("arms")),
            ("D_max", _fmt(m.get("D_max"), " mm") + f" (over {m.get('dense_samples')} samples)"),
            ("E_shape", _fmt(m.get("E_shape"), " mm")),
            ("collisions", _fmt(m.get("collisions")) if m.get("collisions") is not None
             else "not checked (wood)"),
            ("time", f"{time.perf_counter() - t0:.1f} s")]
    width = max(len(k) for k, _ in rows)
    print(f"scissorfab build: {result.out_dir}")
    for k, v in rows:
        print(f"  {k:<{width}}  {v}")
    print("  files:")
    for p in result.paths:
        print(f"    {p}")
    for w in result.warnings:
        if w:
            print(f"  note: {w}")
    print("\nBill of materials:")
    print(cast("BomResult", result.bom).table)
    return 0
