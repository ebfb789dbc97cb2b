"""Arm solids for 3D printing, with manifold3d.

An arm is its two beams as rounded bars (the hull of the end circles, i.e. a capsule),
joined at o with the arm's bend angle, extruded to the thickness, with the pin holes at
l, o and r cut by boolean subtraction and its mark (its id, or on a short arm its part name
or a tally of its part number: :mod:`scissorfab.fab.marks`) engraved on its outer face.

Every :class:`Part` is held in its print orientation (resting on z = 0, engraved face up)
with the rigid transform ``place`` that puts it in the assembly at t = 0. A1 arms sit on
the top layer, A2 arms on the bottom one (paper §7); a bottom arm is printed upside down
so that its id faces outward too, which is why its print frame is the mirror image of
its plan view.

Polygons: outer arcs are inscribed (the printed outline lies inside the true one by at
most ``CHORD``); holes are circumscribed, so the inscribed circle of a hole polygon has the
exact hole diameter and a pin of ``pin_diameter`` turns with at least ``hole_clearance``
all round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import manifold3d as m3d
import numpy as np

from ..core.model.structure import Structure
from ..errors import Code, FabricationError, GeometryError, Problem, summary
from .cutlist import group_parts
from .marks import MIN_TEXT_HEIGHT, TEXT_STROKE, Mark, choose_mark, label_frame, mark_polygons
from .params import MM, WALL, FabricationParams

__all__ = ["CHORD", "MIN_TEXT_HEIGHT", "TEXT_STROKE", "Part", "circle_segments",
           "circle_points", "capsule_points", "arm_outline", "arm_footprint", "label_frame",
           "marked_arm", "arm_solid", "pocketed_prism", "arm_part", "build_arms",
           "check_structure", "checked", "translation", "turn_over", "unmarked_warnings"]

CHORD = 0.01 * MM            # largest gap between a true arc and its polygon
SIMPLIFY = 1e-6 * MM         # Clipper leaves vertices nanometres apart; slicers choke on them


@dataclass(frozen=True, slots=True)
class Part:
    """One solid of the build, printed or bought.

    Attributes
    ----------
    id : str
        Part id: the arm id (``"S01U03A1"``), or the joint id with a suffix for pins,
        caps and hardware (``"J007"``, ``"J007C"``, ``"J007S"``...).
    kind : str
        ``"arm"``, ``"pin"``, ``"cap"``, ``"screw"``, ``"washer"`` or ``"nut"``.
    solid : manifold3d.Manifold
        The part in its print orientation, resting on z = 0 (mm).
    place : ndarray, shape (4, 4)
        Rigid transform from the print frame to the assembly at t = 0.
    printed : bool
        Whether it goes on the build plate (hardware is bought).
    label : str
        The engraved text, or ``""`` when none was engraved.
    text_angle : float
        Direction of the text's baseline in the print frame (rad), so that a layout can
        keep it readable.
    mark : Mark or None
        How an arm is marked (:mod:`scissorfab.fab.marks`); None for other parts.
    part : str
        The arm's part name (``"P2"``), ``""`` for other parts.
    """

    id: str
    kind: str
    solid: m3d.Manifold
    place: np.ndarray
    printed: bool = True
    label: str = ""
    text_angle: float = 0.0
    mark: Mark | None = None
    part: str = ""

    def __post_init__(self):
        place = np.array(self.place, dtype=float)
        if place.shape != (4, 4):
            raise GeometryError(Problem(
                f"part {self.id}", "place must be a 4 x 4 transform", Code.VALUE))
        place.setflags(write=False)
        object.__setattr__(self, "place", place)

    @property
    def volume(self) -> float:
        """Volume of the solid (mm^3)."""
        return float(self.solid.volume())

    def placed(self) -> m3d.Manifold:
        """The solid in the assembly at t = 0."""
        return self.solid.transform(self.place[:3])


def checked(solid, what: str):
    """``solid`` if manifold3d reports no error, else raise :class:`GeometryError`."""
    status = solid.status() if isinstance(solid, m3d.Manifold) else m3d.Error.NoError
    if status != m3d.Error.NoError:
        raise GeometryError(Problem(what, f"manifold3d failed ({status.name})", Code.KERNEL))
    return solid


def translation(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    """4 x 4 homogeneous translation."""
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def turn_over(thickness: float) -> np.ndarray:
    """Turn a print-frame bottom arm over about the x axis: (x, y, z) -> (x, -y, T - z)."""
    return np.array([[1.0, 0, 0, 0], [0, -1.0, 0, 0], [0, 0, -1.0, thickness], [0, 0, 0, 1]])


def circle_segments(radius: float, *, chord: float = CHORD) -> int:
    """Polygon sides (a multiple of 4, at least 16) keeping within ``chord`` of a circle."""
    if radius <= chord:
        return 16
    n = math.pi / math.acos(1.0 - chord / radius)
    return max(16, 4 * math.ceil(n / 4))


def circle_points(centre, radius: float, *, outside: bool = False, n: int | None = None,
                  start: float = 0.0) -> np.ndarray:
    """Counter-clockwise regular polygon around a circle; shape (n, 2).

    With ``outside`` the polygon circumscribes the circle (its edges touch it), so a pin of
    that radius fits; otherwise it is inscribed.
    """
    n = n or circle_segments(radius)
    rr = radius / math.cos(math.pi / n) if outside else radius
    a = start + 2 * math.pi * np.arange(n) / n
    return np.asarray(centre, dtype=float) + rr * np.stack([np.cos(a), np.sin(a)], axis=1)


def capsule_points(a, b, radius: float) -> np.ndarray:
    """Counter-clockwise polygon of the capsule (hull of two circles) around a–b.

    The end arcs start and stop on the tangent points, so the two straight sides are
    exact and only the arcs are inscribed.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    alpha = math.atan2(d[1], d[0])
    m = circle_segments(radius) // 2
    s = np.linspace(-math.pi / 2, math.pi / 2, m + 1)
    cap_b = b + radius * np.stack([np.cos(alpha + s), np.sin(alpha + s)], axis=1)
    cap_a = a + radius * np.stack([np.cos(alpha + math.pi + s), np.sin(alpha + math.pi + s)],
                                  axis=1)
    return np.concatenate([cap_b, cap_a])


