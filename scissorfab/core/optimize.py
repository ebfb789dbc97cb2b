"""Geometry optimisation (paper §6): closed structures that stay closed while they deploy.

``optimize`` minimises E = Ê_conn + λ E_shape (Eqs. 11-15) over every arm's shape. The
default ``"fast"`` method is Gauss-Newton / Levenberg-Marquardt with variable projection:
the poses of all K + 1 samples are re-solved exactly for each geometry (one banded system),
and the geometry step uses the exact reduced Jacobian of :mod:`.objective`: per sample only
the 2C - n_vars deflection directions the poses cannot absorb (four for a closed chain),
plus the envelope pins' rows by implicit differentiation (NOTES item 8). ``"paper"`` is the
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
import scipy.linalg

from ..errors import DesignError, StructureError
from .metrics import shape_error
from .objective import TIME_DIGITS, DeploymentObjective, initial_poses, layout_of
from .paper_baseline import run_paper
from .separation import SeparationRule, deployed_pins
from .validity import ends as _ends, envelope as _envelope, envelope_limits as _envelope_limits
from .validity import envelope_exceeds, problems as _problems
from .simulate import simulate
from .structure import Structure
from .tolerance import TOL

__all__ = ["OptimizeResult", "History", "Table2Row", "optimize", "measure", "table2_report",
           "default_min_beam", "OPTIMIZERS", "DENSE_SAMPLES"]

OPTIMIZERS = ("fast", "paper")
DENSE_SAMPLES = 1001
# Wall left around a pin hole in a beam (mm), as the fabrication checks use.
_WALL = 0.8
# delta of the smooth distance, relative to the median beam (NOTES item 6). Near 0 the
# IRLS weights 1 / sqrt(d^2 + delta^2) of pins on the curve grow to 1 / delta: at 1e-5
# they held those pins like constraints and the closure crept (duck-bird stopped at
# D_max 1.0e-2 after 18 iterations; with 1e-2 it reaches 4.4e-3 in 8). The first-power
# E_shape is what is reported.
_SMOOTHING = 1e-2
# Converged when E decreases by less than _FTOL (relative) in _PATIENCE iterations running:
# the L1-like shape term then only creeps (IRLS converges linearly).
_FTOL = 1e-4
_PATIENCE = 3
# Pose iterations for a trial geometry (from the first-order prediction).
_TRIAL_POSE_ITERATIONS = 80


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
    times = np.unique(np.round(np.concatenate([np.linspace(0.0, 1.0, dense), k_times]),
                               TIME_DIGITS))
    dep = simulate(structure, times=times)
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


def table2_report(before: Table2Row, after: Table2Row) -> dict:
    """The ``report.json`` object: Table 2 columns for the topology and optimised results."""
    columns = ["units", "iterations", "time_ms", "L_max_arm", "E_overall", "D_max",
               "E_shape", "E_conn"]
    return {"columns": columns, "topology": before.to_dict(), "optimized": after.to_dict(),
            "units_of_measure": {"time_ms": "ms", "L_max_arm": "mm", "D_max": "mm",
                                 "E_shape": "mm", "E_conn": "mm^2", "E_overall": "mixed"}}


# -- the fast method -----------------------------------------------------------------------
class _Model:
    """The Gauss-Newton model 0.5 |F + J dg|^2 and its damped, bounded steps.

    Marquardt scaling D = diag(J^T J). With fewer rows than free columns (large
    structures), the step comes from the M x M system (J~ J~^T + mu I) instead of the
    n x n one: the same step (push-through identity), at a fraction of the cost.
    """

    def __init__(self, lsq):
        self.lsq = lsq
        self.f, self.jac = lsq.f, lsq.jac
        self.grad = self.jac.T @ self.f
        diag = np.einsum("ij,ij->j", self.jac, self.jac)
        self.scale = np.sqrt(np.maximum(diag, 1e-10 * max(diag.max(), 1e-300)))
        self._gram = {}
        self._factor = (None, None)

    def _system(self, free: np.ndarray):
        key = free.tobytes()
        if key not in self._gram:
            jf = self.jac[:, free] / self.scale[free]
            wide = jf.shape[0] < jf.shape[1]
            self._gram = {key: (jf, wide, jf @ jf.T if wide else jf.T @ jf)}
        return key, self._gram[key]

    def step(self, mu: float, free: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Damped Gauss-Newton step for residual ``f`` on the ``free`` columns."""
        key, (jf, wide, gram) = self._system(free)
        if self._factor[0] != (mu, key):
            a = gram + mu * np.eye(len(gram))
            self._factor = ((mu, key), scipy.linalg.cho_factor(a, check_finite=False))
        c = self._factor[1]
        if wide:
            y = -(jf.T @ scipy.linalg.cho_solve(c, f, check_finite=False))
        else:
            y = -scipy.linalg.cho_solve(c, jf.T @ f, check_finite=False)
        out = np.zeros(len(self.scale))
        out[free] = y / self.scale[free]
        return out

    def bounded_step(self, mu, g, lo, hi, free):
        """Projected step: variables that would leave their bounds stop there.

        Returns the step and the columns it left free.
        """
        free = free.copy()
        pinned = np.zeros_like(free)
        shift = np.zeros(len(g))
        for _ in range(8):
            f = self.f + self.jac @ shift if pinned.any() else self.f
            step = self.step(mu, free, f)
            step[pinned] = shift[pinned]
            out = free & ((g + step < lo) | (g + step > hi))
            if not out.any():
                return step, free
            shift[out] = np.clip(g[out] + step[out], lo[out], hi[out]) - g[out]
            pinned |= out
            free &= ~out
            if not free.any():
                break
        return np.clip(g + step, lo, hi) - g, free

    def predicted(self, step: np.ndarray) -> float:
        """Decrease of E the model predicts for ``step``."""
        js = self.jac @ step
        return float(-(self.grad @ step + 0.5 * js @ js))


