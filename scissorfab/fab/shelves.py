"""Shelf packing of rectangles into bins: the one packer of plates and sheets.

Rectangles go in decreasing height, then decreasing length, into shelves: rows along the
bin's first axis, each as tall as its first (tallest) rectangle. Shelves stack along the
second axis, ``gap`` apart, and a shelf that does not fit opens the next bin. The policy
says which shelf a rectangle may join:

``"next-fit"``
    only the last shelf opened (build plates, :func:`.printed.layout.lay_out`);
``"first-fit"``
    the first shelf, in the order they were opened, with room for it (stock sheets,
    :func:`.wood.nesting.nest_rectangles`: first-fit decreasing).

A shelf's cursor stands after its last rectangle (first-fit) or after the gap that follows
it (next-fit). The two round differently in the last bit of a position; each policy keeps
the one its callers' layouts were made with, so their files stay byte for byte the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.model.tolerance import TOL

__all__ = ["POLICIES", "ShelfPacking", "pack_shelves"]

#: Policy -> (only the last shelf may take a rectangle, the cursor includes the gap).
POLICIES = {"next-fit": (True, True), "first-fit": (False, False)}


@dataclass(frozen=True, slots=True)
class ShelfPacking:
    """Where every rectangle lies.

    Attributes
    ----------
    bin : ndarray of int, shape (N,)
        Bin of every rectangle (0-based).
    along, across : ndarray, shape (N,)
        Lower-left corner of every rectangle in its bin, along the shelves and across them.
    n_bins : int
    """

    bin: np.ndarray
    along: np.ndarray
    across: np.ndarray
    n_bins: int


def pack_shelves(lengths, heights, *, limit: tuple, start: tuple, gap: float,
                 policy: str) -> ShelfPacking:
    """Pack rectangles ``lengths`` x ``heights`` on shelves in as many bins as needed.

    Parameters
    ----------
    lengths, heights : array_like, shape (N,)
        Extent of every rectangle along the shelves and across them.
    limit : (float, float)
        Coordinates that a rectangle's far sides may reach, along and across; ``TOL.length``
        more is allowed for round-off (a part exactly as long as the room fits).
    start : (float, float)
        Where a bin's first shelf, and every shelf's first rectangle, begin.
    gap : float
        Between neighbouring rectangles on a shelf and between shelves.
    policy : "next-fit" or "first-fit"
        Which shelves a rectangle may join (module notes).

    Returns
    -------
    ShelfPacking
        A rectangle longer or taller than the room still gets a shelf (and a bin) of its
        own: the callers refuse those first, naming the part.
    """
    last_only, gap_in_cursor = POLICIES[policy]
    lengths = np.asarray(lengths, dtype=float)
    heights = np.asarray(heights, dtype=float)
    n = len(lengths)
    lead, trail = (0.0, gap) if gap_in_cursor else (gap, 0.0)
    cursor: list = []
    shelf_height: list = []
    shelf_of = np.empty(n, dtype=np.int64)
    along = np.empty(n)
    for k in np.lexsort((-lengths, -heights)):
        length, height = lengths[k], heights[k]
        shelves = range(max(len(cursor) - 1, 0) if last_only else 0, len(cursor))
        s = next((s for s in shelves if cursor[s] + lead + length <= limit[0] + TOL.length
                  and shelf_height[s] >= height), None)
        if s is None:
            s = len(cursor)
            along[k] = start[0]
            cursor.append(start[0] + (length + trail))
            shelf_height.append(height)
        else:
            along[k] = cursor[s] + lead
            cursor[s] = cursor[s] + (length + gap)
        shelf_of[k] = s
    shelf_bin, shelf_at = _stack(shelf_height, limit=limit[1], start=start[1], gap=gap)
    return ShelfPacking(bin=shelf_bin[shelf_of], along=along, across=shelf_at[shelf_of],
                        n_bins=int(shelf_bin[-1]) + 1 if n else 0)


def _stack(heights: list, *, limit: float, start: float, gap: float) -> tuple:
    """Bins and across positions (S,) of shelves of ``heights`` stacked in order, a new bin
    when a shelf would reach past ``limit`` (and its round-off)."""
    bins = np.zeros(len(heights), dtype=np.int64)
    at = np.empty(len(heights))
    for s, height in enumerate(heights):
        if s == 0:
            at[s] = start
            continue
        here = at[s - 1] + heights[s - 1] + gap
        if here + height > limit + TOL.length:
            bins[s], at[s] = bins[s - 1] + 1, start
        else:
            bins[s], at[s] = bins[s - 1], here
    return bins, at
