"""Fabrication parameters (``[fabrication]`` of a design file), validated up front.

Lengths are millimetres: ``MM = 1`` (the build123d convention), so ``6 * MM`` reads as
what it is.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import asdict, dataclass, fields
from typing import Iterator

from ..core.model.parts import HOLE_CLEARANCE, PIN_DIAMETER
from ..errors import Code, FabricationError, Problem, summary
from .hardware import COUNTERSINK_CLEARANCE, M3_COUNTERSUNK_HEAD, NUT_POCKET, SCREWS
from .printers import CUSTOM, DEFAULT_PLATE, PRINTERS
from .sizes import FIT, MM, WALL, hole_diameter, least_beam
from .snap import snap_problems

__all__ = ["MM", "WALL", "FIT", "FabricationParams", "PROCESSES", "PIN_KINDS",
           "any_process_layers"]

PROCESSES = ("print", "wood")
PIN_KINDS = ("printed", "snap", "m3", "m2")
#: Arm layers: the paper's two (A1 over A2), or four for wood, where neighbouring units
#: take turns on the lower and the upper pair (:mod:`scissorfab.fab.layers`).
LAYER_COUNTS = (2, 4)
MIN_THICKNESS = 0.4 * MM  # an arm: two layers of a 0.2 mm print
LIP = 0.5 * MM  # least rim of a pin head around its hole
SEAT_FLOOR = 1.5 * MM  # least wood left under a seat
WOOD_MATERIAL = "birch plywood"
WOOD_DENSITY = 0.68  # g/cm^3, birch plywood


@dataclass(frozen=True, slots=True)
class FabricationParams:
    """What a part is made of and how it is made. Defaults suit a consumer FDM printer.

    Attributes
    ----------
    process : str
        ``"print"`` (3D printing) or ``"wood"`` (laser, CNC or hand-cut straight arms).
    arm_width, thickness : float
        Width of every beam and thickness of every arm (mm).
    pin_diameter : float
        Diameter of the pin or bolt shank (mm).
    hole_clearance : float
        Radial play per side between pin and hole (mm); FDM 0.2-0.3 (docs/paper-notes.md).
    layer_gap : float
        Gap between the top (A1) and bottom (A2) layers (mm).
    pin_kind : str
        ``"printed"`` pins with a head on each side, ``"snap"`` one-piece printed snap-fit
        pins (no caps), or ``"m3"`` or ``"m2"`` screws with nuts and washers
        (:data:`~scissorfab.fab.hardware.SCREWS`); ``pin_diameter`` is then the screw's
        3 or 2 mm.
    printer : str
        The printer the plates are laid out for, a name of
        :data:`scissorfab.fab.printers.PRINTERS` (``"prusa-mk4"``...), or ``"custom"``
        (the default): the plate is ``plate``.
    plate : tuple of float
        Printer build plate (width, depth) in mm. Left out (None), the named printer's bed,
        or 220 x 220 mm for ``custom``; given with a named printer, it must be that bed.
    kerf : float
        Width of the cut of a laser or router (mm); outlines grow and holes shrink by kerf/2.
    sheet : tuple of float
        Stock sheet (width, height) for the DXF layout (mm).
    grain : bool
        Lay wooden parts along the sheet's grain (its x axis).
    spacing : float
        Distance between laid-out parts (mm).
    square_ends : bool
        Square-ended wooden arms for hand sawing, instead of rounded ends.
    material : str
        Material name for cut lists and BOMs.
    density : float
        Material density (g/cm^3) for the BOM's mass.
    head_diameter, head_height : float
        Printed pins: diameter and height of the head on each side of the stack (mm).
    engrave_depth : float
        Depth of the arm id engraved on an arm's outer face (mm); 0 for none.
    layers : int
        2 (A1 arms over A2 arms, paper §7) or 4 (wood with M3 hardware: neighbouring units
        alternate between the lower and the upper pair of layers, so that same-layer
        arms are two units apart; joints inside the stack are set flush).
    """

    process: str = "print"
    arm_width: float = 6.0 * MM
    thickness: float = 3.0 * MM
    pin_diameter: float = PIN_DIAMETER
    hole_clearance: float = HOLE_CLEARANCE
    layer_gap: float = 0.3 * MM
    pin_kind: str = "printed"
    printer: str = CUSTOM
    plate: tuple = None  # type: ignore[assignment]  # None: the printer's bed, set below
    kerf: float = 0.2 * MM
    sheet: tuple = (600.0 * MM, 400.0 * MM)
    grain: bool = True
    spacing: float = 3.0 * MM
    square_ends: bool = False
    material: str = "PLA"
    density: float = 1.24
    head_diameter: float = 5.5 * MM
    head_height: float = 1.2 * MM
    engrave_depth: float = 0.4 * MM
    layers: int = 2

    def __post_init__(self):
        if self.plate is None:
            known = isinstance(self.printer, str) and self.printer in PRINTERS
            bed = PRINTERS[self.printer].bed if known else DEFAULT_PLATE
            object.__setattr__(self, "plate", tuple(bed))

    @property
    def stock(self) -> str:
        """The material with its thickness, said once: ``birch plywood 6 mm``."""
        size = f"{self.thickness:g} mm"
        return self.material if size in self.material else f"{self.material} {size}"

    @property
    def hole_diameter(self) -> float:
        """Pin hole diameter: pin_diameter + 2 * hole_clearance (mm)."""
        return hole_diameter(self.pin_diameter, self.hole_clearance)

    @property
    def stack_height(self) -> float:
        """Height of the arm layers and the gaps between them (mm)."""
        return self.layers * self.thickness + (self.layers - 1) * self.layer_gap

    def problems(self) -> list:
        """Every rule the values break, as :class:`~scissorfab.errors.Problem` values that
        read as ``key: rule`` sentences (empty when valid). The rules between values are
        checked once every value is of its kind."""
        p = self._kind_problems() + self._number_problems() + self._material_layer_problems()
        return p or self._combination_problems()

    def _kind_problems(self) -> list:
        p = []
        if self.process not in PROCESSES:
            p.append(Problem("process", f"must be one of {', '.join(map(repr, PROCESSES))}, "
                                        f"got {self.process!r}"))
        if self.pin_kind not in PIN_KINDS:
            p.append(Problem("pin_kind", f"must be one of {', '.join(map(repr, PIN_KINDS))}, "
                                         f"got {self.pin_kind!r}"))
        return p + self._printer_problems()

    def _number_problems(self) -> list:
        p = []
        for name in ("arm_width", "thickness", "pin_diameter", "density", "spacing",
                     "head_diameter", "head_height"):
            v = getattr(self, name)
            if not _number(v) or v <= 0:
                p.append(Problem(name, f"must be a positive number of mm, got {v!r}"))
        for name in ("hole_clearance", "layer_gap", "kerf", "engrave_depth"):
            v = getattr(self, name)
            if not _number(v) or v < 0:
                p.append(Problem(name, f"must be zero or a positive number of mm, got {v!r}"))
        for name in ("plate", "sheet"):
            v = getattr(self, name)
            if (not isinstance(v, (tuple, list)) or len(v) != 2
                    or not all(_number(x) and x > 0 for x in v)):
                p.append(Problem(name, "must be [width, height] in mm, two positive numbers"))
        for name in ("grain", "square_ends"):
            if not isinstance(getattr(self, name), bool):
                p.append(Problem(name, "must be true or false"))
        return p

    def _material_layer_problems(self) -> list:
        p = []
        if not isinstance(self.material, str) or not self.material.strip():
            p.append(Problem("material", "must be a non-empty string"))
        elif len(self.material) > 60 or not self.material.isprintable():
            p.append(Problem("material", "must be one line of at most 60 printable characters "
                                         "(it is written into cut lists, BOMs and the DXF title)"))
        if (isinstance(self.layers, bool) or not isinstance(self.layers, int)
                or self.layers not in LAYER_COUNTS):
            p.append(Problem("layers", f"must be one of {', '.join(map(str, LAYER_COUNTS))}, "
                                       f"got {self.layers!r}"))
        elif self.layers != 2 and self.layers not in _STUDIED_LAYERS:
            p += self._stack_problems()
        return p

    def _stack_problems(self) -> list:
        """More than two layers: wood with M3 hardware, seated flush in the arms."""
        if self.process != "wood" or self.pin_kind != "m3":
            return [Problem("layers", f"{self.layers} layers are built from wood with M3 "
                                      f"hardware (process \"wood\", pin_kind \"m3\"), got "
                                      f"process {self.process!r} and pin_kind {self.pin_kind!r}")]
        if _number(self.thickness) and _number(self.arm_width):
            return self._seat_problems()
        return []

    def _combination_problems(self) -> list:
        p = []
        wall = WALL
        if self.hole_diameter + 2 * wall > self.arm_width + FIT:
            p.append(Problem("pin_diameter", f"a hole of {self.hole_diameter:g} mm "
                     f"(pin {self.pin_diameter:g} + 2 x clearance {self.hole_clearance:g}) "
                     f"plus {wall:g} mm walls needs an arm_width of at least "
                     f"{self.hole_diameter + 2 * wall:g} mm, got {self.arm_width:g}"))
        if self.pin_kind == "snap":
            p += snap_problems(self)
        if self.pin_kind == "snap" and self.process != "print":
            p.append(Problem("pin_kind", f"snap pins are printed with the arms (process "
                                         f"\"print\"), got process {self.process!r}"))
        if (self.pin_kind in ("printed", "snap")
                and self.head_diameter + FIT < self.hole_diameter + 2 * LIP):
            p.append(Problem("head_diameter", f"a pin head of {self.head_diameter:g} mm does "
                     f"not cover the {self.hole_diameter:g} mm hole with a {LIP:g} mm rim; "
                     f"use at least {self.hole_diameter + 2 * LIP:g}"))
        screws = SCREWS.get(self.pin_kind)
        if screws is not None and abs(self.pin_diameter - screws.diameter) > FIT:
            p.append(Problem("pin_diameter", f"must be {screws.diameter:g} mm for pin_kind "
                                             f"\"{self.pin_kind}\" ({screws.name} screws), "
                                             f"got {self.pin_diameter:g}"))
        if self.thickness < MIN_THICKNESS:
            p.append(Problem("thickness", f"must be at least {MIN_THICKNESS:g} mm (two printed "
                     f"layers, or the thinnest sheet worth cutting), got {self.thickness:g}"))
        if self.pin_kind in ("printed", "snap") and self.head_height < MIN_THICKNESS / 2:
            p.append(Problem("head_height", f"must be at least {MIN_THICKNESS / 2:g} mm (one "
                                            f"printed layer), got {self.head_height:g}"))
        if self.engrave_depth > self.thickness / 2:
            p.append(Problem("engrave_depth", f"{self.engrave_depth:g} mm is more than half "
                                              f"the {self.thickness:g} mm thickness"))
        if self.process == "wood" and self.kerf >= self.hole_diameter:
            p.append(Problem("kerf", f"{self.kerf:g} mm is not smaller than the hole "
                                     f"({self.hole_diameter:g} mm)"))
        if self.process == "wood" and self.spacing < self.kerf:
            p.append(Problem("spacing", f"{self.spacing:g} mm is smaller than the kerf "
                                        f"{self.kerf:g} mm, so neighbouring cuts would merge"))
        return p

    def _printer_problems(self) -> list:
        """An unknown printer, or a plate that is not the named printer's bed."""
        if not isinstance(self.printer, str) or (self.printer != CUSTOM
                                                  and self.printer not in PRINTERS):
            names = ", ".join(map(repr, (CUSTOM,) + tuple(PRINTERS)))
            return [Problem("printer", f"must be one of {names}, got {self.printer!r}")]
        plate = self.plate
        if self.printer == CUSTOM or not isinstance(plate, (tuple, list)) or len(plate) != 2:
            return []
        bed = PRINTERS[self.printer].bed
        if not all(_number(x) for x in plate):
            return []           # a plate that is no plate is the plate rule's to report
        if all(abs(a - b) <= FIT for a, b in zip(plate, bed)):
            return []
        return [Problem("plate", f"{plate[0]:g} x {plate[1]:g} mm is not the {bed[0]:g} x "
                f"{bed[1]:g} mm bed of printer {self.printer!r}; leave plate out to use the "
                f"printer's bed, or set printer = \"{CUSTOM}\" to lay the parts out on this "
                "plate")]

    def _seat_problems(self) -> list:
        """A four-layer stack sets joints flush inside its arms: the seats must fit."""
        p = []
        deepest = max(NUT_POCKET[1], M3_COUNTERSUNK_HEAD[1])
        if self.thickness + FIT < deepest + SEAT_FLOOR:
            p.append(Problem("thickness", f"{self.layers} layers seat flush nuts and heads "
                     f"{deepest:g} mm deep in the arms, with {SEAT_FLOOR:g} mm under them: at "
                     f"least {deepest + SEAT_FLOOR:g} mm, got {self.thickness:g}"))
        seat = M3_COUNTERSUNK_HEAD[0] + COUNTERSINK_CLEARANCE
        if self.arm_width + FIT < seat + 2 * WALL:
            p.append(Problem("arm_width", f"{self.layers} layers countersink M3 heads {seat:g} "
                     f"mm wide into the arms, with {WALL:g} mm walls: at least "
                     f"{seat + 2 * WALL:g} mm, got {self.arm_width:g}"))
        return p

    def beam_problems(self, beam_lengths, ids) -> list:
        """Beams too short for their two holes and the wall between them.

        Parameters
        ----------
        beam_lengths : array_like, shape (A, 2)
            b_l and b_r of every arm (mm).
        ids : sequence of str, length A
        """
        need = least_beam(self.hole_diameter)
        out = []
        for k, (b_l, b_r) in enumerate(beam_lengths):
            for name, b in (("o-l", b_l), ("o-r", b_r)):
                if b + FIT < need:
                    out.append(Problem("pin_diameter", f"beam {name} of arm {ids[k]} is "
                               f"{b:.3g} mm, shorter than its {self.hole_diameter:g} mm holes' "
                               f"diameter plus a {WALL:g} mm wall ({need:g} mm)", Code.BEAM))
        return out

    def check(self) -> "FabricationParams":
        """Raise :class:`FabricationError` naming the first broken rule; else ``self``."""
        p = [x.restated(key=f"fabrication.{x.key}") for x in self.problems()]
        if p:
            raise FabricationError(summary(p), p)
        return self

    @classmethod
    def from_mapping(cls, values, **overrides) -> "FabricationParams":
        """Parameters from a ``[fabrication]`` table; unknown keys are an error.

        An override of ``printer`` or ``plate`` replaces both of ``values``: a structure's
        record holds a printer with its bed, and a new printer brings its own bed.
        """
        values = dict(values or {})
        given = {k: v for k, v in overrides.items() if v is not None}
        if {"printer", "plate"} & set(given):
            values.pop("printer", None)
            values.pop("plate", None)
        values.update(given)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise FabricationError(Problem(f"fabrication.{unknown[0]}", f"unknown key "
                                           f"(known: {', '.join(sorted(known))})",
                                           Code.UNKNOWN_KEY))
        for name in ("plate", "sheet"):
            if isinstance(values.get(name), list):
                values[name] = tuple(values[name])
        kind = values.get("pin_kind")
        screws = SCREWS.get(kind) if isinstance(kind, str) else None
        if screws is not None:
            # a screw's shank is its size: the default 3 mm pin would refuse M2 screws
            values.setdefault("pin_diameter", screws.diameter)
        if values.get("process") == "wood":
            # The print defaults (PLA at 1.24 g/cm^3) would mislabel a cut list.
            values.setdefault("material", WOOD_MATERIAL)
            values.setdefault("density", WOOD_DENSITY)
        return cls(**values).check()

    def to_dict(self) -> dict:
        """Plain values for the structure file's ``fabrication`` object."""
        d = asdict(self)
        d["plate"], d["sheet"] = list(self.plate), list(self.sheet)
        return d


#: Layer counts whose stack rules are lifted (:func:`any_process_layers`); empty in a build.
_STUDIED_LAYERS: frozenset = frozenset()


@contextlib.contextmanager
def any_process_layers(*layers: int) -> Iterator[None]:
    """Within the block, parameters with one of ``layers`` layers (of
    :data:`LAYER_COUNTS`) are accepted for every process and pin kind, not only for wood
    with M3 hardware, and without the rules of its flush seats.

    For studies of what more layers would give (``bench/four_layers.py``); what they
    measure cannot be built, and nothing of the build enters this block. Not thread-safe:
    the rule is lifted for the whole process while the block runs.

    >>> with any_process_layers(4):                       # doctest: +SKIP
    ...     FabricationParams(layers=4).check()
    """
    global _STUDIED_LAYERS
    before = _STUDIED_LAYERS
    _STUDIED_LAYERS = before | frozenset(layers)
    try:
        yield
    finally:
        _STUDIED_LAYERS = before


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
