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

Every candidate is checked by the plain simulator over a dense grid; a structure that
locks, flips, jumps, has a beam below the minimum or (open) deflects is never returned as
valid: the best valid structure is, with ``success = False`` and a message saying why.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import DesignError
from .fast_method import _fast
from .metrics import shape_error
from .objective import TIME_DIGITS, DeploymentObjective, initial_poses, layout_of
from .paper_baseline import run_paper
from .separation import SameLayerPairs, SeparationRule, deployed_pins
from .simulate import Deployment, simulate
from .straighten import fit_straight_arms
from .structure import Structure
from .tied import ShapeTie, TiedObjective
from .tolerance import TOL
from .validity import deflection_rounding, distinct_digits
from .validity import ends as _ends, envelope as _envelope, envelope_limits as _envelope_limits
from .validity import problems as _problems

__all__ = ["OptimizeResult", "History", "Table2Row", "optimize", "measure", "table2_report",
           "default_min_beam", "never_worse_problems", "deflection_rounding", "OPTIMIZERS",
           "DENSE_SAMPLES", "STARTS"]

OPTIMIZERS = ("fast", "paper")
#: Dense grid on which D_max is verified and reported (issue #4: at least 1,001 samples).
DENSE_SAMPLES = 1001
# Wall left around a pin hole in a beam (mm), as the fabrication checks use.
_WALL = 0.8
# delta of the smooth distance, relative to the median beam (docs/paper-notes.md §6). Near 0 the
# IRLS weights 1 / sqrt(d^2 + delta^2) of pins on the curve grow to 1 / delta: at 1e-5
# they held those pins like constraints and the closure crept (duck-bird stopped at
# D_max 1.0e-2 after 18 iterations; with 1e-2 it reaches 4.4e-3 in 8). The first-power
# E_shape is what is reported.
_SMOOTHING = 1e-2
@dataclass(frozen=True, slots=True)
class Table2Row:
    """The Table 2 columns of one structure (paper §8).

    Attributes
    ----------
    units, iterations : int
    time_ms : float
    L_max_arm : float
        Largest b_l + b_r (mm).
    E_overall : float
        Ê_conn + λ E_shape, with the first-power E_shape (Eq. 15).
    D_max : float
        Largest connection deflection over the dense grid (mm).
    E_shape : float
        Eq. 14, first-power mean distances (mm).
    E_conn : float
        Ê_conn of Eq. 12 over the K + 1 samples (mm^2).
    locks : tuple of str
        Descriptions of locks or jumps the dense simulation met (empty when none).
    """

    units: int
    iterations: int
    time_ms: float
    L_max_arm: float
    E_overall: float
    D_max: float
    E_shape: float
    E_conn: float
    locks: tuple = ()

    def to_dict(self) -> dict:
        """Plain JSON values; a measure the simulation could not reach is None."""
        def num(v):
            return float(v) if math.isfinite(v) else None
        return {"units": self.units, "iterations": self.iterations,
                "time_ms": round(self.time_ms, 3), "L_max_arm": num(self.L_max_arm),
                "E_overall": num(self.E_overall), "D_max": num(self.D_max),
                "E_shape": num(self.E_shape), "E_conn": num(self.E_conn),
                "locks": list(self.locks)}


@dataclass(frozen=True, slots=True)
class History:
    """Progress of the optimiser; entry 0 is the start.

    Attributes
    ----------
    E : ndarray, shape (n,)
        Objective (smooth E_shape) after every iteration.
    D_max : ndarray, shape (n,)
        Largest deflection over the K + 1 samples (mm).
    time_ms : ndarray, shape (n,)
        Wall time since the start.
    """

    E: np.ndarray
    D_max: np.ndarray
    time_ms: np.ndarray


