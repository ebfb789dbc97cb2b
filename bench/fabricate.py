"""Benchmark: 3D-print fabrication of a 100-unit ring (issue #19's goal).

Prints the time for every output (solids, clearance at 53 times, 3MF, STEP: goal <= 5 s)
and for the build's gates over 53 sampled times alone (``scissorfab.acceptance.check_build``:
the deployment, and the clearance check), with the time of each stage
(``step`` is the wait for the STEP export, which runs beside the other stages).

    python bench/fabricate.py [--units 100] [--samples 51] [--pin-kind printed|m3]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from scissorfab.acceptance import check_build
from scissorfab.core.model.examples import hoberman_ring
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.fab.clearance import sample_times
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.printed.print_job import fabricate_print


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--units", type=int, default=100)
    ap.add_argument("--samples", type=int, default=51, help="interior times (plus t = 0, 1)")
    ap.add_argument("--pin-kind", default="printed", choices=("printed", "m3"))
    args = ap.parse_args()
    structure = hoberman_ring(args.units, radii=(400.0, 900.0))
    params = FabricationParams(pin_kind=args.pin_kind)
    times = sample_times(args.samples)
    print(f"hoberman_ring({args.units}, radii=(400, 900)): {structure.n_arms} arms, "
          f"{len(structure.topology.connections)} joints, {args.pin_kind} pins")

    t0 = time.perf_counter()
    dep = simulate(structure, times=times)
    t1 = time.perf_counter()
    gates = check_build(structure, params, samples=args.samples, deployment=dep)
    t2 = time.perf_counter()
    result = gates.clearance
    if result is None:
        print(f"the ring fails the build's gates before the clearance check: deploys "
              f"{gates.deploys}, envelope {gates.envelope}; {dep.message}")
        return
    print(f"clearance check, {len(times)} samples: {t2 - t0:.2f} s "
          f"(simulate {t1 - t0:.2f} s, check {t2 - t1:.2f} s); "
          f"{result.pairs_tested} piece pairs in the narrow phase; {result.message}")

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        job = fabricate_print(structure, params, out, samples=args.samples)
        total = time.perf_counter() - t0
    stages = ", ".join(f"{k} {v:.2f} s" for k, v in job.timings.items())
    print(f"all outputs: {total:.2f} s (goal <= 5 s: {'met' if total <= 5 else 'NOT met'}): "
          f"{stages}")
    print(f"  {job.n_parts} printed parts on {job.n_plates} plates, {len(job.files)} files; "
          f"{job.message}")


if __name__ == "__main__":
    main()
