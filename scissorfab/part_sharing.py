"""Few distinct parts: the build's policy for sharing arm shapes after the optimiser.

The optimiser gives every arm its own dimensions. Here arms whose shapes lie within
``[optimize] part_tolerance`` of each other (:func:`.core.optimisation.sharing.share_shapes`)
are made one shape and optimised again with those shapes tied
(:mod:`.core.optimisation.tied`). The shared
structure is kept when it still closes within ``part_play`` (by default a fifth of the hole
clearance), fits its shapes within ``part_slack`` of the untied result (or within
:data:`FIT_FLOOR` of the target's diagonal) and makes no same-layer arms touch that did
not; otherwise a smaller tolerance is tried, and at the end the untied structure is kept.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, replace
from typing import Any

from .core.optimisation.sharing import share_shapes
from .core.model.tolerance import TOL

__all__ = ["SharingOutcome", "share_parts", "tries_constructed_first", "run_constructed",
           "keep_constructed", "count_parts", "PLAY_SHARE", "TOLERANCE_STEPS", "FEW_PARTS",
           "FIT_FLOOR"]

#: Default ``[optimize] part_play``: shared shapes may add deflection up to this fraction of
#: the hole clearance, well inside the play that print_job warns about (half the clearance).
PLAY_SHARE = 0.2
#: The fit may always grow by this fraction of the target's diagonal, however well the
#: untied structure fits: 10 % of a 0.09 mm E_shape is 0.009 mm, which no one can see on an
#: object 800 mm across, while a part fewer is one less to print.
FIT_FLOOR = 5e-4
#: Grouping of the constructed arms (mm): the units the construction made alike differ by
#: round-off only.
CONSTRUCTION_TOL = 0.05
#: Tolerances tried, as fractions of ``part_tolerance``, largest first.
TOLERANCE_STEPS = (1.0, 0.5, 0.25)
#: At most this many distinct arms are few already: sharing is not worth its seconds.
FEW_PARTS = 8
#: Outer iterations of one tied optimisation: a count, not seconds, so that the result does
#: not depend on how loaded the machine is (the design's time_limit still bounds it all).
TRY_ITERATIONS = 30


@dataclass(frozen=True, slots=True)
class SharingOutcome:
    """What sharing did.

    Attributes
    ----------
    structure, after, deployment
        The kept structure, its Table 2 row and dense deployment (the input's when no
        shared structure passed).
    parts_before, parts_after : int
        Distinct arms before and after (grouped as the bill of materials groups them).
    tolerance : float
        Tolerance of the kept sharing (mm); 0 when none was kept.
    message : str
        One line for the build's notes (no time in it, so that a build repeats word for
        word).
    seconds : float
        Time of the kept tied optimisation (0 when none was kept).
    """

    structure: object
    after: object
    deployment: object
    parts_before: int
    parts_after: int
    tolerance: float
    message: str
    seconds: float = 0.0

    def refused(self, reason: str) -> "SharingOutcome":
        """Nothing shared after all: a later check of the build refused the shared
        structure for ``reason``."""
        return SharingOutcome(None, None, None, self.parts_before, self.parts_before, 0.0,
                              f"parts: {self.parts_before} distinct arms; the shared "
                              f"structure was refused ({reason})")

    def to_dict(self) -> dict:
        return {"before": self.parts_before, "after": self.parts_after,
                "time_ms": round(1e3 * self.seconds, 3),
                "tolerance_mm": self.tolerance, "message": self.message}


def count_parts(structure) -> int:
    """Distinct arms of ``structure``, grouped as the bill of materials groups them."""
    from .fab.cutlist import group_parts  # the BOM's grouping is the one a maker sees

    return group_parts(structure).n_distinct


def share_parts(design, structure, after, deployment, *, optimize_options: dict,
                time_left: float = math.inf, say=None, workers: int | None = None,
                constructed=None, constructed_run: tuple | None = None) -> SharingOutcome:
    """Share arm shapes of an optimised ``structure`` when the result stays good enough.

    Parameters
    ----------
    design : Design
    structure : Structure
        The optimiser's result, with its Table 2 ``after`` row and dense ``deployment``.
    optimize_options : dict
        Keyword arguments for :func:`.core.optimisation.optimize.optimize` (samples, weight,
        separation, contact).
    time_left : float
        Seconds left of ``[optimize] time_limit``; every try runs at most
        :data:`TRY_ITERATIONS` iterations within them.
    say : callable, optional
        ``say(stage, info)`` progress.
    workers : int, optional
        Processes that run the tied optimisations of the tolerances at once (default: one
        per core, at most one per tolerance; 1 runs them one after another). The outcome
        is the same either way: the largest tolerance whose result passes is kept.
    constructed : Structure, optional
        The structure as constructed (same topology). Its arms come in few shapes (the
        parallel units of a segment are alike, the joint units symmetric), which the
        optimiser spreads apart; when they are fewer than any tolerance gives, they are
        tried first, tied, from the constructed geometry, and kept on the same terms.
    constructed_run : tuple, optional
        ``(result, seconds)`` of that tied run, made already by :func:`run_constructed`
        with the same options (it starts from the constructed geometry, not from
        ``structure``): it is judged here on this function's terms, not run again.
    """
    say = say or (lambda stage, info=None: None)
    tol = float(design.optimize.get("part_tolerance", 1.0))
    slack = float(design.optimize.get("part_slack", 0.1))
    before = count_parts(structure)
    keep = SharingOutcome(structure, after, deployment, before, before, 0.0,
                          f"parts: {before} distinct arms (shapes not shared)")
    if tol <= 0 or not math.isfinite(after.E_shape):
        return keep
    if before <= FEW_PARTS:
        return replace(keep, message=f"parts: {before} distinct arms, few already (at most "
                                     f"{FEW_PARTS}): shapes not shared")
    d_bar = max(after.D_max, _part_play(design))
    diagonal = structure.target.diagonal if structure.target is not None else 0.0
    e_bar = max(after.E_shape * (1.0 + slack), after.E_shape + FIT_FLOOR * diagonal,
                _part_fit(design)) + TOL.length
    optimize_options = _try_options(optimize_options)
    rule = _untied_rule(structure, deployment, optimize_options)
    tried = []
    tries = _tries(structure, before, tol=tol, constructed=constructed,
                   constructed_run=constructed_run)
    runs = _tied_runs(structure, tries, optimize_options,
                      deadline=time.monotonic() + time_left, workers=workers, say=say)
    with contextlib.closing(runs):      # closing stops the tries no longer needed
        for one, result, seconds in runs:
            if result is None:
                tried.append("the time limit was reached")
                break
            kept, why = _judged(one, result, seconds, structure=structure, after=after,
                                before=before, bars=(d_bar, e_bar), rule=rule)
            if kept is not None:
                return kept
            tried.append(f"{one.name}: {why}")
    if not tried:
        return keep
    return SharingOutcome(structure, after, deployment, before, before, 0.0,
                          f"parts: {before} distinct arms; sharing shapes did not keep the "
                          f"fit ({'; '.join(tried)})")


def _tries(structure, before: int, *, tol: float, constructed, constructed_run) -> list:
    """The :class:`_Try` of every grouping, in the order tried: the construction's shapes
    when fewest, then the tolerance steps, largest first, while they share anything."""
    tries = []
    for step in TOLERANCE_STEPS:
        shared = share_shapes(structure.pins, tol=tol * step)
        if shared.n_shapes >= before:
            break
        tries.append(_Try(tol * step, shared, f"{tol * step:g} mm"))
    if constructed is not None:
        # snapped to the construction's shapes, the tied run starts from its geometry
        shared = share_shapes(constructed.pins, tol=CONSTRUCTION_TOL)
        if shared.n_shapes < min([before] + [t.shared.n_shapes for t in tries]):
            # the fewest shapes, so tried first, like the largest tolerance
            tries.insert(0, _Try(CONSTRUCTION_TOL, shared,
                                 f"the construction's {shared.n_shapes} shapes", True,
                                 constructed_run))
    return tries


def _judged(one: "_Try", result, seconds: float, *, structure, after, before: int,
            bars: tuple, rule):
    """``(outcome, "")`` when the tied ``result`` of ``one`` is kept (it closes within
    ``bars[0]``, fits within ``bars[1]``, has fewer than ``before`` distinct arms and
    brings no pair closer than ``rule`` allows), else ``(None, why not)``."""
    d_bar, e_bar = bars
    row = result.after
    n = count_parts(result.structure)
    closer = _closer_pairs(rule, result)
    if (result.valid and result.structure is not structure and row.D_max <= d_bar
            and row.E_shape <= e_bar and n < before and not closer):
        how = one.name if one.constructed else f"shapes shared within {one.name}"
        return SharingOutcome(
            result.structure, row, result.deployment, before, n, one.tolerance,
            f"parts: {before} distinct arms -> {n} ({how}, optimised again tied; E_shape "
            f"{after.E_shape:.4g} -> {row.E_shape:.4g} mm, "
            f"D_max {after.D_max:.3g} -> {row.D_max:.3g} mm)", seconds), ""
    why = closer or _why(result, structure, n, before, d_bar, e_bar)
    # only the fit keeps them out: say how much more slack would keep them
    if (one.constructed and not closer and result.valid and row.D_max <= d_bar
            and row.E_shape > e_bar and after.E_shape > 0):
        from .fab.sizing import round_scale_up

        slack_needed = round_scale_up((row.E_shape / after.E_shape - 1.0) * 1.01)
        why += f" (part_slack = {slack_needed:g} would keep them)"
    return None, why


def _part_play(design) -> float:
    """``[optimize] part_play`` (mm): by default :data:`PLAY_SHARE` of the hole clearance."""
    play = design.optimize.get("part_play")
    return PLAY_SHARE * design.fabrication.hole_clearance if play is None else float(play)


def _part_fit(design) -> float:
    """``[optimize] part_fit`` (mm), 0 when not set."""
    return float(design.optimize.get("part_fit") or 0.0)


def _try_options(optimize_options: dict) -> dict:
    """The options of a tied run."""
    if optimize_options.get("straight_arms"):
        # the arms are straight already: no second, fitted start
        return dict(optimize_options, start="kept")
    return optimize_options


def tries_constructed_first(design, structure) -> bool:
    """Whether the build tries the construction's own shapes before any untied
    optimisation: the design sets ``[optimize] part_fit``, shares parts, and ``structure``
    (as constructed) has more than :data:`FEW_PARTS` arms."""
    return (bool(_part_fit(design)) and float(design.optimize.get("part_tolerance", 1.0)) > 0
            and structure.n_arms > FEW_PARTS)


def run_constructed(design, structure, *, optimize_options: dict,
                    time_left: float = math.inf) -> tuple | None:
    """The tied run of the construction's own shapes, before any untied optimisation.

    For a design that tries them first (:func:`tries_constructed_first`): the fewest
    parts the construction offers, optimised tied from the constructed geometry, as
    :func:`share_parts` would try them first. Returns ``(result, seconds)``, or None when
    the design does not ask for it or the construction's shapes are not fewer than its
    arms.

    Parameters
    ----------
    design : Design
    structure : Structure
        The structure as constructed.
    optimize_options : dict
        As for :func:`share_parts`.
    time_left : float
        Seconds this run may take.
    """
    if not tries_constructed_first(design, structure):
        return None
    shared = share_shapes(structure.pins, tol=CONSTRUCTION_TOL)
    if shared.n_shapes >= structure.n_arms:
        return None
    return _timed_tied_run(structure, shared, _try_options(optimize_options),
                           time.monotonic() + time_left)


def keep_constructed(design, structure, before, deployment, run: tuple | None, *,
                     optimize_options: dict) -> SharingOutcome | None:
    """The tied construction ``run`` (:func:`run_constructed`) as the build's result, with
    no untied optimisation, when it meets the design's own budgets: it fits within
    ``part_fit`` (E_shape, mm), closes within ``part_play`` and brings no same-layer arms
    into contact that the constructed structure (``structure``, with its Table 2
    ``before`` row and dense ``deployment``) keeps apart. None when it does not: the
    build then optimises the arms untied and shares them as usual (:func:`share_parts`
    judges the same run again on its terms).
    """
    if run is None or run[0] is None:
        return None
    result, seconds = run
    row = result.after
    n = count_parts(result.structure)
    play = _part_play(design)
    fit = _part_fit(design)
    if (not result.valid or row.D_max > play + TOL.length or row.E_shape > fit + TOL.length
            or _closer_pairs(_untied_rule(structure, deployment, optimize_options), result)):
        return None
    before_parts = count_parts(structure)
    return SharingOutcome(
        result.structure, row, result.deployment, before_parts, n, CONSTRUCTION_TOL,
        f"parts: the construction's {n} shapes, optimised tied, fit "
        f"within part_fit = {fit:g} mm (E_shape {before.E_shape:.4g} -> {row.E_shape:.4g} mm, "
        f"D_max {before.D_max:.3g} -> {row.D_max:.3g} mm): kept without optimising every "
        "arm on its own", seconds)


@dataclass(frozen=True, slots=True)
class _Try:
    """One grouping of the arms to optimise tied.

    Attributes
    ----------
    tolerance : float
        The grouping's tolerance (mm).
    shared : SharedShapes
    name : str
        What it is, for the notes ("0.5 mm", "the construction's 4 shapes").
    constructed : bool
        The construction's own shapes, rather than the optimised arms shared.
    done : tuple, optional
        ``(result, seconds)`` of its tied run when it was run already
        (:func:`run_constructed`).
    """

    tolerance: float
    shared: Any
    name: str
    constructed: bool = False
    done: tuple | None = None


def _tied_runs(structure, tries, options, *, deadline: float, workers, say):
    """``(try, result, seconds)`` of the tied run of every :class:`_Try`, in order;
    ``result`` is None when the time limit (``deadline``, on ``time.monotonic``) was
    reached first, and nothing follows it.

    The runs do not depend on each other, so with ``workers`` > 1 they run at once in
    forked processes, the earlier tolerances first; closing the generator stops those
    still running. Forking copies the structure without pickling it in, and no module is
    imported again (a script that calls the build needs no ``__main__`` guard).
    """
    workers = _worker_count(workers, sum(t.done is None for t in tries))
    pool = _pool(workers) if workers > 1 else None
    try:
        pending = [None if pool is None or t.done is not None else
                   pool.apply_async(_timed_tied_run, (structure, t.shared, options, deadline))
                   for t in tries]
        for one, job in zip(tries, pending):
            say("share", {"tolerance": one.tolerance, "shapes": one.shared.n_shapes})
            got = (one.done if one.done is not None else
                   _timed_tied_run(structure, one.shared, options, deadline) if job is None
                   else job.get())
            yield (one,) + got
            if got[0] is None:
                return
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()


def _pool(workers: int):
    """A pool of ``workers`` forked processes that end silently when stopped."""
    import multiprocessing

    return multiprocessing.get_context("fork").Pool(processes=workers, initializer=_quiet)


def _quiet() -> None:
    """A worker of :func:`_tied_runs` ends silently when stopped: the parent handles
    Ctrl-C and ends its workers (the command line's handlers, inherited by the fork,
    would turn that into a traceback each)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _worker_count(workers, tries: int) -> int:
    """Processes for ``tries`` tied runs: ``workers``, else one per core this process
    may use; never more than the tries, and 1 where processes cannot be forked."""
    import multiprocessing
    import os

    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
            else (os.cpu_count() or 1)
    return max(1, min(int(workers), tries))


