"""Joints of the two-layer build (paper §7, Fig. 11): printed pins, snap pins, M3 or M2 hardware.

Every connection becomes one joint, through the whole stack: bottom layer (z in [0, T]),
the layer gap, top layer (z in [T + g, 2T + g]). A printed joint is a pin (a head under
the bottom layer and a shaft) and a cap pressed onto the shaft above the top layer, so
the joint has a head on each side. A snap joint is one printed piece: the same head, a
shank, and a slotted tip whose barb springs out above the top layer
(:mod:`scissorfab.fab.snap`), so a joint is one push and has no cap. An M3 or M2 joint is
a socket head screw from the top, a washer on each side and a nut underneath (a lock nut
for M3; for M2, a hex nut held by threadlocker); its length comes from the stack height
(:func:`scissorfab.fab.hardware.select_hardware`, shared with the bill of materials);
every size of the hardware is in :mod:`scissorfab.fab.hardware`.

Each joint must join one top (A1) arm to one bottom (A2) arm (docs/paper-notes.md §1); the plan
reports every joint that does not, and every arm pin used by more than one joint.

Four wooden layers (:mod:`scissorfab.fab.layers`): a joint's screw runs from the upper to
the lower of its two arms, over a spacer through any layer between them. Hardware may
stand out only on the outer faces of the stack, so where a joint ends inside it the
screw is countersunk into its upper arm (ISO 10642), or a thin nut (ISO 4035) is pressed
into a hex pocket of its lower arm, which holds it while the screw is turned in until the
joint turns freely (threadlocker keeps it there). Such a screw must end inside that arm:
the longest stock length that does, cut shorter only when it would hold less than
:data:`MIN_ENGAGED` of thread.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Callable, Iterator

import manifold3d as m3d
import numpy as np

from ..core.model.structure import PIN_NAMES, Structure
from ..core.model.tolerance import TOL
from ..errors import Code, Problem
from .hardware import (COUNTERSINK, M3_HEAD, M3_LENGTHS, M3_NUT_HEIGHT, M3_THIN_NUT,
                       M3_WASHER_OD, M3_WASHER_THICKNESS, NUT_POCKET, NUT_SEAT, SCREWS,
                       SPACER_OD, select_hardware, stock_length)
from .layers import arm_layers, layer_bottoms
from .params import MM, FabricationParams
from .snap import SnapGeometry, snap_geometry, snap_print_frame
from .solids import Part, checked, circle_points, circle_segments, translation

__all__ = ["MIN_ENGAGED", "PinPlan", "plan_pins", "flush_features", "pin_solids",
           "snap_pin_solid", "joint_parts", "stacked_joints_made_by"]

MIN_ENGAGED = 1.0 * MM                # least thread of a flush screw in its thin nut
TIP_CHAMFER = 0.3 * MM                # eases the pin into the cap


@dataclass(frozen=True, slots=True)
class PinPlan:
    """The joints of a structure and the hardware that makes them.

    Attributes
    ----------
    ids : tuple of str, length C
        Joint ids ``"J001"``... in connection order.
    arms : ndarray of int, shape (C, 2)
        The two arms of every connection, in the connection's order.
    top, bottom : ndarray of int, shape (C,)
        The top-layer (A1) and bottom-layer (A2) arm of each joint; -1 when the joint
        has no arm on that layer.
    positions : ndarray, shape (C, 2)
        Joint position at t = 0: the mean of the two pins it joins (mm).
    names : tuple of str, length C
        The pins joined, for messages: ``"S01U01A1.r-S01U02A2.l"``.
    problems : tuple of Problem
        Joints that a two-layer build cannot make (``Code.JOINT``; the joint is named in
        the rule, which is the whole line).
    kind : str
        ``"printed"``, ``"snap"``, ``"m3"`` or ``"m2"``.
    zones : ndarray, shape (Z, 3)
        The z-range and radius ``(z0, z1, radius)`` of every piece of one joint in the
        two-layer assembly (shaft, heads, washers, nut), the same for every joint (mm).
    screw_length : float or None
        Standard screw length (mm), for ``"m3"`` and ``"m2"`` with two layers.
    layers : ndarray of int, shape (C, 2)
        Lower and upper layer of each joint's two arms.
    joint_zones : ndarray, shape (C, Z', 3)
        Every joint's own pieces, as ``zones`` (unused rows have zero height and radius).
    heads, nuts : tuple of str, length C
        ``"socket"`` or ``"countersunk"``, and ``"lock"``, ``"thin"`` (M3) or ``"hex"``
        (M2); both ``"printed"`` for printed pins and ``"snap"`` for snap pins.
    screw_lengths : ndarray, shape (C,)
        Each joint's screw (mm; NaN for printed pins); a flush one is cut to length.
    spacers : ndarray, shape (C,)
        Length of each joint's spacer sleeve between its two arms (mm; 0 for none).
    """

    ids: tuple
    arms: np.ndarray
    top: np.ndarray
    bottom: np.ndarray
    positions: np.ndarray
    names: tuple
    problems: tuple
    kind: str
    zones: np.ndarray
    screw_length: float | None
    layers: np.ndarray
    joint_zones: np.ndarray
    heads: tuple
    nuts: tuple
    screw_lengths: np.ndarray
    spacers: np.ndarray

    def __post_init__(self):
        for name in ("arms", "top", "bottom", "positions", "zones", "layers", "joint_zones",
                     "screw_lengths", "spacers"):
            arr = np.array(getattr(self, name), copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_joints(self) -> int:
        return len(self.ids)

    @property
    def ok(self) -> bool:
        """Whether every joint joins one top arm to one bottom arm, each pin once."""
        return not self.problems


def _zones(params: FabricationParams):
    stack = params.stack_height
    shaft = params.pin_diameter / 2
    if params.pin_kind == "printed":
        head, h = params.head_diameter / 2, params.head_height
        return np.array([[-h, 0.0, head], [0.0, stack, shaft], [stack, stack + h, head]]), None
    if params.pin_kind == "snap":
        # the barb, its seat's play and the lead-in above the top layer as one disc of
        # the barb's radius: like a cap, it must clear the other joints' tips
        g = snap_geometry(params)
        head, h = params.head_diameter / 2, params.head_height
        return np.array([[-h, 0.0, head], [0.0, stack, shaft],
                         [stack, g.tip, g.barb_radius]]), None
    hw = select_hardware(params)
    screws = SCREWS[params.pin_kind]
    w = screws.washer[2]
    nut_top = -w
    nut_bottom = nut_top - screws.nut[1]
    assert hw.screw_length is not None      # a screwed joint has a stocked screw
    tip = stack + w - hw.screw_length
    zones = [[nut_bottom, 0.0, screws.nut_radius],      # washer and nut
             [0.0, stack, shaft],
             [stack, stack + w + screws.head[1], screws.outer_radius]]
    if tip < nut_bottom:
        zones.insert(0, [tip, nut_bottom, shaft])
    return np.array(zones), float(hw.screw_length)


def plan_pins(structure: Structure, params: FabricationParams) -> PinPlan:
    """Check every joint's layers and choose its hardware."""
    params.check()
    top = structure.topology
    conn = top.connections
    arms = conn // 3
    side = top.arm_side[arms]
    ids = tuple(f"J{k + 1:03d}" for k in range(len(conn)))
    names = tuple(f"{top.ids[i // 3]}.{PIN_NAMES[i % 3]}-{top.ids[j // 3]}.{PIN_NAMES[j % 3]}"
                  for i, j in conn)
    first_top = side[:, 0] == 1
    t_arm = np.where(first_top, arms[:, 0], arms[:, 1])
    b_arm = np.where(first_top, arms[:, 1], arms[:, 0])
    mixed = side[:, 0] != side[:, 1]
    problems = []
    for k in np.flatnonzero(~mixed):
        same = "top" if side[k, 0] == 1 else "bottom"
        problems.append(Problem("", f"joint {ids[k]} ({names[k]}) joins two {same}-layer "
                                    "arms; a pin through two layers needs one top and one "
                                    "bottom arm", Code.JOINT))
    t_arm = np.where(mixed, t_arm, np.where(side[:, 0] == 1, t_arm, -1))
    b_arm = np.where(mixed, b_arm, np.where(side[:, 0] == 2, b_arm, -1))
    used, counts = np.unique(conn.reshape(-1), return_counts=True)
    for pin in used[counts > 1]:
        which = [ids[k] for k in np.flatnonzero((conn == pin).any(axis=1))]
        problems.append(Problem("", f"pin {top.ids[pin // 3]}.{PIN_NAMES[pin % 3]} is in "
                                    f"{len(which)} joints ({', '.join(which)}); a two-layer "
                                    "joint holds exactly two arms", Code.JOINT))
    flat = structure.pin_positions
    positions = (flat[conn[:, 0]] + flat[conn[:, 1]]) / 2
    zones, screw = _zones(params)
    layer = np.sort(arm_layers(structure, params.layers)[arms], axis=1)
    if params.layers == 2:
        c = len(conn)
        kind = params.pin_kind if params.pin_kind in ("printed", "snap") else None
        nut = "hex" if params.pin_kind == "m2" else "lock"
        hw = ((kind,) * c, (kind,) * c) if kind else (("socket",) * c, (nut,) * c)
        lengths = np.full(c, np.nan if screw is None else screw)
        joint = (np.broadcast_to(zones, (c,) + zones.shape), *hw, lengths, np.zeros(c))
    else:
        joint = (_stack_maker or _stacked_joints)(layer, params)
    return PinPlan(ids, arms, t_arm, b_arm, positions, names, tuple(problems),
                   params.pin_kind, zones, screw, layer, *joint)


#: What makes the joints of a stack of more than two layers (:func:`stacked_joints_made_by`);
#: None in a build: the M3 hardware of :func:`_stacked_joints`.
_stack_maker: Callable[[np.ndarray, FabricationParams], tuple] | None = None


@contextlib.contextmanager
def stacked_joints_made_by(make: Callable[[np.ndarray, FabricationParams], tuple]
                           ) -> Iterator[None]:
    """Within the block, :func:`plan_pins` makes the joints of a stack of more than two
    layers with ``make`` instead of the wooden stack's M3 hardware.

    For studies of other joints in the stack (``bench/four_layers.py``); nothing of the
    build enters this block. Not thread-safe: it holds for the whole process while the
    block runs.

    Parameters
    ----------
    make : callable
        ``make(layer, params)`` with ``layer`` the two layers of every joint (ndarray of
        int, shape (C, 2), lower first), returning the tuple ``(joint_zones, heads, nuts,
        screw_lengths, spacers)`` of :class:`PinPlan`'s attributes of those names.
    """
    global _stack_maker
    before = _stack_maker
    _stack_maker = make
    try:
        yield
    finally:
        _stack_maker = before


def _stacked_joints(layer: np.ndarray, params: FabricationParams) -> tuple:
    """Pieces and hardware of every joint of a stack of more than two layers: each joint
    spans its own two layers, standing out only where they are outer faces."""
    bottoms = layer_bottoms(params)
    t, w, top_layer = params.thickness, M3_WASHER_THICKNESS, params.layers - 1
    shaft = params.pin_diameter / 2
    outer_r = max(M3_WASHER_OD, M3_HEAD[0]) / 2
    zones, heads, nuts, lengths, spacers = [], [], [], [], []
    for la, lb in layer:
        z0, z1 = bottoms[la], bottoms[lb] + t
        grip = z1 - z0
        rows = [[z0, z1, shaft]]
        head_out, nut_out = lb == top_layer, la == 0
        if head_out:
            rows.append([z1, z1 + w + M3_HEAD[1], outer_r])
        if nut_out:
            length = stock_length(grip + (w if head_out else 0.0) + w + M3_NUT_HEIGHT)
            nut_bottom = z0 - w - M3_NUT_HEIGHT
            rows.append([nut_bottom, z0, M3_WASHER_OD / 2])
            tip = z1 + (w if head_out else 0.0) - length
            if tip < nut_bottom:
                rows.append([tip, nut_bottom, shaft])
        else:
            length = _flush_length(z1 + (w if head_out else 0.0) - z0)
        spacer = bottoms[lb] - (bottoms[la] + t) if lb > la + 1 else 0.0
        if spacer:
            rows.append([bottoms[la] + t, bottoms[lb], SPACER_OD / 2])
        zones.append(rows)
        heads.append("socket" if head_out else "countersunk")
        nuts.append("lock" if nut_out else "thin")
        lengths.append(length)
        spacers.append(spacer)
    z_n = max(len(r) for r in zones)
    table = np.zeros((len(zones), z_n, 3))
    for k, rows in enumerate(zones):
        table[k, :len(rows)] = rows
        table[k, len(rows):, :2] = rows[0][0]        # empty: no height, no radius
    return table, tuple(heads), tuple(nuts), np.array(lengths), np.array(spacers)


def flush_features(structure: Structure, plan: PinPlan,
                   params: FabricationParams) -> np.ndarray:
    """Seat machined at every arm pin for flush hardware; shape (A, 3) int.

    The seat codes of :mod:`scissorfab.fab.hardware`: :data:`NO_SEAT` (0), or
    :data:`COUNTERSINK` on the arm's top face for a countersunk head, and
    :data:`NUT_SEAT` on its bottom face: a hex pocket (:data:`NUT_POCKET`) for a thin nut.
    """
    out = np.zeros((structure.n_arms, 3), dtype=int)
    conn = structure.topology.connections
    layer = arm_layers(structure, params.layers)
    for k, (p, q) in enumerate(conn):
        upper, lower = (p, q) if layer[p // 3] > layer[q // 3] else (q, p)
        if plan.heads[k] == "countersunk":
            out[upper // 3, upper % 3] = COUNTERSINK
        if plan.nuts[k] == "thin":
            out[lower // 3, lower % 3] = NUT_SEAT
    return out


def _flush_length(reach: float) -> float:
    """Screw for a thin nut pressed into the lower arm's pocket, ``reach`` mm from where
    its length starts (under a socket head's washer, or a countersunk head's top) down to
    that arm's lower face: the longest stock length whose tip stays inside the nut's far
    face, or one cut to end there when that stock length holds too little thread."""
    far = NUT_POCKET[1] - M3_THIN_NUT[1]            # the nut's far face above the arm's face
    full = reach - far
    fits = [x for x in M3_LENGTHS if x <= full + TOL.length]
    if fits and fits[-1] - (reach - NUT_POCKET[1]) >= MIN_ENGAGED - TOL.length:
        return float(fits[-1])
    return float(full)


def _revolved(profile, radius: float) -> m3d.Manifold:
    """Solid of revolution of an (r, z) profile about the z axis."""
    n = circle_segments(radius)
    return m3d.CrossSection([np.asarray(profile, dtype=float)]).revolve(n)


def _revolve(profile, radius: float, what: str) -> m3d.Manifold:
    return checked(_revolved(profile, radius), what)


def snap_pin_solid(params: FabricationParams, g: SnapGeometry | None = None) -> m3d.Manifold:
    """The snap pin (:mod:`scissorfab.fab.snap`) in its assembly frame: axis z, head under
    z = 0, flats at x = +-flat."""
    g = g or snap_geometry(params)
    big, h = params.head_diameter / 2, params.head_height
    r, i = g.radius, g.interference
    core = _revolved([(0, -h), (big, -h), (big, 0), (r, 0), (r, g.seat), (0, g.seat)], big)
    half = _revolved([(0, g.seat), (g.hole_radius, g.seat), (g.hole_radius, g.land),
                      (g.tip_radius - i, g.tip), (0, g.tip)], g.barb_radius)
    body = core + half.translate((0, i, 0)) + half.translate((0, -i, 0))
    reach = 2 * max(big, g.barb_radius) + 1.0
    slot = m3d.Manifold.cube((2 * reach, g.slot, g.tip - g.root + 1.0)).translate(
        (-reach, -g.slot / 2, g.root))
    # a round slot bottom: a square one would start a crack where the prongs bend most
    bottom = m3d.Manifold.cylinder(2 * reach, g.slot / 2, -1.0, 32,
                                   True).rotate((0, 90, 0)).translate((0, 0, g.root))
    flats = m3d.Manifold.cube((2 * g.flat, 2 * reach, g.tip + h + 2.0)).translate(
        (-g.flat, -reach, -h - 1.0))
    return checked((body - slot - bottom) ^ flats, "snap pin")


def pin_solids(params: FabricationParams) -> dict:
    """One joint's solids in their own frames, keyed by kind, resting on z = 0.

    Printed: ``"pin"`` (head down, shaft up through the stack and the cap) and ``"cap"``
    (a ring whose bore is the nominal pin diameter: printed bores come out small, so it
    grips; a drop of glue makes it permanent). M3 and M2: ``"screw"`` (shank up, head on
    top as installed), ``"washer"`` and ``"nut"``. Snap: ``"snap"``, the one-piece pin lying
    on its side (:func:`snap_print_frame`).
    """
    stack = params.stack_height
    r = params.pin_diameter / 2
    if params.pin_kind == "snap":
        g = snap_geometry(params)
        return {"snap": snap_pin_solid(params, g).transform(snap_print_frame(g)[:3])}
    if params.pin_kind == "printed":
        big, h = params.head_diameter / 2, params.head_height
        top = h + stack + h
        c = min(TIP_CHAMFER, r / 3)
        pin = _revolve([(0, 0), (big, 0), (big, h), (r, h), (r, top - c), (r - c, top),
                        (0, top)], big, "printed pin")
        cap = _revolve([(r, 0), (big, 0), (big, h), (r, h)], big, "pin cap")
        return {"pin": pin, "cap": cap}
    hw = select_hardware(params)
    screws = SCREWS[params.pin_kind]
    head_r, head_h = screws.head[0] / 2, screws.head[1]
    inner, outer, thick = screws.washer
    length = hw.screw_length
    assert length is not None               # a screwed joint has a stocked screw
    screw = _revolve([(0, 0), (r, 0), (r, length), (head_r, length), (head_r, length + head_h),
                      (0, length + head_h)], head_r, f"{screws.name} screw")
    washer = _revolve([(inner / 2, 0), (outer / 2, 0), (outer / 2, thick), (inner / 2, thick)],
                      outer / 2, "washer")
    corner = screws.nut[0] / math.sqrt(3)
    hexagon = circle_points((0, 0), corner, n=6, start=math.pi / 6)
    bore = m3d.CrossSection([circle_points((0, 0), r, outside=True)])
    nut = checked((m3d.CrossSection([hexagon]) - bore).extrude(screws.nut[1]),
                  f"{screws.name} nut")
    return {"screw": screw, "washer": washer, "nut": nut}


def joint_parts(plan: PinPlan, params: FabricationParams) -> tuple:
    """Every joint's parts, placed in the assembly at t = 0.

    The same few solids serve every joint; only ``place`` differs.
    """
    solids = pin_solids(params)
    stack = params.stack_height
    parts = []
    if plan.kind == "snap":
        back = np.linalg.inv(snap_print_frame(snap_geometry(params)))
        return tuple(Part(ident, "snap", solids["snap"], translation(x, y) @ back)
                     for ident, (x, y) in zip(plan.ids, plan.positions))
    for ident, (x, y) in zip(plan.ids, plan.positions):
        if plan.kind == "printed":
            parts.append(Part(ident, "pin", solids["pin"],
                              translation(x, y, -params.head_height)))
            parts.append(Part(ident + "C", "cap", solids["cap"], translation(x, y, stack)))
            continue
        screws = SCREWS[plan.kind]
        w, nut_height = screws.washer[2], screws.nut[1]
        assert plan.screw_length is not None
        parts.append(Part(ident + "S", "screw", solids["screw"],
                          translation(x, y, stack + w - plan.screw_length), printed=False))
        parts.append(Part(ident + "W1", "washer", solids["washer"], translation(x, y, stack),
                          printed=False))
        parts.append(Part(ident + "W2", "washer", solids["washer"], translation(x, y, -w),
                          printed=False))
        parts.append(Part(ident + "N", "nut", solids["nut"],
                          translation(x, y, -w - nut_height), printed=False))
    return tuple(parts)
