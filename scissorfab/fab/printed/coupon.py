"""Clearance calibration coupon: print once to choose ``hole_clearance`` for a printer.

A short straight arm piece, as wide and thick as the arms, with holes whose clearance per
side steps by 0.05 mm around the chosen one, each hole's clearance engraved beside it,
plus one printed pin (and its cap) of the chosen pin diameter, printed in the same
orientation as the real parts (docs/paper-notes.md). The tightest hole in which the pin turns freely
gives the clearance to use.

With ``pin_kind = "snap"`` the coupon is two such bars, to stack like the two layers of the
build, and one snap pin per hole, sized for that hole's clearance (its barb stands
``SNAP_INTERFERENCE`` over that hole) and lying on its side like the build's. A pin's head
carries its hole's number, counted from the tightest, in notches across its underside
(:data:`NOTCH`), since pins 0.05 mm apart look alike. The tightest pair in which the pin
snaps home through both bars and turns freely gives the clearance to use (stacked without
the build's layer gap, a coupon pin has that much more axial play, which does not change
how it snaps or turns).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import manifold3d as m3d
import numpy as np

from ...errors import Code, FabricationError, Problem
from ..font import CELL_HEIGHT, text_polygons, text_width
from .layout import lay_out
from .mesh_export import threemf_bytes, to_trimesh
from ..params import MM, WALL, FabricationParams
from ..pins import pin_solids, snap_pin_solid
from ..snap import snap_geometry, snap_print_frame
from ..solids import (SIMPLIFY, TEXT_STROKE, Part, capsule_points, checked, circle_points,
                     pocketed_prism, translation)

__all__ = ["COUPON_STEP", "NOTCH", "CouponResult", "coupon_clearances", "coupon_parts",
           "snap_coupon_pins", "write_coupon"]

COUPON_STEP = 0.05 * MM
TEXT_HEIGHT = 2.5 * MM
#: A snap pin's notches: width and pitch across the head (wider than a 0.4 mm line, so
#: that a slicer keeps them), and depth (at most a third of the head).
NOTCH = (0.5 * MM, 1.0 * MM, 0.4 * MM)


@dataclass(frozen=True, slots=True)
class CouponResult:
    """The coupon's files and what it tests.

    Attributes
    ----------
    files : tuple of Path
        ``coupon.3mf`` and ``coupon.stl``.
    clearances : tuple of float
        Clearance per side of each hole, in order along the bar (mm).
    hole_diameters : tuple of float
    parts : tuple of str
        Ids of the printed parts.
    """

    files: tuple
    clearances: tuple
    hole_diameters: tuple
    parts: tuple


def coupon_clearances(clearance: float, *, steps: int = 5,
                      step: float = COUPON_STEP) -> np.ndarray:
    """``steps`` clearances ``step`` apart centred on ``clearance``, none below zero."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 2 <= steps <= 12:
        raise FabricationError(Problem(
            "steps", f"must be a whole number from 2 to 12, got {steps!r}", Code.VALUE))
    if not step > 0:
        raise FabricationError(Problem(
            "step", f"must be a positive number of mm, got {step!r}", Code.VALUE))
    values = clearance + step * (np.arange(steps) - steps // 2)
    return np.round(values - min(values[0], 0.0), 9)


def coupon_parts(params: FabricationParams, *, steps: int = 5,
                 step: float = COUPON_STEP) -> tuple:
    """The coupon bar, one pin and its cap, in print orientation; for snap pins, two bars
    and one snap pin per hole (:func:`snap_coupon_pins`)."""
    snap = params.pin_kind == "snap"
    params = (params if snap else replace(params, pin_kind="printed")).check()
    clear = coupon_clearances(params.hole_clearance, steps=steps, step=step)
    radii = params.pin_diameter / 2 + clear
    half = params.arm_width / 2
    height = min(TEXT_HEIGHT, params.arm_width - 2 * WALL - TEXT_STROKE)
    if height <= 0:
        raise FabricationError(Problem(
            "fabrication.arm_width", f"{params.arm_width:g} mm leaves no room "
                                     f"for the coupon's engraved clearances", Code.VALUE))
    labels = [f"{c:.2f}" for c in clear]
    text_len = text_width(4) * height / CELL_HEIGHT + TEXT_STROKE
    r_max = float(radii.max())
    # each hole, then its label: one pitch per hole, walls between; the first hole sits in
    # the rounded end like an arm's end hole
    pitch = 2 * r_max + 2 * WALL + text_len
    xs = pitch * np.arange(steps)
    if half < r_max + WALL:
        raise FabricationError(Problem(
            "fabrication.arm_width", f"{params.arm_width:g} mm is too narrow for the coupon's "
                                     f"largest hole ({2 * r_max:g} mm) and its walls", Code.VALUE))
    length = float(xs[-1] + r_max + 2 * WALL + text_len)
    bar = m3d.CrossSection([capsule_points((0.0, 0.0), (length, 0.0), half)])
    holes = m3d.CrossSection([circle_points((x, 0.0), r, outside=True)
                              for x, r in zip(xs, radii)])
    rects = np.concatenate([text_polygons(s, height=height, stroke=TEXT_STROKE,
                                          centre=(x + r_max + WALL + text_len / 2, 0.0))
                            for s, x in zip(labels, xs)])
    text = m3d.CrossSection(list(rects)).simplify(SIMPLIFY)
    footprint = (bar - holes).simplify(SIMPLIFY)
    if not (text - footprint).is_empty():
        raise FabricationError(Problem(
            "fabrication.arm_width", "the coupon's labels do not fit on it", Code.VALUE))
    solid = checked(pocketed_prism(footprint, text, params.thickness,
                                   max(params.engrave_depth, 0.2 * MM)), "coupon")
    bar = Part("coupon", "arm", solid, translation(), True, " ".join(labels))
    if snap:
        return (bar, Part("coupon-2", "arm", solid, translation(), True, " ".join(labels)),
                *snap_coupon_pins(params, clear))
    joint = pin_solids(params)
    return (bar, Part("pin", "pin", joint["pin"], translation()),
            Part("cap", "cap", joint["cap"], translation()))


def snap_coupon_pins(params: FabricationParams, clearances) -> tuple:
    """One snap pin per clearance, each sized for a hole of that clearance, its head
    notched once per hole counted from the first; parts ``"snap-0.25"``...

    Raises
    ------
    FabricationError
        When the head is too narrow for the last pin's notches.
    """
    width, pitch, depth = NOTCH
    h = params.head_height
    depth = min(depth, h / 3)
    room = int((params.head_diameter - 2 * width) // pitch) + 1
    if len(clearances) > room:
        raise FabricationError(Problem(
            "steps", "a snap-pin coupon notches each pin's head with its "
                     f"hole's number; a {params.head_diameter:g} mm head holds "
                     f"{room}, got {len(clearances)} holes", Code.VALUE))
    parts = []
    for k, c in enumerate(clearances):
        sized = replace(params, hole_clearance=float(c))
        g = snap_geometry(sized)
        reach = params.head_diameter
        notches = [m3d.Manifold.cube((2 * reach, width, depth + 1.0)).translate(
            (-reach, (j - k / 2) * pitch - width / 2, -h - 1.0)) for j in range(k + 1)]
        pin = checked(snap_pin_solid(sized, g) - m3d.Manifold.batch_boolean(
            notches, m3d.OpType.Add), f"coupon snap pin {k + 1}")
        frame = snap_print_frame(g)
        parts.append(Part(f"snap-{c:.2f}", "snap", pin.transform(frame[:3]), translation()))
    return tuple(parts)


def write_coupon(params: FabricationParams, out_dir, *, steps: int = 5,
                 step: float = COUPON_STEP) -> CouponResult:
    """Write ``coupon.3mf`` (one named object per part) and ``coupon.stl``."""
    import trimesh

    from ...atomic import write_bytes
    from .slicer import project_config

    parts = coupon_parts(params, steps=steps, step=step)
    layout = lay_out([np.asarray(p.solid.to_mesh64().vert_properties)[:, :2] for p in parts],
                     [p.id for p in parts], plate=params.plate, spacing=params.spacing)
    if layout.n_plates != 1:
        raise FabricationError(Problem(
            "fabrication.plate", "the coupon does not fit on one plate", Code.PART_FIT))
    scene = trimesh.Scene()
    meshes = []
    for k, p in enumerate(parts):
        mesh = to_trimesh(p.solid, layout.transforms[k], what=p.id)
        scene.add_geometry(mesh, geom_name=p.id, node_name=p.id)
        meshes.append(mesh)
    out_dir = Path(out_dir)
    files = (write_bytes(out_dir / "coupon.3mf",
                         threemf_bytes(scene, config=project_config(params))),
             write_bytes(out_dir / "coupon.stl",
                         trimesh.util.concatenate(meshes).export(None, file_type="stl")))
    clear = coupon_clearances(params.hole_clearance, steps=steps, step=step)
    return CouponResult(files, tuple(float(c) for c in clear),
                        tuple(float(params.pin_diameter + 2 * c) for c in clear),
                        tuple(p.id for p in parts))
