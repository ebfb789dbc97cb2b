#!/usr/bin/env python3
"""Regenerate the paper's example designs (Figs. 13-15) as design TOML files.

Usage::

    python designs/tools/make_paper_designs.py            # writes designs/<name>.toml
    python designs/tools/make_paper_designs.py --out DIR  # somewhere else
    python designs/tools/make_paper_designs.py --list     # names and vertex counts only
    python designs/tools/make_paper_designs.py --check    # and whether each one passes
    python designs/tools/make_paper_designs.py --search s-g [--grid e0=0.3,0.33 ...]
        [--workers N | --scheduler tcp://HOST:PORT]     # candidates built on Dask

The paper's figures are photographs and renderings, not coordinates, so every shape here is
traced by hand from simple primitives (circle arcs, straight strokes, Bezier strokes) to
resemble the figure. Each pair is resampled to matched vertices (``tracing.matched``): vertex
i of the source corresponds to vertex i of the target, and the files spell that out as
``[topology] correspondence``. An open source against a closed target (line -> Mickey) has
one vertex more than the target: the closed target is cut at its vertex 0, and both ends of
the line map there (issue 3: "both ends meet there").

The source (compact, t = 0) is then scaled so that its longest edge relative to the matched
target edge is ``shrink`` < 1: every source edge is shorter than its target edge (paper
Sec. 5), and the target never needs the tool's automatic scaling. ``SIZING`` fixes each
design's size and unit proportions (see ``Sizing``).

Writing the files is numpy only: no scissorfab import, so they can be regenerated without
the package. ``--check`` checks each design's constructed structure (``evaluate``), and
``--search`` builds every sizing of its grid as ``scissorfab build`` does, on Dask
(``scissorfab.sweep``, as ``scissorfab sweep``). With ``--check``, a sizing passes when
the constructed structure deploys without a lock, meets the envelope bar, and its printed
parts, with the design's own ``[fabrication]``, clear each other by ``MARGIN`` at the 53
times ``scissorfab build`` checks (``check_clearance``); a wood design passes when the
straight-arm structure ``build`` makes from it clears by ``sizing.WOOD_MARGIN``. With
``--search``, a candidate passes when ``scissorfab build`` builds it (printed: with a least
gap of ``MARGIN``); the smallest size with a passing candidate wins, and among its
candidates the longest arms (printed) or the best fit (wood).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DESIGNS = HERE.parent
sys.path.insert(0, str(HERE))

import sizing as sizing_rules  # noqa: E402
from sizing import GRID  # noqa: E402
from tracing import (circle, counter_clockwise, edge_lengths,  # noqa: E402
                     fit_source, matched, path_length, polygon, split)
from paper_shapes import (airplane, bird, capricorn, car, car_for_airplane, chair,  # noqa: E402
                          duck, heart, house, letter_g, letter_s, libra, line, line_marks,
                          mickey, mushroom, star, star_shelf)


# --------------------------------------------------------------------------- designs

@dataclass
class Design:
    name: str
    header: str
    source: np.ndarray
    source_closed: bool
    target: np.ndarray
    target_closed: bool
    tables: dict = field(default_factory=dict)


def _line_to(target: np.ndarray, target_closed: bool, *, spacing: float, marks=()):
    """A straight-line source for ``target``: collinear vertices, edges in proportion."""
    if target_closed:
        target = counter_clockwise(target)
        marks = [target[0], *marks]
    pieces = split(target, target_closed, list(marks))
    lengths = [path_length(p) for p, _ in pieces]
    src, tgt = matched(line(), False, target, target_closed, line_marks(lengths),
                       list(marks), spacing=spacing)
    return src, tgt


def design_line_mickey() -> Design:
    head = mickey()
    src, tgt = _line_to(head, True, spacing=55.0)
    return Design("line-mickey", """\
