"""Drawings and text layout of ``assembly.pdf`` (:mod:`scissorfab.fab.guide`).

Pure functions from an assembly plan to :mod:`scissorfab.fab.pdf` items, in mm on the
page. A segment's drawing is turned so that its run of units lies along the page, and
scaled to fill its box; arm labels are placed one at a time where they cover the least
of the labels placed before, the joint markers and the other arms.
"""

from __future__ import annotations

import numpy as np

from ..core.model.geometry import perp
from .pdf import PT, Circle, Clip, Line, Polygon, Polyline, Style, Text, text_width

__all__ = ["TOP_COLOR", "BOTTOM_COLOR", "wrap", "flow_text", "chunk_extent", "draw_chunk",
           "draw_overview"]

TOP_COLOR = (0.05, 0.2, 0.55)
BOTTOM_COLOR = (0.85, 0.42, 0.0)
BOTTOM_TEXT = (0.62, 0.28, 0.0)      # the bottom colour, darker, for small text
BUILT_COLOR = (0.74, 0.74, 0.74)
WHITE = (1.0, 1.0, 1.0)
BOTTOM_DASH = (1.6, 1.0)
LABEL_SIZE = 6.5                     # pt
JOINT_SIZE = 6.0
JOINT_RADIUS = 2.3                   # mm on the page
MARGIN = 8.0                         # mm kept free around a drawing, for labels
OVERVIEW_ARMS = 240                  # more arms: a page's inset draws the chain as a line
CONTEXT = 22.0                       # mm left free for the units built before a page's


def wrap(text: str, width: float, size: float, font: str = "regular") -> list:
    """``text`` broken at spaces into lines at most ``width`` mm wide at ``size`` pt."""
    lines, line = [], ""
    for word in text.split(" "):
        trial = f"{line} {word}" if line else word
        if text_width(trial, size, font) <= width or not line:
            line = trial
        else:
            lines.append(line)
            line = "  " + word
    while line and text_width(line, size, font) > width and len(line) > 1:
        cut = len(line)
        while cut > 1 and text_width(line[:cut], size, font) > width:
            cut -= 1
        lines.append(line[:cut])
        line = "  " + line[cut:]
    return lines + ([line] if line.strip() else [])


def _blocks(lines) -> list:
    """``lines`` cut into blocks, each a bold heading with the lines after it."""
    out: list = []
    for line in lines:
        if line[2] == "bold" or not out:
            out.append([])
        out[-1].append(line)
    return out


def flow_text(lines, *, first, then) -> list:
    """Lay ``lines`` ((text, size pt, font) each, wrapped to fit) into column boxes
    (x0, y0, x1, y1): ``first`` on the first page, ``then`` on every later one; with no
    ``then`` what does not fit ends in "...". A heading and the lines under it start a new
    column when they would not fit in what is left of one (unless they fill more than a
    column), so that no line is split across columns. Returns a list of item lists, one
    per page."""
    pages: list[list] = [[]]
    boxes, k = list(first), 0
    y = boxes[0][3]

    def layout(block, width):
        rows = []
        for text, size, font in block:
            gap = size * 0.6 / PT if font == "bold" else 0.0
            for n, piece in enumerate(wrap(text, width, size, font)):
                rows.append((piece, size, font, size * 1.35 / PT + (gap if n == 0 else 0.0)))
        return rows

    for block in _blocks(lines):
        rows = layout(block, boxes[k][2] - boxes[k][0])
        height = sum(r[3] for r in rows)
        fresh = y >= boxes[k][3]
        for n, (piece, size, font, step) in enumerate(rows):
            if y - (height if n == 0 and not fresh else step) < boxes[k][1]:
                k += 1
                if k == len(boxes):
                    if not then:
                        if pages[-1]:
                            last = pages[-1][-1]
                            pages[-1][-1] = Text(last.at, last.text + " ...", last.size,
                                                 last.font)
                        return pages
                    pages.append([])
                    boxes, k = list(then), 0
                y = boxes[k][3]
                fresh = True
            y -= step if n or not fresh else size * 1.35 / PT
            pages[-1].append(Text((boxes[k][0], y), piece, size=size, font=font))
    return pages


class _View:
    """A turn by ``angle`` about ``centre`` and a scale into the page box ``box``."""

    def __init__(self, points, box, *, angle=0.0, margin=MARGIN):
        c, s = np.cos(-angle), np.sin(-angle)
        self.rot = np.array([[c, -s], [s, c]])
        q = points @ self.rot.T
        lo, hi = q.min(axis=0), q.max(axis=0)
        x0, y0, x1, y1 = box
        span = np.maximum(hi - lo, 1e-9)
        self.scale = float(min((x1 - x0 - 2 * margin) / span[0],
                               (y1 - y0 - 2 * margin) / span[1]))
        self.offset = (np.array([x0 + x1, y0 + y1]) / 2
                       - self.scale * (lo + hi) / 2)

    def __call__(self, p) -> np.ndarray:
        return np.asarray(p, float) @ self.rot.T * self.scale + self.offset


