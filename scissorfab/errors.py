"""Exception hierarchy.

One base class, with double inheritance so that callers may catch either our name or the
built-in one (the ezdxf convention)::

    try:
        read_design(path)
    except ValueError:      # also catches DesignError
        ...
"""

from __future__ import annotations

import copy
import re
from enum import Enum

__all__ = [
    "Code",
    "Problem",
    "summary",
    "located",
    "ScissorfabError",
    "DesignError",
    "SizeError",
    "StructureError",
    "TopologyError",
    "FabricationError",
    "GeometryError",
    "BuildError",
]


class Code(str, Enum):
    """The kind of rule a problem breaks: callers branch on these, never on message text."""

    VALUE = "value"                     # a value of the wrong kind or out of its range
    SHAPE = "shape"                     # a curve that is not simple, or has too few vertices
    CORRESPONDENCE = "correspondence"   # vertex pairs that cannot be matched as given
    TOO_MANY_UNITS = "too-many-units"   # a unit size that needs more units than allowed
    SOURCE_EDGE = "source-edge"         # a source edge too short for its joint units
    TARGET_EDGE = "target-edge"         # a target edge too short to deploy its segment
    JOINT_UNIT = "joint-unit"           # a corner no symmetric joint unit can turn
    ANCHOR = "anchor"                   # no anchor from which the deployment runs
    DEFECT = "defect"                   # the construction broke its own invariant
    MISSING = "missing"                 # a required key left out
    UNKNOWN_KEY = "unknown-key"         # a key the format does not have
    INDEX = "index"                     # an arm or pin reference out of range, or malformed
    LINKAGE = "linkage"                 # arms that do not join into units or one structure
    BEAM = "beam"                       # a beam too short to carry its holes
    PART_FIT = "part-fit"               # a part larger than the plate or sheet it is laid on,
                                        # or than the drawn size leaves room for
    BENT_ARM = "bent-arm"               # an arm that must be straight is bent
    LOCKED = "locked"                   # a pose the solver cannot move from (singular, no minimum)
    FILE = "file"                       # a file or folder missing, unreadable, not to be written
    KERNEL = "kernel"                   # a geometric kernel failed on a valid input
    SERVICE = "service"                 # a program or server the run needs is missing or mute
    DEPLOYMENT = "deployment"           # a structure that does not deploy onto its shapes
    COLLISION = "collision"             # parts that collide while the structure deploys
    SYNTAX = "syntax"                   # a file that its format's parser cannot read
    JOINT = "joint"                     # a joint that the chosen layers cannot make


#: A key as problems name it: a design key, a table entry or an indexed part.
_KEY = re.compile(r"[A-Za-z_][\w.]*(\[\d+\])?(\.[\w]+)*")


class Problem(str):
    """One problem, which reads as its line (``where: key: rule``).

    A ``str`` so that every message, list and test that holds problem lines keeps working;
    ``key``, ``rule`` and ``code`` say the same in parts, for callers to act on.

    Parameters
    ----------
    key : str
        The design key or the part of the input at fault (``"u0"``, ``"edge 2 (...)"``),
        or "" when the rule is about the whole input.
    rule : str
        The rule broken, in words.
    code : Code
    where : str
        The file (or other input) it is in, or "".
    """

    key: str
    rule: str
    code: Code
    where: str

    def __new__(cls, key: str, rule: str, code: Code = Code.VALUE, *, where: str = ""):
        obj = super().__new__(cls, ": ".join(x for x in (where, key, rule) if x))
        obj.key, obj.rule, obj.code, obj.where = key, rule, code, where
        return obj

    def __reduce__(self):
        # a str subclass whose constructor takes its parts: pickled (to and from the
        # build's worker processes) and copied by them
        return (_problem, (self.key, self.rule, self.code, self.where))

    @property
    def name(self) -> str:
        """The key without an index: ``correspondence`` for ``correspondence[3]``."""
        return self.key.split("[", 1)[0]

    def restated(self, *, key: str | None = None, rule: str | None = None,
                 where: str | None = None) -> "Problem":
        """The same problem with another key, rule or place."""
        return Problem(self.key if key is None else key, self.rule if rule is None else rule,
                       self.code, where=self.where if where is None else where)

    def located(self, where: str) -> "Problem":
        """The same problem inside ``where``: ``where: self.where: key: rule``."""
        return self.restated(where=f"{where}: {self.where}" if self.where else where)

    @classmethod
    def from_line(cls, line: str, code: Code = Code.VALUE) -> "Problem":
        """The problem a ``key: rule`` line states, the key a name such as
        ``optimize.samples`` or ``arms[3]``; a line that does not start with one is a rule
        of the whole input (key ""). A Problem is returned as it is."""
        if isinstance(line, Problem):
            return line
        key, sep, rule = str(line).partition(": ")
        if sep and _KEY.fullmatch(key):
            return cls(key, rule, code)
        return cls("", str(line), code)


def _problem(key: str, rule: str, code: Code, where: str) -> Problem:
    """A :class:`Problem` from its parts (its pickled form)."""
    return Problem(key, rule, code, where=where)


def located(problem, where: str):
    """``problem`` inside ``where``: a :class:`Problem` restated there, a line led by it."""
    return problem.located(where) if isinstance(problem, Problem) else f"{where}: {problem}"


def summary(problems, *, noun: str = "") -> str:
    """The first problem, and how many more there are: ``a: b (and 2 more problems)``.

    Parameters
    ----------
    problems : sequence of str
        At least one.
    noun : str
        What the rest are counted as (``"problem"``, made plural when there are more than
        one); "" for a bare count, ``(and 2 more)``.
    """
    more = len(problems) - 1
    if not more:
        return problems[0]
    what = f" {noun}{'s' * (more > 1)}" if noun else ""
    return f"{problems[0]} (and {more} more{what})"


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
        # every problem a Problem, a line read from its ``key: rule`` form; a message
        # alone is one problem
        self.problems = tuple(map(Problem.from_line, problems or (message,)))

    def __reduce__(self):
        # pickled (to and from the build's worker processes) and copied as it is: its
        # problems as they were built, not read again from its message, and without
        # calling the constructor, whose signature a subclass may change
        return (_rebuilt, (type(self), self.args, dict(self.__dict__)))

    @property
    def code(self) -> Code | None:
        """The :class:`Code` of the first problem, when it has one."""
        return getattr(self.problems[0], "code", None)

    @property
    def where(self) -> str:
        """The place of the first problem (a file), or "" when it names none."""
        return getattr(self.problems[0], "where", "")

    def located(self, where: str) -> "ScissorfabError":
        """The same error, of the same class, inside ``where`` (a file): its message and
        every problem are led by ``where``."""
        out = copy.copy(self)
        out.args = (f"{where}: {self}",)
        out.problems = tuple(located(p, where) for p in self.problems)
        return out


def _rebuilt(cls, args, state):
    """An error of class ``cls`` with ``args`` and attributes ``state``, unconstructed."""
    out = BaseException.__new__(cls, *args)
    out.args = args
    out.__dict__.update(state)
    return out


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