Paper Fig. 13a (Table 2 row 13a): a straight line deploys into Mickey Mouse's head.
Source: an open straight line of K+1 collinear vertices whose edges are 0.4 of the matched
target edges. Target: the outline of the union of a head circle (r 100 mm) and two ear
circles (r 50 mm, centres 125 mm away at 45 and 135 degrees), traced as circle arcs that
meet at the two concave notches, 17 edges; cut at the chin, where both ends of the line
meet.""", src, False, tgt, True)


def design_duck_bird() -> Design:
    src, tgt = matched(duck(), True, bird() * 1.2, True, [(228, 112)], [(314.4, 145.2)],
                       spacing=55.0)
    return Design("duck-bird", """\
Paper Fig. 13b (Table 2 row 13b): a duck morphs into a bird (both closed).
Source: a swimming duck facing right (Bezier strokes: bill, round head, breast, belly,
raised tail, back). Target: a perched songbird facing right (pointed beak, round breast,
long lowered tail). Matched by arc length from the bill tip to the beak tip, every sharp
corner of both kept. (A bird in flight was tried first: its raised wing needs vertex turns
of about 140 degrees and the unoptimised ring jammed near t = 0.8.)""",
                  src, True, tgt, True)


def design_mushroom_heart() -> Design:
    h = heart()
    src, tgt = matched(mushroom(), True, h, True, [(0, 0), (0, 150)], [h[0], (0, 50)],
                       spacing=60.0)
    return Design("mushroom-heart", """\
Paper Fig. 13c (Table 2 row 13c): a mushroom becomes a heart; convex and concave corners
swap (the dome's top becomes the heart's notch, the stem's foot its tip).
Source: a mushroom (straight stem, Bezier cap with an overhanging rim). Target: the classic
heart curve x = 16 sin^3 t, y = 13 cos t - 5 cos 2t - 2 cos 3t - cos 4t (x 10 mm).
Landmarks: stem foot <-> heart tip, dome top <-> notch; arc length in between.""",
                  src, True, tgt, True)


def design_circle_house() -> Design:
    src, tgt = matched(circle((0, 0), 100, start=-135), True, house(), True,
                       [(-100, -100)], [(0, 0)], spacing=63.0)
    return Design("circle-house", """\
Paper Fig. 13d (Table 2 row 13d): a circle becomes a house with a chimney; the chimney
makes two concave corners out of the convex circle.
Source: a circle. Target: a 240 x 160 mm house body, a gable roof to 270 mm and a chimney
on the left slope, long straight edges subdivided. Vertices matched by arc length
from the circle's lower-left point to the house's lower-left corner.""",
                  src, True, tgt, True)


def design_airplane_car() -> Design:
    # Paired vertex by vertex (no resampling): matched by arc length, a top-view airliner's
    # sharp wing and tail tips fell on straight stretches of the car and its edges ranged
    # from 0.28 to 0.6 of theirs, so the units there folded onto each other when printed.
    return Design("airplane-car", """\
Paper Fig. 13e (Table 2 row 13e): an airplane becomes a car (both closed).
Source: side view of a light aircraft facing right (nose, cowling, windscreen, cabin roof,
fin, tailplane and wing seen edge-on below the fuselage), a 17-vertex polygon. Target: side
view of a car facing right (bonnet, windscreen, roof, boot; 272 x 127 mm as traced) with
both wheels bulging below the sill as half hexagons. Vertex i of one is vertex i of the
other: tailplane <-> rear wheel, wing <-> front wheel, cowling <-> bonnet, cabin <->
windscreen and roof, fin <-> boot and rear; every airplane edge is the same fraction of its
car edge (to 0.2 %), and the two turn the same way at every vertex but the rear's middle.
(A top view of an airliner was traced first: matched by arc length its sharp wing and tail
tips fell on straight stretches of the car, with edges 0.28-0.6 of their car edges, and its
printed arms collided at every size.)""", airplane(), True, car_for_airplane(), True)


def design_capricorn_libra() -> Design:
    src, tgt = matched(capricorn(), False, libra() * 1.6, False, [(50, 100)],
                       [(192, 48)], spacing=1e9, counts=[5, 9])
    return Design("capricorn-libra", """\
Paper Fig. 14a (Table 2 row 14a): the zodiac glyph Capricorn deploys into Libra (open).
Source: Capricorn drawn as one stroke: a V whose right arm arches over into a stem that
curls into a tail, left open so the curve stays simple. Target: Libra as one stroke (about
190 x 100 mm): the bottom bar, a short riser at its right end, then the upper bar with its
round hump (a half circle). Matched by arc length end to end, every corner kept.""",
                  src, False, tgt, False)


def design_s_g() -> Design:
    src, tgt = matched(letter_s(), False, letter_g() * 1.3, False, [], [], spacing=34.0)
    return Design("s-g", """\
Paper Fig. 14b (Table 2 row 14b): the letter S deploys into the letter G (open).
Source: an S as three Bezier strokes (top bowl, spine, bottom bowl). Target: a G as a
300-degree circle arc (r 65 mm) ending in the vertical spur and the inward bar.
Matched by arc length end to end, every corner kept.""",
                  src, False, tgt, False)


def design_circle_star() -> Design:
    src, tgt = matched(circle((0, 0), 100, start=90), True, star(5, 150.0, 60.0), True,
                       [(0, 100)], [(0, 150)], spacing=1e9, counts=[10])
    return Design("circle-star", """\
Paper Fig. 14d (Table 2 row 14d): a circle deploys into a five-pointed star (closed).
Source: a circle of 20 vertices. Target: a star with tips at r 150 mm and inner corners at
r 60 mm, each edge split at its midpoint (20 vertices). Matched by arc length from the top.""",
                  src, True, tgt, True)


def design_square_car() -> Design:
    square = polygon((0, 0), (100, 0), (100, 100), (0, 100))
    src, tgt = matched(square, True, car(1.0), True, [(0, 0)], [(0, 25)], spacing=36.0)
    return Design("square-car", """\
Paper Fig. 14e (Table 2 row 14e): a square deploys into a car (closed).
Source: a square. Target: side view of a car facing right (270 x 150 mm), wheels (r 28 mm)
bulging below the sill as half circles. Matched by arc length from the square's lower-left
corner to the car's lower rear corner, every corner of both kept.""",
                  src, True, tgt, True)


