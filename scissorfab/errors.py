"""Exception hierarchy.

One base class, with double inheritance so that callers may catch either our name or the
built-in one (the ezdxf convention)::

    try:
        read_design(path)
    except ValueError:      # also catches DesignError
        ...
"""

from __future__ import annotations

__all__ = [
    "ScissorfabError",
    "DesignError",
    "SizeError",
    "StructureError",
    "TopologyError",
    "FabricationError",
    "GeometryError",
    "BuildError",
]


class ScissorfabError(Exception):
    """Base class of every error scissorfab raises on purpose.

    Parameters
    ----------
    message : str
        One line naming what is wrong (the key, and the rule broken).
    problems : sequence of str, optional
        Every problem an auditor found; ``message`` summarises them.
    """

    def __init__(self, message: str, problems=()):
        super().__init__(message)
        self.problems = tuple(problems) or (message,)


class DesignError(ScissorfabError, ValueError):
    """A design file, or a design value, breaks a rule of the design contract."""


class SizeError(DesignError):
    """The design's parts cannot be made at its drawn size; the message says what size
    (or which smaller parts) would build."""


class StructureError(ScissorfabError, ValueError):
    """A structure (file or in memory) is malformed: bad indices, pins, values."""


class TopologyError(ScissorfabError, ValueError):
    """Two shapes cannot be joined by a scissor structure as given."""


class FabricationError(ScissorfabError, ValueError):
    """Fabrication parameters cannot work, or a solid could not be built."""


class BuildError(ScissorfabError):
    """The pipeline ran, but its result must not be written (for example it locks)."""


class GeometryError(ScissorfabError, RuntimeError):
    """A geometric kernel (manifold3d, OpenCASCADE) failed on a valid input."""
