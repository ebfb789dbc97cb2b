"""Printers and filaments that ``[fabrication] printer`` and ``material`` name.

A printer gives the build plate the parts are laid out on (its bed, width x depth) and
what a slicer needs to know of it: nozzle and build height. ``custom`` is no printer in
particular: the plate is ``[fabrication] plate``. Beds are the printable area the makers
publish, from the bed's front left corner. Lengths are mm; this module imports nothing of
the package, since :mod:`scissorfab.fab.params` checks names against it.

A filament gives the slicer's temperatures and fan; it is found by the type named in the
material (``"PLA"``, ``"Silk PLA"``, ``"PETG"``...), else PLA's settings are used and the
print job says so.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["Printer", "Filament", "PRINTERS", "CUSTOM", "DEFAULT_PLATE", "FILAMENTS",
           "printer_named", "filament_for"]

CUSTOM = "custom"
DEFAULT_PLATE = (220.0, 220.0)   # mm: a common consumer bed (Ender 3 class)


@dataclass(frozen=True, slots=True)
class Printer:
    """One printer model.

    Attributes
    ----------
    name : str
        The ``[fabrication] printer`` value, lower case with dashes: ``"prusa-mk4"``.
    title : str
        Maker and model as people write them.
    bed : tuple of float
        Printable width (x) and depth (y) of the bed (mm).
    max_height : float
        Build height (mm).
    nozzle : float
        Nozzle diameter the printer ships with (mm).
    """

    name: str
    title: str
    bed: tuple
    max_height: float
    nozzle: float = 0.4


_TABLE = (
    Printer("prusa-mk4", "Prusa MK4", (250.0, 210.0), 220.0),
    Printer("prusa-mk4s", "Prusa MK4S", (250.0, 210.0), 220.0),
    Printer("prusa-mk3s", "Prusa i3 MK3S+", (250.0, 210.0), 210.0),
    Printer("prusa-mini", "Prusa MINI+", (180.0, 180.0), 180.0),
    Printer("prusa-core-one", "Prusa CORE One", (250.0, 220.0), 270.0),
    Printer("prusa-xl", "Prusa XL", (360.0, 360.0), 360.0),
    Printer("bambu-x1", "Bambu Lab X1", (256.0, 256.0), 256.0),
    Printer("bambu-p1", "Bambu Lab P1", (256.0, 256.0), 256.0),
    Printer("bambu-a1", "Bambu Lab A1", (256.0, 256.0), 256.0),
    Printer("bambu-a1-mini", "Bambu Lab A1 mini", (180.0, 180.0), 180.0),
    Printer("creality-ender-3", "Creality Ender-3", (220.0, 220.0), 250.0),
)

#: Every printer by name; ``custom`` is not among them (its bed is ``plate``).
PRINTERS = {p.name: p for p in _TABLE}


def printer_named(name: str, plate=DEFAULT_PLATE) -> Printer:
    """The printer called ``name``; ``custom`` is a printer with ``plate`` as its bed.

    Raises
    ------
    KeyError
        For a name not in :data:`PRINTERS` (``FabricationParams.problems`` reports it).
    """
    if name == CUSTOM:
        return Printer(CUSTOM, "custom printer", tuple(float(x) for x in plate), 200.0)
    return PRINTERS[name]


@dataclass(frozen=True, slots=True)
class Filament:
    """Slicer settings of one filament type.

    Attributes
    ----------
    type : str
        PrusaSlicer's ``filament_type``: ``"PLA"``, ``"PETG"``...
    nozzle, first_nozzle : float
        Nozzle temperature, and for the first layer (deg C).
    bed, first_bed : float
        Bed temperature, and for the first layer (deg C).
    fan : tuple of float
        Part cooling fan, least and most (percent); (0, 0) for none.
    """

    type: str
    nozzle: float
    first_nozzle: float
    bed: float
    first_bed: float
    fan: tuple


# Mid-range values of the makers' generic profiles (Prusa, Bambu): they print on every
# printer of the table; a user tuning a filament does it in the slicer.
FILAMENTS = {
    "PLA": Filament("PLA", 210, 215, 60, 60, (100, 100)),
    "PETG": Filament("PETG", 240, 235, 85, 85, (30, 50)),
    "ABS": Filament("ABS", 255, 255, 100, 100, (0, 15)),
    "ASA": Filament("ASA", 260, 260, 105, 105, (0, 15)),
    "TPU": Filament("FLEX", 230, 230, 50, 50, (50, 80)),
    "PA": Filament("PA", 280, 280, 90, 90, (0, 20)),
    "PC": Filament("PC", 275, 275, 110, 110, (0, 20)),
}
_ALIASES = {"PET": "PETG", "FLEX": "TPU", "NYLON": "PA", "PA6": "PA", "PA12": "PA"}


def filament_for(material: str) -> tuple:
    """The filament a material names, and whether it named one: ``(Filament, bool)``.

    A word of the material that is a filament type decides (``"Silk PLA"`` is PLA,
    ``"PETG-CF"`` is PETG); with none, PLA and False.
    """
    for word in re.split(r"[^A-Za-z0-9]+", material.upper()):
        key = _ALIASES.get(word, word)
        if key in FILAMENTS:
            return FILAMENTS[key], True
    return FILAMENTS["PLA"], False