# Figs. 13-14 print on a resin (SLA / material-jetting) printer, as the paper's Fig. 14 did:
# 4.2 mm wide, 3 mm thick arms on 2 mm printed pins (0.1 mm play per side, 0.2 mm on the
# diameter: docs/paper-notes.md's SLA range), 0.4 mm above the least arm a 2.2 mm hole with
# 0.8 mm walls allows. SIZING makes the shapes large enough that these arms clear (MARGIN).
PRINT = {"process": "print", "arm_width": 4.2, "thickness": 3.0, "pin_diameter": 2.0,
         "hole_clearance": 0.1, "head_diameter": 3.4, "material": "SLA resin",
         "density": 1.15}

# 20 x 6 mm birch plywood strips; the project's wood hardware is M3 screws with lock nuts
# (a 3.4 mm hole: 0.2 mm play per side), kerf of 6 mm ply (docs/paper-notes.md), a
# 1220 x 610 mm sheet.
WOOD = {"process": "wood", "arm_width": 20.0, "thickness": 6.0, "pin_kind": "m3",
        "pin_diameter": 3.0, "hole_clearance": 0.2, "kerf": 0.25,
        "material": "birch plywood 6 mm", "density": 0.68, "sheet": [1220.0, 610.0]}


def design_line_chair() -> Design:
    src, tgt = _line_to(chair(), False, spacing=1e9)
    return Design("line-chair", """\
Paper Fig. 15a (Table 2 row 15a, L_max^arm 200 mm): a short line deploys into a chair.
Source: an open straight line 0.375 of the chair's profile long (below); a line chain
uses only its ends, and its inner vertices mark the chair's vertices at that scale.
Target: the side profile of a cantilever chair as one open polyline: backrest top at
850 mm, seat rear at 430 mm, seat front, front foot, and the floor runner back under the
seat. Straight arms for woodwork (paper Sec. 7): two straight units per edge solved onto
the line and the profile's vertices (method line-chain), on the paper's two layers; two
such structures joined by cross bars make the chair, as in the paper.""", src, False, tgt,
                  False,
                  {"topology": {"method": "line-chain", "units_per_edge": 2, "u0": 250.0,
                                "ratio": 3.0},
                   "optimize": {"straight_arms": True}, "fabrication": dict(WOOD)})


