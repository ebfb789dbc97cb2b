"""The hardware catalogue: every bought part a joint uses, and the seats cut for them.

M3 socket head screws (ISO 4762) in their stocked lengths, countersunk screws (ISO 10642),
nylon-insert lock nuts (ISO 10511), thin nuts (ISO 4035), washers (ISO 7089) and spacer
sleeves; the pocket and countersink that set a nut or a head flush inside a four-layer
stack (:mod:`scissorfab.fab.pins`); M2 socket head screws, hex nuts (ISO 4032: ISO 10511
has no M2 size, so threadlocker holds the nut) and small-series washers (ISO 7092) for
the thinner pins of a two-layer joint; and the choice of screw for a joint through the
whole stack, shared by the joints, the bill of materials and the assembly guide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..core.model.tolerance import TOL
from ..errors import Code, FabricationError, Problem
from .sizes import MM

if TYPE_CHECKING:
    from .params import FabricationParams

__all__ = ["ScrewSet", "M3", "M2", "SCREWS", "M2_LENGTHS", "M2_HEAD", "M2_NUT", "M2_WASHER",
           "M3_LENGTHS", "M3_HEAD", "M3_COUNTERSUNK_HEAD", "COUNTERSINK_CLEARANCE",
           "M3_NUT_FLATS", "M3_NUT_HEIGHT", "M3_THIN_NUT", "NUT_POCKET", "M3_WASHER_ID",
           "M3_WASHER_OD", "M3_WASHER_THICKNESS", "WASHERS_PER_JOINT", "SPACER_ID", "SPACER_OD",
           "SOCKET_SCREW", "COUNTERSUNK_SCREW", "THIN_NUT",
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
SPACER_ID, SPACER_OD = 3.2 * MM, 7.0 * MM   # M3 spacer sleeve between two arms a layer apart
# The parts as the bill of materials names them, after the size ("M3 x 12 ...").
SOCKET_SCREW = "socket head cap screw, ISO 4762"
COUNTERSUNK_SCREW = "countersunk screw, ISO 10642"
THIN_NUT = "thin nut, ISO 4035"

# ISO 4762 M2 socket head cap screws, preferred lengths (mm), and their head.
M2_LENGTHS = (3, 4, 5, 6, 8, 10, 12, 16, 20)
M2_HEAD = (3.8 * MM, 2.0 * MM)
M2_NUT = (4.0 * MM, 1.6 * MM)                 # ISO 4032 M2 hex nut: across flats, height
# ISO 7092 (small series, for socket head screws) M2 washer: inner, outer, thickness. The
# normal series' 5 mm would set how close two joints may come.
M2_WASHER = (2.2 * MM, 4.5 * MM, 0.3 * MM)


@dataclass(frozen=True, slots=True)
class ScrewSet:
    """One size of the hardware of a joint through the whole stack: a socket head screw
    from the top, a washer on each side and a nut underneath.

    Attributes
    ----------
    name : str
        ``"M3"``, ``"M2"``.
    diameter : float
        Shank diameter: the joint's ``pin_diameter`` (mm).
    lengths : tuple of float
        Stocked screw lengths, ascending (mm).
    head : tuple of float
        Socket head (ISO 4762) diameter and height (mm).
    nut : tuple of float
        Nut across flats and height (mm).
    nut_name : str
        The nut as the bill of materials names it.
    nut_note : str
        How the nut holds a joint that must turn.
    washer : tuple of float
        Washer inner and outer diameter and thickness (mm).
    washer_standard : str
        The washer's standard: ``"ISO 7089"`` (normal series) or ``"ISO 7092"`` (small).
    """

    name: str
    diameter: float
    lengths: tuple
    head: tuple
    nut: tuple
    nut_name: str
    nut_note: str
    washer: tuple
    washer_standard: str

    @property
    def outer_radius(self) -> float:
        """Radius of the widest piece above the stack: the washer, or the head (mm)."""
        return max(self.washer[1], self.head[0]) / 2

    @property
    def nut_radius(self) -> float:
        """Radius of the widest piece under the stack: the washer, or the nut's corners
        (mm)."""
        return max(self.washer[1] / 2, self.nut[0] / math.sqrt(3))

    def stock_length(self, needed: float) -> float:
        """:func:`stock_length` of this size's screws."""
        return stock_length(needed, lengths=self.lengths, name=self.name)

    @property
    def nut_label(self) -> str:
        """The nut with its size, as the bill of materials lists it."""
        return f"{self.name} {self.nut_name}"

    @property
    def washer_label(self) -> str:
        """The washer with its size and standard, as the bill of materials lists it."""
        inner, outer, thick = self.washer
        return f"{self.name} flat washer {inner:g} x {outer:g} x {thick:g}, {self.washer_standard}"

    def screw_label(self, length: float, *, kind: str = SOCKET_SCREW) -> str:
        """A screw of this size, ``length`` mm long, as the bill of materials lists it."""
        return f"{self.name} x {length:g} {kind}"


M3 = ScrewSet("M3", 3.0 * MM, M3_LENGTHS, M3_HEAD, (M3_NUT_FLATS, M3_NUT_HEIGHT),
              "nylon-insert lock nut, ISO 10511", "tighten until the joint turns freely",
              (M3_WASHER_ID, M3_WASHER_OD, M3_WASHER_THICKNESS), "ISO 7089")
M2 = ScrewSet("M2", 2.0 * MM, M2_LENGTHS, M2_HEAD, M2_NUT, "hex nut, ISO 4032",
              "medium threadlocker on the thread, turned on until the joint turns freely",
              M2_WASHER, "ISO 7092")
#: The screw size of each screwed ``pin_kind``.
SCREWS = {"m3": M3, "m2": M2}

#: Seats cut at an arm pin for flush hardware (:func:`scissorfab.fab.pins.flush_features`).
NO_SEAT, COUNTERSINK, NUT_SEAT = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Hardware:
    """What joins one connection.

    Attributes
    ----------
    kind : str
        ``"printed"``, ``"snap"``, ``"m3"`` or ``"m2"``.
    grip : float
        Stack height the pin passes through (mm).
    screw_length : float or None
        Chosen standard screw length (mm), for ``"m3"`` and ``"m2"``.
    needed : float
        Least length that works: grip, plus washers and nut for screws (mm).
    """

    kind: str
    grip: float
    screw_length: float | None
    needed: float


def stock_length(needed: float, *, lengths: tuple = M3_LENGTHS, name: str = "M3") -> float:
    """The shortest stocked screw of ``lengths`` (M3: :data:`M3_LENGTHS`) at least
    ``needed`` mm long.

    Raises
    ------
    FabricationError
        When none is that long (the stack is too thick).
    """
    fits = [x for x in lengths if x >= needed - TOL.length]
    if not fits:
        raise FabricationError(Problem(
            "fabrication.thickness", f"joints need {name} screws of at "
                                     f"least {needed:g} mm, longer than the longest stocked "
                                     f"{lengths[-1]} mm", Code.VALUE))
    return float(fits[0])


def select_hardware(params: FabricationParams) -> Hardware:
    """Pin or screw for a joint through the whole stack, from the stack height."""
    grip = params.stack_height
    if params.pin_kind in ("printed", "snap"):
        return Hardware(kind=params.pin_kind, grip=grip, screw_length=None, needed=grip)
    screws = SCREWS[params.pin_kind]
    needed = grip + WASHERS_PER_JOINT * screws.washer[2] + screws.nut[1]
    return Hardware(kind=params.pin_kind, grip=grip, screw_length=screws.stock_length(needed),
                    needed=needed)
