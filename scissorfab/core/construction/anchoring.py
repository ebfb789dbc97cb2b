"""Where a closed structure is driven from: an anchor whose deployment does not lock.

A closed structure closes exactly only at t = 0 and t = 1. In between, its least-squares
deployment (Eq. 7) spreads the misfit over the joints, and a long lazy-tong segment turns
tiny joint deflections into large changes of its span, so the pose can drift until a unit
flips (a jam). Where that happens depends on which unit line drives the ring. The anchor
is X11's left unit line, so choosing it is choosing which matched vertex the ring is
numbered from; :func:`choose_anchor` tries vertices in a spread-out order and keeps the
first whose deployment reaches the target state without a lock.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..kinematics.simulate import simulate
from ..model.bars import EXACT_DEFLECTION
from ..model.structure import Structure

__all__ = ["AnchorCheck", "check_anchor", "choose_anchor", "spread_order", "ANCHOR_TRIES",
           "ANCHOR_CHECK_SAMPLES", "CLOSURE"]

#: Anchors tried per structure, and samples of each deployment check.
ANCHOR_TRIES = 6
ANCHOR_CHECK_SAMPLES = 21
#: Largest deflection (mm) at t = 1 for the deployment to count as reaching the target:
#: the exact-closure bar.
CLOSURE = EXACT_DEFLECTION


@dataclass(frozen=True, slots=True)
class AnchorCheck:
    """The deployment check of one anchor.

    Attributes
    ----------
    vertex : int
        Matched vertex of the anchor.
    reach : float
        Time of the first lock, 1.0 when there is none.
    closes : bool
        No lock, and the ring is closed again at t = 1 (not on another branch).
    D_max : float
        Largest deflection over the check's samples (mm).
    message : str
    """

    vertex: int
    reach: float
    closes: bool
    D_max: float
    message: str

    @property
    def deploys(self) -> bool:
        return self.reach == 1.0 and self.closes

    def describe(self) -> str:
        if self.deploys:
            return "deploys without a lock"
        if self.reach == 1.0:
            return "reaches t = 1 on another branch (the ring stays open there)"
        return f"locks at t = {self.reach:.3g}"


def check_anchor(structure: Structure, vertex: int) -> AnchorCheck:
    """Simulate the deployment (``ANCHOR_CHECK_SAMPLES`` samples, default solver)."""
    dep = simulate(structure, samples=ANCHOR_CHECK_SAMPLES)
    reach = float(dep.locks[0].t) if dep.locks else 1.0
    closes = bool(not dep.locks and dep.times[-1] == 1.0
                  and dep.deflections[-1].max() <= CLOSURE)
    return AnchorCheck(vertex, reach, closes, dep.D_max, dep.message)


def spread_order(k: int) -> list:
    """0, then the other indices of range(k) in a low-discrepancy (golden ratio) order."""
    order, seen = [0], {0}
    for i in range(1, 8 * k):
        j = int(((i * 0.6180339887498949) % 1.0) * k)
        if j not in seen:
            seen.add(j)
            order.append(j)
        if len(order) == k:
            break
    return order + [j for j in range(k) if j not in seen]


def choose_anchor(renumber: Callable[[int], Structure], count: int, *,
                  tries: int = ANCHOR_TRIES) -> tuple:
    """The first anchor, in :func:`spread_order`, whose deployment deploys.

    Parameters
    ----------
    renumber : callable
        ``renumber(k)`` is the structure numbered from matched vertex k.
    count : int
        Number of matched vertices.

    Returns
    -------
    (int, list of AnchorCheck)
        The vertex chosen (the one that got farthest when none deploys) and every check.
    """
    checks = []
    for k in spread_order(count)[:tries]:
        check = check_anchor(renumber(k), k)
        checks.append(check)
        if check.deploys:
            return k, checks
    best = max(checks, key=lambda c: (c.reach, -c.D_max))
    return best.vertex, checks
