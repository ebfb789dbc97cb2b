"""The sizing rules of the paper's designs: does a design pass, and the grid search.

Used by ``make_paper_designs.py --check`` and ``--search``. Unlike the rest of the tools
this needs the scissorfab package: :func:`evaluate` checks the constructed structure
(topology construction, then the build's gates with the design's ``[fabrication]``:
``scissorfab.acceptance.check_build``), and
:func:`search` builds every candidate as ``scissorfab build`` does, on Dask, through
:mod:`scissorfab.sweep`.
"""

from __future__ import annotations

import math
from dataclasses import replace

#: Least gap (mm) between any two printed parts over the deployment of the constructed
#: structure: the clearance check's verdict with room for a print's few-tenths error and
#: for construction changes of a few microns.
MARGIN = 0.3

#: Each pair must still need no scaling with the target this much smaller.
FEASIBLE_MARGIN = 0.1

#: The grid of :func:`search`: the diagonal as a multiple of the design's SIZING diagonal
#: (smallest first: the search stops at the first size where any configuration passes),
#: then shrink, u0 and e0 as in :class:`Sizing`.
GRID = {"scale": (1.0, 1.25, 1.5, 1.75), "shrink": (0.4, 0.5, 0.6, 0.7),
        "u0": (0.3, 0.4, 0.5, 0.6, 0.8), "e0": (0.15, 0.2, 0.3, 0.4)}


def evaluate(text: str) -> dict:
    """Build a design (TOML text) as ``scissorfab build`` does and say whether it passes.

    A design passes when it constructs with its own ``[topology]`` keys, the target needs
    no scaling, and the constructed structure passes the build's gates
    (:func:`scissorfab.acceptance.check_build` at the 53 times of the build's clearance
    check): it deploys from t = 0 to 1 without a lock, its envelope meets the envelope bar
    in both states, and (print designs) its arms print with its own ``[fabrication]``
    without a collision, and clear each other by ``MARGIN`` over the deployment.

    Returns a dict: ``ok``, ``why`` (the first rule broken), ``units``, ``L_max``,
    ``min_gap``, ``E_shape`` (t = 0 plus t = 1, mm), ``collisions`` and
    ``feasible_margin`` (whether it also needs no scaling with the target
    ``FEASIBLE_MARGIN`` smaller: a preference of :func:`search`, not a rule).

    A wood design is built from the optimiser's straight arms, so that structure's slats
    must clear instead (:func:`_evaluate_wood`).
    """
    from scissorfab.acceptance import check_build
    from scissorfab.core.model.geometry import Curve
    from scissorfab.core.construction.topology import construct
    from scissorfab.errors import ScissorfabError
    from scissorfab.io.design_file import parse_design
    from scissorfab.pipeline import construct_design

    row = {"ok": False, "why": "", "units": None, "L_max": None, "min_gap": None,
           "E_shape": None, "collisions": None, "feasible_margin": None}
    design = parse_design(text)
    top = design.topology
    try:
        con = construct_design(design)
    except ScissorfabError as exc:
        row["why"] = f"construction: {exc}"
        return row
    s = con.structure
    row.update(units=s.n_units, L_max=float(s.max_arm_length))
    if con.target_scale != 1.0:
        row["why"] = f"target scaled by {con.target_scale:.4g}"
        return row
    printed = design.fabrication.process == "print"
    try:
        # the parts' own errors come only after the deployment and the envelope pass
        gates = check_build(s, design.fabrication if printed else None, samples=51)
    except ScissorfabError as exc:
        row["why"] = f"fabrication: {exc}"
        return row
    if not gates.deploys:
        row["why"] = f"deployment: {gates.deployment.message}"
        return row
    if gates.missed:
        row["why"] = f"envelope bar missed at t = {gates.missed[0]:g}"
        return row
    row["E_shape"] = gates.E_shape[0] + gates.E_shape[1]
    if design.fabrication.process == "wood":
        return _evaluate_wood(design, row)
    if printed:
        clear = gates.clearance
        row.update(collisions=len(clear.collisions), min_gap=clear.min_gap)
        if not gates.clears:
            row["why"] = f"collisions: {clear.message}"
            return row
        if clear.min_gap is not None and clear.min_gap < MARGIN:
            row["why"] = f"min_gap {clear.min_gap:.3g} mm < {MARGIN:g} mm"
            return row
    # A preference, not a rule: the pair still needs no scaling with the target
    # FEASIBLE_MARGIN smaller about its bounding-box centre
    pts = design.target.points
    f = 1.0 - FEASIBLE_MARGIN
    small = f * pts + 0.5 * (1.0 - f) * (pts.min(0) + pts.max(0))
    try:
        construct(design.source, Curve(small, design.target.closed),
                  correspondence=top["correspondence"], u0=top["u0"], e0=top["e0"],
                  ratio=top["ratio"], scale_target=False)
        row["feasible_margin"] = True
    except ScissorfabError:
        row["feasible_margin"] = False
    row["ok"] = True
    return row