def _arm_style(top: bool) -> Style:
    if top:
        return Style(stroke=TOP_COLOR, width=0.75)
    return Style(stroke=BOTTOM_COLOR, width=0.75, dash=BOTTOM_DASH)


def _chunk_angle(pins, first_arms, last_arms) -> float:
    """Direction of a run of units: from its first unit's l pins to its last's r pins."""
    d = pins[list(last_arms), 2].mean(axis=0) - pins[list(first_arms), 0].mean(axis=0)
    if np.hypot(*d) < 1e-9:
        pts = pins[list(first_arms) + list(last_arms)].reshape(-1, 2)
        _, _, vt = np.linalg.svd(pts - pts.mean(axis=0))
        d = vt[0]
    return float(np.arctan2(d[1], d[0]))


def _overlap(boxes, rects) -> np.ndarray:
    """Total overlap area of each of ``rects`` (n, 4: x0, y0, x1, y1) with ``boxes``."""
    if not len(boxes):
        return np.zeros(len(rects))
    b, r = np.asarray(boxes)[None], np.asarray(rects)[:, None]
    w = np.clip(np.minimum(b[..., 2], r[..., 2]) - np.maximum(b[..., 0], r[..., 0]), 0, None)
    h = np.clip(np.minimum(b[..., 3], r[..., 3]) - np.maximum(b[..., 1], r[..., 1]), 0, None)
    return (w * h).sum(axis=1)


#: Where a label may go: fractions along each beam from o, and distances (mm on the page)
#: off the beam on either side.
LABEL_ALONG = (0.3, 0.45, 0.6, 0.75)
LABEL_OFF = (0.0, 3.5, -3.5, 6.0, -6.0, 9.0, -9.0, 13.0, -13.0, 18.0, -18.0)


def _place_labels(items_out, labels, beams, obstacles, box) -> None:
    """Place each label (text, color, stroke color, arm polyline on the page, arm index)
    where it overlaps least: other labels and the joint markers ``obstacles`` most, then
    other arms' lines, then its own, then the farther from its arm. ``beams``: (B, 2, 2)
    segments on the page and their arm (B,)."""
    seg, owner = beams
    t = np.linspace(0.0, 1.0, 16)
    samples = (seg[:, :1] + t[None, :, None] * (seg[:, 1:] - seg[:, :1])).reshape(-1, 2)
    sample_owner = np.repeat(owner, len(t))
    placed = list(obstacles)
    h = LABEL_SIZE / PT + 1.4
    f = np.array(LABEL_ALONG)[:, None, None]
    off = np.array(LABEL_OFF)[None, :, None]
    for text, color, stroke, line, arm in labels:
        w = text_width(text, LABEL_SIZE) + 1.6
        anchor_runs, centre_runs = [], []
        for a, b in ((line[1], line[0]), (line[1], line[2])):
            along = np.asarray(b) - np.asarray(a)
            normal = perp(along) / (float(np.hypot(*along)) or 1.0)
            anchor = np.broadcast_to(np.asarray(a) + f * along, (len(LABEL_ALONG),
                                                                  len(LABEL_OFF), 2))
            anchor_runs.append(anchor.reshape(-1, 2))
            centre_runs.append((anchor + off * normal).reshape(-1, 2))
        anchors, centres = np.concatenate(anchor_runs), np.concatenate(centre_runs)
        rects = np.column_stack([centres - (w / 2, h / 2), centres + (w / 2, h / 2)])
        inside = ((samples[None, :, 0] > rects[:, None, 0])
                  & (samples[None, :, 0] < rects[:, None, 2])
                  & (samples[None, :, 1] > rects[:, None, 1])
                  & (samples[None, :, 1] < rects[:, None, 3]))
        mine = sample_owner == arm
        outside = ((rects[:, 0] < box[0]) | (rects[:, 1] < box[1]) | (rects[:, 2] > box[2])
                   | (rects[:, 3] > box[3]))
        distance = np.abs(np.tile(np.repeat(LABEL_OFF, 1), 2 * len(LABEL_ALONG)))
        cost = (40.0 * _overlap(placed, rects) + 4.0 * inside[:, ~mine].sum(axis=1)
                + 1.0 * inside[:, mine].sum(axis=1) + 0.4 * distance + 1e6 * outside)
        k = int(np.argmin(cost))
        anchor = anchors[k]
        # a label that fits nowhere inside the box is pushed into it
        shift = (np.clip(rects[k, :2], box[:2], None) - rects[k, :2]
                 + np.clip(rects[k, 2:], None, box[2:]) - rects[k, 2:])
        x0, y0, x1, y1 = (float(v) for v in rects[k] + np.tile(shift, 2))
        placed.append((x0, y0, x1, y1))
        if distance[k] > 0:
            cx, cy = np.clip(anchor[0], x0, x1), np.clip(anchor[1], y0, y1)
            items_out.append(Line(tuple(anchor), (float(cx), float(cy)),
                                  Style(stroke=stroke, width=0.2)))
            items_out.append(Circle(tuple(anchor), 0.45, Style(stroke=None, fill=stroke)))
        items_out.append(Polygon(((x0, y0), (x1, y0), (x1, y1), (x0, y1)),
                                 Style(stroke=stroke, fill=WHITE, width=0.2)))
        items_out.append(Text(((x0 + x1) / 2, y0 + 0.75 + 0.12 * LABEL_SIZE / PT), text,
                              size=LABEL_SIZE, color=color, align="centre"))