# Geodesic acceleration: the second-order correction must stay below this fraction of the
# first-order step (Transtrum and Sethna's alpha), else the step is too long for the model.
_ACCELERATION = 0.75


class _Spacing:
    """Hinge rows c (floor + m - d) for same-layer pairs within a margin m of their floor.

    The separation was kept by refusing trial steps only; the model did not know of it, so
    once a pair reached its floor every step the model proposed moved it closer, was
    refused, and Levenberg-Marquardt shrank the step until it gave up (square-car stalled
    at 3.6 x the closure it reaches without the rule). With the hinge rows the model
    slides along the floor. The refusal stays as the hard guard; the margin keeps the
    pairs a little away from the floor between the samples, and c makes a pair that
    crosses the whole margin cost as much as the input's E: a near-barrier that does not
    compete with the deflections elsewhere. Each pair counts once, at its worst sample.
    """

    def __init__(self, obj, rule, batch0, value0: float):
        self.obj, self.rule = obj, rule
        self.margin = _SPACING_MARGIN * rule.separation
        self.c = math.sqrt(2.0 * max(value0, 1e-300)) / self.margin
        self._last = (None, None)
        self._near, self._extra = None, _SPACING_REACH * rule.separation
        # A pair already inside its margin at the start hinges at its start distance: the
        # rows resist coming closer and never push it out (a start penalty made the
        # optimiser trade the whole shape fit for spacing: airplane-car's E_shape x 14).
        a, floor = rule.approach(batch0.pins, self.margin)
        self._keys = a.pairs[:, 0] * obj.n_arms + a.pairs[:, 1]
        self._start = np.minimum(a.dist, floor + self.margin)

    def _threshold(self, pairs, floor):
        out = floor + self.margin
        key = pairs[:, 0] * self.obj.n_arms + pairs[:, 1]
        if len(self._keys) and len(key):
            at = np.minimum(np.searchsorted(self._keys, key), len(self._keys) - 1)
            hit = self._keys[at] == key
            out[hit] = np.minimum(out[hit], self._start[at[hit]])
        return out

    def _candidates(self, pins):
        """Beam pairs that can come within the margin at ``pins``: those found within a
        wider reach at pins that no pin has left by more than half the extra reach (the
        distance of two beams changes by at most twice the largest pin motion)."""
        if (self._near is None
                or np.sqrt(((pins - self._near[0]) ** 2).sum(-1)).max() > 0.5 * self._extra):
            self._near = (pins, self.rule.pairs.near(
                pins, self.rule.separation + self.margin + self._extra))
        return self._near[1]

    def rows(self, batch):
        """Approach of the pairs in the margin and their residuals c (threshold - d)."""
        if self._last[0] is not batch:
            a, floor = self.rule.approach(batch.pins, self.margin,
                                          self._candidates(batch.pins))
            bad = bool(np.any(a.dist < floor * (1 - 1e-9) - TOL.length))
            f = self.c * np.maximum(self._threshold(a.pairs, floor) - a.dist, 0.0)
            keep = f > 0
            a = type(a)(*(x[keep] for x in (a.pairs, a.sample, a.pins, a.weights, a.dist)))
            self._last = (batch, (a, f[keep], bad))
        return self._last[1][:2]

    def violated(self, batch) -> bool:
        """Whether a pair comes closer than its floor (the rule's hard check)."""
        self.rows(batch)
        return self._last[1][2]

    def penalty(self, batch) -> float:
        return 0.5 * float((self.rows(batch)[1] ** 2).sum())

    def extend(self, lsq, g, batch):
        """The model ``lsq`` with the hinge rows appended (exact Jacobian, -c dd/dg)."""
        a, f = self.rows(batch)
        if not len(f):
            return lsq
        arms = a.pairs[:, [0, 0, 1, 1]]
        jac = -self.c * self.obj.distance_rows(g, batch, a.sample, arms, a.pins, a.weights)
        return replace(lsq, f=np.concatenate([lsq.f, f]), jac=np.concatenate([lsq.jac, jac]))


