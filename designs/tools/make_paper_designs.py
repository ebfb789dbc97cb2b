#!/usr/bin/env python3
"""Regenerate the paper's example designs (Figs. 13-15) as design TOML files.

Usage::

    python designs/tools/make_paper_designs.py            # writes designs/<name>.toml
    python designs/tools/make_paper_designs.py --out DIR  # somewhere else
    python designs/tools/make_paper_designs.py --list     # names and vertex counts only

The paper's figures are photographs and renderings, not coordinates, so every shape here is
traced by hand from simple primitives (circle arcs, straight strokes, Bezier strokes) to
resemble the figure. Each pair is resampled to the same number of vertices K: both curves are
walked by arc length between matched landmarks (beak to beak, tail to tail, ...) and every sharp
corner of either curve keeps a vertex, so vertex i of the source corresponds to vertex i of the
target and matched edges have nearly the same length ratio. An open source against a closed
target (line -> Mickey) gets one vertex more than the target: the closed target is cut at its
vertex 0, and the two ends of the line both map there (issue 3: "both ends meet there").

The source (compact, t = 0) is then scaled so that its longest edge relative to the matched
target edge is ``shrink``: every source edge is shorter than its target edge (paper Sec. 5).

numpy only: no scissorfab import, so the files can be regenerated without the package.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DESIGNS = HERE.parent

# A bend sharper than this between consecutive dense segments is a corner that keeps a vertex.
CORNER_TURN = math.radians(20.0)
# Dense sampling step of arcs and Bezier strokes, as a turning angle (arcs) or count (Bezier).
ARC_STEP = math.radians(2.0)
BEZIER_SAMPLES = 64


# --------------------------------------------------------------------------- primitives

class Path2:
    """A dense polyline built from strokes, in order; coordinates in mm."""

    def __init__(self, start):
        self.pts = [np.asarray(start, float)]

    @property
    def end(self) -> np.ndarray:
        return self.pts[-1]

    def line_to(self, *points) -> "Path2":
        for p in points:
            self.pts.append(np.asarray(p, float))
        return self

    def arc(self, centre, radius, a0, a1) -> "Path2":
        """Arc from angle a0 to a1 (degrees; a1 < a0 runs clockwise), joined by a line."""
        c = np.asarray(centre, float)
        n = max(2, int(math.ceil(abs(math.radians(a1 - a0)) / ARC_STEP)))
        a = np.radians(np.linspace(a0, a1, n + 1))
        pts = c + radius * np.stack([np.cos(a), np.sin(a)], 1)
        if np.linalg.norm(pts[0] - self.end) < 1e-9:
            pts = pts[1:]
        self.pts.extend(pts)
        return self

    def bezier(self, *controls) -> "Path2":
        """Bezier stroke from the current end through the given control points to the last."""
        ctrl = np.vstack([self.end[None], np.asarray(controls, float)])
        deg = len(ctrl) - 1
        s = np.linspace(0.0, 1.0, BEZIER_SAMPLES + 1)[1:, None]
        coef = [math.comb(deg, k) for k in range(deg + 1)]
        pts = sum(coef[k] * s ** k * (1 - s) ** (deg - k) * ctrl[k] for k in range(deg + 1))
        self.pts.extend(pts)
        return self

    def array(self, closed: bool) -> np.ndarray:
        p = np.asarray(self.pts)
        keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
        p = p[keep]
        if closed and np.linalg.norm(p[0] - p[-1]) < 1e-9:
            p = p[:-1]
        return p


def polygon(*points) -> np.ndarray:
    return np.asarray(points, float)


def circle(centre, radius, *, start=-90.0) -> np.ndarray:
    """Dense counter-clockwise circle starting at angle ``start`` (degrees)."""
    return Path2(np.asarray(centre) + radius * np.array(
        [math.cos(math.radians(start)), math.sin(math.radians(start))])).arc(
        centre, radius, start, start + 360.0).array(closed=True)


def signed_area(p: np.ndarray) -> float:
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def counter_clockwise(p: np.ndarray) -> np.ndarray:
    """The closed curve walked counter-clockwise, keeping its first vertex."""
    return p if signed_area(p) > 0 else np.vstack([p[:1], p[:0:-1]])


# --------------------------------------------------------------------------- resampling

def _nearest(dense: np.ndarray, point) -> int:
    return int(np.argmin(np.linalg.norm(dense - np.asarray(point, float), axis=1)))


def _corners(dense: np.ndarray, closed: bool) -> np.ndarray:
    """Indices of dense vertices where the curve turns sharply (plus open ends)."""
    prev = dense - np.roll(dense, 1, axis=0)
    nxt = np.roll(dense, -1, axis=0) - dense
    turn = np.abs(np.arctan2(prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0],
                             np.einsum("ij,ij->i", prev, nxt)))
    sharp = turn > CORNER_TURN
    if not closed:
        sharp[0] = sharp[-1] = True
    return np.flatnonzero(sharp)


def _arc(dense: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]


def _at(dense: np.ndarray, pos: np.ndarray) -> np.ndarray:
    s = _arc(dense)
    return np.stack([np.interp(pos, s, dense[:, 0]), np.interp(pos, s, dense[:, 1])], 1)


def _indices(want: np.ndarray, n: int) -> list:
    """Strictly increasing integers in 1..n-1 nearest to ``want`` (least squares, by DP)."""
    k = len(want)
    if k == 0:
        return []
    cost = np.full((k, n + 1), np.inf)
    back = np.zeros((k, n + 1), int)
    cost[0, 1:n] = (np.arange(1, n) - want[0]) ** 2
    for j in range(1, k):
        best = np.minimum.accumulate(cost[j - 1])          # best over indices <= i
        arg = np.array([int(np.argmin(cost[j - 1][: i + 1])) for i in range(n + 1)])
        for i in range(j + 1, n):
            cost[j, i] = best[i - 1] + (i - want[j]) ** 2
            back[j, i] = arg[i - 1]
    out = [int(np.argmin(cost[-1]))]
    for j in range(k - 1, 0, -1):
        out.append(int(back[j, out[-1]]))
    return out[::-1]


def _sample_pair(sd, sc, td, tc, n: int):
    """n + 1 matched points on each of two pieces, at common arc-length fractions.

    Every corner of either piece gets a vertex index near its own arc-length fraction; both
    pieces put a vertex at that fraction, so matched edges keep one length ratio (the ratio
    of the piece lengths) wherever both are straight. A corner of one piece that lies close
    to a corner of the other shares its index; each piece then keeps its own corner exactly.
    """
    ss, ts = _arc(sd), _arc(td)
    corners = sorted([(ss[c] / ss[-1], 0) for c in sc if 0 < c < len(sd) - 1]
                     + [(ts[c] / ts[-1], 1) for c in tc if 0 < c < len(td) - 1])
    groups = []
    for g, owner in corners:
        last = groups[-1] if groups else None
        if last and owner not in last and g - max(last.values()) < 0.35 / n:
            last[owner] = g
        else:
            groups.append({owner: g})
    n = max(n, len(groups) + 1)
    where = [float(np.mean(list(grp.values()))) for grp in groups]
    fixed = {0: (0.0, {}), n: (1.0, {})}
    for i, f, grp in zip(_indices(np.asarray(where) * n, n), where, groups):
        fixed[i] = (f, grp)
    keys = sorted(fixed)
    common = np.interp(np.arange(n + 1), keys, [fixed[k][0] for k in keys])
    out = []
    for owner, dense, s in ((0, sd, ss), (1, td, ts)):
        f = common.copy()
        for k in keys:
            if owner in fixed[k][1]:
                f[k] = fixed[k][1][owner]
        out.append(_at(dense, f * s[-1]))
    return out


def _densify(p: np.ndarray, closed: bool, parts: int = 2000) -> np.ndarray:
    """Insert collinear points so that landmarks can be found anywhere along an edge."""
    q = np.vstack([p, p[:1]]) if closed else p
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    step = seg.sum() / parts
    out = [q[:1]]
    for a, b, n in zip(q[:-1], q[1:], np.maximum(1, np.ceil(seg / step)).astype(int)):
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    out = np.vstack(out)
    return out[:-1] if closed else out


def split(dense: np.ndarray, closed: bool, marks) -> list:
    """Cut a dense curve at the vertices nearest to the landmark points ``marks``.

    For a closed curve the first mark is its start; it returns len(marks) pieces, each
    running from one mark to the next (the last back to the first). For an open curve the
    ends are implicit and it returns len(marks) + 1 pieces.
    """
    dense = _densify(dense, closed)
    if closed:
        start = _nearest(dense, marks[0])
        dense = np.roll(dense, -start, axis=0)
        idx = [0] + [_nearest(dense, m) for m in marks[1:]] + [len(dense)]
        ring = np.vstack([dense, dense[:1]])
        corner = _corners(dense, True)
    else:
        idx = [0] + [_nearest(dense, m) for m in marks] + [len(dense) - 1]
        ring = dense
        corner = _corners(dense, False)
    if any(a >= b for a, b in zip(idx, idx[1:])):
        raise ValueError(f"landmarks out of order along the curve: {idx}")
    pieces = []
    for a, b in zip(idx, idx[1:]):
        local = corner[(corner > a) & (corner < b)] - a
        pieces.append((ring[a:b + 1], local))
    return pieces


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def matched(source, source_closed, target, target_closed, marks_source, marks_target, *,
            spacing: float, counts=None):
    """Both curves with matched vertices, piece by piece between landmarks.

    Each piece gets round(target length / spacing) edges unless ``counts`` gives them.
    Returns (source points, target points); for an open source and a closed target the
    source has one vertex more (its last one maps onto the target's vertex 0).
    """
    turn = [signed_area(c) > 0 for c, closed in ((source, source_closed),
                                                  (target, target_closed)) if closed]
    if len(set(turn)) > 1:
        raise ValueError("the two closed curves turn opposite ways: landmarks would mirror")
    if turn and not turn[0]:
        # Walk both closed curves counter-clockwise; the landmark order turns round too.
        source = counter_clockwise(source) if source_closed else source
        target = counter_clockwise(target) if target_closed else target
        marks_source = marks_source[:1] + marks_source[:0:-1]
        marks_target = marks_target[:1] + marks_target[:0:-1]
        counts = None if counts is None else counts[::-1]
    sp = split(source, source_closed, marks_source)
    tp = split(target, target_closed, marks_target)
    if len(sp) != len(tp):
        raise ValueError(f"{len(sp)} source pieces against {len(tp)} target pieces")
    src, tgt = [], []
    for k, ((sd, sc), (td, tc)) in enumerate(zip(sp, tp)):
        n = counts[k] if counts else max(1, int(round(_length(td) / spacing)))
        s_pts, t_pts = _sample_pair(sd, sc, td, tc, n)
        src.append(s_pts if k == 0 else s_pts[1:])
        tgt.append(t_pts if k == 0 else t_pts[1:])
    src, tgt = np.vstack(src), np.vstack(tgt)
    if source_closed:
        src = src[:-1]
    if target_closed:
        tgt = tgt[:-1]
    return src, tgt


def edge_lengths(p: np.ndarray, closed: bool) -> np.ndarray:
    q = np.roll(p, -1, axis=0) if closed else p[1:]
    return np.linalg.norm(q - p[: len(q)], axis=1)


def fit_source(src, source_closed, tgt, target_closed, shrink: float, *, at=None):
    """Scale the source about its centre so max(source edge / target edge) == shrink,
    then move its centre to ``at`` (default: the target's bounding-box centre)."""
    l0 = edge_lengths(src, source_closed)
    l1 = edge_lengths(tgt, target_closed)
    m = min(len(l0), len(l1))
    scale = shrink / float(np.max(l0[:m] / l1[:m]))
    centre = 0.5 * (src.min(0) + src.max(0))
    goal = 0.5 * (tgt.min(0) + tgt.max(0)) if at is None else np.asarray(at, float)
    return (src - centre) * scale + goal


# --------------------------------------------------------------------------- shapes

def line(length: float = 100.0) -> np.ndarray:
    return polygon((0.0, 0.0), (length, 0.0))


def line_marks(weights, length: float = 100.0) -> list:
    """Points on ``line(length)`` cutting it in proportion to ``weights``."""
    c = np.cumsum(weights)[:-1] / np.sum(weights) * length
    return [(x, 0.0) for x in c]


def star(tips: int, r_out: float, r_in: float) -> np.ndarray:
    """Star polygon, a tip straight up first, counter-clockwise."""
    k = np.arange(2 * tips)
    ang = np.pi / 2 + np.pi / tips * k
    rad = np.where(k % 2 == 0, r_out, r_in)
    return np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)


def mickey(r0=100.0, r1=50.0, d=125.0) -> np.ndarray:
    """Union of a head circle and two ear circles, from the chin, counter-clockwise."""
    ear_r = (d * math.cos(math.radians(45)), d * math.sin(math.radians(45)))
    ear_l = (-ear_r[0], ear_r[1])
    # Half-angles of the intersection points seen from each centre (law of cosines).
    a0 = math.degrees(math.acos((d * d + r0 * r0 - r1 * r1) / (2 * d * r0)))
    a1 = math.degrees(math.acos((d * d + r1 * r1 - r0 * r0) / (2 * d * r1)))
    return (Path2((0.0, -r0)).arc((0, 0), r0, -90, 45 - a0)
            .arc(ear_r, r1, 225 + a1 - 360, 225 - a1)
            .arc((0, 0), r0, 45 + a0, 135 - a0)
            .arc(ear_l, r1, 315 + a1 - 360, 315 - a1)
            .arc((0, 0), r0, 135 + a0, 270)).array(closed=True)


def duck() -> np.ndarray:
    """A swimming rubber duck facing right: bill, round head, breast, raised tail."""
    return (Path2((228, 112))                                # bill tip
            .line_to((192, 101))                             # under the bill
            .bezier((180, 94), (176, 82))                    # throat
            .bezier((212, 62), (205, 10), (150, 0))          # breast
            .bezier((100, -8), (40, -5), (20, 25))           # belly
            .line_to((0, 78))                                # tail tip
            .line_to((35, 56))                               # top of the tail
            .bezier((70, 62), (110, 62), (130, 72))          # back
            .bezier((112, 96), (122, 146), (160, 150))       # back of the head
            .bezier((195, 152), (205, 128), (198, 119))      # crown and forehead
            .line_to((228, 112))).array(closed=True)


def bird() -> np.ndarray:
    """A bird in flight facing right, seen from the side, one wing raised high."""
    return (Path2((250, 120))                                # beak tip
            .line_to((218, 108))                             # under the beak
            .bezier((205, 105), (200, 95))                   # throat
            .bezier((190, 70), (150, 60))                    # breast
            .bezier((110, 52), (70, 58))                     # belly
            .line_to((0, 40))                                # tail tip
            .line_to((20, 80))                               # top of the tail fan
            .line_to((75, 85), (40, 200))                    # wing: trailing edge to tip
            .bezier((110, 170), (125, 100))                  # wing leading edge
            .bezier((160, 100), (175, 118))                  # neck and back of the head
            .bezier((190, 135), (215, 130))                  # crown
            .line_to((250, 120))).array(closed=True)


def mushroom() -> np.ndarray:
    """Straight stem under a domed cap with an overhanging rim, from the stem's foot."""
    return (Path2((0, 0)).line_to((24, 0), (18, 60), (75, 62))
            .bezier((92, 64), (92, 80))                       # cap rim
            .bezier((92, 150), (0, 150))                      # dome, right half
            .bezier((-92, 150), (-92, 80))                    # dome, left half
            .bezier((-92, 64), (-75, 62))
            .line_to((-18, 60), (-24, 0))).array(closed=True)


def heart(size: float = 10.0) -> np.ndarray:
    """x = 16 sin^3 t, y = 13 cos t - 5 cos 2t - 2 cos 3t - cos 4t, from the bottom tip."""
    t = np.linspace(math.pi, -math.pi, 721)[:-1]
    return size * np.stack([16 * np.sin(t) ** 3, 13 * np.cos(t) - 5 * np.cos(2 * t)
                            - 2 * np.cos(3 * t) - np.cos(4 * t)], 1)


def house() -> np.ndarray:
    """House body, gable roof and a chimney on the left slope, counter-clockwise."""
    return polygon((0, 0), (200, 0), (200, 140), (100, 240), (60, 200), (60, 235),
                   (30, 235), (30, 170), (0, 140))


def airplane() -> np.ndarray:
    """Top view of an airliner pointing right: nose, swept wings, tailplane."""
    half = [(300, 0), (245, 18), (190, 18), (118, 135), (95, 135), (128, 18), (50, 15),
            (15, 60), (0, 60)]
    return polygon(*half, *[(x, -y) for x, y in half[:0:-1]])


def car(scale: float = 1.0) -> np.ndarray:
    """Side view of a car facing right, wheels bulging below the sill, counter-clockwise."""
    return scale * (Path2((0, 25)).line_to((30, 25)).arc((58, 25), 28, 180, 360)
                    .line_to((182, 25)).arc((210, 25), 28, 180, 360)
                    .line_to((265, 25), (270, 60), (255, 72), (190, 82), (150, 122),
                             (80, 124), (45, 88), (8, 82), (0, 60))).array(closed=True)


def capricorn() -> np.ndarray:
    """The glyph as one stroke: a V whose right arm runs down into a curled tail."""
    return (Path2((0, 100)).line_to((20, 20), (40, 100))
            .bezier((55, 40), (60, 10), (85, 10))
            .bezier((110, 10), (115, 45), (95, 50))
            .bezier((75, 55), (70, 30), (88, 28))).array(closed=False)


def libra() -> np.ndarray:
    """The glyph as one stroke: bottom bar, riser, upper bar with its round hump."""
    return (Path2((0, 0)).line_to((120, 0), (120, 30), (85, 30))
            .arc((60, 52), 33.3, -41, 221)
            .line_to((0, 30))).array(closed=False)


def letter_s() -> np.ndarray:
    return (Path2((45, 80)).bezier((25, 105), (-20, 100), (-20, 75))
            .bezier((-20, 50), (45, 50), (45, 20))
            .bezier((45, -10), (-5, -10), (-20, 10))).array(closed=False)


def letter_g() -> np.ndarray:
    a = math.radians(40)
    return (Path2((50 * math.cos(a), 50 * math.sin(a))).arc((0, 0), 50, 40, 340)
            .line_to((47, 5), (15, 5))).array(closed=False)


def chair() -> np.ndarray:
    """Cantilever chair, side profile: backrest, seat at 430 mm, front leg, floor runner."""
    return polygon((-40, 850), (0, 430), (430, 430), (450, 0), (40, 0))


def star_shelf(gap: float = 0.08) -> np.ndarray:
    """A five-pointed star opened at its bottom inner corner (ends ``gap`` short)."""
    ring = np.roll(star(5, 300.0, 125.0), -5, axis=0)
    first = ring[0] + gap * (ring[1] - ring[0])
    last = ring[0] + gap * (ring[-1] - ring[0])
    return np.vstack([first, ring[1:], last])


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


def _line_to(target: np.ndarray, target_closed: bool, shrink: float, *, spacing: float,
             marks=(), at=None):
    """A straight-line source for ``target``: collinear vertices, edges in proportion."""
    if target_closed:
        target = counter_clockwise(target)
        marks = [target[0], *marks]
    pieces = split(target, target_closed, list(marks))
    lengths = [_length(p) for p, _ in pieces]
    src, tgt = matched(line(), False, target, target_closed, line_marks(lengths),
                       list(marks), spacing=spacing)
    return fit_source(src, False, tgt, target_closed, shrink, at=at), tgt


def design_line_mickey() -> Design:
    head = mickey()
    src, tgt = _line_to(head, True, 0.5, spacing=34.0, at=(0.0, -100.0))
    return Design("line-mickey", """\
Paper Fig. 13a (Table 2 row 13a): a straight line deploys into Mickey Mouse's head.
Source: an open straight line of K+1 collinear vertices whose edges are half the matched
target edges. Target: the outline of the union of a head circle (r 100 mm) and two ear
circles (r 50 mm, centres 125 mm away at 45 and 135 degrees), traced as circle arcs that
meet at the two concave notches, about 34 mm per edge; cut at the chin, where both ends of
the line meet.""", src, False, tgt, True)


def design_duck_bird() -> Design:
    src, tgt = matched(duck(), True, bird() * 1.2, True, [(228, 112), (0, 78)],
                       [(300, 144), (0, 48)], spacing=38.0)
    return Design("duck-bird", """\
Paper Fig. 13b (Table 2 row 13b): a duck morphs into a flying bird (both closed).
Source: a swimming duck facing right (Bezier strokes: bill, round head, breast, belly,
raised tail, back). Target: a bird in flight facing right (about 300 x 190 mm), one wing
raised high, with a fanned tail. Landmarks matched: bill tip <-> beak tip and tail tip <->
tail tip; vertices spread by arc length in between, every sharp corner kept.""",
                  fit_source(src, True, tgt, True, 0.6), True, tgt, True)


def design_mushroom_heart() -> Design:
    h = heart()
    src, tgt = matched(mushroom(), True, h, True, [(0, 0), (0, 150)], [h[0], (0, 50)],
                       spacing=45.0)
    return Design("mushroom-heart", """\
Paper Fig. 13c (Table 2 row 13c): a mushroom becomes a heart; convex and concave corners
swap (the dome's top becomes the heart's notch, the stem's foot its tip).
Source: a mushroom (straight stem, Bezier cap with an overhanging rim). Target: the classic
heart curve x = 16 sin^3 t, y = 13 cos t - 5 cos 2t - 2 cos 3t - cos 4t (x 10 mm).
Landmarks: stem foot <-> heart tip, dome top <-> notch; arc length in between.""",
                  fit_source(src, True, tgt, True, 0.6), True, tgt, True)


def design_circle_house() -> Design:
    src, tgt = matched(circle((0, 0), 100, start=-135), True, house(), True,
                       [(-100, -100)], [(0, 0)], spacing=44.0)
    return Design("circle-house", """\
Paper Fig. 13d (Table 2 row 13d): a circle becomes a house with a chimney; the chimney
makes two concave corners out of the convex circle.
Source: a circle. Target: a 200 x 140 mm house body, a gable roof to 240 mm and a chimney
on the left slope, straight edges subdivided to about 44 mm. Vertices matched by arc length
from the circle's lower-left point to the house's lower-left corner.""",
                  fit_source(src, True, tgt, True, 0.6), True, tgt, True)


def design_airplane_car() -> Design:
    c = car(1.25)
    src, tgt = matched(airplane(), True, c, True, [(300, 0)], [c[_nearest(c, (337, 50))]],
                       spacing=26.0)
    return Design("airplane-car", """\
Paper Fig. 13e (Table 2 row 13e): an airplane becomes a car (both closed).
Source: top view of an airliner pointing right (nose, swept wings, tailplane), a polygon.
Target: side view of a car facing right (bonnet, windscreen, roof, boot; 340 x 190 mm)
with both wheels bulging below the sill as half circles. Matched by arc length from the
nose to the front bumper, every corner of both kept.""",
                  fit_source(src, True, tgt, True, 0.6), True, tgt, True)


def design_capricorn_libra() -> Design:
    src, tgt = matched(capricorn(), False, libra() * 1.6, False, [], [], spacing=30.0)
    return Design("capricorn-libra", """\
Paper Fig. 14a (Table 2 row 14a): the zodiac glyph Capricorn deploys into Libra (open).
Source: Capricorn drawn as one stroke: a V whose right arm runs down into a tail that
curls into a loop, left open so the curve stays simple. Target: Libra as one stroke (about
190 x 110 mm): the bottom bar, a short riser at its right end, then the upper bar with its
round hump (a 262-degree arc). Matched by arc length end to end, every corner kept.""",
                  fit_source(src, False, tgt, False, 0.6), False, tgt, False)


def design_s_g() -> Design:
    src, tgt = matched(letter_s(), False, letter_g() * 1.3, False, [], [], spacing=26.0)
    return Design("s-g", """\
Paper Fig. 14b (Table 2 row 14b): the letter S deploys into the letter G (open).
Source: an S as three Bezier strokes (top bowl, spine, bottom bowl). Target: a G as a
300-degree circle arc (r 65 mm) ending in the vertical spur and the inward bar.
Matched by arc length end to end, every corner kept.""",
                  fit_source(src, False, tgt, False, 0.6), False, tgt, False)


def design_circle_star() -> Design:
    src, tgt = matched(circle((0, 0), 100, start=90), True, star(5, 150.0, 60.0), True,
                       [(0, 100)], [(0, 150)], spacing=1e9, counts=[20])
    return Design("circle-star", """\
Paper Fig. 14d (Table 2 row 14d): a circle deploys into a five-pointed star (closed).
Source: a circle of 20 vertices. Target: a star with tips at r 150 mm and inner corners at
r 60 mm, each edge split at its midpoint (20 vertices). Matched by arc length from the top.""",
                  fit_source(src, True, tgt, True, 0.6, at=(0.0, 0.0)), True, tgt, True)


def design_square_car() -> Design:
    square = polygon((0, 0), (100, 0), (100, 100), (0, 100))
    src, tgt = matched(square, True, car(1.0), True, [(0, 0)], [(0, 25)], spacing=26.0)
    return Design("square-car", """\
Paper Fig. 14e (Table 2 row 14e): a square deploys into a car (closed).
Source: a square. Target: side view of a car facing right (270 x 150 mm), wheels (r 28 mm)
bulging below the sill as half circles. Matched by arc length from the square's lower-left
corner to the car's lower rear corner, every corner of both kept.""",
                  fit_source(src, True, tgt, True, 0.6), True, tgt, True)


# 20 x 6 mm birch plywood strips; the project's wood hardware is M3 screws with lock nuts
# (a 3.4 mm hole: 0.2 mm play per side), kerf of 6 mm ply (NOTES), a 1220 x 610 mm sheet.
WOOD = {"process": "wood", "arm_width": 20.0, "thickness": 6.0, "pin_kind": "m3",
        "pin_diameter": 3.0, "hole_clearance": 0.2, "kerf": 0.25,
        "material": "birch plywood 6 mm", "density": 0.68, "sheet": [1220.0, 610.0]}


def design_line_chair() -> Design:
    src, tgt = _line_to(chair(), False, 0.5, spacing=1e9, at=(200.0, 430.0))
    return Design("line-chair", """\
Paper Fig. 15a (Table 2 row 15a, L_max^arm 200 mm): a short line deploys into a chair.
Source: an open straight line, one vertex per chair vertex, each edge half its target edge.
Target: the side profile of a cantilever chair as one open polyline: backrest top at
850 mm, seat rear at 430 mm, seat front, front foot, and the floor runner back under the
seat. Straight arms for woodwork (paper Sec. 7); two such structures joined by cross bars
make the chair, as in the paper.""", src, False, tgt, False,
                  {"optimize": {"straight_arms": True}, "fabrication": dict(WOOD)})


def design_line_star_shelf() -> Design:
    src, tgt = _line_to(star_shelf(), False, 0.5, spacing=1e9, at=(0.0, 0.0))
    return Design("line-star-shelf", """\
Paper Fig. 15b (Table 2 row 15b, L_max^arm 100 mm): a short line deploys into a star shelf.
Source: an open straight line, one vertex per star vertex, each edge half its target edge.
Target: a five-pointed star (tips r 300 mm, inner corners r 125 mm) walked as one open
polyline that starts and ends 8 % of an edge short of its bottom inner corner; after
deployment the two end units are bolted together there, as in the paper. Straight arms
for woodwork (paper Sec. 7).""", src, False, tgt, False,
                  {"optimize": {"straight_arms": True}, "fabrication": dict(WOOD)})


DESIGNS_ALL = (design_line_mickey, design_duck_bird, design_mushroom_heart,
               design_circle_house, design_airplane_car, design_capricorn_libra, design_s_g,
               design_circle_star, design_square_car, design_line_chair,
               design_line_star_shelf)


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


def to_toml(d: Design) -> str:
    head = "\n".join("# " + line if line else "#" for line in d.header.splitlines())
    out = [head,
           "# Generated by designs/tools/make_paper_designs.py (edit that script, not this",
           "# file). Lengths in mm; vertex i of the source corresponds to vertex i of the target.",
           "", f"name = {_value(d.name)}", ""]
    for key, pts, closed in (("source", d.source, d.source_closed),
                             ("target", d.target, d.target_closed)):
        out += [f"[{key}]", f"closed = {_value(closed)}", _points(pts), ""]
    for table, values in d.tables.items():
        out.append(f"[{table}]")
        out += [f"{k} = {_value(v)}" for k, v in values.items()]
        out.append("")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DESIGNS, help="output folder (designs/)")
    ap.add_argument("--list", action="store_true", help="only list names and vertex counts")
    ap.add_argument("names", nargs="*", help="only these designs")
    args = ap.parse_args(argv)
    for make in DESIGNS_ALL:
        d = make()
        if args.names and d.name not in args.names:
            continue
        l0 = edge_lengths(d.source, d.source_closed)
        l1 = edge_lengths(d.target, d.target_closed)
        m = min(len(l0), len(l1))
        info = (f"{d.name:18s} source {len(d.source):3d} v  target {len(d.target):3d} v  "
                f"L0/L1 {np.min(l0[:m] / l1[:m]):.2f}-{np.max(l0[:m] / l1[:m]):.2f}  "
                f"edges {l1.min():.1f}-{l1.max():.1f} mm")
        if not args.list:
            args.out.mkdir(parents=True, exist_ok=True)
            path = args.out / f"{d.name}.toml"
            tmp = path.with_suffix(".toml.tmp")
            tmp.write_text(to_toml(d))
            tmp.replace(path)
        print(info)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
