"""What :func:`.optimize.optimize` returns, and how it chooses it.

A method (:data:`.optimize.METHODS`) ends on a candidate. :func:`select_result` checks it
by the plain simulator over the dense grid (:func:`.table2.measure`) against every rule
(:func:`.validity.problems`) and against the input (never worse in E_shape or D_max). A
candidate that fails is replaced by the best earlier iterate that passes, else by the
input; only when the input fails too is the result invalid (status 3).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..kinematics.simulate import Deployment
from ..model.structure import Structure
from .table2 import Table2Row, measure, never_worse_problems
from ..model.tolerance import TOL
from .validity import distinct_digits
from .validity import problems as _problems

__all__ = ["History", "OptimizeResult", "Prepared", "Run", "select_result"]

# Iterates no worse than the input that are checked densely, best first.
_NEVER_WORSE_TRIES = 3


@dataclass(frozen=True, slots=True)
class History:
    """Progress of the optimiser; entry 0 is the start.

    Attributes
    ----------
    E : ndarray, shape (n,)
        Objective (smooth E_shape) after every iteration.
    D_max : ndarray, shape (n,)
        Largest deflection over the samples (mm).
    time_ms : ndarray, shape (n,)
        Wall time since the start.
    samples : ndarray of int, shape (n,)
        The grid each entry's E and D_max are over: K, or the coarse grid's intervals
        (:mod:`.coarse`) for the entries of the fast method's coarse run.
    """

    E: np.ndarray
    D_max: np.ndarray
    time_ms: np.ndarray
    samples: np.ndarray


@dataclass(frozen=True, slots=True)
class OptimizeResult:
    """Result of :func:`.optimize.optimize`, in the style of ``scipy.optimize.OptimizeResult``.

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


@dataclass(frozen=True, slots=True)
class Prepared:
    """What :func:`.optimize.optimize` prepares before its method runs: the objective, the
    start, and the rules every result is judged by.

    Attributes
    ----------
    structure : Structure
        The input.
    samples : int
    weight : float
    straight : bool
        Straight arms (§7).
    start : str
        The straight start (``"kept"`` or ``"fitted"``).
    min_beam : float
    floor : ndarray, shape (A, 2)
        Least length of every beam: ``min_beam``, or the input's own when shorter.
    n_short : int
        Beams of the input shorter than ``min_beam``.
    before : Table2Row
    dep0 : Deployment
        The input's Table 2 row and dense deployment.
    input_problems : list of str
        The input's own failures of the rules (empty: it may be returned).
    obj : DeploymentObjective
    fast_obj : DeploymentObjective or TiedObjective
        The objective the fast method works on (tied with shared shapes).
    lo, hi : ndarray, shape (n,)
        Bounds of the geometry variables of ``fast_obj``.
    g0 : ndarray, shape (n_geo,)
        The start geometry.
    x0 : ndarray
        ``g0`` in ``fast_obj``'s variables.
    layout0 : Structure
        The start as a structure.
    batch : PoseBatch
        The start's poses at the K + 1 samples.
    rule : SeparationRule or None
    start_measured : (Table2Row, Deployment)
        The never-worse reference: the input, or the straightened start it was made into.
    limits : EnvelopeLimits or None
        The envelope bar (None with straight arms).
    rounding : float
        D_max that is solver rounding only (mm).
    """

    structure: Structure
    samples: int
    weight: float
    straight: bool
    start: str
    min_beam: float
    floor: np.ndarray
    n_short: int
    before: Table2Row
    dep0: Deployment
    input_problems: list
    obj: Any
    fast_obj: Any
    lo: np.ndarray
    hi: np.ndarray
    g0: np.ndarray
    x0: np.ndarray
    layout0: Structure
    batch: Any
    rule: Any
    start_measured: tuple
    limits: Any
    rounding: float

    @property
    def reference(self) -> Table2Row:
        return self.start_measured[0]

    # E_shape at t = 0 and 1 is the dense one; the sampled D_max is at most the dense.
    def shape_ok(self, e_shape: float) -> bool:
        return self.straight or e_shape <= self.reference.E_shape * (1 + TOL.relative) + TOL.length

    def closure_ok(self, d_max: float) -> bool:
        return d_max <= max(self.reference.D_max, self.rounding) * (1 + TOL.relative) + TOL.length

    def no_worse(self, e_shape: float, d_max: float) -> bool:
        return self.shape_ok(e_shape) and self.closure_ok(d_max)

    def excess(self, e_shape: float, d_max: float) -> float:
        """How much worse than the reference an iterate is, relative: <= 0 when no worse."""
        if self.no_worse(e_shape, d_max):
            return 0.0
        ref = self.reference
        return max(0.0 if self.straight else e_shape / max(ref.E_shape, TOL.length) - 1,
                   d_max / max(ref.D_max, TOL.length) - 1)

    def problems(self, candidate, row, dep) -> list:
        """Every rule ``candidate`` (with its ``row`` and dense ``dep``) breaks."""
        return _problems(candidate, row, dep, floor=self.floor, straight=self.straight,
                         envelope=self.limits, rule=self.rule)

    def worse(self, row) -> list:
        """How ``row`` is worse than the reference."""
        return never_worse_problems(row, self.reference, shape=not self.straight,
                                    rounding=self.rounding)