# Margin of the separation's hinge rows, and the extra reach of the beam pairs kept as
# candidates for the trial steps near one geometry, relative to the separation.
_SPACING_MARGIN = 0.05
_SPACING_REACH = 0.5


def _fast(obj, g, batch, lo, hi, *, max_iterations, deadline, record, rule=None,
          limits=None, path=None):
    """Projected Levenberg-Marquardt with geodesic acceleration on the variable-projection
    model (objective.py). Returns (g, batch, iterations, converged, reason); ``path``, a
    list, receives the t = 0 pins of every accepted iterate.
    """
    ref = obj.crossings(batch.pins[:1])[0]
    flips = int((obj.crossings(batch.pins) != ref).sum())
    value = obj.value(batch)["E"]
    spacing = _Spacing(obj, rule, batch, value) if rule is not None else None

    def total(b):
        return obj.value(b)["E"] + (spacing.penalty(b) if spacing is not None else 0.0)

    value = total(batch)
    record(0, value, batch.D_max)
    mu, nu, small = 1e-4, 2.0, 0
    for it in range(1, max_iterations + 1):
        if time.perf_counter() > deadline:
            return g, batch, it - 1, False, "time limit reached"
        try:
            lsq = obj.least_squares_model(g, batch)
            if spacing is not None:
                lsq = spacing.extend(lsq, g, batch)
            model = _Model(lsq)
        except StructureError as err:
            return g, batch, it - 1, False, f"stopped: {err}"
        grad = model.grad
        free = ~(((g <= lo) & (grad > 0)) | ((g >= hi) & (grad < 0)))
        if not free.any() or np.abs(grad[free]).max() == 0.0:
            return g, batch, it - 1, True, "the projected gradient vanishes"
        while True:
            step, free_now = model.bounded_step(mu, g, lo, hi, free)
            accepted, trial, ratio = False, None, np.nan
            # The gain is judged against the first-order step's prediction: the correction
            # only bends the path so that the model's prediction holds further out.
            pred = model.predicted(step)
            if pred > 0:
                rvv = obj.shape_curvature(g, batch, model.lsq, step)
                if np.any(rvv):
                    second = model.step(mu, free_now, rvv)
                    size = np.linalg.norm(model.scale * step)
                    if 2 * np.linalg.norm(model.scale * second) <= _ACCELERATION * size:
                        step = np.clip(g + step + 0.5 * second, lo, hi) - g
                    else:
                        pred = 0.0
            if pred > 0:
                g_try = np.clip(g + step, lo, hi)
                trial = _trial(obj, g_try, batch, obj.predict_poses(g, batch, g_try - g),
                               ref, flips, spacing, limits)
                if trial is not None:
                    v_try = total(trial)
                    ratio = (value - v_try) / pred
                    accepted = ratio > 1e-4
            if accepted:
                gain = value - v_try
                g, batch, value = g_try, trial, v_try
                if path is not None:
                    path.append(batch.pins[0].copy())
                flips = int((obj.crossings(batch.pins) != ref).sum())
                mu *= max(1 / 3, 1 - (2 * ratio - 1) ** 3)
                nu = 2.0
                break
            mu *= nu
            nu *= 2
            if mu > 1e12:
                return g, batch, it - 1, True, "no step decreases E further"
        record(it, value, batch.D_max)
        small = small + 1 if gain <= _FTOL * value else 0
        if small >= _PATIENCE:
            return g, batch, it, True, (f"E decreased by less than {_FTOL:g} relative in "
                                        f"{_PATIENCE} iterations")
    return g, batch, max_iterations, False, "iteration limit reached"