def _thin(points, most: int = 300) -> np.ndarray:
    """At most ``most`` of ``points``, evenly spaced along them, both ends kept: an inset
    a few centimetres wide shows no more."""
    if len(points) <= most:
        return points
    return points[np.unique(np.linspace(0, len(points) - 1, most).round().astype(int))]


def _in_box(shapes, box) -> np.ndarray:
    """Which of ``shapes`` (n, k, 2 page points) have a bounding box meeting ``box``."""
    if not len(shapes):
        return np.zeros(0, dtype=bool)
    lo, hi = shapes.min(axis=1), shapes.max(axis=1)
    return ((hi[:, 0] >= box[0]) & (lo[:, 0] <= box[2]) & (hi[:, 1] >= box[1])
            & (lo[:, 1] <= box[3]))


def _joint_marker(items, centre, number: int) -> float:
    """A joint's numbered disc; returns its radius (mm), grown for a long number."""
    size = JOINT_SIZE if number < 100 else JOINT_SIZE * 0.85
    radius = max(JOINT_RADIUS, text_width(str(number), size, "bold") / 2 + 0.6)
    items.append(Circle(tuple(centre), radius, Style(stroke=(0, 0, 0), fill=WHITE,
                                                     width=0.3)))
    items.append(Text((float(centre[0]), float(centre[1]) - 0.36 * size / PT), str(number),
                      size=size, font="bold", align="centre"))
    return radius


def _chunk_frame(plan, chunk):
    steps = [plan.steps[k] for k in chunk]
    arms = [a for st in steps for a in st.arms]
    pins = plan.structure.pins
    return steps, arms, _chunk_angle(pins, steps[0].arms, steps[-1].arms)


def chunk_extent(plan, chunk) -> tuple:
    """Width and height (mm, at t = 0) of the run of steps ``chunk`` turned along x."""
    _, arms, angle = _chunk_frame(plan, chunk)
    c, s = np.cos(-angle), np.sin(-angle)
    q = plan.structure.pins[arms].reshape(-1, 2) @ np.array([[c, -s], [s, c]]).T
    return tuple(float(v) for v in np.ptp(q, axis=0))


def draw_chunk(plan, chunk, *, box) -> list:
    """Items of a page's drawing: the run of steps ``chunk`` (indices into plan.steps)
    at t = 0, turned along the page and scaled into ``box``, already-built arms faint."""
    pins = plan.structure.pins
    side = plan.structure.topology.arm_side
    steps, arms, angle = _chunk_frame(plan, chunk)
    built = [a for s in plan.steps[:chunk[0]] for a in s.arms]
    # room on the left, where the run joins what was built before it, to show that faintly
    lead = CONTEXT if built else 0.0
    view = _View(pins[arms].reshape(-1, 2), (box[0] + lead,) + tuple(box[1:]), angle=angle)
    # only what shows in the box: a long chain's earlier units are far off the page
    seen = _in_box(view(pins[built]) if built else np.zeros((0, 3, 2)), box)
    faint: list = [Polyline(tuple(map(tuple, view(pins[a]))), Style(stroke=BUILT_COLOR, width=0.5))
             for a, ok in zip(built, seen) if ok]
    earlier = [n for st in plan.steps[:chunk[0]] for n in st.joints]
    where = view(np.array([plan.joints[n - 1].position for n in earlier]).reshape(-1, 2))
    faint += [Circle(tuple(c), 0.9, Style(stroke=BUILT_COLOR, fill=WHITE, width=0.3))
              for c, ok in zip(where, _in_box(where[:, None], box)) if ok]
    items: list = [Clip(tuple(box), tuple(faint))] if faint else []
    order = sorted(arms, key=lambda a: side[a] == 1)        # bottom arms first, top over
    for a in order:
        items.append(Polyline(tuple(map(tuple, view(pins[a]))), _arm_style(side[a] == 1)))
    for a in arms:
        for p in view(pins[a]):
            items.append(Circle(tuple(p), 0.8, Style(stroke=(0.3, 0.3, 0.3), fill=WHITE,
                                                     width=0.2)))
    numbers = [n for s in steps for n in s.joints]
    centres = [view(plan.joints[n - 1].position) for n in numbers]
    radii = [_joint_marker(items, c, n) for n, c in zip(numbers, centres)]
    obstacles = [(c[0] - r, c[1] - r, c[0] + r, c[1] + r) for c, r in zip(centres, radii)]
    page = {a: view(pins[a]) for a in arms}
    seg = np.array([[page[a][k], page[a][k + 1]] for a in arms for k in (0, 1)])
    owner = np.repeat(arms, 2)
    labels = [(plan.label(a), TOP_COLOR if side[a] == 1 else BOTTOM_TEXT,
               TOP_COLOR if side[a] == 1 else BOTTOM_COLOR, page[a], a)
              for a in sorted(arms, key=lambda a: -side[a])]
    _place_labels(items, labels, (seg, owner), obstacles, box)
    return items