def _timed_tied_run(structure, shared, options, deadline: float):
    """``(result, seconds)`` of :func:`_tied_run` within ``deadline``; ``(None, 0.0)`` when
    less than a second is left."""
    left = deadline - time.monotonic()
    if left <= 1.0:
        return None, 0.0
    clock = time.perf_counter()
    result = _tied_run(structure, shared, options, time_left=left)
    return result, time.perf_counter() - clock


def _tied_run(structure, shared, options, *, time_left: float):
    """The tied optimisation of one grouping, from the snapped structure (every arm given
    its group's shape in place) simulated afresh.

    Starting instead from the untied structure and its own poses kept fewer parts on the
    shipped designs (airplane-car none of 135, against 84 from the snap) and rescued none
    of three where the snap fails, so it is not tried: it would only double the time of a
    design whose arms cannot share.
    """
    from .core.optimisation.optimize import measure, optimize

    snapped = structure.with_pins(shared.pins)
    measured = measure(snapped, samples=options.get("samples", 100),
                       weight=options.get("weight", 1e-3))
    kwargs: dict[str, Any] = dict(options, max_iterations=TRY_ITERATIONS)
    return optimize(snapped, shapes=shared.labels, measured=measured, time_limit=time_left,
                    **kwargs)


def _untied_rule(structure, deployment, options):
    """Same-layer beams that do not touch in the untied structure's dense deployment must
    not touch in the shared one either (None without a separation).

    The tied run's own rule is made from the snapped start, which may already have
    neighbours closer (circle-star: two arms 4.2 mm into each other), and would leave
    those pairs to the fabrication check.
    """
    from .core.optimisation.separation import SeparationRule, deployed_pins

    # Beams may come closer than the optimiser's margin (an arm width plus the play) but
    # never touch: a near miss of 0.07 mm still clears, and the fabrication check, which
    # judges the built parts, has the last word.
    contact = options.get("contact") or options.get("separation")
    if not contact:
        return None
    pins = deployed_pins(structure.pins, deployment.angles, deployment.offsets)
    return SeparationRule(structure.topology, contact, pins, contact=contact)


