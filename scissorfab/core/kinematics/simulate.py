"""Deployment simulation (paper §3.2): least-squares poses along t with branch safety.

One solver covers open and closed structures: Levenberg-Marquardt on D^T D (Eq. 7) with
the anchor constraint (Eq. 3) built into the unknowns. An open structure gives a square
system that the solver drives to D = 0; a closed one is over-determined and the solution
spreads the deflection over all connections.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack

from ...errors import Code, Problem, StructureError
from ..model.geometry import rotation
from .kinematics import PoseProblem, anchor_placement
from .pose_model import beam_crossings
from ..model.structure import Structure
from ..model.tolerance import TOL, Tolerance

_PBSV, _PBTRS = lapack.get_lapack_funcs(("pbsv", "pbtrs"), (np.zeros(1),))

__all__ = ["SolverOptions", "PoseSolution", "Lock", "Deployment", "solve_pose", "simulate",
           "unit_crossings"]


@dataclass(frozen=True, slots=True)
class SolverOptions:
    """Options of the pose solver.

    Attributes
    ----------
    max_iterations : int
        Levenberg-Marquardt iterations per pose.
    tol : Tolerance
    """

    max_iterations: int = 60
    tol: Tolerance = field(default=TOL)


@dataclass(frozen=True, slots=True)
class PoseSolution:
    """One solved pose.

    Attributes
    ----------
    x : ndarray, shape (n_vars,)
        Unknowns of :class:`PoseProblem`.
    cost : float
        D^T D (mm^2).
    iterations : int
    success : bool
        Whether the solver met its stopping test.
    residual : ndarray, shape (C, 2)
        Deflection vector of every connection (mm).
    """

    x: np.ndarray
    cost: float
    iterations: int
    success: bool
    residual: np.ndarray


@dataclass(frozen=True, slots=True)
class Lock:
    """A unit whose two arms pass through each other (the paper's lock), or a jump.

    Attributes
    ----------
    unit : int
        Unit number, or -1 for a jump of the whole pose.
    t : float
        Time at which it happens.
    kind : str
        ``"lock"`` (the unit's beams meet) or ``"jump"`` (the pose would leap to another
        branch: the unit flips from far away, or an arm turns too far in one step).
    """

    unit: int
    t: float
    kind: str = "lock"

    def describe(self) -> str:
        if self.kind == "jump" and self.unit < 0:
            return f"the pose jumps to another branch at t = {self.t:.6g}"
        if self.kind == "jump":
            return (f"the structure jams at t = {self.t:.6g}: unit {self.unit} would flip "
                    "(the least-squares pose leaves its branch)")
        return f"unit {self.unit} locks at t = {self.t:.6g} (its arms' beams meet)"


@dataclass(frozen=True, slots=True)
class Deployment:
    """A simulated deployment: a result object, in the style of scipy.optimize.

    Attributes
    ----------
    times : ndarray, shape (K,)
        Times reached, in increasing order. Shorter than requested after a lock.
    angles : ndarray, shape (K, A)
        Rotation of every arm from its t = 0 pose (rad).
    offsets : ndarray, shape (K, A, 2)
        Translation T of every arm: a pin p moves to R(angle) p + T.
    deflections : ndarray, shape (K, C)
        Distance between the two pins of every connection (mm).
    locks : tuple of Lock
    success : bool
        True when every requested time was reached without a lock and every pose converged.
    status : int
        0 success, 1 some pose did not converge, 2 locked or jumped.
    message : str
    iterations : ndarray of int, shape (K,)
    """

    times: np.ndarray
    angles: np.ndarray
    offsets: np.ndarray
    deflections: np.ndarray
    locks: tuple
    success: bool
    status: int
    message: str
    iterations: np.ndarray

    @property
    def D_max(self) -> float:
        """Largest connection deflection over all samples (mm)."""
        return float(self.deflections.max()) if self.deflections.size else 0.0

    @property
    def D_max_t(self) -> float:
        """Time at which :attr:`D_max` occurs."""
        if not self.deflections.size:
            return 0.0
        return float(self.times[np.unravel_index(self.deflections.argmax(),
                                                 self.deflections.shape)[0]])

    @property
    def E_conn(self) -> float:
        """Eq. 12 read as the mean over samples of D^T D, standing for the integral of Eq. 11
        (mm^2, docs/paper-notes.md §7)."""
        return float((self.deflections ** 2).sum(axis=1).mean()) if self.times.size else 0.0

    def arm_pins(self, pins: np.ndarray, k: int) -> np.ndarray:
        """World positions of ``pins`` (A, 3, 2) at sample ``k``; shape (A, 3, 2)."""
        return np.einsum("aij,apj->api", rotation(self.angles[k]), pins) + self.offsets[k][:, None]


#: The march stops when the poses stop converging: after this many accepted steps in a row
#: that did not converge, or this many failed solves within STALL_WINDOW of t (both far
#: beyond a deployment's occasional slow pose; a jammed ring near a bifurcation fails
#: hundreds of solves within 0.005 of t, each costing every iteration).
MAX_UNCONVERGED = 25
STALL_WINDOW = 0.02

#: Relative rounding of D^T D: a trial step that raises the cost by less is not worse.
_COST_ROUNDING = 1e-12
#: A change of D^T D by more than this fraction is far above that rounding: the difference
#: of the two sums then has the digits that acceptance and the gain test read.
_DIRECT_GAIN = 1e-6
#: A step at most this fraction of the median beam changes J^T J by about as little,
#: relatively: the next step is solved with the same factorisation.
_CHORD_STEP = 1e-6


def unit_crossings(structure: Structure, arm_pins: np.ndarray) -> np.ndarray:
    """Signed crossing of every unit's beams; shape (U, 2) for the l and r sides.

    cross(l1 - o1, l2 - o2) and cross(r1 - o1, r2 - o2). A sign change means the two arms
    of the unit passed through each other: the beams met (paper §3.1).
    """
    return beam_crossings(structure.topology.units, arm_pins)


def _sum_sq(res: np.ndarray) -> float:
    flat = res.reshape(-1)
    return float(np.dot(flat, flat))


def _trial(problem: PoseProblem, x, res, cost, dx, t, anchor):
    """The pose x + dx: ``(x_new, res_new, gi_new, gj_new, cost_new, change)``.

    ``change`` is that of D^T D, from the change of D where the difference of the two sums
    loses the digits that decide: near the minimum of an over-constrained structure every
    step was refused by that difference and damped down to nothing.
    """
    x_new = x + dx
    res_new, gi_new, gj_new = problem.residual_and_slopes(x_new, t, anchor)
    cost_new = _sum_sq(res_new)
    change = cost_new - cost
    if abs(change) < _DIRECT_GAIN * cost:
        dr = problem.residual_change(x, x_new)
        change = float(np.dot(dr.reshape(-1), (res + res + dr).reshape(-1)))
    return x_new, res_new, gi_new, gj_new, cost_new, change


def _unpermuted(problem: PoseProblem, dp: np.ndarray) -> np.ndarray:
    dx = np.empty_like(dp)
    dx[problem.perm] = dp
    return dx


def _lm(problem: PoseProblem, x0: np.ndarray, t: float, opts: SolverOptions) -> PoseSolution:
    """Levenberg-Marquardt on the band-stored normal equations.

    Stops when the step is below the tolerance, when the structure closes exactly, or when
    the observed linear rate predicts that the remaining error is below the tolerance.
    """
    anchor = anchor_placement(problem.structure, t)
    x = x0.copy()
    res, gi, gj = problem.residual_and_slopes(x, t, anchor)
    cost = _sum_sq(res)
    scale = max(problem.length_scale, 1e-12)
    step_tol = opts.tol.solver_step * max(1.0, scale)
    exact_cost = len(res) * (opts.tol.solver_step * max(1.0, scale)) ** 2
    band = problem.bandwidth
    mu, last_step, it, factor, gain = 0.0, np.inf, 0, None, np.inf
    if cost <= exact_cost * 1e-6:
        return PoseSolution(x, cost, 0, True, res)
    while it < opts.max_iterations:
        it += 1
        trial = None
        if factor is not None:
            # After a tiny undamped step J^T J has changed by as little, relatively: the
            # last factorisation gives the next step (checked like any other).
            dp, _ = _PBTRS(factor, -problem.gradient(res, gi, gj)[problem.perm], lower=0)
            dx = _unpermuted(problem, dp)
            trial = _trial(problem, x, res, cost, dx, t, anchor)
            if trial[5] > _COST_ROUNDING * cost + 1e-300:
                trial = None
        factor = None
        if trial is None:
            ab, grad = problem.normal_equations(res, gi, gj)
            diag_max = float(ab[band].max())
            floor = 1e-14 * diag_max
            rhs = -grad[problem.perm]
            while True:
                ab_try = ab.copy(order="F")
                # Undamped first: the normal equations of a long chain have a condition
                # number far above 1e14, and a floor of 1e-14 of the largest diagonal on
                # every step turned Gauss-Newton into a slow damped iteration (a 5,000-unit
                # tong took minutes). The floor is for systems Cholesky refuses.
                if mu > 0:
                    ab_try[band] += max(mu, floor)
                c, dp, info = _PBSV(ab_try, rhs, lower=0, overwrite_ab=1)
                if info != 0:
                    mu = max(10 * mu, 1e-10 * diag_max)
                    continue
                dx = _unpermuted(problem, dp)
                trial = _trial(problem, x, res, cost, dx, t, anchor)
                if trial[5] <= _COST_ROUNDING * cost + 1e-300:
                    break
                mu = max(10 * mu, 1e-8 * diag_max)
                if mu > 1e12 * diag_max:
                    return PoseSolution(x, cost, it, False, res)
            factor = c if mu == 0 else None  # the factor of an undamped step only
            mu = mu / 10 if mu > floor else 0.0
        step = float(np.abs(dx).max())
        x, res, gi, gj, cost, change = trial
        gain = -change
        if step > _CHORD_STEP * scale:
            factor = None
        rate = step / last_step if np.isfinite(last_step) and last_step > 0 else 1.0
        if (step <= step_tol or cost <= exact_cost
                or (rate < 0.5 and step * rate / (1 - rate) <= step_tol)
                or gain <= opts.tol.solver_cost * cost):
            return PoseSolution(x, cost, it, True, res)
        last_step = step
    # Out of iterations on a slow (near-singular) descent: converged when the last step
    # lowered D^T D by less than its rounding, which no step could be told from.
    return PoseSolution(x, cost, it, bool(gain <= _COST_ROUNDING * cost), res)


def solve_pose(structure: Structure, t: float, *, initial: np.ndarray | None = None,
               options: SolverOptions = SolverOptions(),
               problem: PoseProblem | None = None) -> PoseSolution:
    """Least-squares pose of ``structure`` at time ``t`` (Eq. 7), from ``initial``.

    Without ``initial`` the solve starts from the t = 0 pose; far from t = 0 prefer
    :func:`simulate`, whose continuation keeps the physical branch.
    """
    if not np.isfinite(t) or not 0.0 <= t <= 1.0:
        raise StructureError(Problem("t", f"must lie in [0, 1], got {t!r}", Code.VALUE))
    problem = problem or PoseProblem(structure)
    x0 = np.zeros(problem.n_vars) if initial is None else np.asarray(initial, dtype=float)
    if x0.shape != (problem.n_vars,):
        raise StructureError(Problem(
            "initial", f"must have shape ({problem.n_vars},), got {x0.shape}", Code.VALUE))
    return _lm(problem, x0, float(t), options)


def _check_times(times) -> np.ndarray:
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.size == 0:
        raise StructureError(Problem("times", "need at least one time", Code.VALUE))
    if not np.all(np.isfinite(t)) or t.min() < 0.0 or t.max() > 1.0:
        raise StructureError(Problem("times", "every time must lie in [0, 1]", Code.VALUE))
    if np.any(np.diff(t) <= 0):
        raise StructureError(Problem("times", "must be strictly increasing", Code.VALUE))
    return t


def simulate(structure: Structure, *, samples: int = 101, times=None,
             options: SolverOptions = SolverOptions(),
             problem: PoseProblem | None = None) -> Deployment:
    """Deploy ``structure`` from t = 0 through the requested times.

    Parameters
    ----------
    structure : Structure
    samples : int
        Number of evenly spaced times in [0, 1] (ignored when ``times`` is given).
    times : array_like, optional
        Strictly increasing times in [0, 1].
    options : SolverOptions
    problem : PoseProblem, optional
        A prepared problem for ``structure``, to skip its set-up.

    Returns
    -------
    Deployment
        Never raises for a lock or a failed solve: those are in ``status`` and ``locks``.

    Notes
    -----
    Continuation along t, warm-started by extrapolating the last three poses. A step is
    halved when a unit's beams cross (sign change of :func:`unit_crossings`), when an arm
    turns by more than ``tol.max_rotation_step`` or when the solve fails; at the smallest
    step a crossing is reported as a lock and a turn as a jump, and the march stops.
    """
    times = _requested_times(samples, times)
    problem = problem or PoseProblem(structure)
    tol = options.tol
    sol = _lm(problem, np.zeros(problem.n_vars), 0.0, options)
    crossing0 = problem.crossings(sol.x)
    ref = np.sign(crossing0)
    start_crossing = np.abs(crossing0)
    t_cur, history, locks = 0.0, [(0.0, sol.x)], []
    reached = [(0.0, sol)] if times[0] == 0.0 else []
    all_ok, stalled, unconverged = sol.success, None, 0
    failed_at: deque = deque(maxlen=2 * MAX_UNCONVERGED)
    for t_goal in times[times > 0.0]:
        dt = t_goal - t_cur
        while t_cur < t_goal:
            t_try = min(t_cur + dt, t_goal)
            cand = _lm(problem, _predict(history, t_try), t_try, options)
            if not cand.success:
                failed_at.append(t_try)
                if (len(failed_at) == failed_at.maxlen
                        and failed_at[-1] - failed_at[0] < STALL_WINDOW):
                    stalled = t_cur
                    break
            sign, flipped, jumped = _branch_change(problem, cand.x, sol.x, ref, tol)
            # A pose that only fails to converge is retried on a few shorter steps, not down
            # to the smallest one: far from a branch change, shorter steps rarely help.
            only_slow = not cand.success and not (flipped.any() or jumped)
            if only_slow and dt < (t_goal - t_cur) / 16:
                pass  # accepted below, and reported through status 1
            elif flipped.any() or jumped or not cand.success:
                if t_try - t_cur > tol.min_time_step:
                    dt = (t_try - t_cur) / 2
                    continue
                if flipped.any() or jumped:
                    locks = _locks(problem, sol.x, flipped, start_crossing, float(t_try))
                    break
            all_ok &= cand.success
            ref = np.where(sign == 0, ref, sign)
            sol, t_cur = cand, t_try
            unconverged = 0 if cand.success else unconverged + 1
            if unconverged >= MAX_UNCONVERGED:
                stalled = t_cur
                break
            history = (history + [(t_cur, sol.x)])[-3:]
            dt = 2 * dt
        if locks or stalled is not None:
            break
        reached.append((t_cur, sol))
    return _deployment(problem, reached, tuple(locks), all_ok, stalled=stalled)


def _requested_times(samples, times) -> np.ndarray:
    """The checked ``times``, or ``samples`` evenly spaced times in [0, 1] without them."""
    if times is None:
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
            raise StructureError(Problem(
                "samples", f"must be an integer of at least 2, got {samples!r}", Code.VALUE))
        times = np.linspace(0.0, 1.0, int(samples))
    return _check_times(times)


def _branch_change(problem: PoseProblem, x_new: np.ndarray, x: np.ndarray, ref: np.ndarray,
                   tol: Tolerance) -> tuple:
    """How the pose ``x_new`` left the branch of ``x``.

    Returns
    -------
    sign : ndarray, shape (U, 2)
        Signs of every unit's beam crossings at ``x_new``.
    flipped : ndarray of bool, shape (U,)
        Units whose crossings changed sign from ``ref``.
    jumped : bool
        Whether an arm turned by more than ``tol.max_rotation_step``.
    """
    sign = np.sign(problem.crossings(x_new))
    flipped = (sign * ref < 0).any(axis=1)
    turn = np.abs(x_new[: problem.n_arms] - x[: problem.n_arms]) / problem.rho
    return sign, flipped, bool(turn.max() > tol.max_rotation_step)


def _locks(problem: PoseProblem, x: np.ndarray, flipped: np.ndarray,
           start_crossing: np.ndarray, t: float) -> list:
    """The locks at ``t`` after the last pose ``x``: every flipped unit, or a jump of the
    whole pose when none flipped."""
    if not flipped.any():
        return [Lock(-1, t, "jump")]
    # Beams that met were nearly aligned just before; a sign change from far away means
    # the least-squares pose left its branch (a jam).
    before = np.abs(problem.crossings(x))
    met = (before <= 0.05 * start_crossing).any(axis=1) & flipped
    kind = np.where(met, "lock", "jump")
    return [Lock(int(u), t, str(kind[u])) for u in np.flatnonzero(flipped)]


def _predict(history: list, t: float) -> np.ndarray:
    """Lagrange extrapolation through the last (up to three) solved poses."""
    ts = [h[0] for h in history]
    guess = np.zeros_like(history[-1][1])
    for k, (tk, xk) in enumerate(history):
        w = 1.0
        for m, tm in enumerate(ts):
            if m != k:
                w *= (t - tm) / (tk - tm)
        guess += w * xk
    return guess


def _deployment(problem: PoseProblem, reached: list, locks: tuple, converged,
                stalled: float | None = None) -> Deployment:
    n, k = problem.n_arms, len(reached)
    ts = np.array([t for t, _ in reached])
    xs = np.array([sol.x for _, sol in reached]).reshape(k, problem.n_vars)
    angles = xs[:, :n] / problem.rho
    offs = np.broadcast_to(problem.pivots, (k, n, 2)).copy()
    offs[:, problem.free] += xs[:, n:].reshape(k, -1, 2)
    ka, kb = problem.anchor_arms
    for m, t in enumerate(ts):
        offs[m, ka], offs[m, kb] = anchor_placement(problem.structure, float(t))
    # a pin p moves to R (p - c) + offs = R p + (offs - R c)
    c, s = np.cos(angles), np.sin(angles)
    px, py = problem.pivots[:, 0], problem.pivots[:, 1]
    offs[..., 0] -= c * px - s * py
    offs[..., 1] -= s * px + c * py
    offsets = offs
    res = np.array([sol.residual for _, sol in reached]).reshape(k, -1, 2)
    defl = np.hypot(res[..., 0], res[..., 1])
    its = np.array([sol.iterations for _, sol in reached], dtype=np.int64)
    if locks:
        # Hundreds of units can lock at one step; the first names the place, locks has all.
        more = f" (and {len(locks) - 1} more units)" if len(locks) > 1 else ""
        status, message = 2, locks[0].describe() + more
    elif stalled is not None:
        status, message = 1, (f"some poses did not converge to the solver's tolerance: they "
                              f"stopped converging near t = {stalled:.4g}, where the "
                              "deployment was stopped")
    elif not converged:
        status, message = 1, "some poses did not converge to the solver's tolerance"
    else:
        status, message = 0, "deployed through every requested time"
    return Deployment(ts, angles, offsets, defl, locks, status == 0, status, message, its)