def design_line_star_shelf() -> Design:
    src, tgt = _line_to(star_shelf(), False, spacing=1e9)
    return Design("line-star-shelf", """\
Paper Fig. 15b (Table 2 row 15b: 12 units, E_shape 0): a short line deploys into a star shelf.
Source: an open straight line 0.3 of the star's walk long (below); a line chain uses only
its ends, and its inner vertices mark the star's vertices at that scale.
Target: a five-pointed star (tips r 300 mm, inner corners r 125 mm) walked as one open
polyline that starts and ends 8 % of an edge short of its bottom inner corner; after
deployment the two end units are bolted together there, as in the paper. Straight arms
for woodwork (paper Sec. 7): one straight unit per star edge solved onto the line and the
star's vertices (method line-chain), on four layers of 20 x 6 mm slats so that the units
that meet at a star tip, or stand side by side in the line, are on different layers.""",
                  src, False, tgt, False,
                  {"topology": {"method": "line-chain", "u0": 100.0},
                   "optimize": {"straight_arms": True},
                   "fabrication": dict(WOOD, layers=4)})


DESIGNS_ALL = (design_line_mickey, design_duck_bird, design_mushroom_heart,
               design_circle_house, design_airplane_car, design_capricorn_libra, design_s_g,
               design_circle_star, design_square_car, design_line_chair,
               design_line_star_shelf)


@dataclass(frozen=True)
class Sizing:
    """How a traced pair becomes a buildable design.

    diagonal : bounding-box diagonal of the deployed target (mm); None keeps the traced
               size (the chair and the shelf are traced at their real size);
    shrink   : largest source edge / matched target edge after scaling the source;
    u0, e0   : unit-line length and joint-unit top side at t = 0, as fractions of the
               shortest source edge. The paper's default is 0.2 and 0.2; larger units give
               fewer, longer arms (about four to six units per segment instead of tens);
    ratio    : lambda = u0 / u1 (paper: 2);
    at       : where the source's bounding-box centre goes, in traced coordinates
               (default: the target's centre).

    The printed designs' values come from :func:`search` (``--search NAME``, the grid in
    the comment beside each entry of ``SIZING``): the smallest size at which some
    (shrink, u0, e0) passes :func:`evaluate` (no lock, issue 3's bar, no scaling of the
    target, printed parts clear by ``MARGIN``), and there the one that keeps a 10 %
    feasibility margin, then the longest arms. Narrow sources (Capricorn's V, a duck's
    bill) and high compaction put the arms of neighbouring units on top of each other at
    t = 0, so the clearing sizes are 800-1200 mm diagonals with 0.3-0.7 shrink. Four of
    them (line-mickey, s-g, circle-star, circle-house) were then shrunk by what
    ``scissorfab.fab.sizing.measure_size_need`` says their constructed structures could
    lose, and built there (the comment above ``SIZING``), to 416-900 mm.
    """

    diagonal: float | None = 800.0
    shrink: float = 0.6
    u0: float = 0.2
    e0: float = 0.2
    ratio: float = 2.0
    at: tuple | None = None


