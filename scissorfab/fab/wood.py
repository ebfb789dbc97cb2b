"""Woodwork outputs: ``cutlist.dxf``, ``cutlist.csv`` and ``cutlist.md`` for straight arms.

The paper's chair and star shelf (Fig. 15) were cut from straight arms; a laser or a saw
cannot make anything else from a board, so bent arms are refused up front.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.geometry import cross2
from ..core.structure import Structure
from ..errors import FabricationError
from .cutlist import GROUP_TOL, PartGroups, group_parts, write_cutlist
from .dxf import BarFrames, bar_frames, part_size, write_dxf
from .nesting import Layout, nest_rectangles
from .params import MM, FabricationParams

__all__ = ["STRAIGHT_TOL", "WoodPlan", "bent_arms", "check_straight", "plan_wood",
           "write_wood_outputs"]

STRAIGHT_TOL = 1e-6 * MM  # issue 6: l, o, r collinear within 1e-6 mm
SHOWN = 5


@dataclass(frozen=True, slots=True)
class WoodPlan:
    """Everything the wood outputs are made from.

    Attributes
    ----------
    groups : PartGroups
        Arms grouped into distinct parts.
    frames : BarFrames
        Every arm's pins along its bar axis.
    layout : Layout
        Where every arm (part k of the layout is arm k) lies on the sheets.
    """

    groups: PartGroups
    frames: BarFrames
    layout: Layout


def bent_arms(pins: np.ndarray, *, tol: float = STRAIGHT_TOL) -> np.ndarray:
    """Indices of arms whose pin o lies more than ``tol`` mm off the line l–r.

    Parameters
    ----------
    pins : ndarray, shape (A, 3, 2)
    """
    pins = np.asarray(pins, dtype=float)
    lr = pins[:, 2] - pins[:, 0]
    n = np.linalg.norm(lr, axis=1)
    off = np.abs(cross2(lr, pins[:, 1] - pins[:, 0])) / np.where(n > 0, n, 1.0)
    return np.flatnonzero(off > tol)


def check_straight(structure: Structure) -> None:
    """Raise :class:`FabricationError` naming the bent arms, if there are any."""
    bad = bent_arms(structure.pins)
    if bad.size:
        ids = structure.topology.ids
        named = ", ".join(ids[k] for k in bad[:SHOWN])
        more = f" and {bad.size - SHOWN} more" if bad.size > SHOWN else ""
        raise FabricationError(
            f"arms: --process wood needs straight arms (l, o, r collinear within "
            f"{STRAIGHT_TOL:g} mm), but {bad.size} of {structure.n_arms} are bent: "
            f"{named}{more}; set straight_arms = true in [optimize] and design again")


def plan_wood(structure: Structure, params: FabricationParams, *,
              tol: float = GROUP_TOL) -> WoodPlan:
    """Check, group and lay out the arms of ``structure`` for cutting."""
    params.check()
    check_straight(structure)
    frames = bar_frames(structure.pins)
    ids = structure.topology.ids
    layout = nest_rectangles(part_size(frames.span, params), sheet=params.sheet,
                             spacing=params.spacing, grain=params.grain, names=ids)
    return WoodPlan(groups=group_parts(structure, tol=tol), frames=frames, layout=layout)


def write_wood_outputs(structure: Structure, params: FabricationParams, out_dir, *,
                       name: str = "scissorfab", tol: float = GROUP_TOL) -> list:
    """Write ``cutlist.dxf``, ``cutlist.csv`` and ``cutlist.md`` into ``out_dir``.

    Raises
    ------
    FabricationError
        When an arm is bent, a parameter is invalid, or a part does not fit on a sheet.
        Nothing is written then.
    """
    plan = plan_wood(structure, params, tol=tol)
    out_dir = Path(out_dir)
    parts = [plan.groups.parts[g].name for g in plan.groups.part_of]
    dxf = write_dxf(out_dir / "cutlist.dxf", pins=structure.pins, ids=structure.topology.ids,
                    parts=parts, layout=plan.layout, params=params,
                    title=f"scissorfab cut list: {name}")
    return [dxf, *write_cutlist(plan.groups, params, out_dir, name=name)]
