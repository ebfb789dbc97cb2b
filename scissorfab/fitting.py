"""Unit size and object size for the parts a design is made of, decided before optimising.

The construction (paper §5) sizes its units from the shapes alone; a print's holes, walls
and arm widths do not shrink with them. :func:`fit_units` measures what the constructed
structure's parts need (:func:`~scissorfab.fab.sizing.measure_size_need`: one simulation,
no solids) and, when the design leaves ``[topology] u0`` to the default, tries larger
units, which are fewer and longer and stand farther apart at t = 0. What is left is a
size: :func:`size_advice` says in one line at which scale the pair builds (and, where
they exist, which smaller pins and arms would build it as drawn), and :func:`scale_design`
makes that design for ``scissorfab build --fit``.
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .acceptance import COVER_BAR, SHAPE_BAR
from .core.model.tolerance import TOL
from .errors import Code, Problem, TopologyError

if TYPE_CHECKING:
    from .core.construction.topology import Construction
    from .fab.sizing import SizeNeed

__all__ = ["UNIT_STEPS", "RATIOS", "FIT_SAFETY", "LINE_CHAIN_TRIES", "PART_KEYS", "UnitFit",
           "fit_units", "fit_line_chain", "fit_smaller_parts", "measure_construction",
           "scale_design", "size_advice", "fit_scale", "SizingNote", "SIZINGS", "sizing_of"]

#: How a printed design was made buildable at a size its parts fit: as it is, as a line
#: chain, with smaller printed parts (both at the drawn size), or scaled up (``--fit``).
SIZINGS = ("as drawn", "line chain", "smaller parts", "scaled")


class SizingNote(str):
    """The build's note on how a design was sized, which reads as its sentence.

    A ``str`` (the report's notes hold it as text); ``how`` says the same as one of
    :data:`SIZINGS`, for callers to act on.
    """

    how: str

    def __new__(cls, text: str, how: str):
        if how not in SIZINGS:
            raise ValueError(f"how: must be one of {SIZINGS}, got {how!r}")
        obj = super().__new__(cls, text)
        obj.how = how
        return obj

    def __reduce__(self):
        return (SizingNote, (str(self), self.how))


def sizing_of(note) -> str:
    """The :data:`SIZINGS` entry of a sizing step's note ("" when the design was built as
    it is, which is "as drawn")."""
    return note.how if isinstance(note, SizingNote) else "as drawn"

#: Unit sizes tried, as multiples of the construction's default u0, while the default's
#: parts overlap (:func:`fit_units` says which of them is kept).
UNIT_STEPS = (1.5, 2.25, 3.375, 5.0625, 7.59375)
#: Ratios u0 / u1 tried when the design gives none: a larger ratio puts fewer units on a
#: segment for the same u0 (Eq. 10), which some pairs need and others do not.
RATIOS = (2.0, 3.0, 4.0)
#: The scale offered is the measured one times this, rounded up: construction steps
#: (halved unit sizes, chosen top sides) are not exactly proportional to the size.
FIT_SAFETY = 1.02


@dataclass(frozen=True, slots=True)
class UnitFit:
    """The construction chosen for a printed design, and what its parts need.

    Attributes
    ----------
    construction : Construction
    need : SizeNeed
        Of ``construction``'s structure, with the design's ``[fabrication]``.
    tried : tuple of str
        One phrase per other unit size tried, in order.
    options : tuple of (Construction, SizeNeed)
        Every construction measured, the default's first.
    """

    construction: Construction
    need: SizeNeed
    tried: tuple = ()
    options: tuple = ()


def _construct(design, u0, ratio):
    from .core.construction.topology import construct

    top = design.topology
    return construct(design.source, design.target,
                     correspondence=top.get("correspondence", "auto"), u0=u0,
                     e0=top.get("e0"), ratio=ratio)


def measure_construction(design, con):
    """:class:`~scissorfab.fab.sizing.SizeNeed` of a construction's printed parts."""
    from .fab.sizing import measure_size_need

    return measure_size_need(con.structure, design.fabrication)