@dataclass(frozen=True, slots=True)
class OptimizeResult:
    """Result of :func:`optimize`, in the style of ``scipy.optimize.OptimizeResult``.

    Attributes
    ----------
    success : bool
        Converged and the returned structure passed every check.
    status : int
        0 converged; 1 iteration or time limit reached (structure valid, not converged);
        2 the optimised structure failed a check, the input is returned; 3 neither the
        optimised structure nor the input is valid (do not write it).
    message : str
    structure : Structure
        The best valid structure (see ``valid``).
    valid : bool
        Whether ``structure`` passed every check: no lock, flip or jump over the dense grid,
        beams at least ``min_beam`` (a beam the input has shorter: at least its input
        length), arms straight in straight mode, open structures D = 0.
    iterations : int
    time_ms : float
    history : History
    before, after : Table2Row
        Table 2 of the input and of ``structure``.
    optimizer : str
    deployment : Deployment
        ``structure``'s deployment by the plain simulator over the dense grid merged with
        the K + 1 samples, the one ``after`` was measured on (callers need not simulate
        it again).
    """

    success: bool
    status: int
    message: str
    structure: Structure
    valid: bool
    iterations: int
    time_ms: float
    history: History
    before: Table2Row
    after: Table2Row
    optimizer: str
    deployment: Deployment


def default_min_beam(structure: Structure) -> float:
    """2 x (hole radius + wall): the shortest beam that keeps a wall around both holes.

    The hole comes from the structure's ``fabrication`` record (``pin_diameter``,
    ``hole_clearance``), else the fabrication defaults (3 mm pin, 0.25 mm clearance).
    """
    fab = structure.fabrication
    pin = float(fab.get("pin_diameter", 3.0))
    clearance = float(fab.get("hole_clearance", 0.25))
    return 2.0 * ((pin + 2.0 * clearance) / 2.0 + _WALL)


def measure(structure: Structure, *, samples: int = 100, weight: float = 1e-3,
            dense: int = DENSE_SAMPLES, iterations: int = 0, time_ms: float = 0.0):
    """Table 2 of ``structure`` by the plain simulator, and the dense deployment.

    Ê_conn and E_shape use the K + 1 objective samples, D_max the ``dense`` grid (the
    two grids are merged into one simulation). Returns ``(Table2Row, Deployment)``.
    """
    k_times = np.linspace(0.0, 1.0, samples + 1)
    dep = simulate(structure, times=_measure_times(samples, dense))
    reached = np.isin(np.round(k_times, TIME_DIGITS), dep.times)
    pick = np.flatnonzero(np.isin(dep.times, np.round(k_times, TIME_DIGITS)))
    e_conn = float((dep.deflections[pick] ** 2).sum(axis=1).mean()) if pick.size else math.inf
    e_shape = 0.0
    for curve, k, ok in ((structure.source, 0, reached[0]),
                         (structure.target, len(dep.times) - 1, reached[-1])):
        if curve is not None:
            e_shape += (shape_error(structure, dep.arm_pins(structure.pins, k), curve)
                        if ok else math.inf)
    if not reached.all():
        e_conn = math.inf
    row = Table2Row(units=structure.n_units, iterations=int(iterations),
                    time_ms=float(time_ms), L_max_arm=structure.max_arm_length,
                    E_overall=e_conn + weight * e_shape, D_max=dep.D_max, E_shape=e_shape,
                    E_conn=e_conn, locks=tuple(lk.describe() for lk in dep.locks))
    return row, dep


def _measure_times(samples: int, dense: int = DENSE_SAMPLES) -> np.ndarray:
    """The times :func:`measure` simulates: the dense grid merged with the K + 1 samples."""
    return np.unique(np.round(np.concatenate([np.linspace(0.0, 1.0, dense),
                                              np.linspace(0.0, 1.0, samples + 1)]),
                              TIME_DIGITS))


