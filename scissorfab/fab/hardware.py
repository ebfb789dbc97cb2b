"""The hardware catalogue: every bought part a joint uses, and the seats cut for them.

M3 socket head screws (ISO 4762) in their stocked lengths, countersunk screws (ISO 10642),
nylon-insert lock nuts (ISO 10511), thin nuts (ISO 4035), washers (ISO 7089) and spacer
sleeves; the pocket and countersink that set a nut or a head flush inside a four-layer
stack (:mod:`scissorfab.fab.pins`); and the choice of screw for a joint through the whole
stack, shared by the joints, the bill of materials and the assembly guide.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..core.tolerance import TOL
from ..errors import FabricationError
from .sizes import MM

if TYPE_CHECKING:
    from .params import FabricationParams

__all__ = ["M3_LENGTHS", "M3_HEAD", "M3_COUNTERSUNK_HEAD", "COUNTERSINK_CLEARANCE",
           "M3_NUT_FLATS", "M3_NUT_HEIGHT", "M3_THIN_NUT", "NUT_POCKET", "M3_WASHER_ID",
           "M3_WASHER_OD", "M3_WASHER_THICKNESS", "WASHERS_PER_JOINT", "SPACER_OD",
           "NO_SEAT", "COUNTERSINK", "NUT_SEAT", "Hardware", "stock_length",
           "select_hardware"]

# ISO 4762 M3 socket head cap screws, preferred lengths (mm).
M3_LENGTHS = (4, 5, 6, 8, 10, 12, 16, 20, 25, 30, 35, 40, 45, 50)
M3_HEAD = (5.5 * MM, 3.0 * MM)                # ISO 4762 socket head: diameter, height
M3_COUNTERSUNK_HEAD = (6.72 * MM, 1.86 * MM)  # ISO 10642 M3 head: diameter, height (90 deg)
COUNTERSINK_CLEARANCE = 0.3 * MM              # the countersink's diameter over the head's
# ISO 10511 M3 nylon-insert lock nut, which holds a turning joint: across flats, height.
M3_NUT_FLATS, M3_NUT_HEIGHT = 5.5 * MM, 4.0 * MM
M3_THIN_NUT = (5.5 * MM, 1.8 * MM)            # ISO 4035 M3 thin nut: across flats, height
NUT_POCKET = (5.6 * MM, 2.0 * MM)             # hex pocket: across flats (a press fit), depth
# ISO 7089 M3 washer, 3.2 x 7 x 0.5: inner and outer diameter, thickness.
M3_WASHER_ID, M3_WASHER_OD, M3_WASHER_THICKNESS = 3.2 * MM, 7.0 * MM, 0.5 * MM
WASHERS_PER_JOINT = 2          # one under the head, one under the nut
SPACER_OD = 7.0 * MM           # M3 spacer sleeve between two arms a layer apart

#: Seats cut at an arm pin for flush hardware (:func:`scissorfab.fab.pins.flush_features`).
NO_SEAT, COUNTERSINK, NUT_SEAT = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Hardware:
    """What joins one connection.

    Attributes
    ----------
    kind : str
        ``"printed"``, ``"snap"`` or ``"m3"``.
    grip : float
        Stack height the pin passes through (mm).
    screw_length : float or None
        Chosen standard screw length (mm), for ``"m3"``.
    needed : float
        Least length that works: grip, plus washers and nut for screws (mm).
    """

    kind: str
    grip: float
    screw_length: float | None
    needed: float


def stock_length(needed: float) -> float:
    """The shortest stocked M3 screw (:data:`M3_LENGTHS`) at least ``needed`` mm long.

    Raises
    ------
    FabricationError
        When none is that long (the stack is too thick).
    """
    fits = [x for x in M3_LENGTHS if x >= needed - TOL.length]
    if not fits:
        raise FabricationError(f"fabrication.thickness: joints need M3 screws of at least "
                               f"{needed:g} mm, longer than the longest stocked "
                               f"{M3_LENGTHS[-1]} mm")
    return float(fits[0])


def select_hardware(params: FabricationParams) -> Hardware:
    """Pin or screw for a joint through the whole stack, from the stack height."""
    grip = params.stack_height
    if params.pin_kind in ("printed", "snap"):
        return Hardware(kind=params.pin_kind, grip=grip, screw_length=None, needed=grip)
    needed = grip + WASHERS_PER_JOINT * M3_WASHER_THICKNESS + M3_NUT_HEIGHT
    return Hardware(kind="m3", grip=grip, screw_length=stock_length(needed), needed=needed)