def _candidates(design, con, ratio, steps):
    """Constructions with larger units (:data:`UNIT_STEPS`) at ``ratio``, each with its
    need, while they fit the edges and the envelope bar; and a phrase for every try.

    At the design's own ratio the steps multiply ``con``'s u0; at another, the default
    construction at that ratio comes first and its u0 is the one multiplied."""
    out, tried = [], []
    own = ratio == design.topology.get("ratio", 2.0)
    base = con.u0 if own else None
    steps = steps if own else (1.0,) + steps
    for step in steps:
        try:
            bigger = _construct(design, None if base is None else base * step, ratio)
        except TopologyError:
            size = "the default u0" if base is None else f"{base * step:.4g}"
            tried.append(f"{size} at ratio {ratio:g} (does not fit the shortest edges)")
            break       # larger units fit the edges no better
        base = bigger.u0 if base is None else base
        where = f"{bigger.u0:.4g} at ratio {ratio:g}"
        q = bigger.quality
        if q["shape_ratio"] > SHAPE_BAR or q["coverage_ratio"] > COVER_BAR:
            tried.append(f"{where} (misses the envelope bar)")
            break       # the envelope only gets farther from the curves with larger units
        if bigger.target_scale > con.target_scale * (1 + TOL.relative):
            tried.append(f"{where} (scales the target)")
            continue
        got = measure_construction(design, bigger)
        tried.append(f"{where} ({bigger.structure.n_units} units, needs {got.scale:.3g}x)")
        out.append((bigger, got))
        if got.fits and got.converged:
            break       # larger units would only fit the shapes less well
    return out, tried


def fit_units(design, con, *, steps=UNIT_STEPS, ratios=RATIOS,
              parts: str = "printed parts") -> UnitFit:
    """The construction to build for a printed design, chosen for its parts.

    A design's own ``[topology] u0`` is kept and only measured. With the default, the
    default construction is kept when its parts do not overlap; otherwise larger units
    (:data:`UNIT_STEPS`) are tried, at the design's ``ratio`` or, when it gives none, at
    each of :data:`RATIOS`; each within the envelope bar and needing no more scaling of
    the target than the default. Constructions that deploy over the sampled times come
    first; of those whose parts clear by the sizing margin, the one with the fewest units
    is kept; else the fewest of those that do not overlap; else the one that needs the
    least scaling.

    Parameters
    ----------
    design : Design
    con : Construction
        The default construction of ``design``.
    steps : tuple of float
        Unit sizes tried, as multiples of the default u0, ascending.
    ratios : tuple of float
        Ratios u0 / u1 tried when the design gives none.
    parts : str
        What the design's ``[fabrication]`` parts are, for the note on the unit size.
    """
    need = measure_construction(design, con)
    if design.topology.get("u0") is not None or not need.overlaps:
        return UnitFit(con, need, options=((con, need),))
    if need.beam_scale > steps[-1]:
        # beams grow about in proportion to u0: when even the largest units could not
        # carry the holes, only a larger drawing can, and the default is what scales
        return UnitFit(_warned(con, need), need, options=((con, need),))
    given = "ratio" in design.topology_given
    ratios = (design.topology.get("ratio", 2.0),) if given else ratios
    found, tried = [(con, need)], []
    for ratio in ratios:
        more, said = _candidates(design, con, ratio, steps)
        found += more
        tried += said

    def rank(item):
        c, n = item
        return (not n.deploys, not n.converged, not n.fits, n.overlaps,
                c.structure.n_units if not n.overlaps else n.scale, c.quality["shape_ratio"])

    chosen_con, chosen = min(found, key=rank)
    chosen_con = _warned(chosen_con, chosen)
    if chosen_con.u0 == con.u0 and chosen_con.u1 == con.u1:
        return UnitFit(chosen_con, need, tuple(tried), tuple(found))
    ratio = chosen_con.u0 / chosen_con.u1
    note = (f"u0 {con.u0:.4g} mm (the default) gave {con.structure.n_units} units whose "
            f"{parts} {'overlap' if need.overlaps else 'crowd'} ({need.limit}); "
            f"used u0 = {chosen_con.u0:.4g} mm and ratio {ratio:g}: "
            f"{chosen_con.structure.n_units} units"
            + ("" if chosen.overlaps else ", whose parts clear"))
    chosen_con = replace(chosen_con, messages=tuple(chosen_con.messages) + (note,))
    return UnitFit(chosen_con, chosen, tuple(tried), tuple(found))


def _warned(con, need):
    """``con`` with a message saying at which scale its parts fit, when they overlap."""
    if not need.overlaps:
        return con
    warn = (f"the printed parts cannot be made at this size ({need.limit}): it builds at "
            f"{fit_scale(need.scale):g}x (scissorfab build --fit)")
    return replace(con, messages=tuple(con.messages) + (warn,))


def fit_scale(scale: float) -> float:
    """The scale to offer for a measured need of ``scale``: with :data:`FIT_SAFETY`,
    rounded up to two figures."""
    from .fab.sizing import round_scale_up

    return round_scale_up(scale * FIT_SAFETY)