def table2_report(before: Table2Row, after: Table2Row) -> dict:
    """The ``report.json`` object: Table 2 columns for the topology and optimised results."""
    columns = ["units", "iterations", "time_ms", "L_max_arm", "E_overall", "D_max",
               "E_shape", "E_conn"]
    return {"columns": columns, "topology": before.to_dict(), "optimized": after.to_dict(),
            "units_of_measure": {"time_ms": "ms", "L_max_arm": "mm", "D_max": "mm",
                                 "E_shape": "mm", "E_conn": "mm^2", "E_overall": "mixed"}}


def never_worse_problems(row: Table2Row, reference: Table2Row, *,
                         shape: bool = True, rounding: float = 0.0) -> list:
    """How ``row`` is worse than ``reference`` in E_shape or the dense D_max (empty: not).

    The optimised structure may not fit its shapes worse than the topology
    result, and a result that closes worse than its input is no optimisation.
    ``shape=False`` leaves E_shape out (straight arms trade the fit for flat stock, as
    the envelope guard already allows). A D_max up to ``rounding`` (mm) is never worse:
    an open structure deflects by solver rounding only
    (:func:`.validity.deflection_rounding`).
    """
    p = []
    for name in ("E_shape", "D_max") if shape else ("D_max",):
        new, old = getattr(row, name), getattr(reference, name)
        if name == "D_max":
            old = max(old, rounding)
        if math.isfinite(old) and not new <= old * (1 + 1e-9) + TOL.length:
            a, b = distinct_digits(new, old)
            p.append(f"{name} {a} mm is worse than the input's {b} mm")
    return p



# Iterates no worse than the input that are checked densely, best first.
_NEVER_WORSE_TRIES = 3


def _backoff(last: int, tries: int = 6) -> list:
    """Accepted iterates to check, newest first, at doubling distances from ``last``."""
    out, step = [], 1
    while last - step + 1 >= 1 and len(out) < tries:
        out.append(last - step + 1)
        step *= 2
    return out


# -- entry point ---------------------------------------------------------------------------
def _check_options(samples, weight, optimizer, max_iterations, time_limit, min_beam,
                   progress, separation, contact):
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise DesignError(f"optimize.samples: must be an integer of at least 2, got {samples!r}")
    if (isinstance(weight, bool) or not isinstance(weight, (int, float, np.floating))
            or not math.isfinite(weight) or weight < 0):
        raise DesignError(f"optimize.weight: must be a finite number >= 0, got {weight!r}")
    if optimizer not in OPTIMIZERS:
        raise DesignError(f"optimize.optimizer: must be one of "
                          f"{', '.join(map(repr, OPTIMIZERS))}, got {optimizer!r}")
    if max_iterations is not None and (isinstance(max_iterations, bool)
                                       or not isinstance(max_iterations, (int, np.integer))
                                       or max_iterations < 0):
        raise DesignError(f"optimize.max_iterations: must be an integer >= 0, "
                          f"got {max_iterations!r}")
    if time_limit is not None and (isinstance(time_limit, bool)
                                   or not isinstance(time_limit, (int, float))
                                   or not time_limit > 0):
        raise DesignError(f"optimize.time_limit: must be a positive number of seconds, "
                          f"got {time_limit!r}")
    if min_beam is not None and (isinstance(min_beam, bool)
                                 or not isinstance(min_beam, (int, float))
                                 or not math.isfinite(min_beam) or min_beam < 0):
        raise DesignError(f"optimize.min_beam: must be a number of mm >= 0, got {min_beam!r}")
    if separation is not None and (isinstance(separation, bool)
                                   or not isinstance(separation, (int, float, np.floating))
                                   or not math.isfinite(separation) or separation < 0):
        raise DesignError(f"optimize.separation: must be a number of mm >= 0, "
                          f"got {separation!r}")
    if contact is not None and (isinstance(contact, bool)
                                or not isinstance(contact, (int, float, np.floating))
                                or not math.isfinite(contact) or contact < 0):
        raise DesignError(f"optimize.contact: must be a number of mm >= 0, got {contact!r}")
    if progress is not None and not callable(progress):
        raise DesignError("optimize.progress: must be callable as progress(iteration, E, D_max)")


