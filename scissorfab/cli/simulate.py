"""``scissorfab simulate STRUCTURE.json``: deploy a structure and report its deflection."""

from __future__ import annotations

import argparse
import json

EXAMPLES = """examples:
  scissorfab simulate designs/hoberman-ring.structure.json
  scissorfab simulate output/circle-star/structure.json --samples 1001 --json
"""


def register(sub) -> None:
    p = sub.add_parser("simulate", help="deploy a structure file and report deflections",
                       description="Simulate the deployment of a structure file from t = 0 "
                                   "to t = 1 and report D_max, E_conn and any locks.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("structure", help="a scissorfab/structure@1 JSON file")
    p.add_argument("--samples", type=int, default=101,
                   help="evenly spaced times in [0, 1] (default 101)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..core.kinematics.simulate import simulate
    from ..errors import StructureError
    from ..io.structure_file import read_structure
    from .limits import check_samples

    check_samples(args.samples, least=2, error=StructureError)
    structure = read_structure(args.structure)
    dep = simulate(structure, samples=args.samples)
    report = {
        "D_max": dep.D_max,
        "D_max_t": dep.D_max_t,
        "E_conn": dep.E_conn,
        "locks": [{"unit": lk.unit, "t": lk.t, "kind": lk.kind} for lk in dep.locks],
        "samples": int(len(dep.times)),
        "samples_requested": int(args.samples),
        "units": int(structure.n_units),
        "arms": int(structure.n_arms),
        "closed": bool(structure.closed),
        "success": bool(dep.success),
        "status": int(dep.status),
        "message": dep.message,
    }
    if args.json:
        print(json.dumps(report))
    else:
        kind = "closed" if structure.closed else "open"
        print(f"{args.structure}: {structure.n_units} units, {structure.n_arms} arms, {kind}")
        print(f"  D_max   {dep.D_max:.6g} mm at t = {dep.D_max_t:.4g}")
        print(f"  E_conn  {dep.E_conn:.6g} mm^2 (Eq. 12, mean over {len(dep.times)} samples)")
        print(f"  locks   {'none' if not dep.locks else dep.message}")
        if dep.status == 1:
            print(f"  warning {dep.message}")
    return 0 if dep.success else 1
