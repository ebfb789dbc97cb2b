"""``assembly.step``: the structure at t = 0 as B-rep solids, one named solid per part.

build123d (OpenCASCADE) costs about 2 s and 400 MB to import (docs/paper-notes.md), so it is
imported here only, inside :func:`write_step`. Arm outlines are exact lines and arcs, and the pin
holes exact circles of ``hole_diameter``; the engraved ids are left to the mesh files.
The file carries no pcurves (readers rebuild them), which makes it a third faster to write.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from ...atomic import atomic_path, source_date
from ...core.model.geometry import cross2, perp
from ...core.model.structure import Structure
from ...errors import Code, GeometryError, Problem
from ..hardware import SCREWS
from ..params import FabricationParams
from ..pins import PinPlan
from ..snap import snap_geometry

__all__ = ["arm_outline_edges", "write_step"]


def _unit(v):
    return v / np.hypot(*v)


def arm_outline_edges(pins, half_width: float):
    """The arm outline as exact pieces, when it has the plain shape; else None.

    Plain shape: two end caps, one outer arc at o and one inner corner where the inner
    sides of the beams meet, which holds unless the arm is bent so sharply that an end
    cap reaches the other beam.

    Returns
    -------
    list of tuple or None
        ``("line", p, q)`` and ``("arc", p, mid, q)`` pieces (points (2,)), in order
        around the outline.
    """
    l, o, r = (np.asarray(p, dtype=float) for p in pins)
    h = float(half_width)
    d1, d2 = _unit(l - o), _unit(r - o)
    b1, b2 = np.hypot(*(l - o)), np.hypot(*(r - o))
    cross = cross2(d1, d2)
    turn = math.pi - math.atan2(abs(cross), float(d1 @ d2))   # pi - phi
    if h * turn < 1e-6:                     # straight: one slot from l to r
        n = perp(_unit(r - l))
        return [("line", l + h * n, r + h * n), ("arc", r + h * n, r + h * _unit(r - l), r - h * n),
                ("line", r - h * n, l - h * n), ("arc", l - h * n, l - h * _unit(r - l), l + h * n)]
    s = 1.0 if cross > 0 else -1.0
    n1, n2 = s * perp(d1), -s * perp(d2)  # towards the inside of the bend
    q = o + h * (n1 + n2) / (1.0 + n1 @ n2)
    if (q - o) @ d1 >= b1 or (q - o) @ d2 >= b2:
        return None
    for p, a, b in ((l, o, r), (r, o, l)):
        t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        if np.hypot(*(p - a - t * (b - a))) < 2 * h:
            return None
    m = _unit(n1 + n2)
    return [("line", q, l + h * n1), ("arc", l + h * n1, l + h * d1, l - h * n1),
            ("line", l - h * n1, o - h * n1), ("arc", o - h * n1, o - h * m, o - h * n2),
            ("line", o - h * n2, r - h * n2), ("arc", r - h * n2, r + h * d2, r + h * n2),
            ("line", r + h * n2, q)]


def _arm_face(bd, pins, params: FabricationParams):
    h = params.arm_width / 2
    pieces = arm_outline_edges(pins, h)

    def v(p):
        return bd.Vector(float(p[0]), float(p[1]), 0.0)

    if pieces is not None:
        edges = [bd.Edge.make_line(v(p[1]), v(p[2])) if p[0] == "line"
                 else bd.Edge.make_three_point_arc(v(p[1]), v(p[2]), v(p[3])) for p in pieces]
        outline = bd.Wire(edges)
    else:                                   # sharply bent: unite the two slots
        outline = None
        for end in (pins[0], pins[2]):
            d = end - pins[1]
            c = (end + pins[1]) / 2
            slot = (bd.Pos(float(c[0]), float(c[1]))
                    * bd.Rot(0, 0, math.degrees(math.atan2(d[1], d[0])))
                    * bd.SlotCenterToCenter(float(np.hypot(*d)), 2 * h))
            outline = slot if outline is None else outline + slot
        if len(outline.faces()) != 1:
            raise GeometryError(Problem(
                "step", "the two beams of a sharply bent arm did not unite", Code.KERNEL))
        outline = outline.faces()[0].outer_wire()
    r = params.hole_diameter / 2
    holes = [bd.Wire([bd.Edge.make_circle(r, bd.Plane.XY.move(bd.Location((float(p[0]),
                                                                            float(p[1]), 0.0))))])
             for p in pins]
    return bd.Face(outline, holes)


def _joint_solids(bd, params: FabricationParams, plan: PinPlan) -> dict:
    def cyl(radius, z0, z1):
        return bd.Solid.make_cylinder(radius, z1 - z0, bd.Plane.XY.offset(z0))

    stack, r = params.stack_height, params.pin_diameter / 2
    if plan.kind == "printed":
        big, h = params.head_diameter / 2, params.head_height
        pin = cyl(big, -h, 0.0).fuse(cyl(r, 0.0, stack + h)).clean()
        cap = cyl(big, stack, stack + h).cut(cyl(r, stack, stack + h))
        return {"": pin, "C": cap}
    if plan.kind == "snap":
        return {"": _snap_solid(bd, params)}
    screws = SCREWS[plan.kind]
    (inner, outer, w), (flats, nut_h) = screws.washer, screws.nut
    assert plan.screw_length is not None    # two layers: one stocked screw length
    low = stack + w - plan.screw_length
    screw = cyl(r, low, stack + w).fuse(cyl(screws.head[0] / 2, stack + w,
                                            stack + w + screws.head[1])).clean()
    washer = cyl(outer / 2, 0.0, w).cut(cyl(inner / 2, 0.0, w))
    hexagon = bd.RegularPolygon(flats / math.sqrt(3), 6)
    nut = (bd.Solid.extrude(hexagon.faces()[0], (0, 0, nut_h))
           .cut(cyl(r, 0.0, nut_h)).moved(bd.Location((0, 0, -w - nut_h))))
    return {"S": screw, "W1": washer.moved(bd.Location((0, 0, stack))),
            "W2": washer.moved(bd.Location((0, 0, -w))), "N": nut}


def _snap_solid(bd, params: FabricationParams):
    """The snap pin of :func:`scissorfab.fab.snap.snap_pin_solid` as exact B-rep: the same
    cylinders, cones, slot and flats."""
    g = snap_geometry(params)
    big, h, i = params.head_diameter / 2, params.head_height, g.interference

    def cyl(radius, z0, z1):
        return bd.Solid.make_cylinder(radius, z1 - z0, bd.Plane.XY.offset(z0))

    core = cyl(big, -h, 0.0).fuse(cyl(g.radius, 0.0, g.seat))
    half = cyl(g.hole_radius, g.seat, g.land).fuse(
        bd.Solid.make_cone(g.hole_radius, g.tip_radius - i, g.tip - g.land,
                           bd.Plane.XY.offset(g.land)))
    body = core.fuse(half.moved(bd.Location((0, i, 0)))).fuse(half.moved(bd.Location((0, -i, 0))))
    reach = 2 * max(big, g.barb_radius) + 1.0
    slot = bd.Solid.make_box(2 * reach, g.slot, g.tip - g.root + 1.0,
                             bd.Plane.XY.offset(g.root)).moved(
        bd.Location((-reach, -g.slot / 2, 0)))
    bottom = bd.Solid.make_cylinder(g.slot / 2, 2 * reach, bd.Plane.YZ.offset(-reach)).moved(
        bd.Location((0, 0, g.root)))
    flats = bd.Solid.make_box(2 * g.flat, 2 * reach, g.tip + h + 2.0,
                              bd.Plane.XY.offset(-h - 1.0)).moved(bd.Location((-g.flat, -reach, 0)))
    out = body.cut(slot).cut(bottom).intersect(flats)
    out = list(out) if isinstance(out, list) else [out]      # a ShapeList in build123d 0.13
    if len(out) != 1:
        raise GeometryError(Problem(
            "step", f"the snap pin came out as {len(out)} solids", Code.KERNEL))
    return out[0].clean()


def write_step(structure: Structure, params: FabricationParams, plan: PinPlan, path) -> Path:
    """Write the assembly at t = 0 to ``path`` as STEP (AP214, millimetres).

    Top-layer (A1) arms occupy z in [T + g, 2T + g], bottom ones [0, T]; every joint's
    pin (and cap), snap pin, or screw, washers and nut goes through both, as in
    ``assembly.stl``.
    """
    import build123d as bd

    t, g = params.thickness, params.layer_gap
    top = structure.topology
    solids = []
    for k in range(structure.n_arms):
        face = _arm_face(bd, structure.pins[k], params)
        z = t + g if top.arm_side[k] == 1 else 0.0
        solid = bd.Solid.extrude(face, (0, 0, t)).moved(bd.Location((0, 0, z)))
        solid.label = top.ids[k]
        solids.append(solid)
    kinds = _joint_solids(bd, params, plan)
    bad = [s.label for s in solids if not s.is_valid]
    bad += [f"joint part {k or 'pin'}" for k, s in kinds.items() if not s.is_valid]
    if bad:
        raise GeometryError(Problem(
            "step", f"OpenCASCADE built invalid solids for {', '.join(bad[:5])}", Code.KERNEL))
    for ident, (x, y) in zip(plan.ids, plan.positions):
        for suffix, shape in kinds.items():
            # a copy of its own: instances of one shape would share one name in the file
            placed = copy.deepcopy(shape).moved(bd.Location((float(x), float(y), 0.0)))
            placed.label = ident + suffix
            solids.append(placed)
    with atomic_path(path) as tmp:
        if not bd.export_step(bd.Compound(children=solids), str(tmp), unit=bd.Unit.MM,
                              write_pcurves=False, timestamp=_timestamp()):
            raise GeometryError(Problem("step", f"OpenCASCADE could not write {path}", Code.KERNEL))
    return Path(path)


def _timestamp() -> str | None:
    """The header's time: ``SOURCE_DATE_EPOCH`` when set (reproducible-builds.org), so that
    a build can be repeated byte for byte; else None, the time of writing."""
    epoch = source_date()
    return None if epoch is None else epoch.strftime("%Y-%m-%dT%H:%M:%S")
