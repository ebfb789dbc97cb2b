"""Benchmark: deployment of a closed ring of 100 units over 101 samples (issue #2).

Prints states per second for scissorfab's solver and for scipy.optimize.least_squares
(trf with the same analytic sparse Jacobian, the same unknowns, the same warm start and
xtol = ftol = gtol = 1e-12) solving the same poses in the same run, and their ratio.
least_squares needs seconds per 100-unit pose (its sparse path is LSMR, which converges
slowly on these ill-conditioned normal equations), so it solves only the first
``--baseline-states`` samples of the same warm-started march; its rate is states over time.

Then the cost against the unit count: open lazy tongs of 625 to 5,000 units over the same
samples, with the exponent fitted to time ~ units^k (1 is linear).

Issue #19's goals, printed with every figure they apply to: at least 2,000 states/s for a
100-unit ring, and the 5,000-unit tong in at most 5 s at a cost linear in the unit count.
``--json PATH`` also writes the figures as JSON, so that runs can be compared.

    python bench/simulate.py [--units 100] [--samples 101] [--repeat 5] [--baseline-states 3]
                             [--tongs 625,1250,2500,5000] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from scissorfab.core import PoseProblem, simulate
from scissorfab.core.model.examples import hoberman_ring, lazy_tong

#: Issue #19's goals.
STATES_GOAL = 2000.0
TONG_GOAL_UNITS = 5000
TONG_GOAL_S = 5.0


def baseline(problem: PoseProblem, times: np.ndarray, tol: float):
    """least_squares per sample, warm-started from the previous solution."""
    x = np.zeros(problem.n_vars)
    worst = 0.0
    for t in times:
        sol = least_squares(problem.residual, x, jac=problem.jacobian, args=(t,),
                            method="trf", tr_solver="lsmr", xtol=tol, ftol=tol, gtol=tol)
        x = sol.x
        worst = max(worst, float(np.abs(sol.fun).max()))
    return worst


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def run(structure, label: str, samples: int, repeat: int, baseline_states: int) -> dict:
    problem = PoseProblem(structure)
    times = np.linspace(0.0, 1.0, samples)
    dep = simulate(structure, times=times, problem=problem)
    ours = best_of(lambda: simulate(structure, times=times, problem=problem), repeat)
    rate = samples / ours
    print(f"{label}: {structure.n_units} units, {structure.n_arms} arms, "
          f"{problem.n_vars} unknowns, band {problem.bandwidth}")
    print(f"  scissorfab     {rate:9.0f} states/s  ({ours * 1e3:7.1f} ms, "
          f"D_max {dep.D_max:.3g} mm, {dep.iterations.mean():.2f} it/state, {dep.message})")
    print(f"  goal >= {STATES_GOAL:,.0f} states/s: {_met(rate >= STATES_GOAL)}")
    row = {"label": label, "units": structure.n_units, "arms": structure.n_arms,
           "unknowns": problem.n_vars, "band": problem.bandwidth, "samples": samples,
           "seconds": ours, "states_per_s": rate, "D_max": dep.D_max,
           "iterations_per_state": float(dep.iterations.mean()), "status": dep.status,
           "goal_states_per_s": STATES_GOAL, "goal_met": rate >= STATES_GOAL,
           "least_squares_states_per_s": None, "speedup": None}
    if baseline_states > 0:
        sub = times[1: baseline_states + 1]
        t0 = time.perf_counter()
        worst = baseline(problem, sub, 1e-12)
        theirs = (time.perf_counter() - t0) / len(sub) * samples
        print(f"  least_squares  {samples / theirs:9.2f} states/s  ({theirs / samples * 1e3:7.1f}"
              f" ms/state over {len(sub)} states, D_max {worst:.3g} mm)")
        print(f"  speed-up       {theirs / ours:9.1f}x")
        row.update(least_squares_states_per_s=samples / theirs, speedup=theirs / ours)
    return row


def scaling(units, samples: int) -> dict:
    print(f"open lazy tongs, {samples} samples:")
    rows = []
    for n in units:
        structure = lazy_tong(n)
        t0 = time.perf_counter()
        dep = simulate(structure, samples=samples)
        seconds = time.perf_counter() - t0
        rows.append({"units": n, "seconds": seconds,
                     "iterations_per_state": float(dep.iterations.mean()),
                     "status": dep.status})
        goal = (f"  (goal <= {TONG_GOAL_S:g} s: {_met(seconds <= TONG_GOAL_S)})"
                if n == TONG_GOAL_UNITS else "")
        print(f"  {n:6d} units  {seconds:7.2f} s  {dep.iterations.mean():5.2f} it/state  "
              f"{dep.message}{goal}")
    out = {"samples": samples, "rows": rows, "exponent": None,
           "goal_units": TONG_GOAL_UNITS, "goal_seconds": TONG_GOAL_S}
    if len(rows) > 1:
        n, t = np.log([r["units"] for r in rows]), np.log([r["seconds"] for r in rows])
        out["exponent"] = float(np.polyfit(n, t, 1)[0])
        print(f"  fitted exponent: time ~ units^{out['exponent']:.2f} (goal: 1, linear)")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--units", type=int, default=100)
    ap.add_argument("--samples", type=int, default=101)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline-states", type=int, default=3,
                    help="states least_squares solves per ring (0 to skip it)")
    ap.add_argument("--tongs", default="625,1250,2500,5000",
                    help="unit counts of the scaling run (empty to skip)")
    ap.add_argument("--json", default=None, help="also write the figures here as JSON")
    args = ap.parse_args()
    n = args.units
    # Joint radii chosen so the arms stay about 60 mm long whatever n is.
    r0 = 40.0 / np.sin(np.pi / n) * np.sin(np.pi / 12)
    figures = {"rings": [
        run(hoberman_ring(n, beam=30.0, radii=(r0 * 0.6, r0)), "Hoberman ring (mobile)",
            args.samples, args.repeat, args.baseline_states),
        run(hoberman_ring(n, beam=30.0, radii=(r0 * 0.6, r0 * 0.62), straight=True),
            "straight-arm ring (over-constrained)", args.samples, args.repeat,
            args.baseline_states)]}
    if args.tongs:
        figures["tongs"] = scaling([int(v) for v in args.tongs.split(",")], args.samples)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
