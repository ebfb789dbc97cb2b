"""Geometry optimisation (paper §6): closed structures that stay closed while they deploy.

``optimize`` minimises E = Ê_conn + λ E_shape (Eqs. 11-15) over every arm's shape. The
default ``"fast"`` method is Gauss-Newton / Levenberg-Marquardt with variable projection:
the poses of all K + 1 samples are re-solved exactly for each geometry (one banded system),
and the geometry step uses the exact reduced Jacobian of :mod:`.objective`: per sample only
the 2C - n_vars deflection directions the poses cannot absorb (four for a closed chain),
plus the envelope pins' rows by implicit differentiation (docs/paper-notes.md §8); the loop is in
:mod:`.fast_method`, the validity checks in :mod:`.validity`. ``"paper"`` is the
paper's own method, BFGS on finite-difference gradients with the simulator re-run for
every evaluation (:mod:`.paper_baseline`), kept only as a baseline to measure against.

The steps are those of ``scipy.optimize.least_squares``: validate the options
(:func:`_check_options`), prepare the objective and the rules (:func:`_prepare`), run one
method of :data:`METHODS`, and select what is returned (:func:`.outcome.select_result`),
one start at a time (:func:`_one_start`; ``start="auto"`` runs it from both straight starts
and keeps the better, :func:`_both_starts`). Every candidate is checked by the plain
simulator over a dense grid, and a structure that locks, flips, jumps, has a beam below the
minimum or (open) deflects is never returned as valid: the best valid structure is, with
``success = False`` and a message saying why.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from ...errors import Code, DesignError, Problem
from . import OPTIMIZERS
from .coarse import coarse_batch, coarse_stride, full_batch, needs_full_grid
from .fast_method import _fast
from .objective import TIME_DIGITS, DeploymentObjective, initial_poses, layout_of
from .outcome import History, OptimizeResult, Prepared, Run, select_result
from .paper_baseline import run_paper
from .separation import SameLayerPairs, SeparationRule, deployed_pins
from ..kinematics.simulate import Deployment
from .straighten import fit_straight_arms
from ..model.parts import HOLE_CLEARANCE, PIN_DIAMETER, hole_diameter, least_beam
from ..model.structure import Structure
from ..model.tolerance import TOL
from .table2 import (DENSE_SAMPLES, Table2Row, measure, measure_times, never_worse_problems,
                     table2_report)
from .tied import ShapeTie, TiedObjective
from .validity import deflection_rounding
from .validity import ends as _ends, envelope as _envelope, envelope_limits as _envelope_limits
from .validity import problems as _problems

__all__ = ["OptimizeResult", "History", "Table2Row", "optimize", "measure", "table2_report",
           "default_min_beam", "never_worse_problems", "deflection_rounding", "OPTIMIZERS",
           "METHODS", "DENSE_SAMPLES", "STARTS"]

# delta of the smooth distance, relative to the median beam (docs/paper-notes.md §6). Near 0 the
# IRLS weights 1 / sqrt(d^2 + delta^2) of pins on the curve grow to 1 / delta: at 1e-5
# they held those pins like constraints and the closure crept (duck-bird stopped at
# D_max 1.0e-2 after 18 iterations; with 1e-2 it reaches 4.4e-3 in 8). The first-power
# E_shape is what is reported.
_SMOOTHING = 1e-2
#: Straight starts :func:`optimize` knows (``start=``).
STARTS = ("auto", "kept", "fitted")


def default_min_beam(structure: Structure) -> float:
    """The shortest beam that carries its two holes, a wall between them
    (:func:`..model.parts.least_beam`, the fabrication check's rule).

    The hole comes from the structure's ``fabrication`` record (``pin_diameter``,
    ``hole_clearance``), else the fabrication defaults (3 mm pin, 0.25 mm clearance).
    """
    fab = structure.fabrication
    pin = float(fab.get("pin_diameter", PIN_DIAMETER))
    clearance = float(fab.get("hole_clearance", HOLE_CLEARANCE))
    return least_beam(hole_diameter(pin, clearance))



def _check_options(samples, weight, optimizer, max_iterations, time_limit, min_beam,
                   progress, separation, contact):
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise DesignError(Problem(
            "optimize.samples", f"must be an integer of at least 2, got {samples!r}", Code.VALUE))
    if (isinstance(weight, bool) or not isinstance(weight, (int, float, np.floating))
            or not math.isfinite(weight) or weight < 0):
        raise DesignError(Problem(
            "optimize.weight", f"must be a finite number >= 0, got {weight!r}", Code.VALUE))
    if optimizer not in OPTIMIZERS:
        raise DesignError(Problem(
            "optimize.optimizer",
            f"must be one of {', '.join(map(repr, OPTIMIZERS))}, got {optimizer!r}", Code.VALUE))
    if max_iterations is not None and (isinstance(max_iterations, bool)
                                       or not isinstance(max_iterations, (int, np.integer))
                                       or max_iterations < 0):
        raise DesignError(Problem("optimize.max_iterations", "must be an integer >= 0, "
                                                             f"got {max_iterations!r}", Code.VALUE))
    if time_limit is not None and (isinstance(time_limit, bool)
                                   or not isinstance(time_limit, (int, float))
                                   or not time_limit > 0):
        raise DesignError(Problem("optimize.time_limit", "must be a positive number of seconds, "
                                                         f"got {time_limit!r}", Code.VALUE))
    if min_beam is not None and (isinstance(min_beam, bool)
                                 or not isinstance(min_beam, (int, float))
                                 or not math.isfinite(min_beam) or min_beam < 0):
        raise DesignError(Problem(
            "optimize.min_beam", f"must be a number of mm >= 0, got {min_beam!r}", Code.VALUE))
    if separation is not None and (isinstance(separation, bool)
                                   or not isinstance(separation, (int, float, np.floating))
                                   or not math.isfinite(separation) or separation < 0):
        raise DesignError(Problem("optimize.separation", "must be a number of mm >= 0, "
                                                         f"got {separation!r}", Code.VALUE))
    if contact is not None and (isinstance(contact, bool)
                                or not isinstance(contact, (int, float, np.floating))
                                or not math.isfinite(contact) or contact < 0):
        raise DesignError(Problem(
            "optimize.contact", f"must be a number of mm >= 0, got {contact!r}", Code.VALUE))
    if progress is not None and not callable(progress):
        raise DesignError(Problem(
            "optimize.progress", "must be callable as progress(iteration, E, D_max)", Code.VALUE))



def _contacts(result: OptimizeResult, contact) -> int:
    """Same-layer arm pairs of ``result`` that come closer than ``contact`` (touching)."""
    if contact is None:
        return 0
    dep = result.deployment
    pins = deployed_pins(result.structure.pins, dep.angles, dep.offsets)
    _, dist = SameLayerPairs(result.structure.topology).distances(pins, float(contact))
    return int((dist < float(contact) * (1 - TOL.relative)).sum())


def _better_start(fitted: OptimizeResult, kept: OptimizeResult, contact) -> OptimizeResult:
    """Of the results from the two straight starts: valid first, then the fewer touching
    same-layer pairs, then the lower E_shape; the message says which start won."""
    touching = {id(r): _contacts(r, contact) if r.valid else 0 for r in (fitted, kept)}

    def rank(r):
        return (not r.valid, touching[id(r)], r.after.E_shape)

    best, other = (fitted, kept) if rank(fitted) <= rank(kept) else (kept, fitted)
    name = "fitted to the chain" if best is fitted else "beam lengths kept"
    why = ("invalid: " + other.message if not other.valid else
           f"E_shape {other.after.E_shape:.4g} mm"
           + (f", {touching[id(other)]} same-layer pairs touching" if touching[id(other)]
              else ""))
    return replace(best, message=f"{best.message}; straight start {name} (the other: {why})",
                   time_ms=fitted.time_ms + kept.time_ms)


def optimize(structure: Structure, *, samples: int = 100, weight: float = 1e-3,
             straight_arms: bool = False, optimizer: str = "fast",
             max_iterations: int | None = None, time_limit: float | None = None,
             min_beam: float | None = None, progress=None, separation: float | None = None,
             contact: float | None = None, measured=None,
             start: str = "auto", shapes=None) -> OptimizeResult:
    """Optimise every arm's shape for closure during deployment and shape fit (Eq. 15).

    Parameters
    ----------
    structure : Structure
        Its ``source`` and ``target`` curves give E_shape (0 without them).
    samples : int
        K: the objective samples t_k = k / K, k = 0..K (paper: 100). The fast method runs
        a closed structure on a coarse subset of them first, and on all only when its
        optimum does not close within the bar on them (:mod:`.coarse`).
    weight : float
        λ of Eq. 15 (paper: 0.001).
    straight_arms : bool
        Every arm straight, φ = π (paper §7, woodwork); arms that are not are straightened.
    optimizer : {"fast", "paper"}
        ``"paper"`` is finite-difference BFGS, only for comparison.
    max_iterations : int, optional
        Outer iterations (default 200 for ``"fast"``, 30 for ``"paper"``).
    time_limit : float, optional
        Wall-clock seconds; then the best structure so far is checked and returned (status 1).
    min_beam : float, optional
        Shortest beam (mm), default :func:`default_min_beam`; one the input has shorter is
        never shortened.
    progress : callable, optional
        ``progress(iteration, E, D_max)`` after every iteration (E and D_max over the
        samples the iteration ran on: see ``History.samples``); with two straight starts,
        the kept run's numbered on from the fitted.
    separation : float, optional
        Least distance (mm) between the centre-line beams of same-layer arms not joined,
        at every sample (arm width plus gap): hinge rows of the model, and a refusal of
        steps that break it; the result is checked over the dense grid too.
    contact : float, optional
        Centre-line distance at which two beams touch (the arm width), at most
        ``separation``: a pair the input has closer than ``separation`` may come down to
        it; one closer already is left to the clearance check. Default ``separation``.
    measured : tuple, optional
        ``measure(structure, samples=samples, weight=weight)`` when the caller has it
        already: the input is not simulated again.
    start : {"auto", "kept", "fitted"}
        The straight start (``straight_arms`` only): ``"kept"`` keeps every beam's length;
        ``"fitted"`` (open) fits straight beams to the constructed chain
        (:func:`.straighten.fit_straight_arms`); ``"auto"`` runs an open structure from
        both, ``time_limit`` split, and returns the better (:func:`_better_start`).
    shapes : ndarray of int, shape (A,), optional
        Shape group of every arm (``"fast"`` only): arms of one group keep one shape, up
        to a mirror image (:mod:`.tied`), so the result has that many distinct parts.

    Returns
    -------
    OptimizeResult
        Never raises on non-convergence or an invalid outcome: see ``status``.
    """
    _check_options(samples, weight, optimizer, max_iterations, time_limit, min_beam, progress,
                   separation, contact)
    straight = bool(straight_arms)
    _check_start(start, straight=straight, closed=structure.closed, shapes=shapes,
                 optimizer=optimizer)
    options: dict[str, Any] = dict(samples=samples, weight=weight, straight=straight,
                                   optimizer=optimizer, max_iterations=max_iterations,
                                   min_beam=min_beam, separation=separation, contact=contact)
    if start == "auto" and straight and not structure.closed:
        return _both_starts(structure, time_limit=time_limit, progress=progress,
                            measured=measured, **options)
    return _one_start(structure, start=start, shapes=shapes, time_limit=time_limit,
                      progress=progress, measured=measured, **options)


def _one_start(structure: Structure, *, samples: int, weight: float, straight: bool,
               optimizer: str, max_iterations: int | None, time_limit: float | None,
               min_beam: float | None, progress, separation: float | None,
               contact: float | None, measured, start: str, shapes) -> OptimizeResult:
    """One run of :func:`optimize` from one start, its options checked already: prepare
    (:func:`_prepare`), run the method of :data:`METHODS`, select
    (:func:`.outcome.select_result`)."""
    t_start = time.perf_counter()
    if max_iterations is None:
        max_iterations = 200 if optimizer == "fast" else 30
    deadline = t_start + (time_limit if time_limit is not None else math.inf)
    measured = _checked_measured(structure, measured, samples=samples, weight=weight)
    prepared = _prepare(structure, measured, samples=samples, weight=weight,
                        straight=straight, start=start, shapes=shapes,
                        min_beam=default_min_beam(structure) if min_beam is None
                        else float(min_beam),
                        separation=separation, contact=contact)
    record = _Recorder(t_start, progress, samples)
    run = METHODS[optimizer](prepared, max_iterations=max_iterations, deadline=deadline,
                             record=record)
    return select_result(prepared, run, optimizer=optimizer, history=record.history(),
                         t_start=t_start)


def _check_start(start, *, straight: bool, closed: bool, shapes, optimizer: str) -> None:
    if start not in STARTS:
        raise DesignError(Problem(
            "optimize.start", f"must be one of {', '.join(map(repr, STARTS))}, "
                              f"got {start!r}", Code.VALUE))
    if start == "fitted" and (not straight or closed):
        raise DesignError(Problem("optimize.start", "'fitted' needs straight_arms and an open "
                                                    "structure", Code.VALUE))
    if shapes is not None and optimizer != "fast":
        raise DesignError(Problem(
            "optimize.shapes", "shared shapes need the 'fast' optimizer", Code.VALUE))
    if shapes is not None and start == "auto" and straight and not closed:
        # "auto" would try the fitted start too, whose beams are not the groups' shapes;
        # it used to drop the shapes without a word
        raise DesignError(Problem(
            "optimize.shapes", "shared shapes of an open structure with straight arms need "
                               "start='kept' (the fitted start changes every beam)",
            Code.VALUE))


class _Recorder:
    """``record(iteration, E, D_max, samples=K)`` of a method: the :class:`History` as it
    grows, each entry passed on to ``progress``."""

    def __init__(self, t_start: float, progress, samples: int):
        self._t0, self._progress, self._samples = t_start, progress, samples
        self._rows: list = []

    def __call__(self, it, e, d, *, samples: int | None = None) -> None:
        self._rows.append((float(e), float(d), 1e3 * (time.perf_counter() - self._t0),
                           self._samples if samples is None else samples))
        if self._progress is not None:
            self._progress(int(it), float(e), float(d))

    def history(self) -> History:
        rows = np.array(self._rows, dtype=float).reshape(-1, 4)
        return History(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3].astype(np.int64))


def _both_starts(structure: Structure, *, time_limit, progress, measured, samples, weight,
                 **options) -> OptimizeResult:
    """``start="auto"`` of an open straight structure: :func:`_one_start` from both
    straight starts, the better returned (:func:`_better_start`), ``time_limit`` split
    between them."""
    if measured is None:
        measured = measure(structure, samples=samples, weight=weight)
    # no shapes: _check_start refuses shared shapes with both starts
    both: dict[str, Any] = dict(options, samples=samples, weight=weight, shapes=None,
                                time_limit=None if time_limit is None else 0.5 * time_limit,
                                progress=progress, measured=measured)
    dep_in = measured[1] if isinstance(measured, tuple) and len(measured) == 2 else None
    if isinstance(dep_in, Deployment) and dep_in.times[-1] != 1.0:
        # the chain to fit is the constructed one at t = 1, which it never reaches
        kept = _one_start(structure, start="kept", **both)
        return replace(kept, message=f"{kept.message}; straight start beam lengths "
                       f"kept (the input stops at t = {dep_in.times[-1]:.4g}, so "
                       "there is no chain at t = 1 to fit)")
    fitted = _one_start(structure, start="fitted", **both)
    if progress is not None:
        # numbered on from the fitted run, so that live lines never restart at 0
        offset = len(fitted.history.E)
        both["progress"] = lambda it, e, d: progress(offset + it, e, d)
    kept = _one_start(structure, start="kept", **both)
    contact = options.get("contact")
    return _better_start(fitted, kept, contact if contact is not None
                         else options.get("separation"))


def _checked_measured(structure: Structure, measured, *, samples: int, weight: float):
    """``measured`` when it is ``measure(structure)`` over the times of ``samples``; the
    measurement itself when it is None."""
    if measured is None:
        return measure(structure, samples=samples, weight=weight)
    if not (isinstance(measured, tuple) and len(measured) == 2
            and isinstance(measured[0], Table2Row) and isinstance(measured[1], Deployment)):
        raise DesignError(Problem(
            "optimize.measured", "must be the (Table2Row, Deployment) pair "
                                 "measure(structure, samples=, weight=) returns", Code.VALUE))
    expected = measure_times(samples)
    got = np.round(measured[1].times, TIME_DIGITS)
    if len(got) > len(expected) or not np.array_equal(got, expected[:len(got)]):
        raise DesignError(Problem(
            "optimize.measured", "its deployment is not over the times "
                                 f"measure() uses for samples={samples}", Code.VALUE))
    return measured


def _prepare(structure: Structure, measured, *, samples: int, weight: float, straight: bool,
             start: str, shapes, min_beam: float, separation, contact) -> Prepared:
    """The objective, the start and the rules of one run (:class:`.outcome.Prepared`)."""
    before, dep0 = measured
    # Beams the input already has shorter than the minimum are not shortened further.
    floor = np.minimum(min_beam, structure.beam_lengths)
    smoothing = _SMOOTHING * float(np.median(structure.beam_lengths))
    obj = DeploymentObjective(structure, samples=samples, weight=weight,
                              straight_arms=straight, smoothing=smoothing)
    lo, hi = obj.bounds(floor)
    g_in = obj.initial_geometry()
    if start == "fitted":
        if dep0.times[-1] != 1.0:
            raise DesignError(Problem(
                "optimize.start", "'fitted' fits the chain at t = 1, but the input stops at "
                                  f"t = {dep0.times[-1]:.4g}: use 'kept'", Code.VALUE))
        g_in = fit_straight_arms(structure, _ends(structure, dep0), floor=floor).beams.reshape(-1)
    g0 = np.clip(g_in, lo, hi)
    fast_obj: DeploymentObjective | TiedObjective = obj
    x0 = g0
    if shapes is not None:
        tie = ShapeTie.of(obj, g0, shapes)
        lo, hi = tie.bounds(lo, hi)
        x0 = np.clip(tie.reduce(g0), lo, hi)
        fast_obj, g0 = TiedObjective(obj, tie), tie.expand(x0)
    reshaped = straight or not np.array_equal(g0, g_in)
    layout0 = layout_of(obj, structure, g0) if reshaped else structure
    # Shared shapes: the input has its groups' shapes already, up to rounding and the
    # members' beam floors, so its own poses are the start; a cold simulation of the
    # layout could settle on another branch at t = 0.
    batch = initial_poses(obj, g0, layout0,
                          None if reshaped and shapes is None else dep0)
    # The fitted start moves pins by up to tens of mm: its own close pairs, not the
    # input's, are the ones it may not bring closer (the same rule as for the input).
    rule = (SeparationRule(structure.topology, separation,
                           batch.pins if start == "fitted"
                           else deployed_pins(structure.pins, dep0.angles, dep0.offsets),
                           contact=contact)
            if separation is not None and separation > 0 else None)
    # The envelope may not end worse than its fixed bar or the input's. Straight arms (§7)
    # are exempt: they trade the fit for flat stock, and on the paper's wood designs the
    # best straight structure found leaves a quarter of a shape's diagonal uncovered, which
    # the result's E_shape and the build report say.
    limits = (None if straight else
              _envelope_limits(_envelope(structure, _ends(structure, dep0))))
    return Prepared(
        structure=structure, samples=samples, weight=weight, straight=straight, start=start,
        min_beam=min_beam, floor=floor, n_short=int((structure.beam_lengths < min_beam).sum()),
        before=before, dep0=dep0,
        input_problems=_problems(structure, before, dep0, floor=floor, straight=straight),
        obj=obj, fast_obj=fast_obj, lo=lo, hi=hi, g0=g0, x0=x0, layout0=layout0, batch=batch,
        rule=rule,
        start_measured=(measure(layout0, samples=samples, weight=weight) if reshaped
                        else measured),
        limits=limits, rounding=deflection_rounding(structure))


def _run_fast(p: Prepared, *, max_iterations: int, deadline: float, record) -> Run:
    """The fast method (:mod:`.fast_method`): on the coarse grid first (:mod:`.coarse`),
    then on all K + 1 samples, from where it ended, when its optimum does not close (or
    keep the separation) on them; the history's first entries are then on the coarse
    grid. A coarse run that could not step, or whose poses on all samples fail, leaves
    the whole run to the full grid from the start."""
    stride = coarse_stride(p.samples, closed=p.structure.closed)
    x, batch, done, path = p.x0, p.batch, 0, []
    coarse = stride > 1 and max_iterations > 0
    if coarse:
        c_path: list = []
        obj = DeploymentObjective(p.structure, samples=p.samples // stride, weight=p.weight,
                                  straight_arms=p.straight, smoothing=p.obj.smoothing)
        c_obj = obj if p.fast_obj is p.obj else TiedObjective(obj, p.fast_obj.tie)
        x_c, b_c, done, converged, reason = _fast(
            c_obj, p.x0, coarse_batch(p.batch, stride), p.lo, p.hi,
            max_iterations=max_iterations, deadline=deadline,
            record=lambda it, e, d: record(it, e, d, samples=p.samples // stride),
            rule=p.rule, limits=p.limits, path=c_path, excess=p.excess)
        full = full_batch(p.fast_obj, x_c, b_c, stride, p.batch) if done else None
        if full is not None and not needs_full_grid(p, full):
            return Run(done, converged, reason, p.structure.with_pins(b_c.pins[0]), c_path)
        out_of = ("time limit reached" if time.perf_counter() > deadline else
                  "iteration limit reached" if done >= max_iterations else "")
        if out_of:
            # the full grid was needed (or its poses could not be had): not converged
            return Run(done, False, out_of, p.structure.with_pins(b_c.pins[0]), c_path,
                       unmoved=done == 0)
        # entry j of the path stays iterate j; the coarse end, where the full run starts,
        # is measured on all samples (the coarse entries before it keep their coarse E,
        # a few per cent below the full grid's)
        path = c_path
        if full is not None:
            e_full = p.fast_obj.value(full)
            path = c_path[:-1] + [(full.pins[0].copy(), e_full["E"], e_full["E_shape"],
                                   full.D_max)]
            x, batch = x_c, full
        # else: nothing to go on from, so the full grid from the start (the coarse
        # iterations stay counted)
    _, batch, iterations, converged, reason = _fast(
        p.fast_obj, x, batch, p.lo, p.hi, max_iterations=max_iterations - done,
        deadline=deadline, record=record if not coarse else
        (lambda it, e, d: record(done + it, e, d) if it else None),
        rule=p.rule, limits=p.limits, path=path, excess=p.excess)
    return Run(done + iterations, converged, reason, p.structure.with_pins(batch.pins[0]),
               path)


def _run_paper(p: Prepared, *, max_iterations: int, deadline: float, record) -> Run:
    """The paper's method (:mod:`.paper_baseline`)."""
    record(0, p.obj.value(p.batch)["E"], p.batch.D_max)
    g, _, iterations, converged, reason = run_paper(
        p.obj, p.structure, p.g0, p.lo, p.hi, max_iterations=max_iterations,
        deadline=deadline, record=record, start=p.batch)
    unmoved = bool(np.array_equal(g, p.g0))
    candidate = p.layout0 if unmoved else layout_of(p.obj, p.structure, g)
    return Run(iterations, converged, reason, candidate, [], unmoved)


#: The methods of :func:`optimize` (``optimizer=``): each runs from a :class:`Prepared`
#: start and returns the :class:`.outcome.Run` it ends on.
METHODS = dict(zip(OPTIMIZERS, (_run_fast, _run_paper)))