def size_advice(design, fit: UnitFit) -> Problem:
    """One line: why the design's parts cannot be made at its drawn size, and what would
    (a :class:`~.errors.Problem` of the design file, :attr:`~.errors.Code.PART_FIT`).

    The scale is given as the ``scale`` keys to set (the shapes' own ``scale`` times the
    factor); smaller printed parts are offered when some fit at the drawn size.
    """
    from .fab.sizing import measure_size_need, smaller_parts, smallest_parts

    need = fit.need
    where = str(design.path or "<design>")
    p = design.fabrication
    head = (f"[source] and [target] are too small for the "
            f"{p.arm_width:g} mm arms on {p.pin_diameter:g} mm pins of [fabrication]: "
            f"{need.limit}")
    if need.scale == float("inf"):
        return Problem("", head + "; no scale separates them (their centre lines cross): "
                       "change the shapes or [topology] u0", Code.PART_FIT, where=where)
    s = fit_scale(need.scale)
    src, tgt = design.scales
    keys = (f"set scale = {src * s:g} in [source] and [target]" if src == tgt else
            f"set scale = {src * s:g} in [source] and scale = {tgt * s:g} in [target]")
    line = f"{head}; it builds at {s:g}x this size: {keys}, or run scissorfab build --fit"
    small = smaller_parts(fit.construction.structure, p, need)
    if small:
        keys = ", ".join(f"{k} = {v:g}" for k, v in small.items())
        line += f"; or, at this size, set {keys} in [fabrication]"
    elif p.process == "print" and p.pin_kind == "printed":
        least = smallest_parts(p)
        if least != p:
            got = measure_size_need(fit.construction.structure, least, margin=need.margin)
            if got.scale < need.scale and math.isfinite(got.scale):
                keys = ", ".join(f"{k} = {getattr(least, k):g}" for k in
                                 ("pin_diameter", "head_diameter", "arm_width"))
                line += (f"; with the smallest printed parts ({keys} in [fabrication]) it "
                         f"builds at {fit_scale(got.scale):g}x")
    if fit.tried:
        c = fit.construction
        line += (f" ({len(fit.tried)} unit sizes tried; this is for "
                 f"u0 = {c.u0:.4g} mm at ratio {c.u0 / c.u1:g}: {c.structure.n_units} units)")
    return Problem("", line, Code.PART_FIT, where=where)


def scale_design(design, factor: float):
    """``design`` with both shapes (and any given u0, e0) ``factor`` times larger, about
    the origin, as if ``scale`` had been multiplied by ``factor`` in both."""
    from .core.model.geometry import Curve

    top = dict(design.topology)
    for key in ("u0", "e0"):
        if top.get(key) is not None:
            top[key] = top[key] * factor
    src, tgt = design.scales
    return replace(design,
                   source=Curve(design.source.points * factor, design.source.closed),
                   target=Curve(design.target.points * factor, design.target.closed),
                   topology=types.MappingProxyType(top), scales=(src * factor, tgt * factor))


#: Line chains tried for an open printed pair whose construction's parts overlap: (units
#: per target edge, u0 as a multiple of the line chain's default, ratio u0 / u1), fewest
#: units first. Neighbouring arms stand closest at t = 0 when u0 is large and at t = 1 when
#: u1 is small, so smaller and larger u0 and ratios are tried around the default.
LINE_CHAIN_TRIES = ((1, 1.0, 2.0), (1, 1.0, 3.0), (1, 1.0, 1.5), (1, 0.7, 2.0),
                    (1, 1.4, 2.0), (1, 0.7, 3.0), (1, 1.4, 3.0), (1, 0.7, 1.5),
                    (1, 1.4, 1.5), (2, 1.0, 2.0), (2, 1.0, 3.0), (2, 0.7, 2.0),
                    (2, 0.7, 3.0), (3, 1.0, 2.0))
#: The unit sizes and ratios searched for the smallest parts: finer than
#: :data:`UNIT_STEPS` and :data:`RATIOS`, as a pair that the default parts miss by a
#: little often fits smaller ones at a unit size between their steps.
FINE_UNIT_STEPS = tuple(sorted({round(1.5 ** k, 6) for k in range(1, 6)}
                               | {round(1.25 ** k, 6) for k in range(1, 10)}))
FINE_RATIOS = (2.0, 2.5, 3.0, 3.5, 4.0)
#: The finer search is not made when the smallest arms, scaling the need by their width,
#: would still leave it above this: on the desk pairs it found needs at most 7 % below
#: that estimate, and the closed pairs it skips need 1.5-2.2 by it.
HOPELESS = 1.4
#: Keys that size a print's parts: a design giving none of them may get smaller parts.
PART_KEYS = ("arm_width", "pin_diameter", "head_diameter", "hole_clearance", "pin_kind")


