"""Lay printed parts flat on build plates: a shelf packer of rotated bounding boxes.

Each part is turned about z so that its smallest bounding rectangle is axis-aligned and
lies long side along x, then the rectangles go in rows (shelves), tallest first, each
``spacing`` from its neighbours and ``EDGE`` from the plate's edges; a new row starts when
the row is full and a new plate when the plate is (:func:`..shelves.pack_shelves`,
next-fit). Rectangles that do not overlap hold parts that do not overlap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from ...errors import Code, FabricationError, Problem
from ..params import FIT, MM
from ..shelves import pack_shelves

__all__ = ["EDGE", "PlateLayout", "min_area_rotation", "lay_out", "check_plate"]

EDGE = 5.0 * MM   # keeps skirts and brims on the plate


@dataclass(frozen=True, slots=True)
class PlateLayout:
    """Where every part lies.

    Attributes
    ----------
    plate : ndarray of int, shape (N,)
        Plate number of every part (0-based).
    transforms : ndarray, shape (N, 4, 4)
        Print frame of each part to its plate: a turn about z and a shift in x, y.
    boxes : ndarray, shape (N, 4)
        Each part's rectangle on its plate: x0, y0, x1, y1 (mm).
    size : tuple of float
        Plate width and depth (mm).
    n_plates : int
    """

    plate: np.ndarray
    transforms: np.ndarray
    boxes: np.ndarray
    size: tuple
    n_plates: int

    def __post_init__(self):
        for name in ("plate", "transforms", "boxes"):
            arr = np.array(getattr(self, name), copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def on_plate(self, p: int) -> np.ndarray:
        """Indices of the parts on plate ``p``."""
        return np.flatnonzero(self.plate == p)


def min_area_rotation(points: np.ndarray) -> tuple:
    """Turn (rad) that makes the smallest bounding rectangle of ``points`` axis-aligned.

    The smallest rectangle has a side on an edge of the convex hull, so only the hull's
    edge directions are tried; the turn also puts the long side along x.

    Returns
    -------
    (angle, width, height)
    """
    pts = np.asarray(points, dtype=float)
    try:
        hull = pts[ConvexHull(pts).vertices]
    except Exception:          # degenerate (collinear) point set: its extent is enough
        hull = pts
    edges = np.roll(hull, -1, axis=0) - hull
    angles = -np.arctan2(edges[:, 1], edges[:, 0])
    c, s = np.cos(angles), np.sin(angles)
    x = c[:, None] * hull[None, :, 0] - s[:, None] * hull[None, :, 1]
    y = s[:, None] * hull[None, :, 0] + c[:, None] * hull[None, :, 1]
    w, h = np.ptp(x, axis=1), np.ptp(y, axis=1)
    best = int(np.argmin(w * h))
    angle, w, h = float(angles[best]), float(w[best]), float(h[best])
    if h > w:
        angle, w, h = angle + math.pi / 2, h, w
    return angle, w, h


def _turn(angle: float) -> np.ndarray:
    t = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def lay_out(outlines, names, *, plate, spacing: float, headings=None) -> PlateLayout:
    """Pack parts on as many plates of size ``plate`` as needed.

    Parameters
    ----------
    outlines : sequence of ndarray, each (n_i, 2)
        Plan-view points of every part in its print frame (mesh vertices will do).
    names : sequence of str
        Part ids, for the error naming a part that fits on no plate.
    plate : (2,) float
        Plate width and depth (mm).
    spacing : float
        Gap between parts (mm).
    headings : sequence of float, optional
        Direction of each part's engraved text (rad); of the two turns that give the
        same rectangle, the one that keeps the text reading left to right is used.
    """
    width, depth = float(plate[0]), float(plate[1])
    # A part exactly as wide as the room fits, whatever the outline's round-off.
    room_w, room_d = width - 2 * EDGE + FIT, depth - 2 * EDGE + FIT
    n = len(outlines)
    turns, sizes, lows = np.zeros(n), np.zeros((n, 2)), np.zeros((n, 2))
    for k, pts in enumerate(outlines):
        angle, w, h = min_area_rotation(pts)
        if w > room_w or h > room_d:
            if h <= room_w and w <= room_d:
                angle, w, h = angle + math.pi / 2, h, w
            else:
                raise FabricationError(Problem(
                    "fabrication.plate", f"part {names[k]} ({w:.1f} x {h:.1f} mm) does not fit "
                    f"on a {width:g} x {depth:g} mm plate with {EDGE:g} mm edges", Code.PART_FIT))
        if headings is not None and math.cos(angle + headings[k]) < -1e-9:
            angle += math.pi
        c, s = math.cos(angle), math.sin(angle)
        p = np.asarray(pts, dtype=float) @ np.array([[c, s], [-s, c]])
        turns[k], sizes[k], lows[k] = angle, (w, h), p.min(axis=0)
    packed = pack_shelves(sizes[:, 0], sizes[:, 1], limit=(width - EDGE, depth - EDGE),
                          start=(EDGE, EDGE), gap=spacing, policy="next-fit")
    x, y = packed.along, packed.across
    boxes = np.column_stack([x, y, x + sizes[:, 0], y + sizes[:, 1]])
    transforms = np.zeros((n, 4, 4))
    for k in range(n):
        transforms[k] = _turn(turns[k])
        transforms[k, :2, 3] = (x[k] - lows[k, 0], y[k] - lows[k, 1])
    return PlateLayout(packed.bin, transforms, boxes, (width, depth), packed.n_bins)


def check_plate(pins: np.ndarray, ids, params) -> None:
    """Refuse, before any solid is made, a plate too small for some arm.

    Each arm's outline is the hull of three discs of the arm's half width around its pins;
    their inscribed 64-gons are never larger than the printed outline, so an arm refused
    here does not fit as printed either.

    Parameters
    ----------
    pins : ndarray of shape (A, 3, 2)
    ids : sequence of str, length A
    params : FabricationParams
    """
    width, depth = (float(v) for v in params.plate)
    room = sorted((width - 2 * EDGE + FIT, depth - 2 * EDGE + FIT))
    a = 2 * math.pi * np.arange(64) / 64
    disc = 0.5 * params.arm_width * np.stack([np.cos(a), np.sin(a)], axis=1)
    for k, arm in enumerate(np.asarray(pins, dtype=float)):
        _, w, h = min_area_rotation((arm[:, None, :] + disc[None]).reshape(-1, 2))
        if min(w, h) > room[0] or max(w, h) > room[1]:
            raise FabricationError(Problem(
                "fabrication.plate", f"part {ids[k]} ({w:.1f} x {h:.1f} mm) does not fit "
                f"on a {width:g} x {depth:g} mm plate with {EDGE:g} mm edges", Code.PART_FIT))
