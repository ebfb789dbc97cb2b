"""Benchmark: ten shape pairs drawn at desk size, built as a new user would.

Sources 80-200 mm across, targets 2-3x larger; open and closed; equal and different
vertex counts; the default ``[fabrication]`` (print). Each pair is built with
``scissorfab build`` (no slicing) as drawn, which may choose a line chain or smaller
printed parts to build it at that size (the build's ``sizing``: the "how" column); a pair
refused as too small for its parts is then built with ``--fit``. Every built structure is
read back from its ``structure.json`` and simulated again over 1,001 samples
(``scissorfab.acceptance.check_build``; closed: D_max against the closure bar, 1e-4 x the
longest arm; open: the build's 1e-6 mm end deflection). Prints one row per pair and asserts
nothing; ``--json PATH`` writes the rows.

    python bench/desk_pairs.py [--only NAME ...] [--json desk.json] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from scissorfab.errors import ScissorfabError, SizeError
from scissorfab.io.design_file import read_design
from scissorfab.pipeline import build


def _polygon(n, radius, *, turn=0.0):
    a = turn + 2 * math.pi * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


def _star(n, outer, inner):
    a = math.pi / 2 + math.pi * np.arange(2 * n) / n
    r = np.where(np.arange(2 * n) % 2 == 0, outer, inner)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def _open(xs, ys):
    return np.stack([np.asarray(xs, float), np.asarray(ys, float)], axis=1)


def pairs() -> dict:
    """name -> (source points, source closed, target points, target closed)."""
    x = np.linspace(-75, 75, 7)
    xt = np.linspace(-180, 180, 7)
    arc = np.linspace(math.radians(200), math.radians(340), 7)
    return {
        "square-diamond": (_polygon(4, 57, turn=math.pi / 4), True, _polygon(4, 140), True),
        "square-circle": (_polygon(4, 70, turn=math.pi / 4), True, _polygon(12, 130), True),
        "triangle-hexagon": (_polygon(3, 70, turn=math.pi / 2), True,
                             _polygon(6, 150, turn=math.pi / 2), True),
        "pentagon-star": (_polygon(5, 60, turn=math.pi / 2), True, _star(5, 170, 80), True),
        "triangle-pentagon": (_polygon(3, 70, turn=math.pi / 2), True,
                              _polygon(5, 170, turn=math.pi / 2), True),
        "rectangle-oval": (_open([-80, 80, 80, -80], [-40, -40, 40, 40]), True,
                           _polygon(8, 200) * [1.0, 0.55], True),
        "line-arc": (_open(x, 0 * x), False,
                     _open(180 * np.cos(arc), 180 * np.sin(arc) + 120), False),
        "zigzag-wave": (_open(x, 12 * (np.arange(7) % 2)), False,
                        _open(xt, 60 * np.sin(np.linspace(0, 2 * math.pi, 7))), False),
        "arc-line": (_open(70 * np.cos(arc), 70 * np.sin(arc) + 50), False,
                     _open(xt * 0.9, 0 * xt), False),
        "octagon-square": (_polygon(8, 55), True, _polygon(4, 150, turn=math.pi / 4), True),
    }


def pair_toml(name, src, src_closed, tgt, tgt_closed) -> str:
    """The design file of one pair of :func:`pairs` (default ``[fabrication]``)."""
    def pts(p):
        return "[" + ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in p) + "]"
    return (f'name = "{name}"\n\n[source]\nclosed = {str(src_closed).lower()}\n'
            f"points = {pts(src)}\n\n[target]\nclosed = {str(tgt_closed).lower()}\n"
            f"points = {pts(tgt)}\n")


def _across(points) -> float:
    return float(np.ptp(points, axis=0).max())


def _resimulate(folder: Path) -> dict:
    """The built structure simulated again at 1,001 times (``check_build``, without the
    parts): it closes by the optimiser's closure bar (closed) or the build's end
    deflection (open, which deploys with D = 0 up to rounding)."""
    from scissorfab.acceptance import check_build
    from scissorfab.io.structure_file import read_structure

    s = read_structure(folder / "structure.json")
    gates = check_build(s, samples=999)
    ok = gates.deployment.success and gates.closes
    return {"resim_D_max": gates.D_max, "resim_ok": bool(ok), "longest_arm": s.max_arm_length}


def measure_pair(name, spec, work: Path) -> dict:
    path = work / f"{name}.toml"
    path.write_text(pair_toml(name, *spec))
    design = read_design(path)
    row = {"pair": name, "source_across": _across(spec[0]), "target_across": _across(spec[2]),
           "closed": spec[1], "vertices": f"{len(spec[0])}->{len(spec[2])}"}
    clock = time.perf_counter()
    try:
        result = build(design, out=work / name, slice_plates=False, pictures=False)
        row["as_drawn"] = "built"
    except SizeError as err:
        row["as_drawn"] = "too small"
        row["refusal"] = str(err)
        row["refused_s"] = time.perf_counter() - clock
        clock = time.perf_counter()
        try:
            result = build(design, out=work / name, slice_plates=False, pictures=False,
                           fit=True)
            row["fit"] = (str(result.outcome.messages[0]) if result.sizing == "scaled"
                          else "")
        except ScissorfabError as err2:
            row.update(built=False, error=str(err2), seconds=time.perf_counter() - clock)
            return row
    except ScissorfabError as err:
        row.update(as_drawn="refused", built=False, error=str(err),
                   seconds=time.perf_counter() - clock)
        return row
    m = result.metrics
    if result.sizing == "line chain":
        row["how"] = "line chain"
    elif result.sizing == "smaller parts":
        parts = result.structure.fabrication
        row["how"] = (f"{parts['arm_width']:g} mm arms on {parts['pin_diameter']:g} mm "
                      "pins")
    row.update(built=True, seconds=time.perf_counter() - clock, units=m.get("units"),
               collisions=m.get("collisions"), D_max=m.get("D_max"),
               E_shape=m.get("E_shape"), parts=result.bom.n_distinct_arms)
    row.update(_resimulate(result.out_dir))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--json")
    ap.add_argument("--keep", help="folder to keep the designs and builds in")
    args = ap.parse_args(argv)
    todo = {k: v for k, v in pairs().items() if not args.only or k in args.only}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.keep or tmp)
        work.mkdir(parents=True, exist_ok=True)
        for name, spec in todo.items():
            row = measure_pair(name, spec, work)
            rows.append(row)
            print(_line(row), flush=True)
    built = sum(1 for r in rows if r.get("built") and r.get("as_drawn") == "built")
    fitted = sum(1 for r in rows if r.get("built") and r.get("as_drawn") == "too small")
    print(f"\n{built} of {len(rows)} built as drawn; {fitted} more built with --fit")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    return 0


def _line(r) -> str:
    head = (f"{r['pair']:18s} {r['vertices']:6s} {r['source_across']:5.0f} -> "
            f"{r['target_across']:5.0f} mm  {r['as_drawn']:9s}")
    if not r.get("built"):
        return head + f"  NOT BUILT: {r.get('error', '')[:160]}"
    fit = f"  refused in {r['refused_s']:.1f} s, {r['fit'][:60]}" if "refused_s" in r else ""
    fit += f"  ({r['how']})" if r.get("how") else ""
    return (head + f"  {r['units']:4d} units  longest arm {r['longest_arm']:6.1f} mm  "
            f"collisions {r['collisions']}  resim D_max {r['resim_D_max']:.2e} "
            f"({'ok' if r['resim_ok'] else 'FAILS'})  {r['seconds']:5.1f} s" + fit)


if __name__ == "__main__":
    raise SystemExit(main())
