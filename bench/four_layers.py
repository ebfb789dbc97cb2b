"""Benchmark: how much would four layers lower what desk-size closed pairs need of their size?

For the four closed desk pairs that ``bench/desk_pairs.py`` cannot build at their drawn
size, and the README's smallest design (a 60 mm square to a circle of radius 120), prints
the need (:func:`scissorfab.fab.sizing.measure_size_need`: the least scale at which every
part clears by 0.3 mm) of the construction the build's unit search chooses, with two
layers and with four, for the default printed parts and for
:func:`~scissorfab.fab.sizing.smallest_parts` (2 mm pins on 4.1 mm arms; searched on the
finer unit grid of ``fitting.fit_smaller_parts``).

Four layers are accepted by ``FabricationParams`` only for wood with M3 hardware, so this
script lifts that rule while it measures (``fab.params.any_process_layers``), and tries
three kinds of joint in the stack (``fab.pins.stacked_joints_made_by``):

* ``m3``: the wooden stack's hardware (``fab.pins``): washers and socket heads on the
  outer faces, 7 mm spacer sleeves through the layers a joint spans;
* ``printed``: printed pins, a head on each outer face the joint reaches, flush ends
  inside the stack, and a printed sleeve of the hole plus two walls through the layers a
  joint spans (what keeps its two arms apart);
* ``shaft``: as ``printed`` but with no sleeve: only the pin's shaft crosses the layers
  a joint spans (nothing keeps its two arms apart; the thinnest real joint);
* ``bound``: joints of no width at all: only the arms, and the line of every joint
  through the layers it spans. No real joint does better, so this bounds what four
  layers could give.

Two-layer rows with M3 and M2 screws (``pin_kind`` "m3", "m2"), on the narrowest arms
that carry their holes (5.1 and 4.1 mm), compare the bought pins.

    python bench/four_layers.py [--only NAME ...] [--joints KIND ...] [--screws KIND ...]
                                [--json PATH]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from desk_pairs import pair_toml, pairs  # noqa: E402

from scissorfab import fitting  # noqa: E402
from scissorfab.construction import construct_and_fit  # noqa: E402
from scissorfab.fab.hardware import SCREWS  # noqa: E402
from scissorfab.fab.layers import layer_bottoms  # noqa: E402
from scissorfab.fab.params import any_process_layers  # noqa: E402
from scissorfab.fab.pins import stacked_joints_made_by  # noqa: E402
from scissorfab.fab.sizes import WALL  # noqa: E402
from scissorfab.fab.sizing import smallest_parts  # noqa: E402
from scissorfab.io.design_file import read_design  # noqa: E402

CLOSED = ("square-circle", "pentagon-star", "rectangle-oval", "triangle-pentagon")
README_SMALLEST = ('name = "readme-smallest"\n\n[source]\nclosed = true\n'
                   "points = [[0, 0], [60, 0], [60, 60], [0, 60]]\n\n[target]\n"
                   'shape = "circle"\nradius = 120\nvertices = 12\n')


def _printed_stack(width: str):
    """Joints of the stack for ``fab.pins.stacked_joints_made_by``: printed joints, or
    (``bound``) joints of no width."""

    def stacked(layer, params):
        bottoms, t, top = layer_bottoms(params), params.thickness, params.layers - 1
        tiny = 1e-3
        shaft = tiny if width == "bound" else params.pin_diameter / 2
        head = tiny if width == "bound" else params.head_diameter / 2
        sleeve = {"bound": tiny, "shaft": shaft}.get(width, params.hole_diameter / 2 + WALL)
        table = []
        for la, lb in layer:
            z0, z1 = bottoms[la], bottoms[lb] + t
            rows = [[z0, z1, shaft]]
            if lb == top:
                rows.append([z1, z1 + params.head_height, head])
            if la == 0:
                rows.append([z0 - params.head_height, z0, head])
            if lb > la + 1:
                rows.append([bottoms[la] + t, bottoms[lb], sleeve])
            table.append(rows)
        out = np.zeros((len(table), max(map(len, table)), 3))
        for k, rows in enumerate(table):
            out[k, :len(rows)] = rows
            out[k, len(rows):, :2] = rows[0][0]
        c = len(layer)
        return (out, ("printed",) * c, ("printed",) * c, np.full(c, np.nan), np.zeros(c))

    return stacked


@contextlib.contextmanager
def four_layer_prints(joints: str):
    """Lift the rule that four layers are wood with M3 hardware; with ``joints`` other
    than ``m3``, put printed (or no-width) joints in the stack."""
    with contextlib.ExitStack() as stack:
        stack.enter_context(any_process_layers(4))
        if joints != "m3":
            stack.enter_context(stacked_joints_made_by(_printed_stack(joints)))
        yield


def _designs(only, work: Path) -> dict:
    specs = pairs()
    texts = {name: pair_toml(name, *specs[name]) for name in CLOSED}
    texts["readme-smallest"] = README_SMALLEST
    out = {}
    for name, text in texts.items():
        if only and name not in only:
            continue
        path = work / f"{name}.toml"
        path.write_text(text)
        out[name] = read_design(path)
    return out


def _measure(design, base, fab, *, fine: bool) -> dict:
    clock = time.perf_counter()
    grid = dict(steps=fitting.FINE_UNIT_STEPS, ratios=fitting.FINE_RATIOS) if fine else {}
    fit = fitting.fit_units(replace(design, fabrication=fab), base, **grid)
    c = fit.construction
    return {"need": fit.need.scale, "units": c.structure.n_units, "u0": c.u0,
            "ratio": c.u0 / c.u1, "limit": fit.need.limit, "deploys": fit.need.deploys,
            "seconds": time.perf_counter() - clock}


JOINTS = ("m3", "printed", "shaft", "bound")
SCREWED = ("m3", "m2")


def _screwed(params, kind):
    """``params`` with ``kind`` screws and the narrowest arm that carries their hole
    between two walls."""
    pin = SCREWS[kind].diameter
    hole = pin + 2 * params.hole_clearance
    return replace(params, pin_kind=kind, pin_diameter=pin,
                   arm_width=math.ceil((hole + 2 * WALL) * 10 - 1e-9) / 10)


def measure_design(design, joints=JOINTS, screws=SCREWED) -> list:
    """Rows (layers, joints, parts, need...) for one design: two printed layers, two
    layers with each of ``screws`` on their narrowest arms, and four layers with each
    of ``joints``."""
    _, fit = construct_and_fit(design, measure=True)
    base = fit.options[0][0]
    default = design.fabrication
    least = smallest_parts(default)
    rows = [{"layers": 2, "joints": "printed", "parts": "default", "need": fit.need.scale,
             "units": fit.construction.structure.n_units, "limit": fit.need.limit},
            {"layers": 2, "joints": "printed", "parts": "smallest",
             **_measure(design, base, least, fine=True)}]
    for kind in screws:
        rows.append({"layers": 2, "joints": kind, "parts": "narrowest",
                     **_measure(design, base, _screwed(default, kind), fine=True)})
    for kind in joints:
        with four_layer_prints(kind):
            fab = replace(default, layers=4)
            if kind == "m3":
                fab = replace(fab, pin_kind="m3")
            rows.append({"layers": 4, "joints": kind, "parts": "default",
                         **_measure(design, base, fab, fine=False)})
            if kind != "m3":      # M3 hardware has 3 mm screws, no smaller
                rows.append({"layers": 4, "joints": kind, "parts": "smallest",
                             **_measure(design, base, replace(least, layers=4), fine=True)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--joints", nargs="*", choices=JOINTS, default=JOINTS)
    ap.add_argument("--screws", nargs="*", choices=SCREWED, default=SCREWED)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    import tempfile

    out = []
    print(f"{'design':18s} {'layers':>6s} {'joints':8s} {'parts':9s} {'need':>6s} "
          f"{'units':>5s}  what sets it")
    with tempfile.TemporaryDirectory() as tmp:
        for name, design in _designs(args.only, Path(tmp)).items():
            for row in measure_design(design, args.joints, args.screws):
                row["design"] = name
                out.append(row)
                print(f"{name:18s} {row['layers']:6d} {row['joints']:8s} {row['parts']:9s} "
                      f"{row['need']:6.3f} {row['units']:5d}  {row['limit'][:90]}",
                      flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
