"""``scissorfab design DESIGN.toml -o STRUCTURE.json``: topology and geometry (paper §5-6).

Builds the structure from the design's two shapes, optimises its arms (unless
``--no-optimize``), checks the deployment over a dense grid and writes the structure file
with its metrics, and ``report.json`` (Table 2 of the paper) beside it.
Exit status: 0 when the structure deploys from source to target, 1 when no valid structure
could be made (nothing is written), 2 for a bad design file or shapes that cannot be joined.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    from ..core.model.structure import Structure
    from ..core.construction.topology import Construction

EXAMPLES = """examples:
  scissorfab design designs/circle-star.toml -o output/circle-star/structure.json
  scissorfab design designs/line-arc.toml -o line-arc.structure.json --no-optimize
  scissorfab design designs/duck-bird.toml -o duck-bird.json --samples 50 --json
"""


def register(sub) -> None:
    p = sub.add_parser("design", help="build (and optimise) a scissor structure from a design",
                       description="Construct the topology of a scissor structure that traces "
                                   "the design's source shape at t = 0 and its target at "
                                   "t = 1 (paper §5), optimise its geometry (§6), check the "
                                   "deployment and write the structure file and report.json.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("design", help="a design TOML file")
    p.add_argument("-o", "--output", required=True, help="structure JSON file to write")
    p.add_argument("--no-optimize", action="store_true",
                   help="skip geometry optimisation (paper §6)")
    p.add_argument("--optimizer", choices=("fast", "paper"),
                   help="fast (default) or the paper's finite-difference BFGS, for comparison")
    p.add_argument("--samples", type=int, default=None,
                   help="K of Eq. 12 (default: the design's [optimize] samples); D_max is "
                        "always measured over 1,001 samples")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _progress(stage, info=None):
    # Nothing before the topology is built: a design it refuses gets its one error line only.
    if stage == "topology":
        return
    info = info or {}
    if stage == "iteration":
        print(f"  iteration {info['iteration']:4d}  E {info['E']:.4e}  "
              f"D_max {info['D_max']:.3e} mm", file=sys.stderr, flush=True)
    else:
        detail = ", ".join(f"{k} {v}" for k, v in info.items())
        print(f"{stage}{': ' + detail if detail else ''}", file=sys.stderr, flush=True)


def _check_outputs(args, design) -> tuple:
    """The structure file and the report beside it, both checked before any work."""
    from ..errors import Code, Problem
    from ..io.output_paths import OutputPathError, check_output_file

    out = check_output_file(args.output, flag="-o", inputs=design.inputs)
    report = out.with_name("report.json")
    if out.name == "report.json":
        raise OutputPathError(Problem(
            f"-o {out}", "report.json is written beside the structure file: "
                         "give the structure file another name", Code.FILE))
    check_output_file(report, flag=f"-o {out}: report.json beside it,", inputs=design.inputs)
    return out, report


def run(args) -> int:
    from ..errors import DesignError
    from ..io.design_file import read_design
    from ..io.staging import move_in, staging_folder
    from ..atomic import write_text
    from ..io.structure_file import write_structure
    from ..fitting import sizing_of
    from ..pipeline import design_structure, fit_as_drawn
    from .limits import check_samples

    check_samples(args.samples, least=2, error=DesignError)
    design = read_design(args.design)
    out, report_path = _check_outputs(args, design)
    start = time.perf_counter()
    fitted, constructed = "", None
    if design.fabrication.process == "print":
        # the structure ``scissorfab build`` would make: parts that overlap at the drawn
        # size are made as a line chain or with smaller printed parts when those fit
        design, fitted, constructed = fit_as_drawn(design)
    outcome = design_structure(design, optimize=not args.no_optimize,
                               optimizer=args.optimizer, samples=args.samples,
                               constructed=constructed,
                               progress=None if args.json else _progress)
    seconds = time.perf_counter() - start
    structure = cast("Structure", outcome.structure)
    messages = ([fitted] if fitted else []) + list(outcome.messages)
    if args.no_optimize:
        messages.append("geometry optimisation skipped (--no-optimize)")
    # Both files are made in a staging folder and moved in together: never one without
    # the other, and never half of either.
    folder = out.parent
    with staging_folder(folder / "scissorfab-design") as stage:
        files = [write_structure(structure, stage / out.name),
                 write_text(stage / report_path.name,
                            json.dumps(dict(outcome.report, sizing=sizing_of(fitted)),
                                       indent=1, default=float) + "\n")]
        move_in(stage, folder, files, manifest=False)
    m = dict(structure.metrics)
    report = {"design": design.name, "output": str(out), "report": str(report_path),
              "closed": structure.closed, "seconds": seconds, "messages": messages, **m,
              "table2": outcome.report, "success": not m["locks"]}
    if args.json:
        print(json.dumps(report, default=float))
    else:
        construction = cast("Construction", outcome.construction)
        _print_summary(report, design.source.diagonal, construction.target.diagonal)
    return 0


def _mm(v) -> str:
    return "-" if v is None else f"{v:.4g} mm"


def _print_summary(r: dict, diag0: float, diag1: float) -> None:
    kind = "closed" if r["closed"] else "open"
    print(f"{r['design']}: {r['units']} units, {r['arms']} arms, {kind} "
          f"({r['seconds']:.1f} s) -> {r['output']}")
    print(f"  wrote    {r['output']} and {r['report']}")
    for m in r["messages"]:
        print(f"  note     {m}")
    e1 = r["E_shape_t1"]
    print(f"  E_shape  t = 0: {_mm(r['E_shape_t0'])} ({r['E_shape_t0'] / diag0:.2%} of the "
          f"diagonal); t = 1: {_mm(e1)}"
          + ("" if e1 is None else f" ({e1 / diag1:.2%})") + "  (Eq. 13)")
    print(f"  D        t = 0: {_mm(r['D_t0'])}; t = 1: {_mm(r['D_t1'])}; "
          f"max over {r['dense_samples']} samples: {_mm(r['D_max'])} at t = {r['D_max_t']:.3g}")
    if r["target_scale"] != 1.0:
        print(f"  scale    target x {r['target_scale']:.6g}")
    print(f"  locks    {'none' if not r['locks'] else r['locks']}")
    t2 = r["table2"]
    cols = ["units", "iterations", "time_ms", "L_max_arm", "E_overall", "D_max", "E_shape",
            "E_conn"]
    print("  Table 2  " + "  ".join(f"{c:>10}" for c in cols))
    for row in ("topology", "optimized"):
        vals = t2[row]
        cells = [f"{vals[c]:>10.4g}" if isinstance(vals[c], float) else f"{vals[c]:>10}"
                 for c in cols]
        print(f"  {row:<9}" + "  ".join(cells))
