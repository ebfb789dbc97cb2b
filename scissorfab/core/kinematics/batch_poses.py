"""Least-squares poses (Eq. 7) of many sampled times at once, for given arm shapes: the
batched driver of the pose model (:mod:`.pose_model`).

The samples of a deployment are independent once the arm shapes are fixed, so the normal
matrix of all of them is block diagonal: stacked, it is one band matrix with the bandwidth
of a single pose (the model's reverse Cuthill-McKee order), and one LAPACK band Cholesky
solves every sample together. Every free arm pivots on its joint o (the anchor arms on
their anchor pin), the frame in which the optimiser describes an arm's shape; a pin with
arm-frame position v moves to R(theta) v + P + tau, P being the arm's pivot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from ..model.geometry import rotate as _rotate
from .pose_model import PoseModel, anchor_placement, beam_crossings
from ..model.structure import Structure
from ..model.tolerance import TOL

__all__ = ["PoseBatch", "BatchedPoses", "LOOSE"]

_PBTRF = lapack.get_lapack_funcs("pbtrf", (np.zeros(1),))
_PBTRS = lapack.get_lapack_funcs("pbtrs", (np.zeros(1),))
#: Step tolerance of :meth:`BatchedPoses.solve`'s ``loose`` samples, relative to the
#: solver's: their poses end within about 1e-5 of the length scale, where D^T D is
#: within 1e-10 of its minimum (the deflections are stationary in the poses).
LOOSE = 1e5


@dataclass(frozen=True, slots=True)
class PoseBatch:
    """Solved poses of every sample for one geometry.

    Attributes
    ----------
    x : ndarray, shape (S, n_vars)
        Pose unknowns of every sample.
    residual : ndarray, shape (S, C, 2)
        Deflection vectors at the solution (mm).
    pins : ndarray, shape (S, A, 3, 2)
        World pins of every arm.
    converged : ndarray of bool, shape (S,)
    iterations : int
    """

    x: np.ndarray
    residual: np.ndarray
    pins: np.ndarray
    converged: np.ndarray
    iterations: int

    @property
    def cost(self) -> np.ndarray:
        """D^T D of every sample (mm^2); shape (S,)."""
        return (self.residual ** 2).sum(axis=(1, 2))

    @property
    def D_max(self) -> float:
        """Largest connection deflection over the samples (mm)."""
        return float(np.sqrt((self.residual ** 2).sum(axis=2)).max())


@dataclass(frozen=True, slots=True)
class _Iterates:
    """Working state of :meth:`BatchedPoses.solve` for S samples; its arrays are updated
    in place by every iteration.

    Attributes
    ----------
    x : ndarray, shape (S, n_vars)
        Current poses.
    res, wi, wj : ndarray, shape (S, C, 2)
        Residuals and both rotated pins of every connection at ``x``.
    cost : ndarray, shape (S,)
        D^T D at ``x``.
    mu : ndarray, shape (S,)
        Levenberg-Marquardt damping.
    newton : ndarray of bool, shape (S,)
        Whether the next step uses the exact Hessian.
    done, stuck : ndarray of bool, shape (S,)
        Stopped samples, and those stopped because the damping ran away.
    last : ndarray, shape (S,)
        Each sample's last accepted step (inf before the first).
    """

    x: np.ndarray
    res: np.ndarray
    wi: np.ndarray
    wj: np.ndarray
    cost: np.ndarray
    mu: np.ndarray
    newton: np.ndarray
    done: np.ndarray
    stuck: np.ndarray
    last: np.ndarray


class BatchedPoses(PoseModel):
    """Pose solver for every sample time of one structure's topology and anchor motion.

    Parameters
    ----------
    structure : Structure
        Fixes the topology, the anchor motion and the pivots (from its t = 0 pins).
    times : array_like, shape (S,)
        The sample times.
    """

    def __init__(self, structure: Structure, times):
        super().__init__(structure, pivot="joint")
        self.times = np.asarray(times, dtype=float)
        self.n_samples = len(self.times)
        self.pivot0 = self.pivots
        self.anchors = np.stack([anchor_placement(structure, float(t)) for t in self.times])
        self.ka, self.kb = self.anchor_arms

    @property
    def problem(self) -> PoseModel:
        """The pose model (this solver is one): bandwidth, length scale, band ordering."""
        return self

    def _split(self, x: np.ndarray, idx: np.ndarray):
        """Angles (S, A) and pivot positions (S, A, 2) of poses x (S, n_vars)."""
        return self.split_poses(x, self.anchors[idx])

    def world_pins(self, v: np.ndarray, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """World pins (S, A, 3, 2) of local pins ``v`` at poses ``x`` of samples ``idx``."""
        return self.posed_pins(v, x, self.anchors[idx])

    def _residual(self, v, x, idx):
        """Residuals (S, C, 2) of Eq. 4, Eq. 5 and Eq. 6 at every connection
        (:meth:`.PoseModel.connection_residuals` of arm-frame pins ``v``), and both
        rotated pins."""
        return self.connection_residuals(x, self.anchors[idx], self.end_points(v))

    def _blocks(self, wi, wj):
        """Pose Jacobian blocks (S, C, 2, 6), columns s_i, tau_i, s_j, tau_j."""
        gi, gj = self.rotation_slopes(wi, wj)
        blocks = np.zeros(wi.shape[:2] + (2, 6))
        blocks[..., 0] = gi
        blocks[..., 0, 1] = blocks[..., 1, 2] = 1.0
        blocks[..., 3] = -gj
        blocks[..., 0, 4] = blocks[..., 1, 5] = -1.0
        return blocks

    def _exact_hessian_diag(self, res, wi, wj):
        """Second-order part of the pose Hessian: only the rotations, (S, A)."""
        s_count, n = len(res), self.n_arms
        a = -(res * wi).sum(-1) / self.rho[self.arm_i] ** 2
        b = (res * wj).sum(-1) / self.rho[self.arm_j] ** 2
        off = n * np.arange(s_count)[:, None]
        tgt = np.concatenate([self.arm_i[None] + off, self.arm_j[None] + off], axis=1)
        return np.bincount(tgt.reshape(-1), weights=np.concatenate([a, b], axis=1).reshape(-1),
                           minlength=s_count * n).reshape(s_count, n)

    def _factor(self, ab):
        """Banded Cholesky; returns (factor, first failing slot or -1)."""
        c, info = _PBTRF(ab, lower=0, overwrite_ab=1)
        if info > 0:
            return None, (info - 1) // self.n_vars
        return c, -1

    def _solve(self, factor, rhs):
        """Solve with the stacked factor; ``rhs`` (S, n) or (S, n, m) unpermuted."""
        perm = self.perm
        shape = rhs.shape
        b = rhs[:, perm].reshape(shape[0] * self.n_vars, -1)
        x, info = _PBTRS(factor, b, lower=0)
        out = np.empty(shape)
        out[:, perm] = x.reshape(shape)
        return out

    def _apply_jp(self, blocks, z):
        """J_p z per sample: blocks (S, C, 2, 6), z (S, n, m) -> (S, C, 2, m)."""
        cols = self.cols
        zz = np.concatenate([z, np.zeros((z.shape[0], 1, z.shape[2]))], axis=1)
        gathered = zz[:, np.where(cols >= 0, cols, self.n_vars)]  # (S, C, 6, m)
        return blocks @ gathered

    def _apply_jpt(self, blocks, y):
        """J_p^T y per sample: y (S, C, 2, m) -> (S, n, m)."""
        return self.scatter_columns(blocks.swapaxes(-1, -2) @ y)

    def solve(self, v: np.ndarray, x0: np.ndarray, idx=None, *,
              max_iterations: int = 40, loose=None) -> PoseBatch:
        """Least-squares poses (Eq. 7) of samples ``idx`` from ``x0``, all in one system.

        Newton steps on D^T D with the exact Hessian (Gauss-Newton converges only linearly
        on a closed structure, whose residual is not zero), safeguarded per sample by
        Levenberg-Marquardt damping. A sample stops when its step, or the error its
        convergence rate predicts, is below the pose solver's tolerance.

        Parameters
        ----------
        v : ndarray, shape (A, 3, 2)
            Arm pins relative to their pivots, in the t = 0 orientation.
        x0 : ndarray, shape (S, n_vars)
            Starting poses of the samples ``idx`` (default: all samples).
        loose : ndarray of bool, shape (S,), optional
            Samples that stop at ``LOOSE`` times the step tolerance (the rest at the
            tolerance itself).
        """
        idx = np.arange(self.n_samples) if idx is None else np.asarray(idx)
        x = np.array(x0, dtype=float, copy=True)
        s_count = len(x)
        res, wi, wj = self._residual(v, x, idx)
        cost = (res ** 2).sum(axis=(1, 2))
        scale = max(self.length_scale, 1.0)
        step_tol: float | np.ndarray = TOL.solver_step * scale
        exact = self.n_conn * step_tol ** 2
        if loose is not None:
            step_tol = np.where(loose, LOOSE * step_tol, step_tol)
        state = _Iterates(x, res, wi, wj, cost, mu=np.zeros(s_count),
                          newton=np.zeros(s_count, dtype=bool), done=cost <= exact * 1e-6,
                          stuck=np.zeros(s_count, dtype=bool), last=np.full(s_count, np.inf))
        it = 0
        while it < max_iterations and not state.done.all():
            it += 1
            self._iteration(v, idx, state, step_tol=step_tol, exact=exact, scale=scale)
        pins = self.world_pins(v, state.x, idx)
        return PoseBatch(state.x, state.res, pins, state.done & ~state.stuck, it)

    def _iteration(self, v: np.ndarray, idx: np.ndarray, state: "_Iterates", *, step_tol,
                   exact: float, scale: float) -> None:
        """One damped Newton step of every unconverged sample, ``state`` updated in place.

        ``step_tol`` is the step tolerance, one for all samples or one per sample (S,);
        ``exact`` the D^T D below which a sample has closed; ``scale`` the length scale.
        """
        x, res, wi, wj, cost = state.x, state.res, state.wi, state.wj, state.cost
        mu, newton, last = state.mu, state.newton, state.last
        band, n = self.bandwidth, self.n_vars
        # Only the unconverged samples are stacked: the blocks are independent, and
        # after the first steps most samples have stopped (a trial solve of 101
        # samples often ends with a handful still iterating).
        act = np.flatnonzero(~state.done)
        m = len(act)
        xa, ra, wia, wja = x[act], res[act], wi[act], wj[act]
        mua, was_newton, la = mu[act], newton[act], last[act]
        gi, gj = self.rotation_slopes(wia, wja)
        second = self._exact_hessian_diag(ra, wia, wja) * was_newton[:, None]
        ab, grad = self.normal_band(gi, gj, ra, second)
        dmax = np.abs(ab[band]).reshape(m, n).max(axis=1)
        ab[band] += np.repeat(np.maximum(mua, 1e-14 * dmax), n)
        factor, bad = self._factor(ab)
        if factor is None:
            k = act[bad]
            if newton[k]:
                newton[k] = False
            else:
                mu[k] = max(10 * mu[k], 1e-10 * dmax[bad])
            return
        dx = -self._solve(factor, grad)
        # A step whose predicted decrease is below the rounding of D^T D cannot be
        # judged by the cost (soft near-mechanism modes give such steps of 1e-7 mm):
        # the Newton step itself is accurate there, so it is taken.
        pred = -0.5 * (grad * dx).sum(axis=1)
        noise = 2 * np.abs(ra).sum(axis=(1, 2)) * self._coord_eps + self._coord_eps ** 2
        x_new = xa + dx
        res_new, wi_new, wj_new = self._residual(v, x_new, idx[act])
        cost_new = (res_new ** 2).sum(axis=(1, 2))
        ok = (cost_new <= cost[act] * (1 + 1e-12) + 1e-300) | (pred <= noise)
        step = np.abs(dx).max(axis=1)
        # Gauss-Newton while far (it is safe); exact Newton once the steps are small,
        # where Gauss-Newton would only converge linearly; back to Gauss-Newton on a
        # rejected Newton step.
        newton[act] = np.where(ok, was_newton | (step <= 1e-2 * scale), False)
        moved = act[ok]
        x[moved], res[moved] = x_new[ok], res_new[ok]
        wi[moved], wj[moved], cost[moved] = wi_new[ok], wj_new[ok], cost_new[ok]
        mua = np.where(ok, np.where(mua > 1e-14 * dmax, mua / 10, 0.0),
                       np.maximum(10 * mua, 1e-8 * dmax))
        mu[act] = mua
        rate = np.where(np.isfinite(la) & (la > 0), step / np.where(la > 0, la, 1), 1.0)
        ahead = np.where(rate < 0.5, step * rate / np.maximum(1 - rate, 0.5), np.inf)
        tol_a = step_tol[act] if np.ndim(step_tol) else step_tol
        da = ok & ((step <= tol_a) | (cost[act] <= exact) | (ahead <= tol_a))
        # A Newton step whose predicted decrease is below the rounding of D^T D: the
        # cost is at its minimum to working precision. Along a soft mode (pose Hessian
        # eigenvalues 1e-9 on rings of 200 units) rounding alone keeps such steps far
        # above the step tolerance, and they would never stop.
        da |= ok & was_newton & (pred <= noise)
        # A rejected step already below the tolerance: the cost is at rounding level.
        da |= ~ok & (step <= tol_a)
        last[act] = np.where(ok, step, la)
        st = ~da & (mua > 1e12 * dmax)
        state.stuck[act] = st
        state.done[act] = da | st

    def crossings(self, pins: np.ndarray) -> np.ndarray:
        """Signs of every unit's beam crossings (S, U, 2) of posed pins (S, A, 3, 2)."""
        return np.sign(beam_crossings(self.units, pins))

    def pose_from_deployment(self, angles: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """Pose unknowns (S, n_vars) of simulator poses (pin p -> R p + offset)."""
        s_count = len(angles)
        x = np.empty((s_count, self.n_vars))
        x[:, : self.n_arms] = angles * self.rho
        # R (p - c) + P + tau = R p + offset  =>  tau = offset + R c - P
        rc = _rotate(self.pivot0[None], angles)
        tau = offsets + rc - self.pivot0[None]
        x[:, self.n_arms:] = tau[:, self.free].reshape(s_count, -1)
        return x
