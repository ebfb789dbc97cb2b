"""``scissorfab design DESIGN.toml -o STRUCTURE.json``: topology construction (paper §5).

Reads a design file, builds the scissor structure from its two shapes, simulates the
deployment driven by the anchor alone, and writes the structure file with its metrics.
Exit status: 0 when the structure deploys from source to target, 1 when it locks (the file
is still written, for inspection), 2 for a bad design file or shapes that cannot be joined.
"""

from __future__ import annotations

import argparse
import json
import time

EXAMPLES = """examples:
  scissorfab design designs/square-circle.toml -o output/square-circle/structure.json
  scissorfab design designs/line-arc.toml -o line-arc.structure.json --no-optimize
  scissorfab design designs/blob-star.toml -o blob-star.json --json
"""


def register(sub) -> None:
    p = sub.add_parser("design", help="build a scissor structure from a design's two shapes",
                       description="Construct the topology of a scissor structure that traces "
                                   "the design's source shape at t = 0 and its target at "
                                   "t = 1 (paper §5), simulate its deployment and write the "
                                   "structure file with its metrics.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("design", help="a design TOML file")
    p.add_argument("-o", "--output", required=True, help="structure JSON file to write")
    p.add_argument("--no-optimize", action="store_true",
                   help="skip geometry optimisation (paper §6)")
    p.add_argument("--samples", type=int, default=None,
                   help="simulated times K + 1 (default: the design's [optimize] samples + 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def optimise_geometry(structure, design):
    """The one place where geometry optimisation (paper §6, issue #4) will be called.

    It is not wired in yet: the structure comes back unchanged, with a note that says so.
    """
    return structure, "geometry optimisation is not wired into this command yet (issue #4)"


def run(args) -> int:
    from ..core.metrics import coverage, shape_error
    from ..core.simulate import simulate
    from ..errors import DesignError
    from ..io.design_file import read_design
    from ..io.structure_file import write_structure
    from ..pipeline import construct_design

    if args.samples is not None and args.samples < 2:
        raise DesignError(f"--samples: must be at least 2, got {args.samples}")
    design = read_design(args.design)
    start = time.perf_counter()
    con = construct_design(design)
    build_s = time.perf_counter() - start
    structure = con.structure.with_records(fabrication=design.fabrication.to_dict())
    messages = list(con.messages)
    if args.no_optimize:
        messages.append("geometry optimisation skipped (--no-optimize)")
    else:
        structure, note = optimise_geometry(structure, design)
        messages.append(note)
    samples = args.samples or int(design.optimize["samples"]) + 1
    dep = simulate(structure, samples=samples)
    reached = bool(dep.times[-1] == 1.0)
    last = len(dep.times) - 1
    pins0 = dep.arm_pins(structure.pins, 0)
    pins1 = dep.arm_pins(structure.pins, last) if reached else None
    e0 = shape_error(structure, pins0, structure.source)
    e1 = shape_error(structure, pins1, structure.target) if reached else None
    metrics = {
        "D_max": dep.D_max, "D_max_t": dep.D_max_t, "E_conn": dep.E_conn,
        "E_shape": e0 + e1 if reached else None, "E_shape_t0": e0, "E_shape_t1": e1,
        "D_t0": float(dep.deflections[0].max()),
        "D_t1": float(dep.deflections[last].max()) if reached else None,
        "coverage_t0": coverage(structure, pins0, structure.source),
        "coverage_t1": coverage(structure, pins1, structure.target) if reached else None,
        "units": structure.n_units, "arms": structure.n_arms, "samples": samples,
        "target_scale": con.target_scale, "u0": con.u0, "u1": con.u1,
        "locks": [{"unit": lk.unit, "t": lk.t, "kind": lk.kind} for lk in dep.locks],
    }
    structure = structure.with_records(metrics=metrics)
    write_structure(structure, args.output)
    report = {"design": design.name, "output": str(args.output), "closed": structure.closed,
              "construction_s": build_s, "messages": messages, **metrics,
              "success": bool(dep.success), "status": int(dep.status),
              "message": dep.message}
    if args.json:
        print(json.dumps(report))
    else:
        _print_summary(report, design.source.diagonal, con.target.diagonal)
    return 0 if dep.success else 1


def _mm(v) -> str:
    return "-" if v is None else f"{v:.4g} mm"


def _print_summary(r: dict, diag0: float, diag1: float) -> None:
    kind = "closed" if r["closed"] else "open"
    print(f"{r['design']}: {r['units']} units, {r['arms']} arms, {kind} "
          f"(built in {r['construction_s']:.2f} s) -> {r['output']}")
    for m in r["messages"]:
        print(f"  note     {m}")
    e1 = r["E_shape_t1"]
    print(f"  E_shape  t = 0: {_mm(r['E_shape_t0'])} ({r['E_shape_t0'] / diag0:.2%} of the "
          f"diagonal); t = 1: {_mm(e1)}"
          + ("" if e1 is None else f" ({e1 / diag1:.2%})") + "  (Eq. 13)")
    print(f"  D        t = 0: {_mm(r['D_t0'])}; t = 1: {_mm(r['D_t1'])}; "
          f"max over {r['samples']} samples: {_mm(r['D_max'])} at t = {r['D_max_t']:.3g}")
    if r["target_scale"] != 1.0:
        print(f"  scale    target x {r['target_scale']:.6g}")
    print(f"  locks    {'none' if not r['locks'] else r['message']}")
