#!/usr/bin/env python3
"""Issue 3's bar on many random shape pairs: how often it holds, and how often it is refused.

Usage::

    python bench/topology_random.py                  # 40 pairs of each kind
    python bench/topology_random.py --examples 200 --kinds closed-closed
    python bench/topology_random.py --wild           # sharper, shorter-edged, 1.05-4x bigger

Pairs come from ``tests/strategies.py`` (hypothesis, generate phase only, no shrinking).
Each pair is constructed and simulated (21 samples) and checked against the bar of
``tests/test_topology_bar.py``. Printed per kind: passes, bar failures, refusals with a
``TopologyError`` (and which kind: the joint-unit limit counts as genuinely infeasible),
crashes, units, and times. Timings are of this machine at this moment.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402
from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

from scissorfab.core.construction.topology import construct  # noqa: E402
from scissorfab.errors import Code, TopologyError  # noqa: E402
from strategies import shape_pairs  # noqa: E402
from test_topology_bar import assert_bar  # noqa: E402

KINDS = {"open-open": (False, False), "closed-closed": (True, True),
         "open-closed": (False, True), "closed-open": (True, False)}
WILD = {"grow": (1.05, 4.0), "min_edge": 0.02, "min_corner": math.radians(6)}


def _pair_text(source, target) -> str:
    def pts(c):
        return np.array2string(np.round(c.points, 3), separator=", ", max_line_width=200)
    return (f"source closed={source.closed} {pts(source)}\n"
            f"target closed={target.closed} {pts(target)}")


def run_kind(kind: str, examples: int, shape: dict, seed_value: int) -> dict:
    tally, units, t_build, t_all, notes = Counter(), [], [], [], []
    src_closed, tgt_closed = KINDS[kind]

    @seed(seed_value)
    @settings(max_examples=examples, deadline=None, database=None,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(shape_pairs(source_closed=src_closed, target_closed=tgt_closed, **shape))
    def one(pair):
        source, target = pair
        start = time.perf_counter()
        try:
            con = construct(source, target)
        except TopologyError as exc:
            # a real limit of the method: a corner no symmetric joint unit can turn
            tally["infeasible" if exc.code is Code.JOINT_UNIT else "refused"] += 1
            notes.append(f"refused: {exc}\n{_pair_text(source, target)}")
            return
        except Exception:       # a crash is a bug: count it, show it, go on
            tally["crash"] += 1
            notes.append(traceback.format_exc(limit=3) + _pair_text(source, target))
            return
        t_build.append(time.perf_counter() - start)
        try:
            assert_bar(con, samples=21)
            tally["pass"] += 1
        except AssertionError as exc:
            tally["bar fails"] += 1
            notes.append(f"bar fails ({con.structure.n_units} units): {exc}\n"
                         f"{_pair_text(source, target)}")
        units.append(con.structure.n_units)
        t_all.append(time.perf_counter() - start)

    one()
    return {"tally": tally, "units": units, "t_build": t_build, "t_all": t_all,
            "notes": notes}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=40, help="pairs per kind (default 40)")
    ap.add_argument("--kinds", nargs="*", choices=list(KINDS), default=list(KINDS))
    ap.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    ap.add_argument("--wild", action="store_true",
                    help="min edge 2%% of the diagonal, corners down to 6 degrees, 1.05-4x")
    args = ap.parse_args(argv)
    shape = WILD if args.wild else {}
    total = Counter()
    for kind in args.kinds:
        r = run_kind(kind, args.examples, shape, args.seed)
        t = r["tally"]
        total.update(t)
        n = sum(t.values())
        u = sorted(r["units"])
        med = u[len(u) // 2] if u else 0
        print(f"{kind:14s} {n:4d} pairs: pass {t['pass']:4d}  bar fails {t['bar fails']:3d}  "
              f"infeasible {t['infeasible']:3d}  other refusals {t['refused']:3d}  "
              f"crashes {t['crash']:3d} | units median {med}, max {u[-1] if u else 0} | "
              f"construct median {sorted(r['t_build'])[len(u) // 2] if u else 0:.2f} s, "
              f"with simulation max {max(r['t_all'], default=0):.1f} s")
        for line in r["notes"]:
            print("    " + line.strip().replace("\n", "\n    "))
    n = sum(total.values())
    print(f"\nall {n} pairs: pass {total['pass'] / n:.1%}, bar fails {total['bar fails'] / n:.1%}, "
          f"genuinely infeasible {total['infeasible'] / n:.1%}, other refusals "
          f"{total['refused'] / n:.1%}, crashes {total['crash'] / n:.1%}")
    return 0 if total["bar fails"] == total["refused"] == total["crash"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