SIZING = {
    # "Measured: f F -> G: OLD -> NEW mm": the grid search's size (OLD) shrunk by G, which is
    # f x 1.05 rounded up to two figures, f being scissorfab.fab.sizing.measure_size_need(
    # least=0.25)'s scale for the structure constructed at OLD (its printed parts come
    # within 0.3 mm of each other at f x OLD); applied where G < 0.95. At OLD the others
    # measure f 0.94 (duck-bird), 0.93 (mushroom-heart), 0.95 (airplane-car), 0.98
    # (capricorn-libra) and 0.91 (square-car) and keep the grid's size.
    # --search's scales multiply an entry's diagonal: searching a measured entry starts at NEW.
    # line-mickey and circle-star passed --check as first sized at 800 mm (grid search
    # without clearance).
    # Measured: f 0.756 -> 0.80: 800 -> 640 mm
    "line-mickey": Sizing(diagonal=640.0, shrink=0.4, u0=0.6, e0=0.15, at=(0.0, -100.0)),
    # --search duck-bird (GRID: nothing up to 1400 mm), then with the blunter bill
    # --grid scale=1.25 --grid shrink=0.7 --grid u0=0.3 --grid e0=0.3,0.33,0.36
    "duck-bird": Sizing(diagonal=1000.0, shrink=0.7, u0=0.3, e0=0.33),
    # --grid scale=1.25,1.375,1.5 --grid shrink=0.7 --grid u0=0.3 --grid e0=0.3,0.33
    # (after GRID at 800 mm and shrink 0.6-0.7, u0 0.25-0.35, e0 0.25-0.4 at 1000 mm)
    "mushroom-heart": Sizing(diagonal=1200.0, shrink=0.7, u0=0.3, e0=0.33),
    # --grid scale=1.0,1.25 --grid shrink=0.3,0.35,0.4 --grid u0=0.6,0.8 --grid e0=0.15,0.2,0.3
    # (scales of 800 mm): 1000 mm.
    # Measured: f 0.853 -> 0.90: 1000 -> 900 mm
    "circle-house": Sizing(diagonal=900.0, shrink=0.3, u0=0.8, e0=0.15),
    # --grid shrink=0.5,0.6,0.7 --grid u0=0.3,0.4,0.5 --grid e0=0.2,0.3 at 1000 mm: only
    # this passes (shrink 0.7 and u0 >= 0.4 at 0.6 scale the target; the rest collide)
    "airplane-car": Sizing(diagonal=1000.0, shrink=0.6, u0=0.3, e0=0.3),
    # GRID to 800 mm with the first tracing (narrow V, tail back along the stroke): nothing;
    # with this one, shrink 0.5-0.7, u0 0.25-0.35, e0 0.25-0.33 at 800 and 1000 mm: nothing
    # (closest 0.05 mm), then --grid scale=0.9091,1 --grid shrink=0.6 --grid u0=0.35
    # --grid e0=0.3,0.33
    "capricorn-libra": Sizing(diagonal=1100.0, shrink=0.6, u0=0.35, e0=0.33),
    # --search s-g (GRID): 800 mm.
    # Measured: f 0.582 -> 0.62: 800 -> 496 mm
    "s-g": Sizing(diagonal=496.0, shrink=0.6, u0=0.4, e0=0.3),
    # Measured: f 0.438 -> 0.47: 800 -> 376 mm; built there, D_max (2.4e-3 mm) missed
    # 1e-4 x L_max^arm (2.3e-3 mm), so the factor was raised by 10 %, to 0.52: 416 mm
    "circle-star": Sizing(diagonal=416.0, shrink=0.45, u0=0.4, e0=0.15, at=(0.0, 0.0)),
    # --grid scale=1.25,1.5,1.75 --grid shrink=0.4,0.5,0.6 --grid u0=0.4,0.5,0.6
    # --grid e0=0.2,0.3,0.4 (GRID at 800 mm: nothing)
    "square-car": Sizing(diagonal=1000.0, shrink=0.4, u0=0.6, e0=0.2),
    # Wood: the clearing straight-arm structure with the least E_shape (sizing.py) over
    # ratio 2.5-3.25 x --grid shrink=0.35,0.375,0.4 u0=0.5,0.55,0.6 e0=0.2,0.25 (ratio
    # 1.2-2 with 200 mm arms scales the target 1.1-2.2 x or misses the bar at t = 1). Since
    # session 7 the chair is a line chain and only its shrink (the line) is used; u0, e0
    # and ratio give the paper's construction of the pair (tests/test_straighten.py).
    "line-chair": Sizing(diagonal=None, shrink=0.375, u0=0.55, e0=0.2, ratio=2.75,
                         at=(200.0, 430.0)),
    "line-star-shelf": Sizing(diagonal=None, shrink=0.3, u0=0.8, e0=0.1, at=(0.0, 0.0)),
}


