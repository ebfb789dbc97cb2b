"""Lay rectangular parts out on stock sheets: shelves filled first-fit decreasing
(:func:`..shelves.pack_shelves`).

Straight arms are bars, so their bounding rectangles are the parts to place. Each part's
long side runs along a shelf; with ``grain`` the shelves run along the sheet's x axis
(the grain), otherwise along the sheet's longer side. Parts keep ``spacing`` from each
other and from the sheet's edges; more sheets are opened as needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.model.geometry import rotation
from ...errors import Code, FabricationError, Problem
from ..params import MM
from ..shelves import pack_shelves

__all__ = ["SHEET_GAP", "SheetLayout", "nest_rectangles"]

SHEET_GAP = 50.0 * MM  # between sheets drawn side by side in one DXF model space


@dataclass(frozen=True, slots=True)
class SheetLayout:
    """Where every part lies.

    A part is drawn in its own frame with its bounding box [0, L] x [0, W] and its long
    side along x; ``to_sheet`` maps that frame onto its sheet, ``to_model`` onto the DXF
    model space in which sheet k starts at x = k (sheet width + SHEET_GAP).

    Attributes
    ----------
    sheet_size : ndarray, shape (2,)
        Width and height of every sheet (mm).
    sizes : ndarray, shape (N, 2)
        Bounding box (L, W) of every part, L >= W (mm).
    sheet : ndarray of int, shape (N,)
        Sheet of every part (0-based).
    origin : ndarray, shape (N, 2)
        Where the part's frame origin lands on its sheet (mm).
    angle : ndarray, shape (N,)
        Rotation of the part's frame on the sheet (rad): 0 or pi/2.
    n_sheets : int
    """

    sheet_size: np.ndarray
    sizes: np.ndarray
    sheet: np.ndarray
    origin: np.ndarray
    angle: np.ndarray
    n_sheets: int

    def to_sheet(self, part: int, points) -> np.ndarray:
        """Points (..., 2) of ``part``'s frame in its sheet's coordinates."""
        pts = np.asarray(points, dtype=float)
        return pts @ rotation(self.angle[part]).T + self.origin[part]

    def sheet_offset(self, sheet: int) -> np.ndarray:
        """Model-space position of sheet ``sheet``'s lower-left corner."""
        return np.array([sheet * (self.sheet_size[0] + SHEET_GAP), 0.0])

    def to_model(self, part: int, points) -> np.ndarray:
        """Points (..., 2) of ``part``'s frame in DXF model space."""
        return self.to_sheet(part, points) + self.sheet_offset(int(self.sheet[part]))

    def boxes(self) -> np.ndarray:
        """Sheet-coordinate boxes of every part, shape (N, 2, 2): lower-left, upper-right."""
        corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
        local = corners[None] * self.sizes[:, None, :]
        c = np.einsum("nij,nkj->nki", rotation(self.angle), local) + self.origin[:, None]
        return np.stack([c.min(axis=1), c.max(axis=1)], axis=1)


def nest_rectangles(sizes, *, sheet, spacing: float, grain: bool, names=None) -> SheetLayout:
    """Place rectangles (L, W) on as few sheets of ``sheet = (w, h)`` as shelves allow.

    Parameters
    ----------
    sizes : array_like, shape (N, 2)
        Length and width of every part (mm); the length is laid along the shelf.
    sheet : (float, float)
        Sheet width (x, the grain) and height (mm).
    spacing : float
        Least distance between parts, and between a part and the sheet's edge (mm).
    grain : bool
        Long sides along the sheet's x axis; otherwise along its longer side.
    names : sequence of str, optional
        Part names for error messages.
    """
    sizes = np.asarray(sizes, dtype=float).reshape(-1, 2)
    sizes = np.sort(sizes, axis=1)[:, ::-1]
    w, h = (float(x) for x in sheet)
    along, across = (w, h) if (grain or w >= h) else (h, w)
    room_l, room_w = along - 2 * spacing, across - 2 * spacing
    names = list(names) if names is not None else [f"part {k + 1}" for k in range(len(sizes))]
    too_big = np.flatnonzero((sizes[:, 0] > room_l) | (sizes[:, 1] > room_w))
    if too_big.size:
        k = int(too_big[0])
        hint = ""
        if grain and sizes[k, 0] <= h - 2 * spacing and sizes[k, 1] <= w - 2 * spacing:
            hint = "; it would fit across the grain with fabrication.grain = false"
        raise FabricationError(Problem(
            "fabrication.sheet", f"{names[k]} needs {sizes[k, 0]:.1f} x {sizes[k, 1]:.1f} mm but "
            f"a {w:g} x {h:g} mm sheet leaves {room_l:g} x {room_w:g} mm inside the "
            f"{spacing:g} mm spacing{hint} ({too_big.size} part(s) too big)", Code.PART_FIT))
    # First-fit decreasing: widest first (shelf height), then longest.
    packed = pack_shelves(sizes[:, 0], sizes[:, 1], limit=(room_l, room_w), start=(0.0, 0.0),
                          gap=spacing, policy="first-fit")
    uu = packed.along + spacing
    vv = packed.across + spacing
    if along == w:
        origin = np.column_stack([uu, vv])
        angle = np.zeros(len(sizes))
    else:
        # Shelves run up the sheet: turn each part by +90 degrees, (x, y) -> (-y, x).
        origin = np.column_stack([w - vv, uu])
        angle = np.full(len(sizes), np.pi / 2)
    return SheetLayout(sheet_size=np.array([w, h]), sizes=sizes, sheet=packed.bin,
                       origin=origin, angle=angle, n_sheets=packed.n_bins)
