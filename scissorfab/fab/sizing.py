"""The least size at which a structure's parts can be made.

Scissor structures scale: the construction (paper §5) of shapes s times larger, with a unit
size s times larger, is the same structure s times larger, and so is its deployment. The
parts do not: holes, walls, arm widths and pin heads keep their sizes. So one simulation of
the structure as drawn tells at which scale every part would fit:

* a beam of length b carries its two holes and the wall between them (hole + wall) from
  ``s = (hole + wall) / b``;
* two pieces whose centre lines (beams, or joint centres) come within d of each other at
  some time, with half-widths r_i and r_j, clear by ``margin`` from
  ``s = (r_i + r_j + margin) / d``; pieces the clearance check never pairs (other
  layers, an arm and its own joints) do not count, as there.

Pairs farther apart than ``margin`` at the drawn size only get farther apart when scaled
up, so the clearance check's own narrow phase, searched to ``margin``, finds every pair
that can set a scale of 1 or more. To resolve smaller scales (how far a design could
shrink), the search reaches as far as a pair can be and still bind at ``least``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.kinematics.simulate import simulate
from ..core.model.structure import Structure
from ..errors import Code, FabricationError, Problem
from .clearance import _near_pieces, _pieces, sample_times
from .params import FIT, LIP, MM, WALL, FabricationParams
from .sizes import least_beam
from .pins import plan_pins

__all__ = ["CLEAR_MARGIN", "SMALLEST_PIN", "SizeNeed", "measure_size_need", "round_scale_up",
           "smaller_parts", "smallest_parts"]

#: Least gap (mm) the sizing leaves between any two parts of the constructed structure:
#: room for a print's few-tenths error and for the optimiser, which keeps same-layer arms
#: an arm width plus the hole clearance apart but may move them up to that.
CLEAR_MARGIN = 0.3 * MM

#: Smallest printed pin the sizing suggests instead of scaling (a 2 mm pin prints on
#: resin and fine FDM nozzles).
SMALLEST_PIN = 2.0 * MM


@dataclass(frozen=True, slots=True)
class SizeNeed:
    """What the parts of one structure need of its size.

    Attributes
    ----------
    scale : float
        Least factor of the structure's size at which every part can be made: the larger
        of ``beam_scale`` and ``clearance_scale``; at most 1 when it can be made as it is,
        ``inf`` when no scale helps (two centre lines cross). Exact down to the ``least``
        it was measured with; a smaller need is reported as ``least``.
    beam_scale : float
        Least factor at which the shortest beam carries its holes and their wall.
    clearance_scale : float
        Least factor at which every pair of parts clears by ``margin`` (0 when no pair
        comes within ``margin``).
    contact_scale : float
        Least factor at which no two parts overlap (the clearance check's verdict).
    limit : str
        What sets ``scale``, in words (the beam, or the two parts and the time).
    shortest_beam : float
        The shortest beam (mm).
    closest_arms : float
        Least centre-line distance of two same-layer arms the check pairs (mm; ``inf``
        when none come within ``margin`` of touching).
    margin : float
        The gap asked for (mm).
    deploys : bool
        Whether the simulation reached every sampled time (else the scale is only what the
        reached times need).
    converged : bool
        Whether, moreover, every pose converged to the solver's tolerance: one that did
        not is near a bifurcation, where finer or coarser steps may deploy another way.
    """

    scale: float
    beam_scale: float
    clearance_scale: float
    contact_scale: float
    limit: str
    shortest_beam: float
    closest_arms: float
    margin: float
    deploys: bool
    converged: bool = True

    @property
    def fits(self) -> bool:
        """Whether every part can be made, with ``margin`` to spare, at the structure's
        own size."""
        return self.scale <= 1.0 + FIT

    @property
    def overlaps(self) -> bool:
        """Whether, at the structure's own size, a beam cannot carry its holes or two
        parts overlap somewhere in the deployment: it cannot be built as it is."""
        return max(self.beam_scale, self.contact_scale) > 1.0 + FIT


def measure_size_need(structure: Structure, params: FabricationParams, *,
                      margin: float = CLEAR_MARGIN, samples: int = 51,
                      deployment=None, least: float = 1.0) -> SizeNeed:
    """How much larger ``structure`` must be for its parts to be made with ``params``.

    Parameters
    ----------
    structure : Structure
    params : FabricationParams
    margin : float
        Least gap between two parts (mm).
    samples : int
        Interior sampled times of the deployment, as :func:`~.clearance.check_clearance`.
    deployment : Deployment, optional
        A simulation of ``structure`` at :func:`~.clearance.sample_times` to reuse.
    least : float
        The smallest scale to resolve, in (0, 1]: 1 answers whether and how much larger
        it must be; less also says how much smaller it could be (a wider search).

    Returns
    -------
    SizeNeed
    """
    params.check()
    if not 0 < least <= 1:
        raise FabricationError(Problem("least", f"must be in (0, 1], got {least!r}", Code.VALUE))
    beams = np.asarray(structure.beam_lengths, dtype=float)
    need_beam = least_beam(params.hole_diameter)
    at = np.unravel_index(int(np.argmin(beams)), beams.shape)
    shortest = float(beams[at])
    beam_scale = need_beam / shortest if shortest > 0 else math.inf
    plan = plan_pins(structure, params)
    times = sample_times(samples)
    dep = deployment if deployment is not None else simulate(structure, times=times)
    deploys = len(dep.times) == len(times) and dep.status != 2
    converged = deploys and dep.status == 0
    if not math.isfinite(beam_scale):
        return SizeNeed(math.inf, math.inf, 0.0, 0.0, "a beam has no length", shortest,
                        math.inf, float(margin), deploys, converged)
    # Measured at the size the beams need (when larger): no answer is smaller, and a
    # structure far too small would otherwise put every part near every other.
    base = max(beam_scale, 1.0)
    # (at that size, only pairs that bind above it can set the answer)
    pairs = _closest_pairs(structure, params, plan, dep, base=base, margin=margin,
                           least=least if base <= 1.0 else 1.0)
    clear_scale, touch_scale, closest, limit = pairs
    if beam_scale >= clear_scale:
        arm = structure.topology.ids[at[0]]
        limit = (f"beam {('o-l', 'o-r')[at[1]]} of arm {arm} is {shortest:.3g} mm, shorter "
                 f"than its {params.hole_diameter:g} mm holes plus a {WALL:g} mm wall "
                 f"({need_beam:g} mm)")
    return SizeNeed(scale=max(beam_scale, clear_scale, least), beam_scale=beam_scale,
                    clearance_scale=clear_scale, contact_scale=touch_scale, limit=limit,
                    shortest_beam=shortest, closest_arms=closest, margin=float(margin),
                    deploys=deploys, converged=converged)


#: Samples searched at once: bounds the memory of the candidate pairs.
_BLOCK = 4


def _closest_pairs(structure, params, plan, dep, *, base: float, margin: float,
                   least: float):
    """Over the deployment of ``structure`` drawn ``base`` times larger: the scales (of
    the drawn size) at which every pair clears by ``margin`` and at which none overlaps,
    the least centre-line distance of two arms (mm, at the drawn size) and what sets the
    first scale. Pairs that bind only below ``least`` (of the ``base`` size) are not
    searched."""
    big = structure.with_pins(structure.pins * base)
    parts = _pieces(big, params, plan)
    widest = 2 * float(parts.radius.max())
    # a pair binds at scale s when d <= (r + margin) / s: at ``least``, its gap is at
    # most (r + margin) / least - r, largest for the widest pair of pieces
    search = margin if least >= 1 else (widest + margin) / least - widest
    names = structure.topology.ids + plan.ids
    clear, touch, closest, limit = 0.0, 0.0, math.inf, ""
    for first in range(0, len(dep.times), _BLOCK):
        block = _Poses(dep.times[first:first + _BLOCK], dep.angles[first:first + _BLOCK],
                       base * dep.offsets[first:first + _BLOCK])
        pieces, _, (k, i, j, gap), _ = _near_pieces(big, params, block, plan, search,
                                                    pieces=parts)
        if not len(gap):
            continue
        radii = pieces.radius[i] + pieces.radius[j]
        dist = np.maximum(gap + radii, 0.0) / base          # at the drawn size
        with np.errstate(divide="ignore"):
            inverse = 1.0 / dist                            # inf where centre lines meet
        need = (radii + margin) * inverse
        touch = max(touch, float((radii * inverse).max()))
        arms = (pieces.arm[i] >= 0) & (pieces.arm[j] >= 0)
        if arms.any():
            closest = min(closest, float(dist[arms].min()))
        m = int(np.argmax(need))
        if need[m] > clear:
            clear = float(need[m])
            a, b = names[pieces.part[i[m]]], names[pieces.part[j[m]]]
            limit = (f"{a} and {b} come within {dist[m]:.3g} mm of each other at "
                     f"t = {block.times[k[m]]:.2f} (centre lines; they need "
                     f"{radii[m] + margin:.3g} mm to clear by {margin:g} mm)")
    return clear, touch, closest, limit


@dataclass(frozen=True, slots=True)
class _Poses:
    """The sampled arm poses of a part of a deployment (what the clearance table reads)."""

    times: np.ndarray
    angles: np.ndarray
    offsets: np.ndarray


def _tenths_down(value: float) -> float:
    """``value`` rounded down to 0.1 mm (what a part's size is given in)."""
    return math.floor(value * 10 + 1e-9) / 10


def round_scale_up(scale: float) -> float:
    """``scale`` rounded up to two significant figures (2.37 -> 2.4, 13.2 -> 14)."""
    if not math.isfinite(scale) or scale <= 0:
        return scale
    step = 10.0 ** (math.floor(math.log10(scale)) - 1)
    return round(math.ceil(scale / step - 1e-9) * step, 10)


def smallest_parts(params: FabricationParams) -> FabricationParams:
    """``params`` with the smallest printed parts the sizing offers: a
    :data:`SMALLEST_PIN` pin (unless the pin is already thinner), the least head rim
    around its hole and the narrowest arm that carries the hole between two walls."""
    pin = min(params.pin_diameter, SMALLEST_PIN)
    hole = pin + 2 * params.hole_clearance
    arm = math.ceil((hole + 2 * WALL) * 10 - 1e-9) / 10
    return replace(params, pin_diameter=pin, arm_width=min(params.arm_width, arm),
                   head_diameter=round(min(params.head_diameter, hole + 2 * LIP), 2))


def smaller_parts(structure: Structure, params: FabricationParams, need: SizeNeed, *,
                  deployment=None) -> dict | None:
    """Smaller printed parts that let ``structure`` be made at its own size, or None.

    Tries, in order, and keeps the first that :func:`measure_size_need` finds fitting:
    pin heads with the least rim around the hole; also the widest arm that clears the
    closest same-layer arms; also the thickest pin (at least :data:`SMALLEST_PIN`, in
    0.1 mm steps) whose hole the shortest beam still carries, with its heads.

    Returns
    -------
    dict or None
        The ``[fabrication]`` keys to change, with their new values.
    """
    if params.process != "print" or params.pin_kind != "printed":
        return None
    if deployment is None:      # one simulation for every try: the parts do not move it
        deployment = simulate(structure, times=sample_times(51))
    play = 2 * params.hole_clearance
    width = _tenths_down(min(params.arm_width, need.closest_arms - need.margin))
    # the pin's hole fits the shortest beam (hole + wall) and the arm (hole + 2 walls)
    pin = _tenths_down(min(params.pin_diameter, need.shortest_beam - WALL - play,
                           width - 2 * WALL - play))

    def heads(d):
        return round(min(params.head_diameter, d + play + 2 * LIP), 2)

    tries = [{"head_diameter": heads(params.pin_diameter)},
             {"head_diameter": heads(params.pin_diameter), "arm_width": width}]
    if pin >= SMALLEST_PIN - FIT:
        tries.append({"pin_diameter": pin, "head_diameter": heads(pin), "arm_width": width})
    for keys in tries:
        changed = {k: v for k, v in keys.items() if v != getattr(params, k)}
        if not changed:
            continue
        small = replace(params, **changed)
        if small.problems():
            continue
        try:
            again = measure_size_need(structure, small, margin=need.margin,
                                      deployment=deployment)
        except FabricationError:    # a rule the smaller parts break rules them out
            continue
        if again.fits:
            return changed
    return None
