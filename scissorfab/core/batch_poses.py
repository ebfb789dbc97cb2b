"""Least-squares poses (Eq. 7) of many sampled times at once, for given arm shapes.

The samples of a deployment are independent once the arm shapes are fixed, so the normal
matrix of all of them is block diagonal: stacked, it is one band matrix with the bandwidth
of a single pose (reverse Cuthill-McKee order of :class:`PoseProblem`), and one LAPACK
band Cholesky solves every sample together. The unknowns of a sample are those of
:class:`PoseProblem` (rotations scaled to length units, docs/paper-notes.md §9, then translations of
the non-anchor arms); a pin with arm-frame position v moves to R(theta) v + P + tau, P
being the arm's pivot: its anchor pin for the two anchor arms (placed by Eq. 3), its
joint o otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from .kinematics import PoseProblem, anchor_placement
from .structure import Structure
from .tolerance import TOL

__all__ = ["PoseBatch", "BatchedPoses"]

_PBTRF = lapack.get_lapack_funcs("pbtrf", (np.zeros(1),))
_PBTRS = lapack.get_lapack_funcs("pbtrs", (np.zeros(1),))
# Entries of B^T B for a block row B = [g_i, I, -g_j, -I]: the 11 that vary (in the order
# of the values built in ``_normal``) and the constant translation ones.
_VARYING = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (1, 3), (2, 3), (3, 3), (3, 4),
            (3, 5)]
_CONSTANT = [((1, 1), 1.0), ((2, 2), 1.0), ((4, 4), 1.0), ((5, 5), 1.0), ((1, 4), -1.0),
             ((2, 5), -1.0)]
# Band layouts (one per number of stacked samples) kept at once.
_LAYOUTS_KEPT = 8
#: Step tolerance of :meth:`BatchedPoses.solve`'s ``loose`` samples, relative to the
#: solver's: their poses end within about 1e-5 of the length scale, where D^T D is
#: within 1e-10 of its minimum (the deflections are stationary in the poses).
LOOSE = 1e5


def rotate(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(theta) v with theta broadcasting against v[..., 0]."""
    c, s = np.cos(theta), np.sin(theta)
    out = np.empty(np.broadcast_shapes(np.shape(theta) + (2,), v.shape))
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    return out


