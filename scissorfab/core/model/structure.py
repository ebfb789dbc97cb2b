"""Data model of a planar scissor structure (paper §3.1).

Topology (which pin joins which) lives in :class:`Topology`; dimensions (where the pins
are at t = 0, which the optimiser changes) live in :class:`Structure`. Pins are numbered
``3 * arm + k`` with ``k`` = 0, 1, 2 for the l, o and r pins.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ...errors import Code, Problem, StructureError
from .geometry import Curve, cross2

__all__ = [
    "PIN_NAMES",
    "PIN_INDEX",
    "Arm",
    "ScissorUnit",
    "Topology",
    "Structure",
    "pin_index",
    "pin_label",
]

PIN_NAMES = ("l", "o", "r")
PIN_INDEX = {name: k for k, name in enumerate(PIN_NAMES)}


def pin_index(arm: int, pin: str) -> int:
    """Global pin number of ``pin`` (``"l"``, ``"o"`` or ``"r"``) on ``arm``."""
    return 3 * int(arm) + PIN_INDEX[pin]


def pin_label(index: int) -> tuple[int, str]:
    """Inverse of :func:`pin_index`: ``(arm, pin name)``."""
    return int(index) // 3, PIN_NAMES[int(index) % 3]


def _frozen_array(values, *, dtype=float, shape_tail=()) -> np.ndarray:
    arr = np.array(values, dtype=dtype, copy=True)
    if shape_tail and arr.shape[-len(shape_tail):] != shape_tail:
        raise StructureError(Problem(
            "", f"expected an array of shape (..., {shape_tail}), got {arr.shape}", Code.VALUE))
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class Arm:
    """A rigid arm: pins l, o, r in the arm's frame (paper Fig. 2).

    Attributes
    ----------
    l, o, r : ndarray, shape (2,)
        Left pin, revolute joint and right pin (mm).
    """

    l: np.ndarray
    o: np.ndarray
    r: np.ndarray

    def __post_init__(self):
        for name in PIN_NAMES:
            arr = _frozen_array(getattr(self, name))
            if arr.shape != (2,) or not np.all(np.isfinite(arr)):
                raise StructureError(Problem(
                    "", f"arm pin {name!r} must be two finite numbers, got {arr!r}", Code.VALUE))
            object.__setattr__(self, name, arr)

    @classmethod
    def from_beams(cls, b_l: float, phi: float, b_r: float, *, o=(0.0, 0.0),
                   heading: float = 0.0, bend: int = 1) -> "Arm":
        """Arm with beam lengths ``b_l``, ``b_r`` and bend angle ``phi`` at ``o``.

        The l beam points along ``heading``; the r beam is turned by ``phi`` from it,
        counter-clockwise when ``bend`` is +1 and clockwise when it is -1. A straight arm
        has ``phi = pi``.
        """
        o = np.asarray(o, dtype=float)
        a = heading
        b = heading + bend * phi
        return cls(o + b_l * np.array([np.cos(a), np.sin(a)]), o,
                   o + b_r * np.array([np.cos(b), np.sin(b)]))

    @property
    def pins(self) -> np.ndarray:
        """ndarray, shape (3, 2): l, o, r."""
        return np.stack([self.l, self.o, self.r])

    @property
    def b_l(self) -> float:
        """Length of beam o–l (mm)."""
        return float(np.hypot(*(self.l - self.o)))

    @property
    def b_r(self) -> float:
        """Length of beam o–r (mm)."""
        return float(np.hypot(*(self.r - self.o)))

    @property
    def phi(self) -> float:
        """Unsigned angle between the beams at o, in [0, pi] (pi for a straight arm)."""
        a, b = self.l - self.o, self.r - self.o
        return float(np.arctan2(abs(cross2(a, b)), a @ b))

    @property
    def length(self) -> float:
        """Total beam length b_l + b_r (the paper's l_A)."""
        return self.b_l + self.b_r

    def is_straight(self, *, tol: float = 1e-9) -> bool:
        """True when r lies within ``tol`` mm of the line through l and o."""
        d = self.l - self.r
        n = float(np.hypot(*d))
        if n == 0.0:
            return True
        e = self.o - self.r
        return bool(abs(cross2(d, e)) / n <= tol)


@dataclass(frozen=True, slots=True)
class ScissorUnit:
    """Two arms sharing a revolute joint o (paper §3.1)."""

    a1: Arm
    a2: Arm

    def __post_init__(self):
        if np.hypot(*(self.a1.o - self.a2.o)) > 1e-6 * max(1.0, self.a1.length):
            raise StructureError(Problem(
                "", "the two arms of a scissor unit must share the revolute joint o", Code.LINKAGE))

    @property
    def left_line(self) -> float:
        """Length u^l of the left unit line |p1l p2l|."""
        return float(np.hypot(*(self.a1.l - self.a2.l)))

    @property
    def right_line(self) -> float:
        """Length u^r of the right unit line |p1r p2r|."""
        return float(np.hypot(*(self.a1.r - self.a2.r)))

    @property
    def beams(self) -> np.ndarray:
        """ndarray, shape (6,): Q(X) = (b1l, phi1, b1r, b2l, phi2, b2r)."""
        return np.array([self.a1.b_l, self.a1.phi, self.a1.b_r,
                         self.a2.b_l, self.a2.phi, self.a2.b_r])


@dataclass(frozen=True, slots=True)
class Topology:
    """Which pin joins which: no lengths here.

    Attributes
    ----------
    n_arms : int
        Number of arms A.
    connections : ndarray of int, shape (C, 2)
        Every joint exactly once, as pairs of global pin numbers.
    closed : bool
        Whether the chain of segments closes on itself.
    anchor : ndarray of int, shape (2,)
        The two pins of the anchor unit line (paper §3.1).
    envelope : ndarray of int, shape (E,)
        Pins, in order along the curve, that approximate the shapes (Eq. 13).
    units : ndarray of int, shape (U, 2)
        Arm numbers of A1 and A2 of every unit.
    arm_segment, arm_unit : ndarray of int, shape (A,)
        Segment of each arm, and its unit's position in that segment (0-based).
    arm_side : ndarray of int, shape (A,)
        1 for A1 (top layer), 2 for A2 (bottom layer).
    ids : tuple of str, length A
        Part ids, for example ``"S01U03A1"``.
    """

    n_arms: int
    connections: np.ndarray
    closed: bool
    anchor: np.ndarray
    envelope: np.ndarray
    units: np.ndarray
    arm_segment: np.ndarray
    arm_unit: np.ndarray
    arm_side: np.ndarray
    ids: tuple

    def __post_init__(self):
        for name in ("connections", "anchor", "envelope", "units", "arm_segment",
                     "arm_unit", "arm_side"):
            object.__setattr__(self, name, _frozen_array(getattr(self, name), dtype=np.int64))
        problems = _audit_topology(self)
        if problems:
            raise StructureError(_summarise(problems), problems)

    @property
    def n_units(self) -> int:
        return int(self.units.shape[0])

    @property
    def layers(self) -> tuple:
        """``"top"`` for A1 arms and ``"bottom"`` for A2 arms (paper §7)."""
        return tuple("top" if s == 1 else "bottom" for s in self.arm_side)

    @property
    def n_segments(self) -> int:
        return int(self.arm_segment.max()) + 1 if self.n_arms else 0


def _summarise(problems: list) -> str:
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    return f"{problems[0]}{more}"


def _audit_connections(c: np.ndarray, a: int) -> list:
    p = []
    n_pins = 3 * a
    for k, (i, j) in enumerate(c):
        if not (0 <= i < n_pins and 0 <= j < n_pins):
            p.append(Problem(f"connections[{k}]", f"arm index out of range 0..{a - 1}",
                             Code.INDEX))
        elif i // 3 == j // 3:
            p.append(Problem(f"connections[{k}]", f"joins arm {i // 3} to itself", Code.INDEX))
    pairs = {tuple(sorted(map(int, row))) for row in c}
    if len(pairs) != len(c):
        p.append(Problem("connections", "a joint is listed more than once", Code.VALUE))
    return p


def _audit_topology(top: Topology) -> list:
    """Collect every problem instead of stopping at the first (the ezdxf auditor)."""
    p = []
    a, n_pins = top.n_arms, 3 * top.n_arms
    if a < 2:
        p.append(Problem("arms", f"a structure needs at least 2 arms, got {a}", Code.VALUE))
    c = top.connections
    if c.ndim != 2 or c.shape[1:] != (2,):
        p.append(Problem("connections", "must be a list of pairs of [arm, pin]", Code.VALUE))
        return p
    p += _audit_connections(c, a)
    if top.anchor.shape != (2,):
        p.append(Problem("anchor", "needs exactly two pins a and b", Code.VALUE))
    else:
        i, j = top.anchor
        if not (0 <= i < n_pins and 0 <= j < n_pins):
            p.append(Problem("anchor", "arm index out of range", Code.INDEX))
        elif i // 3 == j // 3:
            p.append(Problem("anchor", "pins a and b must lie on two different arms", Code.VALUE))
    if top.envelope.size and (top.envelope.min() < 0 or top.envelope.max() >= n_pins):
        p.append(Problem("envelope", "arm index out of range", Code.INDEX))
    if top.units.size and (top.units.min() < 0 or top.units.max() >= a):
        p.append(Problem("units", "arm index out of range", Code.INDEX))
    for name in ("arm_segment", "arm_unit", "arm_side"):
        if getattr(top, name).shape != (a,):
            p.append(Problem(f"{name}", "needs one entry per arm", Code.VALUE))
    if len(top.ids) != a:
        p.append(Problem("ids", "needs one id per arm", Code.VALUE))
    elif len(set(top.ids)) != a:
        p.append(Problem("ids", "arm ids must be unique", Code.VALUE))
    return p


@dataclass(frozen=True, slots=True)
class Structure:
    """A scissor structure: topology plus the dimensions the optimiser changes.

    Attributes
    ----------
    topology : Topology
    pins : ndarray, shape (A, 3, 2)
        l, o, r of every arm at t = 0 (mm). Arms are rigid, so this fixes their shapes.
    anchor_t0, anchor_t1 : ndarray, shape (2, 2)
        Positions of the two anchor pins at t = 0 and t = 1 (mm).
    source, target : Curve or None
        The shapes the structure approximates at t = 0 and t = 1.
    fabrication, metrics : Mapping
        Optional records carried through the structure file.
    """

    topology: Topology
    pins: np.ndarray
    anchor_t0: np.ndarray
    anchor_t1: np.ndarray
    source: Curve | None = None
    target: Curve | None = None
    fabrication: Mapping = field(default_factory=dict)
    metrics: Mapping = field(default_factory=dict)

    def __reduce__(self):
        # the read-only records are mapping proxies, which do not pickle: a structure
        # pickles as the arguments that make it again (the part sharing's processes)
        return (type(self), (self.topology, self.pins, self.anchor_t0, self.anchor_t1,
                             self.source, self.target, dict(self.fabrication),
                             dict(self.metrics)))

    def __post_init__(self):
        object.__setattr__(self, "pins", _frozen_array(self.pins))
        object.__setattr__(self, "anchor_t0", _frozen_array(self.anchor_t0))
        object.__setattr__(self, "anchor_t1", _frozen_array(self.anchor_t1))
        object.__setattr__(self, "fabrication", MappingProxyType(dict(self.fabrication)))
        object.__setattr__(self, "metrics", MappingProxyType(dict(self.metrics)))
        problems = []
        if self.pins.shape != (self.topology.n_arms, 3, 2):
            problems.append(Problem("arms", f"pins must have shape ({self.topology.n_arms}, "
                                            f"3, 2), got {self.pins.shape}", Code.VALUE))
        elif not np.all(np.isfinite(self.pins)):
            k = int(np.argwhere(~np.isfinite(self.pins))[0, 0])
            problems.append(Problem(f"arms[{k}]", "pin coordinates must be finite numbers",
                                    Code.VALUE))
        for name in ("anchor_t0", "anchor_t1"):
            arr = getattr(self, name)
            if arr.shape != (2, 2) or not np.all(np.isfinite(arr)):
                problems.append(Problem(f"anchor.{name[-2:]}",
                                        "must be two finite [x, y] points", Code.VALUE))
        if not problems:
            u0 = np.hypot(*(self.anchor_t0[0] - self.anchor_t0[1]))
            if u0 <= 0:
                problems.append(Problem("anchor.t0", "the two anchor pins coincide", Code.VALUE))
            a, b = self.topology.anchor
            got = np.hypot(*(self.pins.reshape(-1, 2)[a] - self.pins.reshape(-1, 2)[b]))
            if abs(got - u0) > 1e-6 * max(1.0, u0):
                problems.append(Problem("anchor.t0", f"length {u0:.6g} mm differs from the "
                                        f"anchor pins' distance {got:.6g} mm at t = 0",
                                        Code.VALUE))
        if problems:
            raise StructureError(_summarise(problems), problems)

    # -- views ------------------------------------------------------------------------
    @property
    def n_arms(self) -> int:
        return self.topology.n_arms

    @property
    def n_units(self) -> int:
        return self.topology.n_units

    @property
    def closed(self) -> bool:
        return self.topology.closed

    @property
    def pin_positions(self) -> np.ndarray:
        """ndarray, shape (3A, 2): every pin at t = 0, by global pin number."""
        return self.pins.reshape(-1, 2)

    def arm(self, k: int) -> Arm:
        """Arm ``k`` as an :class:`Arm` value."""
        return Arm(*self.pins[k])

    def unit(self, k: int) -> ScissorUnit:
        """Unit ``k`` as a :class:`ScissorUnit` value."""
        i, j = self.topology.units[k]
        return ScissorUnit(self.arm(i), self.arm(j))

    def segment_units(self, j: int) -> np.ndarray:
        """Unit numbers of segment ``j``, in order along the segment."""
        arms1 = self.topology.units[:, 0]
        seg = self.topology.arm_segment[arms1]
        idx = np.flatnonzero(seg == j)
        return idx[np.argsort(self.topology.arm_unit[arms1[idx]], kind="stable")]

    @property
    def beam_lengths(self) -> np.ndarray:
        """ndarray, shape (A, 2): b_l and b_r of every arm."""
        return np.linalg.norm(self.pins[:, [0, 2]] - self.pins[:, [1]], axis=2)

    @property
    def max_arm_length(self) -> float:
        """L_max^arm of Table 2: the largest b_l + b_r (mm)."""
        return float(self.beam_lengths.sum(axis=1).max())

    def with_pins(self, pins: np.ndarray) -> "Structure":
        """The same topology with new arm dimensions (anchor pins follow at t = 0)."""
        pins = np.asarray(pins, dtype=float)
        flat = pins.reshape(-1, 2)
        a, b = self.topology.anchor
        t0 = np.stack([flat[a], flat[b]])
        return replace(self, pins=pins, anchor_t0=t0)

    def with_records(self, *, fabrication=None, metrics=None) -> "Structure":
        """The same structure with new ``fabrication`` or ``metrics`` records."""
        return replace(self,
                       fabrication=self.fabrication if fabrication is None else fabrication,
                       metrics=self.metrics if metrics is None else metrics)
