"""Woodwork outputs: ``cutlist.dxf``, ``cutlist.csv`` and ``cutlist.md`` for straight arms.

The paper's chair and star shelf (Fig. 15) were cut from straight arms; a laser or a saw
cannot make anything else from a board, so bent arms are refused up front.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ...core.model.geometry import cross2
from ...core.model.structure import Structure
from ...errors import Code, FabricationError, Problem
from ..cutlist import GROUP_TOL, PartGroups, group_parts, write_cutlist
from .dxf import BarFrames, bar_frames, part_size, write_dxf
from .nesting import SheetLayout, nest_rectangles
from ..params import MM, FabricationParams

if TYPE_CHECKING:
    from ..clearance import ClearanceResult

__all__ = ["STRAIGHT_TOL", "WoodPlan", "WoodClearance", "bent_arms", "check_straight",
           "plan_wood", "check_wood_clearance", "write_wood_outputs"]

STRAIGHT_TOL = 1e-6 * MM  # a wooden arm is straight: l, o, r collinear within 1e-6 mm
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
    layout : SheetLayout
        Where every arm (part k of the layout is arm k) lies on the sheets.
    """

    groups: PartGroups
    frames: BarFrames
    layout: SheetLayout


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
        raise FabricationError(Problem(
            "arms", f"--process wood needs straight arms (l, o, r collinear within "
            f"{STRAIGHT_TOL:g} mm), but {bad.size} of {structure.n_arms} are bent: "
            f"{named}{more}; set straight_arms = true in [optimize] and design again",
            Code.BENT_ARM))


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


@dataclass(frozen=True, slots=True)
class WoodClearance:
    """Outcome of :func:`check_wood_clearance`.

    Attributes
    ----------
    clearance : ClearanceResult
    path : Path
        ``clearance.json``.
    warnings : tuple of str
    success : bool
        No collision (or collisions allowed) over a complete deployment check.
    message : str
    """

    clearance: "ClearanceResult"
    path: Path
    warnings: tuple
    success: bool
    message: str


def check_wood_clearance(structure: Structure, params: FabricationParams, out_dir, *,
                         samples: int = 51, allow_collisions: bool = False) -> WoodClearance:
    """Check that the wooden arms clear each other over the deployment; write
    ``clearance.json`` (the print process's ``scissorfab/clearance@1`` record).

    Wooden slats of one layer that overlap cannot fold past each other any more than
    printed arms can, and bolts, washers and nuts stand out of the stack the same way, so
    this is :func:`~scissorfab.fab.clearance.check_clearance` with the wood parameters
    (its z-ranges follow ``thickness`` and the screws chosen for the stack) at the times
    ``build`` checks prints at. A collision is reported, not raised.

    Raises
    ------
    FabricationError
        When an arm is bent or a parameter is invalid (nothing is written then).
    """
    import json

    from ...core.kinematics.simulate import simulate
    from ...atomic import write_text
    from ..clearance import RATIO_WARNING, check_clearance, clearance_report, sample_times
    from ..pins import plan_pins

    params.check()
    check_straight(structure)
    plan = plan_pins(structure, params)
    times = sample_times(samples)
    dep = simulate(structure, times=times)
    clearance = check_clearance(structure, params, times=times, deployment=dep, plan=plan)
    warnings = list(plan.problems)
    if params.hole_clearance > 0 and clearance.D_max / params.hole_clearance > RATIO_WARNING:
        warnings.append(f"deflection: D_max {clearance.D_max:.3g} mm is "
                        f"{clearance.D_max / params.hole_clearance:.3g} x the hole clearance "
                        f"{params.hole_clearance:g} mm (above {RATIO_WARNING:g}): the bolt "
                        "play may not absorb it")
    if not clearance.complete:
        warnings.append(f"deployment: {clearance.deployment_message}; clearance was checked "
                        f"up to t = {clearance.times[-1]:.4g} only")
    if clearance.collisions and allow_collisions:
        warnings.append(f"collisions: {len(clearance.collisions)} colliding pair(s) allowed")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = write_text(out_dir / "clearance.json",
                      json.dumps(clearance_report(clearance, params, plan, warnings),
                                 indent=1) + "\n")
    ok = not clearance.collisions or allow_collisions
    message = clearance.message if ok else f"not built: {clearance.message}"
    return WoodClearance(clearance=clearance, path=Path(path), warnings=tuple(warnings),
                         success=ok, message=message)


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
    seats, notes = None, None
    if params.layers > 2:
        seats, notes = _layer_notes(structure, params, parts)
    dxf = write_dxf(out_dir / "cutlist.dxf", pins=structure.pins, ids=structure.topology.ids,
                    parts=parts, layout=plan.layout, params=params,
                    title=f"scissorfab cut list: {name}", seats=seats)
    return [dxf, *write_cutlist(plan.groups, params, out_dir, name=name, notes=notes)]


def _layer_notes(structure: Structure, params: FabricationParams, parts: list):
    """Seats of every arm (:func:`..pins.flush_features`) and the cut list's section on
    layers and seats, one row per arm (arms of one part may differ in their seats)."""
    from ...core.model.structure import PIN_NAMES
    from ..layers import arm_layers
    from ..hardware import COUNTERSINK, NUT_POCKET, NUT_SEAT
    from ..pins import flush_features, plan_pins

    seats = flush_features(structure, plan_pins(structure, params), params)
    layer = arm_layers(structure, params.layers)
    frames = bar_frames(structure.pins)
    lines = ["", f"## Layers and seats ({params.layers} layers)", "",
             f"Layer 1 is the bottom of the stack. Seats are drawn in cutlist.dxf: "
             f"COUNTERSINK (90 deg, for an M3 countersunk head) on the engraved face, "
             f"NUT_POCKET (hex, {NUT_POCKET[0]:g} mm across flats, {NUT_POCKET[1]:g} mm deep, "
             f"for an M3 thin nut pressed in) on the back face, so every arm goes in engraved "
             f"face up. Positions are along the arm from its l end.", "",
             "| arm | part | layer | countersink at (mm) | nut pocket at (mm) |",
             "|---|---|---:|---|---|"]
    along = np.abs(frames.x - frames.x[:, :1])
    for k, ident in enumerate(structure.topology.ids):
        cells = [", ".join(f"{PIN_NAMES[i]} {along[k, i]:.2f}" for i in range(3)
                           if seats[k, i] == code) or "-" for code in (COUNTERSINK, NUT_SEAT)]
        lines.append(f"| {ident} | {parts[k]} | {layer[k] + 1} | {cells[0]} | {cells[1]} |")
    return seats, lines
