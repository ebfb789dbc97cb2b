"""The paper's shapes (Figs. 13-15) as polylines, traced to resemble each figure.

Plain numpy, in millimetres before sizing; used by make_paper_designs.py, which pairs
and sizes them into designs.
"""

from __future__ import annotations

import math

import numpy as np

from tracing import Path2, polygon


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
            .line_to((192, 97))                              # under the bill
            .bezier((180, 94), (176, 82))                    # throat
            .bezier((212, 62), (205, 10), (150, 0))          # breast
            .bezier((100, -8), (40, -5), (20, 25))           # belly
            .line_to((0, 78))                                # tail tip
            .line_to((35, 56))                               # top of the tail
            .bezier((70, 62), (110, 62), (130, 72))          # back
            .bezier((112, 96), (122, 146), (160, 150))       # back of the head
            .bezier((195, 152), (205, 128), (198, 128))      # crown and forehead
            .line_to((228, 112))).array(closed=True)


def bird() -> np.ndarray:
    """A perched songbird facing right: pointed beak, round breast, long lowered tail."""
    return (Path2((262, 121))                                # beak tip
            .line_to((220, 112))                             # under the beak
            .bezier((212, 108), (210, 98))                   # throat
            .bezier((232, 70), (215, 30), (170, 20))         # breast
            .bezier((130, 12), (100, 20))                    # belly
            .line_to((28, -38))                              # under the tail
            .line_to((0, -12))                               # tail tip
            .bezier((50, 30), (90, 55), (120, 80))           # back
            .bezier((135, 125), (165, 150), (190, 150))      # back of the head, crown
            .bezier((215, 150), (222, 136))                  # forehead
            .line_to((262, 121))).array(closed=True)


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
    return polygon((0, 0), (240, 0), (240, 160), (120, 270), (80, 233.3), (80, 285),
                   (35, 285), (35, 192.1), (0, 160))


def airplane() -> np.ndarray:
    """Side view of a light aircraft facing right, counter-clockwise from the tail tip:
    tail underside, tailplane, belly, wing (both seen edge-on below the fuselage as swept
    fairings), nose, cowling, windscreen, cabin roof, rear fuselage, fin.

    Vertex i pairs with vertex i of :func:`car_for_airplane`, with the same kind of turn
    (convex/concave) at nearly every vertex, and every edge is that car edge's length to
    0.2 %: the outline was drawn as the car's edges with a plane's headings, closed by the
    least change of those headings."""
    return polygon((3.7, 46.2), (27.8, 36.5), (53.7, 17.6), (85.6, 15.4), (114.7, 28.6),
                   (174.3, 21.1), (200.1, 2.3), (232.0, 0.0), (261.2, 13.2), (317.1, 10.9),
                   (305.5, 50.3), (222.3, 47.9), (166.1, 62.1), (97.3, 48.7), (49.2, 34.5),
                   (27.9, 75.0), (0.0, 73.0))


def car(scale: float = 1.0) -> np.ndarray:
    """Side view of a car facing right, counter-clockwise; each wheel (r 32 mm) bulges
    below the sill as half a hexagon, so its corners keep vertices on both curves."""
    wheel = [(-math.cos(a), -math.sin(a)) for a in np.radians([0, 60, 120, 180])]
    return scale * (Path2((0, 25)).line_to(*[(58 + 32 * x, 25 + 32 * y) for x, y in wheel])
                    .line_to(*[(210 + 32 * x, 25 + 32 * y) for x, y in wheel])
                    .line_to((270, 25), (272, 66), (190, 80), (150, 122), (80, 124),
                             (45, 88), (0, 80))).array(closed=True)


def car_for_airplane() -> np.ndarray:
    """:func:`car` with a shorter wheelbase (the front wheel 28 mm further back) and a
    vertex half way up the rear, so that its 17 vertices pair one to one with
    :func:`airplane`'s: rear wheel <-> tailplane, front wheel <-> wing, bonnet <->
    cowling, windscreen and roof <-> cabin, boot <-> fin."""
    return polygon((0, 25), (26, 25), (42, -2.7), (74, -2.7), (90, 25), (150, 25),
                   (166, -2.7), (198, -2.7), (214, 25), (270, 25), (272, 66), (190, 80),
                   (150, 122), (80, 124), (45, 88), (0, 80), (0, 52))


def capricorn() -> np.ndarray:
    """The glyph as one stroke: a V whose right arm arches over into a stem that curls
    into a tail (the V's arms 39 degrees apart and the tail clear of the stroke: with a
    narrower V and a tail that doubles back along the stroke, arms across the glyph
    collide at t = 0 when printed)."""
    return (Path2((0, 100)).line_to((25, 30), (50, 100))
            .bezier((68, 118), (90, 100), (90, 60))
            .line_to((90, 30))
            .arc((108, 30), 18, 180, 400)).array(closed=False)


def libra() -> np.ndarray:
    """The glyph as one stroke: bottom bar, riser, upper bar with its round hump (a half
    circle: a hump closing in towards the bar, Omega-like, makes corners of about 130
    degrees at its foot, where the deployed arms collide when printed)."""
    return (Path2((0, 0)).line_to((120, 0), (120, 30), (90, 30))
            .arc((60, 30), 30, 0, 180)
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