def finish(d: Design, sizing: Sizing) -> Design:
    """Scale the traced pair, shrink the source into place and fix the unit size."""
    size = 1.0
    if sizing.diagonal is not None:
        size = sizing.diagonal / float(np.linalg.norm(d.target.max(0) - d.target.min(0)))
    tgt = d.target * size
    at = None if sizing.at is None else np.asarray(sizing.at, float) * size
    src = fit_source(d.source, d.source_closed, tgt, d.target_closed, sizing.shrink, at=at)
    l_min = float(edge_lengths(src, d.source_closed).min())
    topology = {"u0": round(sizing.u0 * l_min, 2), "e0": round(sizing.e0 * l_min, 2)}
    if sizing.ratio != 2.0:
        topology["ratio"] = sizing.ratio
    units = (f"u0 = {sizing.u0:g} and e0 = {sizing.e0:g} x the shortest source edge "
             f"(make_paper_designs.py, SIZING).")
    if _line_chain(d):
        units = "the units are those of [topology] (method line-chain) below."
    note = (f"Sizes above are as traced; the pair is scaled by {size:.4g}, so the deployed "
            f"shape's\nbounding-box diagonal is {np.linalg.norm(tgt.max(0) - tgt.min(0)):.0f} mm; "
            f"every source edge is at most {sizing.shrink:g} of its target edge;\n"
            + units)
    tables = {"topology": topology, **d.tables}
    tables.setdefault("fabrication", dict(PRINT))
    return Design(d.name, d.header + "\n" + note, src, d.source_closed, tgt, d.target_closed,
                  tables)


def _line_chain(d: Design) -> bool:
    return d.tables.get("topology", {}).get("method") == "line-chain"


def designs(sizing=None) -> list:
    """Every design, finished with ``SIZING`` (or the given name -> Sizing overrides)."""
    table = {**SIZING, **(sizing or {})}
    out = []
    for make in DESIGNS_ALL:
        d = make()
        out.append(finish(d, table[d.name]))
    return out


# --------------------------------------------------------------------------- sizing search

def evaluate(d: Design) -> dict:
    """Whether a finished design passes (``sizing.evaluate`` of its TOML; needs scissorfab)."""
    return sizing_rules.evaluate(to_toml(d))


def search(make, base: Sizing, grid=None, *, say=print, workers=None, scheduler=None):
    """The best :class:`Sizing` for the design ``make()`` over ``grid`` (default
    ``sizing.GRID``), each candidate built on Dask as ``scissorfab sweep`` builds it; see
    ``sizing.search``. Returns ``(sizing, record)`` or None."""
    traced = make()
    return sizing_rules.search(lambda sz: to_toml(finish(traced, sz)), base, grid, say=say,
                               workers=workers, scheduler=scheduler)


# --------------------------------------------------------------------------- TOML

def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _points(p: np.ndarray) -> str:
    rows = [f"  [{x:.3f}, {y:.3f}]," for x, y in np.round(p, 3) + 0.0]
    return "points = [\n" + "\n".join(rows) + "\n]"


def pairs(d: Design) -> list:
    """The design's vertex correspondence, written out so that no search can change it."""
    k = len(d.target)
    out = [[i, i] for i in range(k)]
    if len(d.source) == k + 1:          # both ends of the open source meet at target vertex 0
        out.append([k, 0])
    return out


def _wrapped(key: str, rows: list, per_line: int = 8) -> str:
    items = [_value(r) for r in rows]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return f"{key} = [\n" + ",\n".join("  " + x for x in lines) + ",\n]"