def arm_outline(pins, half_width: float) -> m3d.CrossSection:
    """Union of the two capsules o–l and o–r: the arm's outline without holes."""
    l, o, r = np.asarray(pins, dtype=float)
    return m3d.CrossSection([capsule_points(o, l, half_width),
                             capsule_points(o, r, half_width)])


def _holes(pins, params: FabricationParams) -> m3d.CrossSection:
    r = params.hole_diameter / 2
    return m3d.CrossSection([circle_points(p, r, outside=True) for p in np.asarray(pins)])


def arm_footprint(pins, params: FabricationParams) -> m3d.CrossSection:
    """Outline minus the three pin holes, in the plane of ``pins``."""
    return (arm_outline(pins, params.arm_width / 2) - _holes(pins, params)).simplify(SIMPLIFY)


def marked_arm(pins, params: FabricationParams, *, ident: str = "", part: str = "",
               what: str = "arm"):
    """The arm with holes, extruded to the thickness, its mark cut into the top (z = T).

    Parameters
    ----------
    pins : ndarray, shape (3, 2)
        l, o, r in the plane the solid is built in (mm).
    ident, part : str
        The arm's id and its part name: the mark is chosen by
        :func:`scissorfab.fab.marks.choose_mark`.

    Returns
    -------
    (manifold3d.Manifold, Mark, float)
        The solid, the mark actually cut (kind ``"none"`` when none fitted) and the
        direction it reads along (rad).
    """
    footprint = arm_footprint(pins, params)
    mark = choose_mark(pins, ident, part, params)
    polygons, angle = mark_polygons(pins, mark, params)
    if not polygons:
        return checked(footprint.extrude(params.thickness), what), mark, 0.0
    pocket = m3d.CrossSection(polygons).simplify(SIMPLIFY)
    # the mark sits between the walls of its beam's holes; on a sharply bent arm the other
    # beam's end hole can come near it too
    walls = m3d.CrossSection([circle_points(p, params.hole_diameter / 2 + WALL)
                              for p in np.asarray(pins)])
    if not (pocket - footprint).is_empty() or (pocket ^ walls).area() > CHORD ** 2:
        mark = Mark("none", reason=f"its {mark.describe()} would cross the arm's outline "
                    f"or a hole's wall")
        return checked(footprint.extrude(params.thickness), what), mark, 0.0
    solid = pocketed_prism(footprint, pocket, params.thickness, params.engrave_depth)
    return checked(solid, f"{what}: engraving"), mark, angle


def arm_solid(pins, params: FabricationParams, *, label: str = "", part: str = "",
              what: str = "arm"):
    """:func:`marked_arm` with ``label`` as the id, returning the engraved text.

    Returns
    -------
    (manifold3d.Manifold, str, float)
        The solid, the text actually engraved (``""`` when no text was: none fitted, or
        the arm carries a tally) and the direction of the mark (rad).
    """
    solid, mark, angle = marked_arm(pins, params, ident=label, part=part, what=what)
    return solid, (mark.text if mark.kind in ("id", "part") else ""), angle