def search(design_text, base, grid=None, *, say=print, workers=None, scheduler=None):
    """The best sizing over ``grid`` (default ``GRID``; keys replace its axes), each
    candidate built by ``scissorfab sweep``'s machinery (:func:`scissorfab.sweep.run_sweep`,
    which runs ``scissorfab build`` on Dask: a local cluster, or ``scheduler``'s).

    ``design_text(sizing)`` gives the design's TOML for a sizing; sizings are ``base``
    with ``diagonal``, ``shrink``, ``u0`` and ``e0`` replaced (``dataclasses.replace``).
    Sizes are tried smallest first, every configuration of one size in one sweep, and the
    search stops at the first size where some candidate builds (and, printed, clears by
    ``MARGIN``); among those it keeps, printed, the longest arms (fewest units) then the
    widest least gap, and wooden, the best fit. Returns ``(sizing, record)`` or None.
    """
    from scissorfab.sweep import Candidate, run_sweep

    grid = {**GRID, **(grid or {})}
    for scale in grid["scale"]:
        diagonal = None if base.diagonal is None else round(base.diagonal * scale, 1)
        sizings = [replace(base, diagonal=diagonal, shrink=shrink, u0=u0, e0=e0)
                   for shrink in grid["shrink"] for u0 in grid["u0"] for e0 in grid["e0"]]
        candidates = [Candidate(k + 1, {}, design_text(sz)) for k, sz in enumerate(sizings)]
        run = run_sweep(candidates, workers=workers, scheduler=scheduler)
        best = None
        for k, sz in enumerate(sizings, start=1):
            r = run.records[k]
            wood = "process = \"wood\"" in candidates[k - 1].text
            gap = r["least_gap"]
            ok = r["status"] == "built" and (wood or gap is None or gap >= MARGIN)
            say(f"  diagonal {diagonal} shrink {sz.shrink:g} u0 {sz.u0:g} e0 {sz.e0:g}: "
                + (f"ok, {r['units']} units, L_max {r['L_max_arm']:.1f} mm, least gap "
                   f"{gap}, E_shape {r['E_shape']:.3g}" if ok else
                   f"{r['status']}: {(r['reason'] or f'least gap {gap} mm < {MARGIN:g}')[:110]}"))
            if ok:
                key = ((-r["E_shape"], r["L_max_arm"]) if wood else
                       (r["L_max_arm"], gap if gap is not None else math.inf))
                if best is None or key > best[0]:
                    best = (key, sz, r)
        if best is not None:
            return best[1], best[2]
    return None


#: Wood: least gap (mm) between two slats of the straight-arm structure that ``build``
#: makes (the optimiser's result, not the bent constructed one): cut plywood is true to a
#: few tenths, like a print.
WOOD_MARGIN = 0.3


def _evaluate_wood(design, row: dict) -> dict:
    """The rest of :func:`evaluate` for a wood design: the straight-arm optimisation that
    ``build`` runs (paper Sec. 7) must give a valid structure whose slats clear each other
    by ``WOOD_MARGIN``; ``units``, ``L_max`` and ``E_shape`` are then that structure's
    (``E_shape`` Eq. 14 over K samples, as ``report.json``), ``E_shape_constructed`` the
    constructed one's."""
    from scissorfab.errors import ScissorfabError
    from scissorfab.fab.clearance import check_clearance, sample_times
    from scissorfab.pipeline import design_structure

    row["E_shape_constructed"] = row["E_shape"]
    row["feasible_margin"] = True
    try:
        outcome = design_structure(design)
    except ScissorfabError as exc:
        row["why"] = f"optimiser: {exc}"
        return row
    s = outcome.structure
    row.update(units=s.n_units, L_max=float(s.max_arm_length),
               E_shape=float(s.metrics["E_shape"]))
    try:
        clear = check_clearance(s, design.fabrication, times=sample_times(51))
    except ScissorfabError as exc:
        row["why"] = f"fabrication: {exc}"
        return row
    row.update(collisions=len(clear.collisions), min_gap=clear.min_gap)
    if clear.collisions or not clear.complete:
        row["why"] = f"collisions: {clear.message}"
        return row
    if clear.min_gap is not None and clear.min_gap < WOOD_MARGIN:
        row["why"] = f"min_gap {clear.min_gap:.3g} mm < {WOOD_MARGIN:g} mm"
        return row
    row["ok"] = True
    return row