@dataclass(frozen=True, slots=True)
class Run:
    """What a method of :data:`.optimize.METHODS` ends on.

    Attributes
    ----------
    iterations : int
    converged : bool
    reason : str
        Why it stopped.
    candidate : Structure
        The last iterate.
    path : list of (ndarray, float, float, float)
        ``(t = 0 pins, E, E_shape, sampled D_max)`` of every accepted iterate (the fast
        method; empty for the paper's).
    unmoved : bool
        Stopped before its first step (the candidate is the start).
    """

    iterations: int
    converged: bool
    reason: str
    candidate: Structure
    path: list
    unmoved: bool = False


def select_result(p: Prepared, run: Run, *, optimizer: str, history: History,
                  t_start: float) -> OptimizeResult:
    """The :class:`OptimizeResult` of ``run``: its candidate when it passes, else the best
    earlier iterate that does, else the input (``t_start`` on ``time.perf_counter``)."""
    problems, only_worse, after, dep1 = _judge(p, run)
    common: dict[str, Any] = dict(iterations=run.iterations, history=history,
                                  before=p.before, optimizer=optimizer)
    elapsed = 1e3 * (time.perf_counter() - t_start)
    notes = ""
    if p.n_short:
        notes += (f"; note: {p.n_short} beams of the input are shorter than the "
                  f"minimum {p.min_beam:.4g} mm and were kept at least as long")
    if p.rule is not None and p.rule.n_ignored:
        notes += (f"; note: {p.rule.n_ignored} same-layer arm pairs already collide in "
                  f"the {'fitted start' if p.start == 'fitted' else 'input'} (closer than "
                  f"{p.rule.contact:.4g} mm) and were left to the clearance check")
    ending = (f"converged ({run.reason}) in {run.iterations} iterations" if run.converged
              else f"not converged: {run.reason} after {run.iterations} iterations")
    if not problems:
        return OptimizeResult(success=run.converged, status=0 if run.converged else 1,
                              message=ending + notes, structure=run.candidate, valid=True,
                              after=replace(after, time_ms=elapsed), time_ms=elapsed,
                              deployment=dep1, **common)
    why = "; ".join(problems)
    found = _earlier_iterate(p, run, why=why, ending=ending, notes=notes,
                             only_worse=only_worse, t_start=t_start, common=common)
    if found is not None:
        return found
    if not p.input_problems:
        return OptimizeResult(success=False, status=2,
                              message=f"{ending}; the optimised structure is invalid "
                                      f"({why}); returned the input", structure=p.structure,
                              valid=True,
                              after=replace(p.before, iterations=run.iterations,
                                            time_ms=elapsed),
                              time_ms=elapsed, deployment=p.dep0, **common)
    return OptimizeResult(success=False, status=3,
                          message=f"no valid structure: the optimised one fails ({why}) and "
                                  f"so does the input ({'; '.join(p.input_problems)})",
                          structure=p.structure, valid=False,
                          after=replace(p.before, iterations=run.iterations, time_ms=elapsed),
                          time_ms=elapsed, deployment=p.dep0, **common)