def pocketed_prism(footprint: m3d.CrossSection, pocket: m3d.CrossSection, height: float,
                   depth: float) -> m3d.Manifold:
    """``footprint`` extruded to ``height`` with ``pocket`` sunk ``depth`` into its top.

    The same solid as ``footprint.extrude(height) - pocket.extrude(...)`` for a pocket
    strictly inside the footprint, but built face by face from 2D triangulations, since a
    3D boolean against text costs ten times the whole arm.
    """
    outer = [np.asarray(c, dtype=float) for c in footprint.to_polygons()]
    inner = [np.asarray(c, dtype=float) for c in pocket.to_polygons()]
    verts, tris = [], []
    offset = 0

    def rings(contours, z_low, z_high):
        nonlocal offset
        starts = []
        for c in contours:
            n = len(c)
            verts.append(np.column_stack([c, np.full(n, z_low)]))
            verts.append(np.column_stack([c, np.full(n, z_high)]))
            starts.append(offset)
            offset += 2 * n
        return starts

    def walls(contours, starts, outward: bool):
        for c, s in zip(contours, starts):
            n = len(c)
            i = np.arange(n)
            j = (i + 1) % n
            lo_i, lo_j, hi_i, hi_j = s + i, s + j, s + n + i, s + n + j
            # for a counter-clockwise ring this faces right of travel: out of the region
            quad = [np.stack([lo_i, lo_j, hi_j], 1), np.stack([lo_i, hi_j, hi_i], 1)]
            tris.extend(quad if outward else [q[:, ::-1] for q in quad])

    def cap(contours, starts, level: int, flip: bool):
        idx = np.concatenate([s + level * len(c) + np.arange(len(c))
                              for c, s in zip(contours, starts)])
        t = idx[np.asarray(m3d.triangulate(contours), dtype=np.int64)]
        tris.append(t[:, ::-1] if flip else t)

    s_out = rings(outer, 0.0, height)
    s_in = rings(inner, height - depth, height)
    walls(outer, s_out, True)
    walls(inner, s_in, False)
    cap(outer, s_out, 0, True)                          # bottom, facing down
    cap(inner, s_in, 0, False)                          # pocket floor, facing up
    top = outer + [c[::-1] for c in inner]
    top_idx = np.concatenate([s + len(c) + np.arange(len(c)) for c, s in zip(outer, s_out)]
                             + [(s + len(c) + np.arange(len(c)))[::-1]
                                for c, s in zip(inner, s_in)])
    tris.append(top_idx[np.asarray(m3d.triangulate(top), dtype=np.int64)])
    mesh = m3d.Mesh64(vert_properties=np.ascontiguousarray(np.concatenate(verts)),
                      tri_verts=np.ascontiguousarray(np.concatenate(tris), dtype=np.uint64))
    return m3d.Manifold(mesh)


def arm_part(structure: Structure, k: int, params: FabricationParams, *,
             part: str = "") -> Part:
    """Arm ``k`` as a printable part, with its placement in the assembly at t = 0.

    ``part`` is its part name, engraved (or counted in a tally) when its id does not fit.
    """
    top = structure.topology
    ident = top.ids[k]
    pins = structure.pins[k]
    if top.arm_side[k] == 1:
        place = translation(z=params.thickness + params.layer_gap)
    else:
        # built mirrored and turned over in place: the engraved face ends up underneath
        pins = pins * np.array([1.0, -1.0])
        place = turn_over(params.thickness)
    solid, mark, angle = marked_arm(pins, params, ident=ident, part=part, what=f"arm {ident}")
    text = mark.text if mark.kind in ("id", "part") else ""
    return Part(ident, "arm", solid, place, True, text, angle, mark, part)


def check_structure(structure: Structure, params: FabricationParams) -> FabricationParams:
    """Raise :class:`FabricationError` when the arms cannot be made with ``params``."""
    params.check()
    problems = [p.restated(key=f"fabrication.{p.key}")
                for p in params.beam_problems(structure.beam_lengths, structure.topology.ids)]
    if problems:
        raise FabricationError(summary(problems), problems)
    return params


def build_arms(structure: Structure, params: FabricationParams) -> tuple:
    """Every arm as a :class:`Part`, in arm order."""
    check_structure(structure, params)
    groups = group_parts(structure)     # the bill of materials' parts, at its tolerance
    return tuple(arm_part(structure, k, params, part=groups.parts[g].name)
                 for k, g in enumerate(groups.part_of))


def unmarked_warnings(arms) -> list:
    """One warning naming the arms of ``arms`` (:class:`Part`) that carry no mark, and why."""
    blank = [p for p in arms if p.mark is not None and not p.mark.marked]
    if not blank:
        return []
    reasons: dict = {}
    for p in blank:
        reasons.setdefault(p.mark.reason, []).append(f"{p.id} {p.part}".strip())
    said = "; ".join(f"{', '.join(ids[:3])}{'...' if len(ids) > 3 else ''}: {reason}"
                     for reason, ids in list(reasons.items())[:3])
    if len(reasons) > 3:
        said += f"; and {len(reasons) - 3} more reasons"
    return [f"marking: {len(blank)} arm(s) carry neither their id nor a part mark ({said})"]