def _backoff(last: int, tries: int = 6) -> list:
    """Accepted iterates to check, newest first, at doubling distances from ``last``."""
    out, step = [], 1
    while last - step + 1 >= 1 and len(out) < tries:
        out.append(last - step + 1)
        step *= 2
    return out


def _trial(obj, g_try, batch, start, ref, flips, spacing=None, limits=None):
    """Poses for a trial geometry (from ``start``), or None when they fail, jump, flip
    another unit, bring same-layer arms closer than ``spacing``'s rule allows or leave the
    shapes by more than the envelope ``limits`` (:func:`.validity.envelope_limits`).

    Steps that break the separation are refused (Levenberg-Marquardt then shortens the
    step), so every iterate stays feasible; the model's hinge rows (:class:`_Spacing`)
    steer the steps away from the floor before it binds.
    """
    try:
        trial = obj.solve_poses(g_try, start, max_iterations=_TRIAL_POSE_ITERATIONS)
    except StructureError:
        return None
    # A jump to another branch is a departure from the first-order prediction, not a large
    # turn: near-mechanism modes of long chains turn arms by tenths of a radian, smoothly,
    # for geometry steps of hundredths of a mm.
    turn = np.abs(trial.x[:, : obj.n_arms] - start[:, : obj.n_arms]) / obj.rho
    if (not trial.converged.all() or turn.max() > TOL.max_rotation_step
            or int((obj.crossings(trial.pins) != ref).sum()) > flips):
        return None
    if spacing is not None and spacing.violated(trial):
        return None
    # The envelope guard of the result, on every iterate: a step that leaves the shapes
    # is refused here rather than the whole result at the end (airplane-car ended 0.4 %
    # of a diagonal past the coverage bar, and the input was returned).
    if limits is not None and envelope_exceeds(obj.structure, (trial.pins[0], trial.pins[-1]),
                                               limits):
        return None
    return trial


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


