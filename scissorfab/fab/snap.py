"""One-piece printed snap-fit pins (``pin_kind = "snap"``): one push per joint, no cap.

In the assembly frame of one joint (z up, the bottom layer's underside at z = 0), a snap pin
is:

- a head under the bottom layer, ``head_diameter`` x ``head_height``, as a printed pin's;
- a shank of ``pin_diameter`` through the stack, up to the barb's seat ``SNAP_PLAY`` above
  the top layer;
- a tip split by a slot into two prongs, each carrying half a barb: a short land
  (:data:`SNAP_LAND`) and a lead-in cone (:data:`SNAP_LEAD_IN`) down to a tip narrower
  than the shank.

Each half-barb is a circle of the *hole's* radius moved out from the axis by the
interference: pushed through, the two prongs close by the interference each and the two
halves make up exactly the hole's circle, whatever the angle round the pin; let go above
the top layer, they spring back and their seats overlap the hole's rim by the
interference.

The pin is printed lying on its side with two flats ``SNAP_FLAT`` deep (one on the bed), the
slot standing upright: the prongs then bend within the printed layers, along the
extrusion lines, where PLA is several times stronger than across layers (a pin printed
upright breaks its prongs off at a layer line), and the slot is an open gap between two
walls instead of a bridge. The flats cut the head and the barb to ``2 x flat`` across in
that direction: both hold the arms by lips on the two sides where the prongs are, which
is where a split barb holds anyway; and across the flats the shank has ``SNAP_FLAT`` more
play in its hole than along the slot.

This module sizes the pin and checks that it works (pure arithmetic, which the fabrication
parameters check with); :func:`scissorfab.fab.pins.snap_pin_solid` builds its solid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

from ..errors import FabricationError, Problem
from .sizes import FIT, MM, WALL

if TYPE_CHECKING:
    from .params import FabricationParams

__all__ = ["SNAP_INTERFERENCE", "SNAP_SLOT_MIN", "SNAP_SLOT_SPARE", "SNAP_PLAY", "SNAP_LAND",
           "SNAP_LEAD_IN", "SNAP_TIP_INSET", "SNAP_FLAT", "SNAP_STRAIN", "SNAP_STRAIN_MAX",
           "SNAP_WALL_MAX", "SNAP_MIN_DIAMETER", "SnapGeometry", "snap_slot", "snap_problems",
           "snap_geometry", "snap_print_frame"]

#: Barb over the hole, per side. At least 0.3 mm: an FDM hole and barb are each off by
#: about 0.1 mm, and less would leave a lip that a printed hole's rounded rim slips
#: over. At most 0.5 mm: the prongs must bend that far each, and more asks for a bending
#: strain PLA does not take (:data:`SNAP_STRAIN`) within a stack a few mm high.
SNAP_INTERFERENCE = 0.4 * MM
#: Least slot: two 0.4 mm extrusion widths; a narrower gap is closed by the slicer's
#: perimeters or fused by ooze.
SNAP_SLOT_MIN = 0.8 * MM
#: The slot must close by twice the interference while the barb passes the hole, with room
#: to spare: a printed slot comes out about 0.1 mm narrower than drawn.
SNAP_SLOT_SPARE = 0.2 * MM
#: Axial play between the top layer's upper face and the barb's seat: arms print up to
#: 0.1 mm thick and the layer gap is not held; without play the barb clamps the stack
#: and the joint does not turn freely.
SNAP_PLAY = 0.2 * MM
#: Straight land of the barb above its seat: the lip is then more than one extrusion
#: width of solid plastic (lying on its side, along the layers), not a cone's edge that
#: shears off.
SNAP_LAND = 0.5 * MM
#: Half-angle of the lead-in cone from the axis (degrees): the wedge turns the push into the
#: prongs' closing force; 30 degrees with PLA on PLA friction (about 0.3) pushes in with
#: a thumb; steeper needs more force, shallower a longer tip.
SNAP_LEAD_IN = 30.0
#: The tip's radius under the shank's: the tip enters the hole without aiming.
SNAP_TIP_INSET = 0.3 * MM
#: Depth of each flat: one 0.2 mm layer, so a 3 mm pin stands on a 1.5 mm wide first layer
#: (nearly four lines) and the overhang above it is that one layer. Across the flats the
#: pin has this much more play in its hole than ``hole_clearance``: deeper flats print
#: more easily but make a sloppier joint.
SNAP_FLAT = 0.2 * MM
#: Bending strain of the prongs that sets their length: a one-time snap in PLA, which breaks
#: at 3-5 % along its layers (snap-fit design guides for brittle plastics use ~2 %).
SNAP_STRAIN = 0.02
#: Most strain allowed where the arms are too thin for prongs of the length above: about
#: 70 % of PLA's strain at yield, the usual bound for a snap made once.
SNAP_STRAIN_MAX = 0.03
#: Thickest prong wall: a thicker one (a thick pin) is too stiff to close by the
#: interference over a few mm, so the slot widens instead.
SNAP_WALL_MAX = 1.2 * MM


@dataclass(frozen=True, slots=True)
class SnapGeometry:
    """Sizes of a snap pin in its assembly frame (z = 0 under the bottom layer; mm).

    Attributes
    ----------
    radius, hole_radius, barb_radius : float
        The shank, the hole it goes through, and the barb (``hole_radius`` +
        ``interference``).
    interference : float
        Barb over the hole, per side.
    slot, wall : float
        Width of the slot, and the prong's wall from the slot to the shank's surface.
    flat : float
        Half the pin's width across the flats.
    seat, land, tip : float
        Heights of the barb's seat (``SNAP_PLAY`` above the stack), the top of its land,
        and the tip.
    tip_radius : float
        Outer radius of the tip, uncompressed.
    root : float
        Height of the slot's rounded bottom.
    strain : float
        Bending strain of a prong closed by ``interference`` (a cantilever from ``root``
        loaded at the middle of the land).
    """

    radius: float
    hole_radius: float
    barb_radius: float
    interference: float
    slot: float
    wall: float
    flat: float
    seat: float
    land: float
    tip: float
    tip_radius: float
    root: float
    strain: float


def snap_slot(pin_diameter: float | None = None,
              interference: float = SNAP_INTERFERENCE) -> float:
    """Slot width (mm): the prongs close by twice ``interference`` without meeting, and a
    thick pin gets a wider slot so that its prongs stay :data:`SNAP_WALL_MAX` thin."""
    least = max(SNAP_SLOT_MIN, 2 * interference + SNAP_SLOT_SPARE)
    if pin_diameter is None:
        return least
    return max(least, pin_diameter - 2 * SNAP_WALL_MAX)


#: Least ``pin_diameter`` of a snap pin: the least slot and a :data:`~.params.WALL` each side.
SNAP_MIN_DIAMETER = snap_slot() + 2 * WALL


def _size(params: FabricationParams) -> SnapGeometry:
    i = SNAP_INTERFERENCE
    r = params.pin_diameter / 2
    slot = snap_slot(params.pin_diameter, i)
    wall = r - slot / 2
    r_h = params.hole_diameter / 2
    seat = params.stack_height + SNAP_PLAY
    land = seat + SNAP_LAND
    tip_radius = r - SNAP_TIP_INSET
    tip = land + (r_h + i - tip_radius) / math.tan(math.radians(SNAP_LEAD_IN))
    # long enough to close by i at SNAP_STRAIN (eps = 3 i t / (2 L^2), t the wall, a
    # cantilever loaded at the middle of the land), but no lower than the middle of the
    # bottom arm: the lower half of that arm bears on a whole shank
    load = (seat + land) / 2
    length = math.sqrt(3 * i * max(wall, 0.0) / (2 * SNAP_STRAIN))
    root = max(load - length, params.thickness / 2)
    strain = 3 * i * wall / (2 * (load - root) ** 2)
    return SnapGeometry(radius=r, hole_radius=r_h, barb_radius=r_h + i, interference=i,
                        slot=slot, wall=wall, flat=r - SNAP_FLAT, seat=seat, land=land,
                        tip=tip, tip_radius=tip_radius, root=root, strain=strain)


def snap_problems(params: FabricationParams) -> list:
    """Why a snap pin of these (otherwise valid) parameters would not work, as
    :meth:`~.params.FabricationParams.problems` problems (``key: rule``)."""
    if params.pin_diameter + FIT < SNAP_MIN_DIAMETER:
        return [Problem("pin_diameter", f"a snap pin (fabrication.pin_kind \"snap\") of "
                f"{params.pin_diameter:g} mm leaves prongs thinner than {WALL:g} mm beside "
                f"its {snap_slot():g} mm slot; use a pin_diameter of at least "
                f"{SNAP_MIN_DIAMETER:g}")]
    g = _size(params)
    if g.strain <= SNAP_STRAIN_MAX:
        return []
    # the prongs reach from the middle of the bottom arm to the middle of the land:
    # 3 i t / (2 L^2) <= max with L = 1.5 T + gap + play + land / 2
    need = math.sqrt(3 * g.interference * g.wall / (2 * SNAP_STRAIN_MAX))
    least = (need - params.layer_gap - SNAP_PLAY - SNAP_LAND / 2) / 1.5
    return [Problem("thickness", f"snap pins (fabrication.pin_kind \"snap\") through "
            f"{params.thickness:g} mm arms have prongs {g.seat + SNAP_LAND / 2 - g.root:.2g} "
            f"mm long that bend {g.strain:.1%} to snap, more than the {SNAP_STRAIN_MAX:.0%} "
            f"PLA takes; use a thickness of at least {math.ceil(least * 10) / 10:g} mm, or "
            f"pin_kind \"printed\"")]


def snap_geometry(params: FabricationParams) -> SnapGeometry:
    """Size a snap pin from the fabrication parameters (any ``pin_kind``).

    Raises
    ------
    FabricationError
        When the pin would not work (:func:`snap_problems`): ``pin_diameter`` below
        :data:`SNAP_MIN_DIAMETER`, or arms too thin for prongs that bend far enough.
    """
    p = snap_problems(params)
    if p:
        raise FabricationError(p[0].restated(key=f"fabrication.{p[0].key}"))
    return _size(params)


def snap_print_frame(g: SnapGeometry) -> np.ndarray:
    """Rigid 4 x 4 transform from a snap pin's assembly frame to its print frame: lying on
    a flat (x = +flat goes to z = 0), axis along +x from the head, slot upright."""
    # (x, y, z) -> (z, y, -x): a turn of +90 degrees about y
    m = np.array([[0.0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]])
    m[:3, 3] = (0.0, 0.0, g.flat)
    return m