def _judge(p: Prepared, run: Run):
    """``(problems, only_worse, after, dep)`` of ``run``'s candidate; ``only_worse``: its
    only problems are being worse than the input (``after``, ``dep`` are None when it was
    not simulated densely)."""
    last = run.path[-1] if run.path else None
    if run.unmoved:
        # Stopped (by the time limit) before its first step: the start, already measured,
        # so that the limit is not spent again on the same dense simulation.
        after, dep1 = replace(p.start_measured[0], iterations=run.iterations), \
            p.start_measured[1]
        return p.problems(run.candidate, after, dep1), False, after, dep1
    if last is not None and not p.no_worse(last[2], last[3]):
        # Worse than the input on its own samples already (the dense D_max is at least
        # the sampled one): not worth a dense simulation.
        problems = []
        if not p.shape_ok(last[2]):
            a, b = distinct_digits(last[2], p.reference.E_shape)
            problems.append(f"E_shape {a} mm is worse than the input's {b} mm")
        if not p.closure_ok(last[3]):
            a, b = distinct_digits(last[3], p.reference.D_max)
            problems.append(f"D_max {a} mm (objective samples) is worse than the input's "
                            f"{b} mm")
        return problems, True, None, None
    after, dep1 = measure(run.candidate, samples=p.samples, weight=p.weight,
                          iterations=run.iterations)
    worse = p.worse(after)
    problems = p.problems(run.candidate, after, dep1) + worse
    return problems, len(problems) == len(worse), after, dep1


def _earlier_iterate(p: Prepared, run: Run, *, why: str, ending: str, notes: str,
                     only_worse: bool, t_start: float, common: dict):
    """The result of the best earlier iterate that passes every check, or None."""
    path = run.path

    def check(pins):
        cand = p.structure.with_pins(pins)
        row, dep = measure(cand, samples=p.samples, weight=p.weight,
                           iterations=run.iterations)
        return cand, row, dep, p.problems(cand, row, dep) + p.worse(row)

    # Only worse than the input in E_shape or D_max (the closure term buys its decrease
    # with the shape fit, or the mean deflection with the largest): the path usually went
    # through iterates that are not, and the best of them (least E) is the result.
    fits = [j for j, (_, e, e_shape, d) in enumerate(path[:-1], start=1)
            if p.no_worse(e_shape, d)]
    tried = set()
    if only_worse:
        for j in sorted(fits, key=lambda j: path[j - 1][1])[:_NEVER_WORSE_TRIES]:
            tried.add(j)
            cand, row, dep, found = check(path[j - 1][0])
            if not found:
                elapsed = 1e3 * (time.perf_counter() - t_start)
                return OptimizeResult(
                    success=run.converged, status=0 if run.converged else 1, structure=cand,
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
                         f"returned iterate {j} of {run.iterations}, the last that passes"),
                after=replace(row, iterations=j, time_ms=elapsed), time_ms=elapsed,
                deployment=dep, **common)
    return None


def _backoff(last: int, tries: int = 6) -> list:
    """Accepted iterates to check, newest first, at doubling distances from ``last``."""
    out: list[int] = []
    step = 1
    while last - step + 1 >= 1 and len(out) < tries:
        out.append(last - step + 1)
        step *= 2
    return out