def fit_line_chain(design, fit: UnitFit):
    """An open printed pair, whose construction's parts overlap, as a line chain whose
    parts fit at the drawn size; or None.

    The line chain (straight units solved onto the target's vertices) has one unit per
    target edge or a few, far fewer and longer than the paper's construction gives, so
    its parts stand farther apart. It is tried only when the design leaves the method and
    the unit size to the build (no ``[topology] method``, ``u0``, ``e0``, ``ratio`` or
    ``correspondence``), in the order of :data:`LINE_CHAIN_TRIES`; the first whose parts
    clear by the sizing margin over a deployment that reaches every sampled time wins.

    Returns
    -------
    (Design, UnitFit, SizingNote) or None
        The design with ``[topology] method = "line-chain"`` (and the units per edge and
        u0 found), its fit, and a note saying why.
    """
    from .errors import ScissorfabError
    from .line_chains import LINE_CHAIN_U0, construct_line_chain_design

    given = set(design.topology_given) & {"method", "u0", "e0", "ratio", "correspondence"}
    if design.source.closed or design.target.closed or given:
        return None
    edges = np.linalg.norm(np.diff(design.target.points, axis=0), axis=1)
    for per, factor, ratio in LINE_CHAIN_TRIES:
        u0 = None if factor == 1.0 else factor * LINE_CHAIN_U0 * float(edges.mean())
        top = {**design.topology, "method": "line-chain", "units_per_edge": per, "u0": u0,
               "ratio": ratio}
        chain = replace(design, topology=types.MappingProxyType(top))
        try:
            con = construct_line_chain_design(chain)
        except ScissorfabError:
            continue        # the source cannot hold so many units, or no solve: next try
        need = measure_construction(chain, con)
        if need.deploys and need.fits:
            keys = (f"units_per_edge = {per}" + ("" if u0 is None else f", u0 = {u0:.4g}")
                    + f", ratio = {ratio:g}")
            note = SizingNote(
                f"the paper's construction's printed parts overlap at the drawn size "
                f"({fit.need.limit}); built as a line chain of {con.structure.n_units} "
                f"straight units instead ([topology] method = \"line-chain\", {keys}), "
                "whose parts clear", "line chain")
            return chain, UnitFit(con, need, options=((con, need),)), note
    return None


def fit_smaller_parts(design, fit: UnitFit):
    """A printed design whose part sizes are all defaults, with the largest smaller parts
    that fit at the drawn size; or None.

    The unit sizes are searched again (:func:`fit_units`) for the smallest printed parts
    (:func:`~scissorfab.fab.sizing.smallest_parts`); the construction found is then given
    the largest parts that still fit it (:func:`~scissorfab.fab.sizing.smaller_parts`),
    else the smallest.

    Returns
    -------
    (Design, UnitFit, SizingNote) or None
        The design with the smaller parts in its ``[fabrication]``, its fit and a note
        naming the keys.
    """
    from .fab.sizing import CLEAR_MARGIN, smaller_parts, smallest_parts

    p = design.fabrication
    if set(design.fabrication_given) & set(PART_KEYS) or p.pin_kind != "printed":
        return None
    least = smallest_parts(p)
    if fit.need.scale * (least.arm_width + CLEAR_MARGIN) / (p.arm_width + CLEAR_MARGIN) \
            > HOPELESS:
        return None     # the same-layer arms set the need, in proportion to their width
    small = replace(design, fabrication=least)
    found = fit_units(small, fit.options[0][0], steps=FINE_UNIT_STEPS, ratios=FINE_RATIOS,
                      parts=f"smallest printed parts ({least.arm_width:g} mm arms on "
                            f"{least.pin_diameter:g} mm pins)")
    if found.need.overlaps or not found.need.deploys:
        return None
    con = found.construction
    keys = smaller_parts(con.structure, p, measure_construction(design, con))
    if keys:
        small = replace(design, fabrication=replace(p, **keys))
        found = UnitFit(con, measure_construction(small, con), found.tried, found.options)
    else:
        keys = {k: getattr(least, k) for k in ("pin_diameter", "head_diameter", "arm_width")}
    named = ", ".join(f"{k} = {v:g}" for k, v in keys.items())
    note = SizingNote(
        f"the default {p.arm_width:g} mm arms on {p.pin_diameter:g} mm pins do not "
        f"fit at the drawn size ({fit.need.limit}); built with {named} in "
        f"[fabrication] (set the part sizes to keep others, or run scissorfab "
        f"build --fit to keep the defaults at {fit_scale(fit.need.scale):g}x this "
        "size)", "smaller parts")
    return small, found, note
