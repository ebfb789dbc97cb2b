"""A small stroke font for engraving part ids: straight strokes on a 4 x 6 grid.

Cheap on purpose: a glyph is a few polylines, every stroke becomes one rectangle, and the
rectangles are united in one manifold3d cross-section by the caller. Square caps that
overhang by half the stroke width close the joints between strokes.
"""

from __future__ import annotations

import numpy as np

from ..core.model.geometry import perp
from ..errors import Code, FabricationError, Problem

__all__ = ["CELL_WIDTH", "CELL_HEIGHT", "ADVANCE", "GLYPHS", "text_segments", "text_width",
           "stroke_polygons", "text_polygons"]

CELL_WIDTH = 4.0
CELL_HEIGHT = 6.0
ADVANCE = 5.5  # glyph pitch in grid units: 1.5 units between glyphs

_O = [(1, 0), (0, 1), (0, 5), (1, 6), (3, 6), (4, 5), (4, 1), (3, 0), (1, 0)]
_P = [(0, 0), (0, 6), (3, 6), (4, 5), (4, 4), (3, 3), (0, 3)]

GLYPHS: dict[str, list] = {
    "0": [_O, [(0.5, 1), (3.5, 5)]],
    "1": [[(1, 5), (2, 6), (2, 0)], [(1, 0), (3, 0)]],
    "2": [[(0, 5), (1, 6), (3, 6), (4, 5), (4, 4), (0, 0), (4, 0)]],
    "3": [[(0, 6), (4, 6), (2, 3.5), (3, 3.5), (4, 2.5), (4, 1), (3, 0), (1, 0), (0, 1)]],
    "4": [[(3, 0), (3, 6), (0, 2), (4, 2)]],
    "5": [[(4, 6), (0, 6), (0, 3.5), (3, 3.5), (4, 2.5), (4, 1), (3, 0), (0, 0)]],
    "6": [[(3.5, 6), (1, 6), (0, 5), (0, 1), (1, 0), (3, 0), (4, 1), (4, 2.5), (3, 3.5),
           (0, 3.5)]],
    "7": [[(0, 6), (4, 6), (1.5, 0)]],
    "8": [[(1, 3), (0, 4), (0, 5), (1, 6), (3, 6), (4, 5), (4, 4), (3, 3), (1, 3), (0, 2),
           (0, 1), (1, 0), (3, 0), (4, 1), (4, 2), (3, 3)]],
    "9": [[(0.5, 0), (3, 0), (4, 1), (4, 5), (3, 6), (1, 6), (0, 5), (0, 3.5), (1, 2.5),
           (4, 2.5)]],
    "A": [[(0, 0), (0, 4), (2, 6), (4, 4), (4, 0)], [(0, 2.5), (4, 2.5)]],
    "B": [[(0, 0), (0, 6), (3, 6), (4, 5), (4, 4), (3, 3), (0, 3)],
          [(3, 3), (4, 2), (4, 1), (3, 0), (0, 0)]],
    "C": [[(4, 5), (3, 6), (1, 6), (0, 5), (0, 1), (1, 0), (3, 0), (4, 1)]],
    "D": [[(0, 0), (0, 6), (2.5, 6), (4, 4.5), (4, 1.5), (2.5, 0), (0, 0)]],
    "E": [[(4, 6), (0, 6), (0, 0), (4, 0)], [(0, 3), (3, 3)]],
    "F": [[(4, 6), (0, 6), (0, 0)], [(0, 3), (3, 3)]],
    "G": [[(4, 5), (3, 6), (1, 6), (0, 5), (0, 1), (1, 0), (3, 0), (4, 1), (4, 3), (2, 3)]],
    "H": [[(0, 0), (0, 6)], [(4, 0), (4, 6)], [(0, 3), (4, 3)]],
    "I": [[(1, 6), (3, 6)], [(2, 6), (2, 0)], [(1, 0), (3, 0)]],
    "J": [[(4, 6), (4, 1), (3, 0), (1, 0), (0, 1)]],
    "K": [[(0, 0), (0, 6)], [(4, 6), (0, 2)], [(1.3, 3.3), (4, 0)]],
    "L": [[(0, 6), (0, 0), (4, 0)]],
    "M": [[(0, 0), (0, 6), (2, 3), (4, 6), (4, 0)]],
    "N": [[(0, 0), (0, 6), (4, 0), (4, 6)]],
    "O": [_O],
    "P": [_P],
    "Q": [_O, [(2.5, 1.5), (4, 0)]],
    "R": [_P, [(2, 3), (4, 0)]],
    "S": [[(4, 5), (3, 6), (1, 6), (0, 5), (0, 4), (1, 3), (3, 3), (4, 2), (4, 1), (3, 0),
           (1, 0), (0, 1)]],
    "T": [[(0, 6), (4, 6)], [(2, 6), (2, 0)]],
    "U": [[(0, 6), (0, 1), (1, 0), (3, 0), (4, 1), (4, 6)]],
    "V": [[(0, 6), (2, 0), (4, 6)]],
    "W": [[(0, 6), (1, 0), (2, 3), (3, 0), (4, 6)]],
    "X": [[(0, 0), (4, 6)], [(0, 6), (4, 0)]],
    "Y": [[(0, 6), (2, 3), (4, 6)], [(2, 3), (2, 0)]],
    "Z": [[(0, 6), (4, 6), (0, 0), (4, 0)]],
    ".": [[(1.6, 0), (2.4, 0)]],
    "-": [[(0.5, 3), (3.5, 3)]],
    "+": [[(0.5, 3), (3.5, 3)], [(2, 1.5), (2, 4.5)]],
    "_": [[(0, 0), (4, 0)]],
    "/": [[(0, 0), (4, 6)]],
    " ": [],
}


