"""Benchmark: geometry optimisation (issue #4). Prints figures, asserts nothing.

Sections (each can be run alone):

* ``designs``  every closed design in ``designs/``: topology construction and its dense
  measurement (which the build makes for its report before it optimises, and passes to
  the optimiser), then the fast optimiser with the design's ``[optimize]`` options. Prints
  the Table 2 columns before and after, whether D_max (dense, 1,001 samples) <= 1e-4 x
  L_max^arm and whether E_shape is no worse than the topology's, and the optimiser's wall
  time.
* ``ring70``   wall time of a closed structure of 70 units (a Hoberman ring bent by a smooth
  deformation, so that it no longer closes while it deploys).
* ``ring1000`` a closed structure of 1,000 units (the bent ring) optimised whole: wall
  time against the goal of 60 s.
* ``paper``    the same closed structure of ``--paper-units`` units optimised by
  ``optimizer="paper"`` (finite-difference BFGS, ``--paper-iterations`` cap) and by the
  fast method, both on the objective of the fast method's coarse grid (K = 25): time for
  the fast method to reach the baseline's final E, and the ratio.
* ``scaling``  time per outer iteration of the fast method for bent rings of 25 ... 1,000
  units (iterations of the coarse grid, where a closed structure's run spends them),
  and the fitted exponent.
* ``spread``   (not run by default) each closed design optimised ``--spread-runs`` times,
  from input poses moved by normally distributed offsets of standard deviation
  ``--spread-size`` mm (about the pose solver's own step tolerance): the spread of E_shape
  and of the time that one run's figures are a draw from.

Every figure is printed with issue #19's goal for it (duck -> bird <= 5 s, every closed
design <= 10 s, 1,000 units <= 60 s, >= 100 x the paper's method, linear scaling);
``--json PATH`` also writes the figures as JSON, so that runs can be compared.

    python bench/optimize.py [designs ring70 ring1000 paper scaling spread] [--paper-units 24]
        [--paper-iterations 20] [--scaling-iterations 6] [--scaling-units 25,...,1000]
        [--spread-runs 6] [--spread-size 1e-10]
        [--only NAME] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from scissorfab.core.model.examples import hoberman_pins, hoberman_ring
from scissorfab.core.model.geometry import Curve
from scissorfab.core.optimisation.coarse import coarse_stride
from scissorfab.core.optimisation.optimize import default_min_beam, optimize
from scissorfab.core.optimisation.validity import CLOSED_DEFLECTION

ROOT = Path(__file__).resolve().parent.parent
#: Issue #19's goals: duck -> bird optimised in 5 s, every closed design in 10 s, a closed
#: structure of 1,000 units in 60 s, and the paper's final E reached at least 100 x sooner
#: than the paper's method reaches it.
DUCK_BIRD_GOAL_S = 5.0
DESIGN_GOAL_S = 10.0
LARGE_UNITS, LARGE_GOAL_S = 1000, 60.0
SPEEDUP_GOAL = 100.0
SHARING_KEYS = ("part_tolerance", "part_slack", "part_play", "part_fit")


def bent_ring(n: int, *, amplitude: float = 0.5, beam: float = 30.0):
    """A Hoberman ring of n units deformed smoothly (closed at t = 0, not mobile).

    Joint radii scale with n so that units keep their proportions; the shapes are the
    exact ring's envelope polylines at t = 0 and t = 1.
    """
    m = beam / np.sin(np.pi / n)
    radii = (0.345 * m, 0.86 * m)
    exact = hoberman_ring(n, beam=beam, radii=radii)
    env = exact.topology.envelope
    source = Curve(exact.pins.reshape(-1, 2)[env], True)
    target = Curve(hoberman_pins(n, beam, radii[1]).reshape(-1, 2)[env], True)
    pins = exact.pins
    k = 2 * np.pi / (2 * radii[0])
    x, y = pins[..., 0], pins[..., 1]
    bent = pins + amplitude * np.stack([np.sin(1.3 * k * y + 0.4), np.cos(0.9 * k * x + 1.1)],
                                       axis=-1)
    return replace(exact.with_pins(bent), source=source, target=target)


def row_text(label, row) -> str:
    def f(v):
        return "   n/a   " if v is None or not np.isfinite(v) else f"{v:9.3e}"
    return (f"  {label:<9} units {row.units:4d}  iters {row.iterations:4d}  "
            f"time {row.time_ms:9.0f} ms  L_max {row.L_max_arm:7.2f}  E {f(row.E_overall)}  "
            f"D_max {f(row.D_max)}  E_shape {f(row.E_shape)}  E_conn {f(row.E_conn)}")


def closed_designs(args):
    """``(name, structure, optimize options, separation options, construction ms)`` of
    every closed design in designs/ (``--only`` filters), set up as the pipeline does."""
    from scissorfab.construction import fit_as_drawn
    from scissorfab.io.design_file import read_design
    from scissorfab.pipeline import construct_design, optimizer_separation

    for path in sorted((ROOT / "designs").glob("*.toml")):
        if args.only and args.only not in path.stem:
            continue
        design = read_design(path)
        if not (design.source.closed and design.target.closed):
            continue
        t0 = time.perf_counter()
        # as the build: the unit size for the parts, and a print whose parts overlap at
        # the drawn size made with smaller ones
        if design.fabrication.process == "print":
            design, _, (built, _) = fit_as_drawn(design)
        else:
            built = construct_design(design)
        topo_ms = 1e3 * (time.perf_counter() - t0)
        structure = built.structure.with_records(fabrication=design.fabrication.to_dict())
        # the build's own keys (shape sharing after the optimiser) are not optimize()'s
        opts = {k: v for k, v in design.optimize.items() if k not in SHARING_KEYS}
        # as scissorfab.pipeline passes them: same-layer beams an arm width + play apart,
        # none when the arms cannot carry their holes
        spacing = {} if args.separation == "none" else optimizer_separation(design, structure)
        yield path.stem, structure, opts, spacing, topo_ms


def section_designs(args) -> None:
    from scissorfab.core.optimisation.table2 import measure

    print("== closed designs: topology (and its dense measurement, as the build makes it), "
          "then optimize (fast), dense check over 1,001 samples")
    summary = []
    for stem, structure, opts, spacing, topo_ms in closed_designs(args):
        t0 = time.perf_counter()
        measured = measure(structure, samples=opts.get("samples", 100),
                           weight=opts.get("weight", 1e-3))
        topo_ms += 1e3 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        result = optimize(structure, **opts, **spacing, measured=measured)
        wall = time.perf_counter() - t0
        before = replace(result.before, time_ms=topo_ms)
        after = result.after
        goal = CLOSED_DEFLECTION * after.L_max_arm
        print(f"{stem}: {structure.n_units} units, min beam "
              f"{default_min_beam(structure):.2f} mm, options {opts}, {spacing or 'no separation'}")
        print(row_text("topology", before))
        print(row_text("optimized", after))
        print(f"  D_max {after.D_max:.3e} <= 1e-4 L_max = {goal:.3e}: "
              f"{'yes' if after.D_max <= goal else 'NO'};  E_shape {after.E_shape:.4f} <= "
              f"{before.E_shape:.4f}: {'yes' if after.E_shape <= before.E_shape else 'NO'};  "
              f"valid {result.valid};  status {result.status}: {result.message}")
        limit = DUCK_BIRD_GOAL_S if stem == "duck-bird" else DESIGN_GOAL_S
        print(f"  wall time {wall:.2f} s (goal <= {limit:g} s: "
              f"{'met' if wall <= limit else 'NOT met'})")
        summary.append((stem, structure.n_units, after.L_max_arm, before.D_max,
                        after.D_max, goal, before.E_shape, after.E_shape, wall,
                        result.iterations, result.status, limit,
                        bool(wall <= limit and after.D_max <= goal
                             and after.E_shape <= before.E_shape)))
    print(f"== summary (separation: {args.separation})")
    print(f"  {'design':<17}{'units':>6}{'L_max':>8}{'D_max topo':>12}{'D_max opt':>11}"
          f"{'goal':>10}{'E_sh topo':>11}{'E_sh opt':>10}{'s':>8}{'its':>5}{'st':>4}")
    for name, n, lmax, d0, d1, goal, e0, e1, wall, its, st, limit, ok in summary:
        print(f"  {name:<17}{n:>6}{lmax:>8.2f}{d0:>12.3e}{d1:>11.3e}{goal:>10.2e}"
              f"{e0:>11.4f}{e1:>10.4f}{wall:>8.1f}{its:>5}{st:>4}  "
              f"(goal <= {limit:g} s: {'met' if ok else 'NOT met'})")
    keys = ("design", "units", "L_max_arm", "D_max_topology", "D_max", "D_max_goal",
            "E_shape_topology", "E_shape", "seconds", "iterations", "status",
            "goal_seconds", "goals_met")
    return {"designs": [dict(zip(keys, row)) for row in summary]}


def _ring_section(units: int, goal_s: float) -> dict:
    """One bent ring of ``units`` optimised whole: its rows, closure and wall time."""
    print(f"== closed structure of {units} units (bent Hoberman ring), fast optimiser")
    ring = bent_ring(units)
    t0 = time.perf_counter()
    result = optimize(ring)
    wall = time.perf_counter() - t0
    goal = CLOSED_DEFLECTION * result.after.L_max_arm
    print(row_text("input", result.before))
    print(row_text("optimized", result.after))
    print(f"  D_max {result.after.D_max:.3e} <= 1e-4 L_max = {goal:.3e}: "
          f"{'yes' if result.after.D_max <= goal else 'NO'};  status {result.status}: "
          f"{result.message}")
    print(f"  wall time {wall:.2f} s (goal <= {goal_s:g} s: "
          f"{'met' if wall <= goal_s and result.after.D_max <= goal else 'NOT met'})")
    return {"units": units, "seconds": wall, "D_max": result.after.D_max,
            "D_max_goal": goal, "iterations": result.iterations, "status": result.status,
            "goal_seconds": goal_s}


def section_ring70(args) -> None:
    return {"ring70": _ring_section(70, DUCK_BIRD_GOAL_S)}


def section_ring1000(args) -> None:
    return {"ring1000": _ring_section(LARGE_UNITS, LARGE_GOAL_S)}


def _time_to_reach(history, value):
    hit = np.flatnonzero(history.E <= value)
    return None if hit.size == 0 else float(history.time_ms[hit[0]])


def section_paper(args) -> None:
    n = args.paper_units
    # the fast method optimises a closed structure on its coarse grid (and needs no full
    # grid here): both methods on that objective, so that their E compare
    samples = 100 // coarse_stride(100, closed=True)
    print(f"== fast vs paper (finite-difference BFGS, cap {args.paper_iterations} "
          f"iterations) on a bent ring of {n} units, both on K = {samples}")
    ring = bent_ring(n)
    paper = optimize(ring, optimizer="paper", max_iterations=args.paper_iterations,
                     samples=samples)
    fast = optimize(ring, samples=samples)
    e_paper = float(paper.history.E[-1])
    t_paper = float(paper.history.time_ms[-1])
    t_fast = _time_to_reach(fast.history, e_paper)
    print(f"  paper: {paper.iterations} iterations, final E {e_paper:.6e} after "
          f"{t_paper / 1e3:.1f} s ({paper.message})")
    print(f"  fast:  {fast.iterations} iterations, final E {fast.history.E[-1]:.6e} after "
          f"{fast.history.time_ms[-1] / 1e3:.2f} s ({fast.message})")
    print(row_text("paper", paper.after))
    print(row_text("fast", fast.after))
    ratio = None
    if t_fast is None:
        print("  the fast method did not reach the baseline's final E "
              f"(goal >= {SPEEDUP_GOAL:g}x: NOT met)")
    else:
        ratio = t_paper / t_fast
        print(f"  fast reaches E <= {e_paper:.6e} after {t_fast / 1e3:.3f} s: "
              f"{ratio:.0f}x less time (goal >= {SPEEDUP_GOAL:g}x: "
              f"{'met' if ratio >= SPEEDUP_GOAL else 'NOT met'})")
    return {"paper": {"units": n, "paper_seconds": t_paper / 1e3, "paper_E": e_paper,
                      "paper_iterations": paper.iterations,
                      "fast_seconds_to_paper_E": None if t_fast is None else t_fast / 1e3,
                      "speedup": ratio, "goal_speedup": SPEEDUP_GOAL}}


def section_scaling(args) -> None:
    its = args.scaling_iterations
    print(f"== scaling: time per outer iteration ({its} iterations, bent rings)")
    print(f"  {'units':>6} {'arms':>6} {'unknowns/sample':>16} {'s/iteration':>12} "
          f"{'per unit (ms)':>14}")
    rows = []
    for n in (int(v) for v in args.scaling_units.split(",")):
        ring = bent_ring(n)
        result = optimize(ring, max_iterations=its)
        h = result.history
        done = len(h.E) - 1
        per = (h.time_ms[-1] - h.time_ms[0]) / max(done, 1) / 1e3
        rows.append({"units": n, "seconds_per_iteration": per})
        print(f"  {n:>6} {ring.n_arms:>6} {3 * ring.n_arms - 4:>16} {per:>12.3f} "
              f"{1e3 * per / n:>14.2f}")
    units = np.log([r["units"] for r in rows])
    secs = np.log([r["seconds_per_iteration"] for r in rows])
    exponent = float(np.polyfit(units, secs, 1)[0])
    print(f"  fitted exponent of time per iteration against units: {exponent:.2f} "
          "(goal: 1, linear)")
    return {"scaling": {"rows": rows, "exponent": exponent}}


def section_spread(args) -> None:
    """The same optimisation from input poses that differ by about the pose solver's own
    step tolerance (every offset moved by a normal deviate of standard deviation
    ``--spread-size`` mm): how far one run's figures are from another's as correct."""
    from scissorfab.core.optimisation.table2 import measure

    size, runs = args.spread_size, args.spread_runs
    print(f"== spread: {runs} runs per design, input poses moved by normal deviates of "
          f"{size:g} mm (the pose solver's step tolerance is 1e-11 of the length scale)")
    out = []
    for stem, structure, opts, spacing, _ in closed_designs(args):
        before, dep = measure(structure, samples=opts.get("samples", 100),
                              weight=opts.get("weight", 1e-3))
        rows = []
        for seed in range(runs):
            noise = np.random.default_rng(seed).standard_normal(dep.offsets.shape)
            moved = replace(dep, offsets=dep.offsets + (size if seed else 0.0) * noise)
            t0 = time.perf_counter()
            r = optimize(structure, **opts, **spacing, measured=(before, moved))
            rows.append({"seconds": time.perf_counter() - t0, "iterations": r.iterations,
                         "E_shape": r.after.E_shape, "D_max": r.after.D_max,
                         "valid": bool(r.valid)})
            print(f"  {stem:<17} run {seed} ({'as given' if not seed else 'moved'}): "
                  f"{rows[-1]['seconds']:6.1f} s {r.iterations:4d} its  E_shape "
                  f"{r.after.E_shape:.4f}  D_max {r.after.D_max:.2e}  valid {r.valid}")
        e = np.array([r["E_shape"] for r in rows])
        t = np.array([r["seconds"] for r in rows])
        print(f"  {stem:<17} E_shape {e.min():.4f} / {np.median(e):.4f} / {e.max():.4f}, "
              f"s {t.min():.1f} / {np.median(t):.1f} / {t.max():.1f} (min / median / max)")
        out.append({"design": stem, "runs": rows})
    return {"spread": out}


SECTIONS = {"designs": section_designs, "ring70": section_ring70,
            "ring1000": section_ring1000, "paper": section_paper,
            "scaling": section_scaling, "spread": section_spread}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # (no choices=: Python 3.11's argparse checks an empty list of positionals against
    # them and refuses it)
    ap.add_argument("sections", nargs="*", metavar="SECTION",
                    help=f"of {', '.join(SECTIONS)}; default: every section but spread")
    ap.add_argument("--paper-units", type=int, default=24)
    ap.add_argument("--paper-iterations", type=int, default=20)
    ap.add_argument("--scaling-iterations", type=int, default=6)
    ap.add_argument("--scaling-units", default="25,50,100,200,400,1000",
                    help="unit counts of the scaling section (comma-separated)")
    ap.add_argument("--only", default="", help="run only designs whose name contains this")
    ap.add_argument("--separation", choices=("pipeline", "none"), default="pipeline",
                    help="designs: separation as scissorfab.pipeline passes it, or none")
    ap.add_argument("--spread-runs", type=int, default=6,
                    help="spread: runs per design (the first from the poses as given)")
    ap.add_argument("--spread-size", type=float, default=1e-10,
                    help="spread: standard deviation (mm) of the other runs' input pose moves")
    ap.add_argument("--json", default=None, help="also write the figures here as JSON")
    args = ap.parse_args()
    unknown = [name for name in args.sections if name not in SECTIONS]
    if unknown:
        ap.error(f"sections: {', '.join(unknown)} not among {', '.join(SECTIONS)}")
    figures = {}
    for name in args.sections or [k for k in SECTIONS if k != "spread"]:
        figures.update(SECTIONS[name](args) or {})
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