def draw_overview(plan, *, box, labels: bool, highlight=None) -> list:
    """The whole structure at t = 0 in ``box``: segment names (``labels``), or the steps
    ``highlight`` dark, the steps before them grey and the rest faint."""
    s = plan.structure
    pins = s.pins
    view = _View(pins.reshape(-1, 2), box, margin=6.0 if labels else 2.0)
    items: list = [Polygon(((box[0], box[1]), (box[2], box[1]), (box[2], box[3]), (box[0], box[3])),
                     Style(stroke=(0.6, 0.6, 0.6), width=0.2))]
    now, before = set(), set()
    if highlight is not None:
        now = {a for k in highlight for a in plan.steps[k].arms}
        before = {a for st in plan.steps[:highlight[0]] for a in st.arms}
    side = s.topology.arm_side
    if highlight is not None and s.n_arms > OVERVIEW_ARMS:
        # a long chain's inset: the line of its units' middle joints, and the page's arms
        mid = view(np.array([pins[st.arms[0], 1] for st in plan.steps]))
        ring = np.vstack([mid, mid[:1]]) if s.closed else mid
        items.append(Polyline(tuple(map(tuple, _thin(ring))), Style(stroke=(0.85, 0.85, 0.85),
                                                                    width=0.3)))
        if highlight[0] > 0:
            items.append(Polyline(tuple(map(tuple, _thin(mid[:highlight[0] + 1]))),
                                  Style(stroke=(0.55, 0.55, 0.55), width=0.4)))
        for a in sorted(now):
            items.append(Polyline(tuple(map(tuple, view(pins[a]))), Style(
                stroke=TOP_COLOR if side[a] == 1 else BOTTOM_COLOR, width=0.45)))
        return items
    for a in range(s.n_arms):
        if a in now:
            style = Style(stroke=TOP_COLOR if side[a] == 1 else BOTTOM_COLOR, width=0.45)
        elif a in before:
            style = Style(stroke=(0.55, 0.55, 0.55), width=0.25)
        else:
            style = Style(stroke=(0.85, 0.85, 0.85) if highlight is not None
                          else (0.45, 0.45, 0.45), width=0.25)
        items.append(Polyline(tuple(map(tuple, view(pins[a]))), style))
    if labels:
        centre = view(pins.reshape(-1, 2).mean(axis=0))
        for j in range(s.topology.n_segments):
            arms = s.topology.units[s.segment_units(j)].reshape(-1)
            c = view(pins[arms].reshape(-1, 2).mean(axis=0))
            d = c - centre
            d = d / (np.hypot(*d) or 1.0)
            at = c + 5.0 * d if s.closed else c + np.array([0.0, 4.0])
            items.append(Text((float(at[0]), float(at[1]) - 1.0), f"S{j + 1:02d}", size=8,
                              font="bold", align="centre"))
        first = view(pins[plan.steps[0].arms[0], 0])
        items.append(Circle(tuple(first), 1.2, Style(stroke=None, fill=(0.8, 0.0, 0.0))))
        items.append(Text((float(first[0]) + 2, float(first[1]) - 4), "step 1", size=7,
                          color=(0.8, 0.0, 0.0)))
        items.append(Text((box[0] + 2, box[1] - 5), "The whole structure at t = 0; "
                          "segments S01, S02, ... are built in this order.", size=7))
    return items