def to_toml(d: Design) -> str:
    head = "\n".join("# " + line if line else "#" for line in d.header.splitlines())
    match = (["# file). Lengths in mm; the line chain uses the source line's two ends and",
              "# puts a unit line on every target vertex."] if _line_chain(d) else
             ["# file). Lengths in mm; vertex i of the source corresponds to vertex i of the",
              "# target ([topology] correspondence spells it out)."])
    out = [head,
           "# Generated by designs/tools/make_paper_designs.py (edit that script, not this",
           *match,
           "", f"name = {_value(d.name)}",
           f"description = {_value(d.header.splitlines()[0])}", ""]
    for key, pts, closed in (("source", d.source, d.source_closed),
                             ("target", d.target, d.target_closed)):
        out += [f"[{key}]", f"closed = {_value(closed)}", _points(pts), ""]
    for table, values in d.tables.items():
        out.append(f"[{table}]")
        out += [f"{k} = {_value(v)}" for k, v in values.items()]
        if table == "topology" and not _line_chain(d):
            out.append(_wrapped("correspondence", pairs(d)))
        out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DESIGNS, help="output folder (designs/)")
    ap.add_argument("--list", action="store_true", help="only list names and vertex counts")
    ap.add_argument("--check", action="store_true",
                    help="build each design (needs scissorfab) and say whether it passes: "
                         "no lock, issue 3's bar, no collision of its printed parts")
    ap.add_argument("--search", action="store_true",
                    help="search GRID for each named design's sizing (needs scissorfab) "
                         "and print the SIZING entry to paste; writes no file")
    ap.add_argument("--grid", action="append", default=[], metavar="KEY=V,V",
                    help="with --search: replace one axis of GRID (scale, shrink, u0, e0), "
                         "for example --grid e0=0.3,0.33,0.36 (repeatable)")
    ap.add_argument("--workers", type=int,
                    help="with --search: Dask worker processes (default: one per core)")
    ap.add_argument("--scheduler", help="with --search: a Dask scheduler's address instead")
    ap.add_argument("names", nargs="*", help="only these designs")
    args = ap.parse_args(argv)
    if args.search:
        makers = {m().name: m for m in DESIGNS_ALL}
        grid = {}
        for item in args.grid:
            key, _, values = item.partition("=")
            if key not in GRID or not values:
                ap.error(f"--grid: {item!r} is not KEY=V,V with KEY one of {', '.join(GRID)}")
            grid[key] = tuple(float(v) for v in values.split(","))
        for name in args.names or list(makers):
            print(f"{name}:")
            found = search(makers[name], SIZING[name], grid, workers=args.workers,
                           scheduler=args.scheduler)
            if found is None:
                print(f"  {name}: nothing in the grid passes")
            else:
                sz, row = found
                print(f"  best: {sz} -> {row}")
        return 0
    for d in designs():
        if args.names and d.name not in args.names:
            continue
        l0 = edge_lengths(d.source, d.source_closed)
        l1 = edge_lengths(d.target, d.target_closed)
        m = min(len(l0), len(l1))
        info = (f"{d.name:18s} source {len(d.source):3d} v  target {len(d.target):3d} v  "
                f"L0/L1 {np.min(l0[:m] / l1[:m]):.2f}-{np.max(l0[:m] / l1[:m]):.2f}  "
                f"edges {l1.min():.1f}-{l1.max():.1f} mm")
        if args.check:
            row = evaluate(d)
            info += ("  passes: " if row["ok"] else "  FAILS: ") + (
                f"{row['units']} units, L_max {row['L_max']:.1f} mm, min_gap "
                f"{row['min_gap']}" if row["ok"] else row["why"])
        elif not args.list:
            args.out.mkdir(parents=True, exist_ok=True)
            path = args.out / f"{d.name}.toml"
            tmp = path.with_suffix(".toml.tmp")
            tmp.write_text(to_toml(d))
            tmp.replace(path)
        print(info)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