def _glyph_segments(char: str) -> np.ndarray:
    try:
        lines = GLYPHS[char.upper()]
    except KeyError:
        raise FabricationError(Problem(
            "text", f"the engraving font has no glyph for {char!r} "
                    f"(it has {''.join(sorted(GLYPHS)).strip()})", Code.VALUE)) from None
    segs = [np.stack([line[:-1], line[1:]], axis=1) for line in map(np.asarray, lines)]
    return np.concatenate(segs).astype(float) if segs else np.empty((0, 2, 2))


def text_segments(text: str) -> np.ndarray:
    """Every stroke of ``text`` in grid units, glyph i starting at x = ADVANCE * i.

    Returns
    -------
    ndarray, shape (S, 2, 2)
        Start and end point of each stroke.
    """
    parts = [_glyph_segments(ch) + np.array([ADVANCE * i, 0.0]) for i, ch in enumerate(text)]
    return np.concatenate(parts) if parts else np.empty((0, 2, 2))


def text_width(n_chars: int) -> float:
    """Width of ``n_chars`` glyphs in grid units (without the stroke's overhang)."""
    return ADVANCE * n_chars - (ADVANCE - CELL_WIDTH) if n_chars else 0.0


def stroke_polygons(segments: np.ndarray, width: float) -> np.ndarray:
    """One counter-clockwise rectangle per stroke, overhanging its ends by width / 2.

    Parameters
    ----------
    segments : ndarray, shape (S, 2, 2)
    width : float

    Returns
    -------
    ndarray, shape (S, 4, 2)
    """
    a, b = segments[:, 0], segments[:, 1]
    d = b - a
    n = np.linalg.norm(d, axis=1, keepdims=True)
    # a dot (zero-length stroke) becomes a square
    d = np.where(n > 0, d / np.where(n > 0, n, 1.0), np.array([1.0, 0.0]))
    h = width / 2
    u, v = d * h, perp(d) * h
    return np.stack([a - u - v, b + u - v, b + u + v, a - u + v], axis=1)


def text_polygons(text: str, *, height: float, stroke: float, centre=(0.0, 0.0),
                  angle: float = 0.0) -> np.ndarray:
    """Stroke rectangles of ``text``, ``height`` mm tall, centred on ``centre``.

    Parameters
    ----------
    text : str
    height : float
        Height of a capital (mm).
    stroke : float
        Width of a stroke (mm).
    centre : (2,) array_like
        Where the middle of the text lands (mm).
    angle : float
        Direction of the baseline (rad, counter-clockwise from +x).

    Returns
    -------
    ndarray, shape (S, 4, 2)
        Counter-clockwise rectangles (mm).
    """
    seg = text_segments(text)
    if not seg.size:
        return np.empty((0, 4, 2))
    scale = height / CELL_HEIGHT
    seg = (seg - np.array([text_width(len(text)) / 2, CELL_HEIGHT / 2])) * scale
    poly = stroke_polygons(seg, stroke)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return poly @ rot.T + np.asarray(centre, dtype=float)