#: Straight starts :func:`optimize` knows (``start=``).
STARTS = ("auto", "kept", "fitted")


def _contacts(result: OptimizeResult, contact) -> int:
    """Same-layer arm pairs of ``result`` that come closer than ``contact`` (touching)."""
    if contact is None:
        return 0
    dep = result.deployment
    pins = deployed_pins(result.structure.pins, dep.angles, dep.offsets)
    _, dist = SameLayerPairs(result.structure.topology).distances(pins, float(contact))
    return int((dist < float(contact) * (1 - 1e-9)).sum())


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


# Over the complexity bar until the planned split: validate, prepare, a method table, select.
def optimize(structure: Structure, *, samples: int = 100, weight: float = 1e-3,  # noqa: C901
             straight_arms: bool = False, optimizer: str = "fast",
             max_iterations: int | None = None, time_limit: float | None = None,
             min_beam: float | None = None, progress=None,
             separation: float | None = None,
             contact: float | None = None, measured=None,
             start: str = "auto", shapes=None) -> OptimizeResult:
    """Optimise every arm's shape for closure during deployment and shape fit (Eq. 15).

    Parameters
    ----------
    structure : Structure
        Its ``source`` and ``target`` curves give E_shape (0 without them).
    samples : int
        K: the objective samples t_k = k / K, k = 0..K (paper: 100).
    weight : float
        λ of Eq. 15 (paper: 0.001).
    straight_arms : bool
        Every arm straight, φ = π (paper §7, woodwork); arms that are not are straightened.
    optimizer : {"fast", "paper"}
        ``"paper"`` is finite-difference BFGS, only for comparison.
    max_iterations : int, optional
        Outer iterations (default 200 for ``"fast"``, 30 for ``"paper"``).
    time_limit : float, optional
        Wall-clock seconds; when reached the best structure so far is checked and returned
        with status 1 ("not converged").
    min_beam : float, optional
        Shortest allowed beam (mm); default :func:`default_min_beam`. A beam the input
        already has shorter is never shortened (the message counts them).
    progress : callable, optional
        ``progress(iteration, E, D_max)`` after every iteration (D_max over the K + 1
        samples). With two straight starts (``start="auto"``) the fitted run reports
        first and the kept run's iterations are numbered on from it.
    separation : float, optional
        Least distance (mm) between the centre-line beams of two same-layer arms that are
        not joined, at every objective sample (arm width plus the wanted gap: the caller
        derives it from its fabrication parameters). The model carries the rule as hinge
        rows and steps that break it are refused; the returned structure is checked over
        the dense grid as well.
    contact : float, optional
        Centre-line distance at which two beams touch (the arm width), at most
        ``separation``. A pair the input already has closer than ``separation`` may come
        down to ``contact``; one the input has closer than ``contact`` already collides
        and is left to the fabrication clearance check. Default ``separation``: every pair
        the input has too close is left out.
    measured : tuple, optional
        ``measure(structure, samples=samples, weight=weight)`` when the caller has it
        already: the input is not simulated again.
    start : {"auto", "kept", "fitted"}
        The straight start (``straight_arms`` only). ``"kept"`` straightens every arm
        with its beam lengths kept; ``"fitted"`` (open structures) fits straight beams to
        the constructed chain unit by unit (:func:`.straighten.fit_straight_arms`), and
        the separation floors are then those of that start. ``"auto"`` optimises an open
        structure from both and returns the better: valid first, then the fewer same-layer
        pairs closer than ``contact``, then the lower E_shape (``time_limit`` is split
        between the two); an input that stops before t = 1 has no chain to fit and gets
        ``"kept"`` alone. Ignored without ``straight_arms``.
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
    if start not in STARTS:
        raise DesignError(f"optimize.start: must be one of {', '.join(map(repr, STARTS))}, "
                          f"got {start!r}")
    straight = bool(straight_arms)
    if start == "fitted" and (not straight or structure.closed):
        raise DesignError("optimize.start: 'fitted' needs straight_arms and an open "
                          "structure")
    if start == "auto" and straight and not structure.closed:
        if measured is None:
            measured = measure(structure, samples=samples, weight=weight)
        both = dict(samples=samples, weight=weight, straight_arms=True, optimizer=optimizer,
                    max_iterations=max_iterations,
                    time_limit=None if time_limit is None else 0.5 * time_limit,
                    min_beam=min_beam, progress=progress, separation=separation,
                    contact=contact, measured=measured)
        dep_in = measured[1] if isinstance(measured, tuple) and len(measured) == 2 else None
        if isinstance(dep_in, Deployment) and dep_in.times[-1] != 1.0:
            # the chain to fit is the constructed one at t = 1, which it never reaches
            kept = optimize(structure, start="kept", **both)
            return replace(kept, message=f"{kept.message}; straight start beam lengths "
                           f"kept (the input stops at t = {dep_in.times[-1]:.4g}, so "
                           "there is no chain at t = 1 to fit)")
        fitted = optimize(structure, start="fitted", **both)
        if progress is not None:
            # numbered on from the fitted run, so that live lines never restart at 0
            offset = len(fitted.history.E)
            both["progress"] = lambda it, e, d: progress(offset + it, e, d)
        kept = optimize(structure, start="kept", **both)
        return _better_start(fitted, kept, contact if contact is not None else separation)
    t_start = time.perf_counter()
    min_beam = default_min_beam(structure) if min_beam is None else float(min_beam)
    if max_iterations is None:
        max_iterations = 200 if optimizer == "fast" else 30
    deadline = t_start + (time_limit if time_limit is not None else math.inf)

    if measured is None:
        measured = measure(structure, samples=samples, weight=weight)
    elif not (isinstance(measured, tuple) and len(measured) == 2
              and isinstance(measured[0], Table2Row) and isinstance(measured[1], Deployment)):
        raise DesignError("optimize.measured: must be the (Table2Row, Deployment) pair "
                          "measure(structure, samples=, weight=) returns")
    else:
        expected = _measure_times(samples)
        got = np.round(measured[1].times, TIME_DIGITS)
        if len(got) > len(expected) or not np.array_equal(got, expected[:len(got)]):
            raise DesignError("optimize.measured: its deployment is not over the times "
                              f"measure() uses for samples={samples}")
    before, dep0 = measured
    # Beams the input already has shorter than the minimum are not shortened further.
    floor = np.minimum(min_beam, structure.beam_lengths)
    n_short = int((structure.beam_lengths < min_beam).sum())
    input_problems = _problems(structure, before, dep0, floor=floor, straight=straight)
    smoothing = _SMOOTHING * float(np.median(structure.beam_lengths))
    obj = DeploymentObjective(structure, samples=samples, weight=weight,
                              straight_arms=straight, smoothing=smoothing)
    lo, hi = obj.bounds(floor)
    g_in = obj.initial_geometry()
    if start == "fitted":
        if dep0.times[-1] != 1.0:
            raise DesignError(f"optimize.start: 'fitted' fits the chain at t = 1, but the "
                              f"input stops at t = {dep0.times[-1]:.4g}: use 'kept'")
        g_in = fit_straight_arms(structure, _ends(structure, dep0), floor=floor).beams.reshape(-1)
    g0 = np.clip(g_in, lo, hi)
    fast_obj = obj
    if shapes is not None:
        if optimizer != "fast":
            raise DesignError("optimize.shapes: shared shapes need the 'fast' optimizer")
        tie = ShapeTie.of(obj, g0, shapes)
        lo, hi = tie.bounds(lo, hi)
        h0 = np.clip(tie.reduce(g0), lo, hi)
        fast_obj, g0 = TiedObjective(obj, tie), tie.expand(h0)
    reshaped = straight or not np.array_equal(g0, g_in)
    layout0 = layout_of(obj, structure, g0) if reshaped else structure

    hist_e, hist_d, hist_t = [], [], []

    def record(it, e, d):
        hist_e.append(float(e))
        hist_d.append(float(d))
        hist_t.append(1e3 * (time.perf_counter() - t_start))
        if progress is not None:
            progress(int(it), float(e), float(d))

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
    # The never-worse reference: the input, or the straightened start it was made into.
    start_measured = measure(layout0, samples=samples, weight=weight) if reshaped else measured
    reference = start_measured[0]
    # The envelope may not end worse than its fixed bar or the input's. Straight arms (§7)
    # are exempt: they trade the fit for flat stock, and on the paper's wood designs the
    # best straight structure found leaves a quarter of a shape's diagonal uncovered, which
    # the result's E_shape and the build report say.
    limits = (None if straight else
              _envelope_limits(_envelope(structure, _ends(structure, dep0))))
    path = []

    # E_shape at t = 0 and 1 is the dense one; the sampled D_max is at most the dense.
    def shape_ok(e_shape):
        return straight or e_shape <= reference.E_shape * (1 + 1e-9) + TOL.length

    rounding = deflection_rounding(structure)

    def closure_ok(d_max):
        return d_max <= max(reference.D_max, rounding) * (1 + 1e-9) + TOL.length

    def no_worse(e_shape, d_max):
        return shape_ok(e_shape) and closure_ok(d_max)

    def excess(e_shape, d_max):
        # how much worse than the input, relative: <= 0 when no worse
        if no_worse(e_shape, d_max):
            return 0.0
        return max(0.0 if straight else e_shape / max(reference.E_shape, TOL.length) - 1,
                   d_max / max(reference.D_max, TOL.length) - 1)

    if optimizer == "fast":
        g, batch, iterations, converged, reason = _fast(
            fast_obj, g0 if shapes is None else h0, batch, lo, hi,
            max_iterations=max_iterations, deadline=deadline, record=record, rule=rule,
            limits=limits, path=path, excess=excess)
        candidate, unmoved = structure.with_pins(batch.pins[0]), False
    else:
        record(0, obj.value(batch)["E"], batch.D_max)
        g, batch, iterations, converged, reason = run_paper(
            obj, structure, g0, lo, hi, max_iterations=max_iterations, deadline=deadline,
            record=record, start=batch)
        unmoved = np.array_equal(g, g0)
        candidate = layout0 if unmoved else layout_of(obj, structure, g)
    last = path[-1] if optimizer == "fast" and path else None
    if optimizer == "paper" and unmoved:
        # Stopped (by the time limit) before its first step: the start, already measured,
        # so that the limit is not spent again on the same dense simulation.
        after, dep1 = replace(start_measured[0], iterations=iterations), start_measured[1]
        problems = _problems(candidate, after, dep1, floor=floor, straight=straight,
                             envelope=limits, rule=rule)
        only_worse = False
    elif last is not None and not no_worse(last[2], last[3]):
        # Worse than the input on its own samples already (the dense D_max is at least
        # the sampled one): not worth a dense simulation.
        problems = []
        if not shape_ok(last[2]):
            a, b = distinct_digits(last[2], reference.E_shape)
            problems.append(f"E_shape {a} mm is worse than the input's {b} mm")
        if not closure_ok(last[3]):
            a, b = distinct_digits(last[3], reference.D_max)
            problems.append(f"D_max {a} mm (objective samples) is worse than the input's "
                            f"{b} mm")
        only_worse = True
    else:
        after, dep1 = measure(candidate, samples=samples, weight=weight,
                              iterations=iterations)
        worse = never_worse_problems(after, reference, shape=not straight,
                                     rounding=rounding)
        problems = _problems(candidate, after, dep1, floor=floor, straight=straight,
                             envelope=limits, rule=rule) + worse
        only_worse = len(problems) == len(worse)
    history = History(np.array(hist_e), np.array(hist_d), np.array(hist_t))
    common = dict(iterations=iterations, history=history, before=before, optimizer=optimizer)
    elapsed = 1e3 * (time.perf_counter() - t_start)
    notes = ""
    if n_short:
        notes += (f"; note: {n_short} beams of the input are shorter than the "
                  f"minimum {min_beam:.4g} mm and were kept at least as long")
    if rule is not None and rule.n_ignored:
        notes += (f"; note: {rule.n_ignored} same-layer arm pairs already collide in "
                  f"the {'fitted start' if start == 'fitted' else 'input'} (closer than "
                  f"{rule.contact:.4g} mm) and were left to the clearance check")
    ending = (f"converged ({reason}) in {iterations} iterations" if converged
              else f"not converged: {reason} after {iterations} iterations")
    if not problems:
        return OptimizeResult(success=converged, status=0 if converged else 1,
                              message=ending + notes, structure=candidate, valid=True,
                              after=replace(after, time_ms=elapsed), time_ms=elapsed,
                              deployment=dep1, **common)
    why = "; ".join(problems)

    def check(pins):
        cand = structure.with_pins(pins)
        row, dep = measure(cand, samples=samples, weight=weight, iterations=iterations)
        return cand, row, dep, (_problems(cand, row, dep, floor=floor, straight=straight,
                                          envelope=limits, rule=rule)
                                + never_worse_problems(row, reference, shape=not straight,
                                                     rounding=rounding))

    # Only worse than the input in E_shape or D_max (the closure term buys its decrease
    # with the shape fit, or the mean deflection with the largest): the path usually went
    # through iterates that are not, and the best of them (least E) is the result.
    fits = [j for j, (_, e, e_shape, d) in enumerate(path[:-1], start=1)
            if no_worse(e_shape, d)]
    tried = set()
    if only_worse:
        for j in sorted(fits, key=lambda j: path[j - 1][1])[:_NEVER_WORSE_TRIES]:
            tried.add(j)
            cand, row, dep, found = check(path[j - 1][0])
            if not found:
                elapsed = 1e3 * (time.perf_counter() - t_start)
                return OptimizeResult(
                    success=converged, status=0 if converged else 1, structure=cand,
                    valid=True, time_ms=elapsed, deployment=dep, **common,
                    message=(f"{ending}; the last iterate is worse than the input ({why}): "
                             f"returned iterate {j}, the best that is no worse" + notes),
                    after=replace(row, iterations=j, time_ms=elapsed))
    # The dense grid can fail where the K + 1 samples passed (a pose the plain simulator
    # cannot converge on a soft structure): the last iterate that passes is returned.
    for j in _backoff(len(path) - 1):
        if j in tried or j not in fits:
            continue
        cand, row, dep, found = check(path[j - 1][0])
        if not found:
            elapsed = 1e3 * (time.perf_counter() - t_start)
            return OptimizeResult(
                success=False, status=1, structure=cand, valid=True,
                message=(f"not converged: the optimised structure is invalid ({why}); "
                         f"returned iterate {j} of {iterations}, the last that passes"),
                after=replace(row, iterations=j, time_ms=elapsed), time_ms=elapsed,
                deployment=dep, **common)
    if not input_problems:
        return OptimizeResult(success=False, status=2,
                              message=f"{ending}; the optimised structure is invalid "
                                      f"({why}); returned the input", structure=structure,
                              valid=True,
                              after=replace(before, iterations=iterations, time_ms=elapsed),
                              time_ms=elapsed, deployment=dep0, **common)
    return OptimizeResult(success=False, status=3,
                          message=f"no valid structure: the optimised one fails ({why}) and "
                                  f"so does the input ({'; '.join(input_problems)})",
                          structure=structure, valid=False,
                          after=replace(before, iterations=iterations, time_ms=elapsed),
                          time_ms=elapsed, deployment=dep0, **common)
