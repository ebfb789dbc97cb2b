"""Connect scissor units into one structure (paper Eqs. 1-2, with docs/paper-notes.md §1).

Inside a segment (Eq. 1) and across joint unit lines (Eq. 2 as corrected), consecutive
units connect the same way: A1.r of a unit joins A2.l of the next, and A2.r joins A1.l.
So a structure is one chain of units, closed or not, and every pin connection joins a
top-layer arm (A1) to a bottom-layer arm (A2).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ...errors import Code, Problem, StructureError
from .geometry import Curve
from .structure import Structure, Topology

__all__ = ["assemble", "chain_topology", "arm_id"]


def arm_id(segment: int, unit: int, arm: int) -> str:
    """Part id of an arm, 1-based in the text: segment 0, unit 2, arm 1 is ``S01U03A1``."""
    return f"S{segment + 1:02d}U{unit + 1:02d}A{arm}"


def chain_topology(counts: Sequence[int], *, closed: bool) -> Topology:
    """Topology of a chain of segments with ``counts[j]`` units each.

    Arms are numbered unit by unit: A1 of unit k is arm 2k, A2 is arm 2k + 1. The anchor
    is the left unit line of the first unit, and the envelope lists A1.l of every unit
    then, for an open chain, A2.r of the last (the pins of Eq. 13, in order).
    """
    counts = [int(c) for c in counts]
    if not counts or min(counts) < 1:
        raise StructureError(Problem(
            "segments", "every segment needs at least one unit", Code.VALUE))
    n = sum(counts)
    if closed and n < 2:
        raise StructureError(Problem(
            "segments", "a closed structure needs at least two units", Code.VALUE))
    seg = np.repeat(np.arange(len(counts)), counts)
    pos = np.concatenate([np.arange(c) for c in counts])
    k = np.arange(n)
    a1, a2 = 2 * k, 2 * k + 1
    revolute = np.stack([3 * a1 + 1, 3 * a2 + 1], axis=1)     # o with o: the joint of Eq. 4
    nxt = (k + 1) % n
    links = k if closed else k[:-1]
    # A1.r with A2.l of the next unit and A2.r with A1.l: Eq. 1 inside a segment, Eq. 2 across
    # a joint unit line
    pin_a = np.stack([3 * a1[links] + 2, 3 * a2[nxt[links]] + 0], axis=1)
    pin_b = np.stack([3 * a2[links] + 2, 3 * a1[nxt[links]] + 0], axis=1)
    pair = np.stack([pin_a, pin_b], axis=1).reshape(-1, 2)
    connections = np.concatenate([revolute, pair])
    envelope = list(3 * a1)
    if not closed:
        envelope.append(3 * a2[-1] + 2)
    ids = tuple(arm_id(int(s), int(p), side) for s, p in zip(seg, pos) for side in (1, 2))
    return Topology(
        n_arms=2 * n, connections=connections, closed=closed,
        anchor=np.array([3 * a1[0], 3 * a2[0]]), envelope=np.array(envelope),
        units=np.stack([a1, a2], axis=1), arm_segment=np.repeat(seg, 2),
        arm_unit=np.repeat(pos, 2), arm_side=np.tile([1, 2], n), ids=ids)


def assemble(segments: Sequence[np.ndarray], *, closed: bool, anchor_t1,
             source: Curve | None = None, target: Curve | None = None,
             fabrication=None, metrics=None) -> Structure:
    """Build a :class:`Structure` from per-segment unit pins at t = 0.

    Parameters
    ----------
    segments : sequence of ndarray, each of shape (n_j, 2, 3, 2)
        For every unit of the segment, the l, o, r pins of A1 and of A2 at t = 0.
    closed : bool
    anchor_t1 : array_like, shape (2, 2)
        Where A1.l and A2.l of the first unit are at t = 1.
    """
    arrays = [np.asarray(s, dtype=float) for s in segments]
    for j, s in enumerate(arrays):
        if s.ndim != 4 or s.shape[1:] != (2, 3, 2):
            raise StructureError(Problem(
                f"segments[{j}]", f"expected shape (n, 2, 3, 2), got {s.shape}", Code.VALUE))
    topology = chain_topology([len(s) for s in arrays], closed=closed)
    pins = np.concatenate(arrays).reshape(-1, 3, 2)
    flat = pins.reshape(-1, 2)
    return Structure(topology=topology, pins=pins,
                     anchor_t0=flat[topology.anchor], anchor_t1=np.asarray(anchor_t1, float),
                     source=source, target=target, fabrication=fabrication or {},
                     metrics=metrics or {})