def _closer_pairs(rule, result) -> str:
    """Why the shared ``result`` makes same-layer arms touch that the untied structure
    keeps apart ("" when it does not)."""
    from .core.optimisation.separation import deployed_pins

    dep = result.deployment
    if rule is None or dep is None or not len(dep.times):
        return ""
    pairs, dist = rule.violations(deployed_pins(result.structure.pins, dep.angles,
                                                dep.offsets))
    if not len(pairs):
        return ""
    ids = result.structure.topology.ids
    k = int(dist.argmin())
    return (f"{len(pairs)} same-layer arm pairs touch that do not in the untied structure "
            f"(first {ids[pairs[k, 0]]} x {ids[pairs[k, 1]]}: {dist[k]:.3g} mm between "
            f"their centre lines, under the arm width {rule.separation:.3g} mm)")


def _why(result, structure, n: int, before: int, d_bar: float, e_bar: float) -> str:
    row = result.after
    if not result.valid or result.structure is structure:
        # invalid, or no tied iterate passed and the optimiser returned its input
        return result.message
    if row.D_max > d_bar:
        return f"D_max {row.D_max:.3g} mm above {d_bar:.3g} mm"
    if row.E_shape > e_bar:
        return f"E_shape {row.E_shape:.4g} mm above {e_bar:.4g} mm"
    return f"{n} distinct arms, no fewer than {before}"
