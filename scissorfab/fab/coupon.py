"""Clearance calibration coupon: print once to choose ``hole_clearance`` for a printer.

A short straight arm piece, as wide and thick as the arms, with holes whose clearance per
side steps by 0.05 mm around the chosen one, each hole's clearance engraved beside it,
plus one printed pin (and its cap) of the chosen pin diameter, printed in the same
orientation as the real parts (docs/paper-notes.md). The tightest hole in which the pin turns freely
gives the clearance to use.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import manifold3d as m3d
import numpy as np

from ..errors import FabricationError
from .font import CELL_HEIGHT, text_polygons, text_width
from .layout import lay_out
from .mesh_export import threemf_bytes, to_trimesh
from .params import MM, WALL, FabricationParams
from .pins import pin_solids
from .solids import (SIMPLIFY, TEXT_STROKE, Part, capsule_points, checked, circle_points,
                     pocketed_prism, translation)

__all__ = ["COUPON_STEP", "CouponResult", "coupon_clearances", "coupon_parts", "write_coupon"]

COUPON_STEP = 0.05 * MM
TEXT_HEIGHT = 2.5 * MM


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
        raise FabricationError(f"steps: must be a whole number from 2 to 12, got {steps!r}")
    if not step > 0:
        raise FabricationError(f"step: must be a positive number of mm, got {step!r}")
    values = clearance + step * (np.arange(steps) - steps // 2)
    return np.round(values - min(values[0], 0.0), 9)


def coupon_parts(params: FabricationParams, *, steps: int = 5,
                 step: float = COUPON_STEP) -> tuple:
    """The coupon bar, one pin and its cap, in print orientation."""
    params = replace(params, pin_kind="printed").check()
    clear = coupon_clearances(params.hole_clearance, steps=steps, step=step)
    radii = params.pin_diameter / 2 + clear
    half = params.arm_width / 2
    height = min(TEXT_HEIGHT, params.arm_width - 2 * WALL - TEXT_STROKE)
    if height <= 0:
        raise FabricationError(f"fabrication.arm_width: {params.arm_width:g} mm leaves no room "
                               f"for the coupon's engraved clearances")
    labels = [f"{c:.2f}" for c in clear]
    text_len = text_width(4) * height / CELL_HEIGHT + TEXT_STROKE
    r_max = float(radii.max())
    # each hole, then its label: one pitch per hole, walls between; the first hole sits in
    # the rounded end like an arm's end hole
    pitch = 2 * r_max + 2 * WALL + text_len
    xs = pitch * np.arange(steps)
    if half < r_max + WALL:
        raise FabricationError(f"fabrication.arm_width: {params.arm_width:g} mm is too narrow "
                               f"for the coupon's largest hole ({2 * r_max:g} mm) and its walls")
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
        raise FabricationError("fabrication.arm_width: the coupon's labels do not fit on it")
    solid = checked(pocketed_prism(footprint, text, params.thickness,
                                   max(params.engrave_depth, 0.2 * MM)), "coupon")
    joint = pin_solids(params)
    return (Part("coupon", "arm", solid, translation(), True, " ".join(labels)),
            Part("pin", "pin", joint["pin"], translation()),
            Part("cap", "cap", joint["cap"], translation()))


def write_coupon(params: FabricationParams, out_dir, *, steps: int = 5,
                 step: float = COUPON_STEP) -> CouponResult:
    """Write ``coupon.3mf`` (one named object per part) and ``coupon.stl``."""
    import trimesh

    from ..io.atomic import write_bytes
    from .slicer import project_config

    parts = coupon_parts(params, steps=steps, step=step)
    layout = lay_out([np.asarray(p.solid.to_mesh64().vert_properties)[:, :2] for p in parts],
                     [p.id for p in parts], plate=params.plate, spacing=params.spacing)
    if layout.n_plates != 1:
        raise FabricationError("fabrication.plate: the coupon does not fit on one plate")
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
                         trimesh.util.concatenate(meshes).export(file_type="stl")))
    clear = coupon_clearances(params.hole_clearance, steps=steps, step=step)
    return CouponResult(files, tuple(float(c) for c in clear),
                        tuple(float(params.pin_diameter + 2 * c) for c in clear),
                        tuple(p.id for p in parts))