def optimize(structure: Structure, *, samples: int = 100, weight: float = 1e-3,
             straight_arms: bool = False, optimizer: str = "fast",
             max_iterations: int | None = None, time_limit: float | None = None,
             min_beam: float | None = None, progress=None,
             separation: float | None = None,
             contact: float | None = None) -> OptimizeResult:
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
        samples).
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

    Returns
    -------
    OptimizeResult
        Never raises on non-convergence or an invalid outcome: see ``status``.
    """
    _check_options(samples, weight, optimizer, max_iterations, time_limit, min_beam, progress,
                   separation, contact)
    t_start = time.perf_counter()
    min_beam = default_min_beam(structure) if min_beam is None else float(min_beam)
    if max_iterations is None:
        max_iterations = 200 if optimizer == "fast" else 30
    deadline = t_start + (time_limit if time_limit is not None else math.inf)
    straight = bool(straight_arms)

    before, dep0 = measure(structure, samples=samples, weight=weight)
    # Beams the input already has shorter than the minimum are not shortened further.
    floor = np.minimum(min_beam, structure.beam_lengths)
    n_short = int((structure.beam_lengths < min_beam).sum())
    rule = (SeparationRule(structure.topology, separation,
                           deployed_pins(structure.pins, dep0.angles, dep0.offsets),
                           contact=contact)
            if separation is not None and separation > 0 else None)
    input_problems = _problems(structure, before, dep0, floor=floor, straight=straight)
    smoothing = _SMOOTHING * float(np.median(structure.beam_lengths))
    obj = DeploymentObjective(structure, samples=samples, weight=weight,
                              straight_arms=straight, smoothing=smoothing)
    lo, hi = obj.bounds(floor)
    g_in = obj.initial_geometry()
    g0 = np.clip(g_in, lo, hi)
    reshaped = straight or not np.array_equal(g0, g_in)
    layout0 = layout_of(obj, structure, g0) if reshaped else structure

    hist_e, hist_d, hist_t = [], [], []

    def record(it, e, d):
        hist_e.append(float(e))
        hist_d.append(float(d))
        hist_t.append(1e3 * (time.perf_counter() - t_start))
        if progress is not None:
            progress(int(it), float(e), float(d))

    batch = initial_poses(obj, g0, layout0, None if reshaped else dep0)
    # The envelope may not end worse than issue 3's bar or the input's. Straight arms (§7)
    # are exempt: they trade the fit for flat stock, and on the paper's wood designs the
    # best straight structure found leaves a quarter of a shape's diagonal uncovered, which
    # the result's E_shape and the build report say.
    limits = (None if straight else
              _envelope_limits(_envelope(structure, _ends(structure, dep0))))
    path = []
    if optimizer == "fast":
        g, batch, iterations, converged, reason = _fast(
            obj, g0, batch, lo, hi, max_iterations=max_iterations, deadline=deadline,
            record=record, rule=rule, limits=limits, path=path)
        candidate = structure.with_pins(batch.pins[0])
    else:
        record(0, obj.value(batch)["E"], batch.D_max)
        g, batch, iterations, converged, reason = run_paper(
            obj, structure, g0, lo, hi, max_iterations=max_iterations, deadline=deadline,
            record=record)
        candidate = layout_of(obj, structure, g)
    after, dep1 = measure(candidate, samples=samples, weight=weight, iterations=iterations)
    problems = _problems(candidate, after, dep1, floor=floor, straight=straight,
                         envelope=limits, rule=rule)
    history = History(np.array(hist_e), np.array(hist_d), np.array(hist_t))
    common = dict(iterations=iterations, history=history, before=before, optimizer=optimizer)
    elapsed = 1e3 * (time.perf_counter() - t_start)
    if not problems:
        status = 0 if converged else 1
        message = (f"converged ({reason}) in {iterations} iterations" if converged
                   else f"not converged: {reason} after {iterations} iterations")
        if n_short:
            message += (f"; note: {n_short} beams of the input are shorter than the "
                        f"minimum {min_beam:.4g} mm and were kept at least as long")
        if rule is not None and rule.n_ignored:
            message += (f"; note: {rule.n_ignored} same-layer arm pairs already collide in "
                        f"the input (closer than {rule.contact:.4g} mm) and were left to the "
                        "clearance check")
        return OptimizeResult(success=converged, status=status, message=message,
                              structure=candidate, valid=True,
                              after=replace(after, time_ms=elapsed), time_ms=elapsed,
                              **common)
    why = "; ".join(problems)

    def check(pins):
        cand = structure.with_pins(pins)
        row, dep = measure(cand, samples=samples, weight=weight, iterations=iterations)
        return cand, row, _problems(cand, row, dep, floor=floor, straight=straight,
                                    envelope=limits, rule=rule)

    # The dense grid can fail where the K + 1 samples passed (a pose the plain simulator
    # cannot converge on a soft structure): the last iterate that passes is returned.
    for j in _backoff(len(path) - 1):
        cand, row, found = check(path[j - 1])
        if not found:
            elapsed = 1e3 * (time.perf_counter() - t_start)
            return OptimizeResult(
                success=False, status=1, structure=cand, valid=True,
                message=(f"not converged: the optimised structure is invalid ({why}); "
                         f"returned iterate {j} of {iterations}, the last that passes"),
                after=replace(row, iterations=j, time_ms=elapsed), time_ms=elapsed,
                **common)
    if not input_problems:
        return OptimizeResult(success=False, status=2,
                              message=f"the optimised structure is invalid ({why}); "
                                      "returned the input", structure=structure, valid=True,
                              after=replace(before, iterations=iterations, time_ms=elapsed),
                              time_ms=elapsed, **common)
    return OptimizeResult(success=False, status=3,
                          message=f"no valid structure: the optimised one fails ({why}) and "
                                  f"so does the input ({'; '.join(input_problems)})",
                          structure=structure, valid=False,
                          after=replace(before, iterations=iterations, time_ms=elapsed),
                          time_ms=elapsed, **common)