def _rotate_cs(c: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`rotate` with cos and sin of the angles given."""
    out = np.empty(np.broadcast_shapes(np.shape(c) + (2,), v.shape))
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    return out


def perp(v: np.ndarray) -> np.ndarray:
    out = np.empty_like(v)
    out[..., 0], out[..., 1] = -v[..., 1], v[..., 0]
    return out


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


class BatchedPoses:
    """Pose solver for every sample time of one structure's topology and anchor motion.

    Parameters
    ----------
    structure : Structure
        Fixes the topology, the anchor motion and the pivots (from its t = 0 pins).
    times : array_like, shape (S,)
        The sample times.
    """

    def __init__(self, structure: Structure, times):
        top = structure.topology
        self.structure = structure
        self.problem = problem = PoseProblem(structure)
        n_arms = top.n_arms
        self.n_arms = n_arms
        self.times = np.asarray(times, dtype=float)
        self.n_samples = len(self.times)
        pins = structure.pins
        pivot = np.ones(n_arms, dtype=np.int64)
        for p in top.anchor:
            pivot[int(p) // 3] = int(p) % 3
        self.pivot_pin = pivot
        self.pivot0 = pins[np.arange(n_arms), pivot].copy()
        self.anchors = np.stack([anchor_placement(structure, float(t)) for t in self.times])
        self.rho = problem.rho
        self.free = problem.free
        self.ka, self.kb = problem.anchor_arms
        self.n_vars = problem.n_vars
        conn = top.connections
        self.arm_i, self.arm_j = conn[:, 0] // 3, conn[:, 1] // 3
        self.pin_i, self.pin_j = conn[:, 0] % 3, conn[:, 1] % 3
        self.n_conn = len(conn)
        self.cols = problem.cols
        self.units = top.units
        tcol = -np.ones(n_arms, dtype=np.int64)
        tcol[self.free] = n_arms + 2 * np.arange(int(self.free.sum()))
        self._tcol = tcol
        self._layouts = {}
        self._slot = None
        # Rounding of a world coordinate: a few ulps of the structure's extent.
        self._coord_eps = 8 * np.finfo(float).eps * (np.abs(pins).max() + problem.length_scale)

    def _split(self, x: np.ndarray, idx: np.ndarray):
        """Angles (S, A) and pivot positions (S, A, 2) of poses x (S, n_vars)."""
        theta = x[:, : self.n_arms] / self.rho
        piv = np.broadcast_to(self.pivot0, (len(x), self.n_arms, 2)).copy()
        piv[:, self.free] += x[:, self.n_arms:].reshape(len(x), -1, 2)
        piv[:, self.ka] = self.anchors[idx, 0]
        piv[:, self.kb] = self.anchors[idx, 1]
        return theta, piv

    def world_pins(self, v: np.ndarray, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """World pins (S, A, 3, 2) of local pins ``v`` at poses ``x`` of samples ``idx``."""
        theta, piv = self._split(x, idx)
        return rotate(theta[:, :, None], v[None]) + piv[:, :, None]

    def _residual(self, v, x, idx):
        """Residuals (S, C, 2) of Eq. 4, Eq. 5 and Eq. 6 at every connection (as in
        :meth:`.kinematics.PoseProblem.residual`), and both rotated pins."""
        theta, piv = self._split(x, idx)
        # cos and sin once per arm, not once per connection end
        c, s = np.cos(theta), np.sin(theta)
        wi = _rotate_cs(c[:, self.arm_i], s[:, self.arm_i], v[self.arm_i, self.pin_i][None])
        wj = _rotate_cs(c[:, self.arm_j], s[:, self.arm_j], v[self.arm_j, self.pin_j][None])
        res = wi + piv[:, self.arm_i] - wj - piv[:, self.arm_j]
        return res, wi, wj

    def _blocks(self, wi, wj):
        """Pose Jacobian blocks (S, C, 2, 6), columns s_i, tau_i, s_j, tau_j."""
        blocks = np.zeros(wi.shape[:2] + (2, 6))
        blocks[..., 0] = perp(wi) / self.rho[self.arm_i, None]
        blocks[..., 0, 1] = blocks[..., 1, 2] = 1.0
        blocks[..., 3] = -perp(wj) / self.rho[self.arm_j, None]
        blocks[..., 0, 4] = blocks[..., 1, 5] = -1.0
        return blocks

    def _slopes(self, wi, wj):
        """Rotation columns of every block: g_i, g_j (S, C, 2)."""
        return (perp(wi) / self.rho[self.arm_i, None],
                perp(wj) / self.rho[self.arm_j, None])

    def _layout(self, n_slots: int):
        """Band-storage scatter targets for ``n_slots`` stacked samples (a few cached).

        The constant translation part of B^T B is assembled once; only the 11 varying
        values are scattered per call. The targets of any number of slots follow from
        those of one (:meth:`solve` stacks only its unconverged samples, a different
        number each iteration).
        """
        if n_slots in self._layouts:
            return self._layouts[n_slots]
        if self._slot is None:
            p = self.problem
            band = p.bandwidth

            def targets_of(pairs):
                a = self.cols[:, [q[0] for q in pairs]]
                b = self.cols[:, [q[1] for q in pairs]]
                ok = ((a >= 0) & (b >= 0)).reshape(-1)
                na = p.inv[np.maximum(a, 0)].reshape(-1)[ok]
                nb = p.inv[np.maximum(b, 0)].reshape(-1)[ok]
                lo_, hi_ = np.minimum(na, nb), np.maximum(na, nb)
                return np.flatnonzero(ok), band + lo_ - hi_, hi_

            vsel, vrow, vcol = targets_of(_VARYING)
            csel, crow, ccol = targets_of([q for q, _ in _CONSTANT])
            cval = np.tile([v for _, v in _CONSTANT], len(self.cols))[csel]
            const = np.bincount(crow * self.n_vars + ccol, weights=cval,
                                minlength=(band + 1) * self.n_vars).reshape(band + 1, -1)
            gsel = np.flatnonzero(self.cols.reshape(-1) >= 0)
            # One slot's entries in (n, band + 1) order, so that the stacked matrix is
            # the transpose of a C-ordered buffer (Fortran order for LAPACK, no copy);
            # sorted by target, every entry of the band is one segment of a reduceat.
            target = vcol * (band + 1) + vrow
            order = np.argsort(target, kind="stable")
            ts = target[order]
            head = np.r_[True, ts[1:] != ts[:-1]]
            self._slot = (vsel[order], np.flatnonzero(head), ts[head], const.T.copy(), gsel,
                          self.cols.reshape(-1)[gsel])
        src1, starts1, tgt1, const1, gsel, gcol = self._slot
        n, n_vary = self.n_vars, 11 * len(self.cols)
        total = n * n_slots
        slot = np.arange(n_slots)[:, None]
        src = (slot * n_vary + src1[None]).reshape(-1)
        starts = (slot * len(src1) + starts1[None]).reshape(-1)
        tgt = (slot * (n * const1.shape[1]) + tgt1[None]).reshape(-1)
        gtarget = (gcol[None] + n * slot).reshape(-1)
        out = (src, starts, tgt, np.tile(const1, (n_slots, 1)), gsel, gtarget, total)
        if len(self._layouts) >= _LAYOUTS_KEPT:
            self._layouts.pop(next(iter(self._layouts)))
        self._layouts[n_slots] = out
        return out

    def _normal(self, gi, gj, res, diag_extra=None):
        """Upper band J^T J (+ diag_extra on the rotations) and gradient J^T r (S, n)."""
        n_slots, n_conn = gi.shape[:2]
        src, starts, tgt, const, gsel, gtarget, total = self._layout(n_slots)
        band = self.problem.bandwidth
        gix, giy, gjx, gjy = gi[..., 0], gi[..., 1], gj[..., 0], gj[..., 1]
        vary = np.empty((n_slots, n_conn, 11))
        vary[..., 0] = gix * gix + giy * giy
        vary[..., 1:3] = gi
        vary[..., 3] = -(gix * gjx + giy * gjy)
        vary[..., 4:6] = -gi
        vary[..., 6:8] = -gj
        vary[..., 8] = gjx * gjx + gjy * gjy
        vary[..., 9:11] = gj
        buf = const.copy()
        buf.reshape(-1)[tgt] += np.add.reduceat(vary.reshape(-1)[src], starts)
        ab = buf.T
        if diag_extra is not None:
            rows = (self.problem.inv[np.arange(self.n_arms)][None]
                    + self.n_vars * np.arange(n_slots)[:, None])
            ab[band, rows.reshape(-1)] += diag_extra.reshape(-1)
        return ab, self._gradient(gi, gj, res)

    def _gradient(self, gi, gj, res):
        """J^T r (S, n) for rotation columns gi, gj (S, C, 2) and residuals r (S, C, 2)."""
        n_slots, n_conn = gi.shape[:2]
        *_, gsel, gtarget, total = self._layout(n_slots)
        g = np.empty((n_slots, n_conn, 6))
        g[..., 0] = (gi * res).sum(-1)
        g[..., 1:3] = res
        g[..., 3] = -(gj * res).sum(-1)
        g[..., 4:6] = -res
        return np.bincount(gtarget, weights=g.reshape(n_slots, -1)[:, gsel].reshape(-1),
                           minlength=total).reshape(n_slots, self.n_vars)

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
        perm = self.problem.perm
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
        s_count, m = len(y), y.shape[-1]
        g = (blocks.swapaxes(-1, -2) @ y).reshape(s_count, -1, m)
        *_, gsel, gtarget, total = self._layout(s_count)
        vals = g[:, gsel]  # (S, nsel, m)
        out = np.empty((s_count, self.n_vars, m))
        for c in range(m):
            out[:, :, c] = np.bincount(gtarget, weights=vals[:, :, c].reshape(-1),
                                       minlength=total).reshape(s_count, self.n_vars)
        return out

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
        scale = max(self.problem.length_scale, 1.0)
        step_tol = TOL.solver_step * scale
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
        theta, piv = self._split(state.x, idx)
        pins = rotate(theta[:, :, None], v[None]) + piv[:, :, None]
        return PoseBatch(state.x, state.res, pins, state.done & ~state.stuck, it)

    def _iteration(self, v: np.ndarray, idx: np.ndarray, state: "_Iterates", *, step_tol,
                   exact: float, scale: float) -> None:
        """One damped Newton step of every unconverged sample, ``state`` updated in place.

        ``step_tol`` is the step tolerance, one for all samples or one per sample (S,);
        ``exact`` the D^T D below which a sample has closed; ``scale`` the length scale.
        """
        x, res, wi, wj, cost = state.x, state.res, state.wi, state.wj, state.cost
        mu, newton, last = state.mu, state.newton, state.last
        band, n = self.problem.bandwidth, self.n_vars
        # Only the unconverged samples are stacked: the blocks are independent, and
        # after the first steps most samples have stopped (a trial solve of 101
        # samples often ends with a handful still iterating).
        act = np.flatnonzero(~state.done)
        m = len(act)
        xa, ra, wia, wja = x[act], res[act], wi[act], wj[act]
        mua, was_newton, la = mu[act], newton[act], last[act]
        gi, gj = self._slopes(wia, wja)
        second = self._exact_hessian_diag(ra, wia, wja) * was_newton[:, None]
        ab, grad = self._normal(gi, gj, ra, second)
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
        """Signs of every unit's beam crossings (S, U, 2), as in ``unit_crossings``."""
        u = self.units
        a1, a2 = pins[:, u[:, 0]], pins[:, u[:, 1]]
        def cr(a, b):
            return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
        left = cr(a1[..., 0, :] - a1[..., 1, :], a2[..., 0, :] - a2[..., 1, :])
        right = cr(a1[..., 2, :] - a1[..., 1, :], a2[..., 2, :] - a2[..., 1, :])
        return np.sign(np.stack([left, right], axis=-1))

    def pose_from_deployment(self, angles: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """Pose unknowns (S, n_vars) of simulator poses (pin p -> R p + offset)."""
        s_count = len(angles)
        x = np.empty((s_count, self.n_vars))
        x[:, : self.n_arms] = angles * self.rho
        # R (p - c) + P + tau = R p + offset  =>  tau = offset + R c - P
        rc = rotate(angles, self.pivot0[None])
        tau = offsets + rc - self.pivot0[None]
        x[:, self.n_arms:] = tau[:, self.free].reshape(s_count, -1)
        return x
