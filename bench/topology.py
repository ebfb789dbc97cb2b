#!/usr/bin/env python3
"""Issue 3's bar for designs: construct, simulate from the anchor alone, and measure.

Usage::

    python bench/topology.py                       # the topology examples in designs/
    python bench/topology.py designs/*.toml        # any designs
    python bench/topology.py --samples 201 designs/square-circle.toml

Per design it prints units and arms, E_shape (Eq. 13) at t = 0 and t = 1 in mm and as a
percentage of the shape's bounding-box diagonal, the coverage distance (largest distance
from the shape to the polyline through the envelope pins, % of the diagonal), the
connection deflection at t = 0, at t = 1 and over the deployment, locks, how far the
simulated t = 1 pins are from the constructed ones, and the construction and simulation
times. Timings are of this machine at this moment: read them as orders of magnitude.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from scissorfab.core.model.metrics import coverage, shape_error  # noqa: E402
from scissorfab.core.kinematics.simulate import simulate  # noqa: E402
from scissorfab.core.construction.topology import construct  # noqa: E402
from scissorfab.io.design_file import read_design  # noqa: E402

#: The hand-made topology examples (issue 3): three open, three closed.
EXAMPLES = ("line-arc", "zigzag-wave", "hook-open", "square-circle", "triangle-hexagon",
            "blob-star")


def measure(path: Path, samples: int) -> dict:
    d = read_design(path)
    top = d.topology
    t0 = time.perf_counter()
    con = construct(d.source, d.target, correspondence=top["correspondence"], u0=top["u0"],
                    e0=top["e0"], ratio=top["ratio"])
    t_build = time.perf_counter() - t0
    s = con.structure
    t0 = time.perf_counter()
    dep = simulate(s, samples=samples)
    t_sim = time.perf_counter() - t0
    reached = dep.times[-1] == 1.0
    k1 = len(dep.times) - 1
    p0 = dep.arm_pins(s.pins, 0)
    p1 = dep.arm_pins(s.pins, k1)
    g0, g1 = s.source.diagonal, s.target.diagonal
    row = {
        "name": d.name, "closed": s.closed, "units": s.n_units, "arms": s.n_arms,
        "scale": con.target_scale, "u0": con.u0,
        "E0": shape_error(s, p0, s.source), "E1": shape_error(s, p1, s.target) if reached
        else float("nan"),
        "C0": coverage(s, p0, s.source), "C1": coverage(s, p1, s.target) if reached
        else float("nan"),
        "g0": g0, "g1": g1,
        "D0": float(dep.deflections[0].max()),
        "D1": float(dep.deflections[k1].max()) if reached else float("nan"),
        "Dmax": dep.D_max, "Dmax_t": dep.D_max_t,
        "pins1": float(np.abs(p1 - con.pins_t1).max()) if reached else float("nan"),
        "locks": "; ".join(lk.describe() for lk in dep.locks) or "none",
        "t_build": t_build, "t_sim": t_sim,
    }
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("designs", nargs="*", type=Path)
    ap.add_argument("--samples", type=int, default=101)
    args = ap.parse_args(argv)
    paths = args.designs or [ROOT / "designs" / f"{n}.toml" for n in EXAMPLES]
    head = (f"{'design':18s} {'kind':6s} {'units':>5s} {'arms':>5s} {'scale':>6s} "
            f"{'E_shape t0':>17s} {'E_shape t1':>17s} {'cover t0':>8s} {'cover t1':>8s} "
            f"{'D t0':>8s} {'D t1':>8s} {'D_max':>8s} {'|p1-c1|':>8s} {'build':>6s} "
            f"{'sim':>6s}  locks")
    print(head)
    print("-" * len(head))
    for p in paths:
        r = measure(p, args.samples)
        print(f"{r['name']:18s} {'closed' if r['closed'] else 'open':6s} {r['units']:5d} "
              f"{r['arms']:5d} {r['scale']:6.3g} "
              f"{r['E0']:7.3f} mm {r['E0'] / r['g0']:5.2%} {r['E1']:7.3f} mm "
              f"{r['E1'] / r['g1']:5.2%} {r['C0'] / r['g0']:8.2%} {r['C1'] / r['g1']:8.2%} "
              f"{r['D0']:8.1e} {r['D1']:8.1e} {r['Dmax']:8.1e} {r['pins1']:8.1e} "
              f"{r['t_build']:5.2f}s {r['t_sim']:5.2f}s  {r['locks']}")
    print(f"\nsamples {args.samples}; E_shape: Eq. 13 (mean distance of the envelope pins, mm, "
          "and % of the bounding-box diagonal); cover: largest distance from the shape to the "
          "envelope polyline (% of the diagonal); D: largest connection deflection (mm); "
          "|p1-c1|: simulated vs constructed pins at t = 1 (mm)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
