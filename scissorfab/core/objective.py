"""The geometry-optimisation objective (paper Eqs. 11-15), batched over the sampled times.

Geometry. Arm a keeps a fixed reference frame (its t = 0 orientation alpha_a and pivot) and
is described by its intrinsic shape g_a = (b_l, b_r, psi * ell_a): the beam lengths and the
bend psi, the counter-clockwise angle from beam o-l to beam o-r (pi for a straight arm),
scaled by a length ell_a so that every parameter is in mm. A rigid motion of an arm's pins
is absorbed by its poses, so three numbers per arm are the whole shape (two with
``straight_arms``, where psi = pi is not a parameter and arms cannot bend).

Poses. Sample k of the K + 1 times holds the unknowns of :class:`PoseProblem` (scaled
rotations, then translations of the non-anchor arms). A pin with arm-frame position v moves
to R(theta) v + P + tau, P being the arm's pivot (its anchor pin for the two anchor arms,
placed by Eq. 3; its joint o otherwise). Samples are independent given the geometry, so the
normal matrix of all samples is one block-diagonal band matrix: one LAPACK call solves all.

Objective. E = mean_k |D_k|^2 + weight * (mean_e h(d_e(0)) + mean_e h(d_e(1))), with D_k the
least-squares deflections at t_k (Eq. 12 read as a mean, NOTES item 7) and d_e the distance
of envelope pin e to P^0 or P^1 (Eqs. 13-14). h(d) = sqrt(d^2 + delta^2) - delta is a smooth
stand-in for the first-power distance (NOTES item 6); the first-power value is reported.

Derivatives are exact: D_k minimises |D|^2 over the poses, so dE_conn/dg needs no pose
derivative (envelope theorem), and the envelope pins' pose derivatives come from implicit
differentiation of the optimality condition with the exact pose Hessian (an adjoint solve).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from ..errors import StructureError
from .kinematics import PoseProblem, anchor_placement
from .structure import Structure
from .tolerance import TOL

__all__ = ["DeploymentObjective", "PoseBatch", "LeastSquaresModel", "nearest_on_polyline"]

_PBTRF = lapack.get_lapack_funcs("pbtrf", (np.zeros(1),))
_PBTRS = lapack.get_lapack_funcs("pbtrs", (np.zeros(1),))
# Fixed pseudo-random probe vectors span the deflection space of a closed chain.
_PROBE_SEED = 20150504
# Entries of B^T B for a block row B = [g_i, I, -g_j, -I]: the 11 that vary (in the order
# of the values built in ``_normal``) and the constant translation ones.
_VARYING = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (1, 3), (2, 3), (3, 3), (3, 4),
            (3, 5)]
_CONSTANT = [((1, 1), 1.0), ((2, 2), 1.0), ((4, 4), 1.0), ((5, 5), 1.0), ((1, 4), -1.0),
             ((2, 5), -1.0)]


def nearest_on_polyline(points: np.ndarray, curve_points: np.ndarray, closed: bool):
    """Distance, nearest point and nearest feature of every point on a polyline.

    Parameters
    ----------
    points : ndarray, shape (k, 2)
    curve_points : ndarray, shape (n, 2)
    closed : bool

    Returns
    -------
    dist : ndarray, shape (k,)
    near : ndarray, shape (k, 2)
    at_vertex : ndarray of bool, shape (k,)
        The nearest point is a vertex (an end of its edge), not inside an edge.
    """
    p = np.asarray(curve_points, dtype=float)
    q = np.roll(p, -1, axis=0) if closed else p[1:]
    a, d = p[: len(q)], q - p[: len(q)]
    dd = np.einsum("ij,ij->i", d, d)
    rel = points[:, None, :] - a[None]
    raw = np.einsum("kij,ij->ki", rel, d) / np.where(dd > 0, dd, 1.0)
    s = np.clip(raw, 0.0, 1.0)
    near = a[None] + s[..., None] * d[None]
    dist = np.linalg.norm(points[:, None, :] - near, axis=2)
    best = dist.argmin(axis=1)
    rows = np.arange(len(points))
    sb = s[rows, best]
    return dist[rows, best], near[rows, best], (sb <= 0.0) | (sb >= 1.0)


def _rot(theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(theta) v with theta broadcasting against v[..., 0]."""
    c, s = np.cos(theta), np.sin(theta)
    out = np.empty(np.broadcast_shapes(np.shape(theta) + (2,), v.shape))
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    return out


def _perp(v: np.ndarray) -> np.ndarray:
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
class LeastSquaresModel:
    """E ~ 0.5 |f + jac dg|^2 + const near a geometry.

    Attributes
    ----------
    f : ndarray, shape (M,)
    jac : ndarray, shape (M, n_geo)
    shape_maps : tuple of (k, start, pin (R,), weighted (R, 2))
        For every shape sample k: where its R rows start, the envelope pin of each row and
        the weighted direction that maps the pin's displacement to the row.
    """

    f: np.ndarray
    jac: np.ndarray
    shape_maps: tuple


class DeploymentObjective:
    """E of Eq. 15 and its exact derivatives for one structure's topology and frames.

    Parameters
    ----------
    structure : Structure
        Fixes the topology, the anchor motion, the arm frames and the shapes P^0, P^1.
    samples : int
        K: the objective samples t_k = k / K, k = 0..K.
    weight : float
        lambda of Eq. 15.
    straight_arms : bool
        Fix psi = pi for every arm (paper §7).
    smoothing : float
        delta of the smooth distance h (mm).
    """

    def __init__(self, structure: Structure, *, samples: int, weight: float,
                 straight_arms: bool, smoothing: float):
        top = structure.topology
        self.structure = structure
        self.problem = problem = PoseProblem(structure)
        n_arms = top.n_arms
        self.n_arms = n_arms
        self.times = np.linspace(0.0, 1.0, samples + 1)
        self.n_samples = len(self.times)
        self.weight = float(weight)
        self.straight = bool(straight_arms)
        self.smoothing = float(smoothing)
        pins = structure.pins
        pivot = np.ones(n_arms, dtype=np.int64)
        for p in top.anchor:
            pivot[int(p) // 3] = int(p) % 3
        self.pivot_pin = pivot
        arange = np.arange(n_arms)
        self.pivot0 = pins[arange, pivot].copy()
        dl, dr = pins[:, 0] - pins[:, 1], pins[:, 2] - pins[:, 1]
        self.alpha = np.arctan2(dl[:, 1], dl[:, 0])
        self.ell = np.maximum(np.linalg.norm(dr, axis=1), 1e-3 * problem.length_scale)
        self.n_per_arm = 2 if self.straight else 3
        self.n_geo = self.n_per_arm * n_arms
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
        env = top.envelope
        self.env_arm, self.env_pin = env // 3, env % 3
        self.units = top.units
        # Deflection space of one sample: 2C residuals minus the pose unknowns.
        self.n_defl = max(2 * self.n_conn - self.n_vars, 0)
        rng = np.random.default_rng(_PROBE_SEED)
        self._probes = rng.standard_normal((self.n_conn, 2, self.n_defl))
        self._layouts = {}
        # Rounding of a world coordinate: a few ulps of the structure's extent.
        self._coord_eps = 8 * np.finfo(float).eps * (np.abs(pins).max() + problem.length_scale)
        self._geo_cols = (self.n_per_arm * np.arange(n_arms)[:, None]
                          + np.arange(self.n_per_arm)[None])
        tcol = -np.ones(n_arms, dtype=np.int64)
        tcol[self.free] = n_arms + 2 * np.arange(int(self.free.sum()))
        self._tcol = tcol

    # -- geometry ------------------------------------------------------------------------
    def initial_geometry(self, pins: np.ndarray | None = None) -> np.ndarray:
        """Parameters g (n_geo,) of arm pins (A, 3, 2); straight mode straightens them."""
        pins = self.structure.pins if pins is None else pins
        dl, dr = pins[:, 0] - pins[:, 1], pins[:, 2] - pins[:, 1]
        b_l, b_r = np.linalg.norm(dl, axis=1), np.linalg.norm(dr, axis=1)
        if self.straight:
            return np.stack([b_l, b_r], axis=1).reshape(-1)
        psi = np.mod(np.arctan2(dl[:, 0] * dr[:, 1] - dl[:, 1] * dr[:, 0],
                                (dl * dr).sum(axis=1)), 2 * np.pi)
        return np.stack([b_l, b_r, psi * self.ell], axis=1).reshape(-1)

    def bounds(self, floor: np.ndarray):
        """Lower and upper bounds of g: beams at least ``floor`` (A, 2) mm, bends inside
        (0, 2 pi) by a margin (or where the input already has them)."""
        g0 = self.initial_geometry().reshape(self.n_arms, self.n_per_arm)
        lo = np.full((self.n_arms, self.n_per_arm), -np.inf)
        hi = np.full((self.n_arms, self.n_per_arm), np.inf)
        lo[:, :2] = floor
        if not self.straight:
            margin = 0.05 * self.ell
            lo[:, 2] = np.minimum(margin, g0[:, 2])
            hi[:, 2] = np.maximum(2 * np.pi * self.ell - margin, g0[:, 2])
        return lo.reshape(-1), hi.reshape(-1)

    def beams(self, g: np.ndarray) -> np.ndarray:
        """b_l, b_r of every arm; shape (A, 2)."""
        return g.reshape(self.n_arms, self.n_per_arm)[:, :2]

    def local_pins(self, g: np.ndarray):
        """Arm-frame pins v (A, 3, 2) relative to the pivot, and dv/dg (A, 3, P, 2)."""
        gg = g.reshape(self.n_arms, self.n_per_arm)
        b_l, b_r = gg[:, 0], gg[:, 1]
        n, npa = self.n_arms, self.n_per_arm
        psi = np.full(n, np.pi) if self.straight else gg[:, 2] / self.ell
        e = np.stack([np.cos(psi), np.sin(psi)], axis=1)
        if self.straight:
            e = np.tile([-1.0, 0.0], (n, 1))
        q = np.zeros((n, 3, 2))
        q[:, 0, 0] = b_l
        q[:, 2] = b_r[:, None] * e
        dq = np.zeros((n, 3, npa, 2))
        dq[:, 0, 0, 0] = 1.0
        dq[:, 2, 1] = e
        if not self.straight:
            dq[:, 2, 2] = b_r[:, None] * _perp(e) / self.ell[:, None]
        ar = np.arange(n)
        q = q - q[ar, self.pivot_pin][:, None]
        dq = dq - dq[ar, self.pivot_pin][:, None]
        v = _rot(self.alpha[:, None], q)
        dv = _rot(self.alpha[:, None, None], dq)
        return v, dv

    # -- poses ---------------------------------------------------------------------------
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
        return _rot(theta[:, :, None], v[None]) + piv[:, :, None]

    def _residual(self, v, x, idx):
        theta, piv = self._split(x, idx)
        wi = _rot(theta[:, self.arm_i], v[self.arm_i, self.pin_i][None])
        wj = _rot(theta[:, self.arm_j], v[self.arm_j, self.pin_j][None])
        res = wi + piv[:, self.arm_i] - wj - piv[:, self.arm_j]
        return res, wi, wj

    def _blocks(self, wi, wj):
        """Pose Jacobian blocks (S, C, 2, 6), columns s_i, tau_i, s_j, tau_j."""
        blocks = np.zeros(wi.shape[:2] + (2, 6))
        blocks[..., 0] = _perp(wi) / self.rho[self.arm_i, None]
        blocks[..., 0, 1] = blocks[..., 1, 2] = 1.0
        blocks[..., 3] = -_perp(wj) / self.rho[self.arm_j, None]
        blocks[..., 0, 4] = blocks[..., 1, 5] = -1.0
        return blocks

    def _layout(self, n_slots: int):
        """Band-storage scatter targets for ``n_slots`` stacked samples (cached).

        The constant translation part of B^T B is assembled once; only the 11 varying
        values are scattered per call.
        """
        if n_slots in self._layouts:
            return self._layouts[n_slots]
        p = self.problem
        n, band = self.n_vars, p.bandwidth
        total = n * n_slots
        offsets = n * np.arange(n_slots)[:, None]

        def targets_of(pairs):
            a = self.cols[:, [q[0] for q in pairs]]
            b = self.cols[:, [q[1] for q in pairs]]
            ok = ((a >= 0) & (b >= 0)).reshape(-1)
            na = p.inv[np.maximum(a, 0)].reshape(-1)[ok]
            nb = p.inv[np.maximum(b, 0)].reshape(-1)[ok]
            lo_, hi_ = np.minimum(na, nb), np.maximum(na, nb)
            base = (band + lo_ - hi_) * total + hi_
            return np.flatnonzero(ok), (base[None] + offsets).reshape(-1)

        vsel, vtarget = targets_of(_VARYING)
        csel, ctarget = targets_of([q for q, _ in _CONSTANT])
        cval = np.tile([v for _, v in _CONSTANT], len(self.cols))[csel]
        const = np.bincount(ctarget, weights=np.tile(cval, n_slots),
                            minlength=(band + 1) * total).reshape(band + 1, total)
        gsel = np.flatnonzero(self.cols.reshape(-1) >= 0)
        gtarget = (self.cols.reshape(-1)[gsel][None] + offsets).reshape(-1)
        out = (vsel, vtarget, const, gsel, gtarget, total)
        self._layouts[n_slots] = out
        return out

    def _slopes(self, wi, wj):
        """Rotation columns of every block: g_i, g_j (S, C, 2)."""
        return (_perp(wi) / self.rho[self.arm_i, None],
                _perp(wj) / self.rho[self.arm_j, None])

    def _normal(self, gi, gj, res, diag_extra=None):
        """Upper band J^T J (+ diag_extra on the rotations) and gradient J^T r (S, n)."""
        n_slots, n_conn = gi.shape[:2]
        vsel, vtarget, const, gsel, gtarget, total = self._layout(n_slots)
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
        ab = np.bincount(vtarget, weights=vary.reshape(n_slots, -1)[:, vsel].reshape(-1),
                         minlength=(band + 1) * total).reshape(band + 1, total)
        ab += const
        if diag_extra is not None:
            rows = (self.problem.inv[np.arange(self.n_arms)][None]
                    + self.n_vars * np.arange(n_slots)[:, None])
            ab[band, rows.reshape(-1)] += diag_extra.reshape(-1)
        g = np.empty((n_slots, n_conn, 6))
        g[..., 0] = (gi * res).sum(-1)
        g[..., 1:3] = res
        g[..., 3] = -(gj * res).sum(-1)
        g[..., 4:6] = -res
        grad = np.bincount(gtarget, weights=g.reshape(n_slots, -1)[:, gsel].reshape(-1),
                           minlength=total).reshape(n_slots, self.n_vars)
        return ab, grad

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

    def solve_poses(self, g: np.ndarray, x0: np.ndarray, idx=None, *,
                    max_iterations: int = 40) -> PoseBatch:
        """Least-squares poses (Eq. 7) of samples ``idx`` from ``x0``, all in one system.

        Newton steps on D^T D with the exact Hessian (Gauss-Newton converges only linearly
        on a closed structure, whose residual is not zero), safeguarded per sample by
        Levenberg-Marquardt damping. A sample stops when its step, or the error its
        convergence rate predicts, is below the pose solver's tolerance.
        """
        idx = np.arange(self.n_samples) if idx is None else np.asarray(idx)
        v, _ = self.local_pins(g)
        x = np.array(x0, dtype=float, copy=True)
        s_count, band, n = len(x), self.problem.bandwidth, self.n_vars
        res, wi, wj = self._residual(v, x, idx)
        cost = (res ** 2).sum(axis=(1, 2))
        scale = max(self.problem.length_scale, 1.0)
        step_tol = TOL.solver_step * scale
        exact = self.n_conn * step_tol ** 2
        mu = np.zeros(s_count)
        newton = np.zeros(s_count, dtype=bool)
        done = cost <= exact * 1e-6
        stuck = np.zeros(s_count, dtype=bool)
        last = np.full(s_count, np.inf)
        it = 0
        while it < max_iterations and not done.all():
            it += 1
            gi, gj = self._slopes(wi, wj)
            second = self._exact_hessian_diag(res, wi, wj) * newton[:, None]
            ab, grad = self._normal(gi, gj, res, second)
            dmax = np.abs(ab[band]).reshape(s_count, n).max(axis=1)
            ab[band] += np.repeat(np.maximum(mu, 1e-14 * dmax), n)
            factor, bad = self._factor(ab)
            if factor is None:
                if newton[bad]:
                    newton[bad] = False
                else:
                    mu[bad] = max(10 * mu[bad], 1e-10 * dmax[bad])
                continue
            dx = -self._solve(factor, grad)
            dx[done] = 0.0
            # A step whose predicted decrease is below the rounding of D^T D cannot be
            # judged by the cost (soft near-mechanism modes give such steps of 1e-7 mm):
            # the Newton step itself is accurate there, so it is taken.
            pred = -0.5 * (grad * dx).sum(axis=1)
            noise = 2 * np.abs(res).sum(axis=(1, 2)) * self._coord_eps + self._coord_eps ** 2
            x_new = x + dx
            res_new, wi_new, wj_new = self._residual(v, x_new, idx)
            cost_new = (res_new ** 2).sum(axis=(1, 2))
            ok = ((cost_new <= cost * (1 + 1e-12) + 1e-300) | (pred <= noise)) & ~done
            step = np.abs(dx).max(axis=1)
            # Gauss-Newton while far (it is safe); exact Newton once the steps are small,
            # where Gauss-Newton would only converge linearly; back to Gauss-Newton on a
            # rejected Newton step.
            newton = np.where(ok, newton | (step <= 1e-2 * scale), False)
            x[ok], res[ok], wi[ok], wj[ok] = x_new[ok], res_new[ok], wi_new[ok], wj_new[ok]
            cost = np.where(ok, cost_new, cost)
            mu = np.where(ok, np.where(mu > 1e-14 * dmax, mu / 10, 0.0),
                          np.maximum(10 * mu, 1e-8 * dmax))
            rate = np.where(np.isfinite(last) & (last > 0), step / np.where(last > 0, last, 1),
                            1.0)
            ahead = np.where(rate < 0.5, step * rate / np.maximum(1 - rate, 0.5), np.inf)
            done |= ok & ((step <= step_tol) | (cost <= exact) | (ahead <= step_tol))
            # A rejected step already below the tolerance: the cost is at rounding level.
            done |= ~ok & (step <= step_tol)
            last = np.where(ok, step, last)
            stuck |= ~done & (mu > 1e12 * dmax)
            done |= stuck
        theta, piv = self._split(x, idx)
        pins = _rot(theta[:, :, None], v[None]) + piv[:, :, None]
        return PoseBatch(x, res, pins, done & ~stuck, it)

    # -- objective -----------------------------------------------------------------------
    def _shape_terms(self, pins_t: np.ndarray, curve):
        """Envelope pins' distances d (E,), offsets w - near (E, 2), vertex flags (E,)."""
        w = pins_t[self.env_arm, self.env_pin]
        d, near, at_vertex = nearest_on_polyline(w, curve.points, curve.closed)
        return d, w - near, at_vertex

    def _curves(self):
        s = self.structure
        out = []
        if s.source is not None:
            out.append((0, s.source))
        if s.target is not None:
            out.append((self.n_samples - 1, s.target))
        return out

    def value(self, batch: PoseBatch) -> dict:
        """E and its parts at solved poses: smooth E, E_conn, E_shape (first power, smooth)."""
        e_conn = float(batch.cost.mean())
        first, smooth = 0.0, 0.0
        for k, curve in self._curves():
            d = self._shape_terms(batch.pins[k], curve)[0]
            first += float(d.mean())
            smooth += float((np.sqrt(d ** 2 + self.smoothing ** 2) - self.smoothing).mean())
        return {"E": e_conn + self.weight * smooth, "E_conn": e_conn,
                "E_shape": first, "E_shape_smooth": smooth,
                "E_overall": e_conn + self.weight * first}

    def _geometry_blocks(self, dv, x, idx):
        """dD/dg of every connection, (S, C, P, 2), for arm i and for arm j."""
        theta = x[:, : self.n_arms] / self.rho
        gi = _rot(theta[:, self.arm_i, None], dv[self.arm_i, self.pin_i][None])
        gj = -_rot(theta[:, self.arm_j, None], dv[self.arm_j, self.pin_j][None])
        return gi, gj

    def _scatter_geo(self, wi, wj, lead: int) -> np.ndarray:
        """Sum per-connection geometry rows (L, C, P) x2 into (L, n_geo)."""
        cols_i = self._geo_cols[self.arm_i]
        cols_j = self._geo_cols[self.arm_j]
        idx = np.concatenate([cols_i, cols_j], axis=0).reshape(-1)
        w = np.concatenate([wi, wj], axis=1).reshape(lead, -1)
        tgt = (idx[None] + self.n_geo * np.arange(lead)[:, None]).reshape(-1)
        return np.bincount(tgt, weights=w.reshape(-1),
                           minlength=lead * self.n_geo).reshape(lead, self.n_geo)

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

    def deflection_basis(self, v: np.ndarray, batch: PoseBatch, idx=None):
        """Orthonormal basis (S, 2C, m) of the residuals orthogonal to the pose Jacobian.

        D_k always lies in this space (J_p^T D = 0 at the solution) and so does the change
        of D_k that a geometry step causes after the poses re-solve (Kaufman's variable
        projection), so the m = 2C - n_vars rows N^T J_g are the whole Gauss-Newton model.
        """
        if self.n_defl == 0:
            return None
        idx = np.arange(self.n_samples) if idx is None else np.asarray(idx)
        _, wi, wj = self._residual(v, batch.x, idx)
        blocks = self._blocks(wi, wj)
        ab, _ = self._normal(*self._slopes(wi, wj), np.zeros(wi.shape))
        factor, _ = self._factor(ab)
        if factor is None:
            raise StructureError("structure: the pose Jacobian is singular (a locked pose)")
        y = np.broadcast_to(self._probes, (len(idx),) + self._probes.shape).copy()
        z = self._solve(factor, self._apply_jpt(blocks, y))
        y = y - self._apply_jp(blocks, z)
        q, _ = np.linalg.qr(y.reshape(len(idx), 2 * self.n_conn, self.n_defl))
        return q

    def least_squares_model(self, g: np.ndarray, batch: PoseBatch) -> "LeastSquaresModel":
        """Gauss-Newton model of E at solved poses: E ~ 0.5 |F + J dg|^2 + const.

        Rows: sqrt(2/S) N_k^T D_k for every sample (variable projection), then the envelope
        pins with IRLS weights sqrt(weight / (E s)), s = sqrt(d^2 + delta^2). J^T F is the
        exact gradient of E.
        """
        v, dv = self.local_pins(g)
        s_count = self.n_samples
        idx = np.arange(s_count)
        f_parts, j_parts, maps = [], [], []
        basis = self.deflection_basis(v, batch)
        if basis is not None:
            gi, gj = self._geometry_blocks(dv, batch.x, idx)
            nb = basis.reshape(s_count, self.n_conn, 2, self.n_defl)
            lead = s_count * self.n_defl
            ri = np.einsum("sckm,scpk->smcp", nb, gi, optimize=True).reshape(lead,
                                                                             self.n_conn, -1)
            rj = np.einsum("sckm,scpk->smcp", nb, gj, optimize=True).reshape(lead,
                                                                             self.n_conn, -1)
            c = np.sqrt(2.0 / s_count)
            f_parts.append(c * np.einsum("sckm,sck->sm", nb, batch.residual).reshape(-1))
            j_parts.append(c * self._scatter_geo(ri, rj, lead))
        start = sum(len(f) for f in f_parts)
        for k, curve in self._curves():
            d, off, at_vertex = self._shape_terms(batch.pins[k], curve)
            # IRLS: h(d) <= const + |r|^2 / (2 s) majorises the smooth distance. Inside an
            # edge r is the normal offset (distance to the edge's line): one row along the
            # normal. At a vertex r is the whole offset (two rows along x and y): the
            # distance to a point grows quadratically sideways, which a normal-only row
            # would not see.
            nrm = off / np.where(d > 0, d, 1.0)[:, None]
            two = np.flatnonzero(at_vertex)
            pin = np.concatenate([np.arange(len(d)), two])
            direction = np.concatenate([np.where(at_vertex[:, None], [1.0, 0.0], nrm),
                                        np.tile([0.0, 1.0], (len(two), 1))])
            order = np.argsort(pin, kind="stable")
            pin, direction = pin[order], direction[order]
            c = np.sqrt(self.weight / (len(d) * np.sqrt(d ** 2 + self.smoothing ** 2)))[pin]
            rows = self.envelope_rows(v, dv, batch, k, pin, direction)
            f_parts.append(c * (off[pin] * direction).sum(axis=1))
            j_parts.append(c[:, None] * rows)
            maps.append((k, start, pin, c[:, None] * direction))
            start += len(pin)
        if not f_parts:
            return LeastSquaresModel(np.zeros(0), np.zeros((0, self.n_geo)), ())
        return LeastSquaresModel(np.concatenate(f_parts), np.concatenate(j_parts),
                                 tuple(maps))

    def shape_curvature(self, g: np.ndarray, batch: PoseBatch, model: "LeastSquaresModel",
                        step: np.ndarray, *, h: float = 0.1) -> np.ndarray:
        """Second directional derivative of the model's rows along ``step`` (M,).

        Only the envelope rows: the deployed pins move far from linearly with the
        geometry, which limits Gauss-Newton steps, while the deflection rows stay linear
        over them. Finite difference along the step (geodesic acceleration, Transtrum and
        Sethna 2012), with the poses of the two shape samples re-solved at g + h step.
        """
        out = np.zeros(len(model.f))
        if not model.shape_maps:
            return out
        idx = np.array([k for k, *_ in model.shape_maps])
        moved = self.solve_poses(g + h * step, batch.x[idx], idx)
        jvp = model.jac @ step
        for row, (k, start, pin, weighted) in enumerate(model.shape_maps):
            ea, ep = self.env_arm[pin], self.env_pin[pin]
            moved_rows = (weighted * (moved.pins[row][ea, ep] - batch.pins[k][ea, ep])).sum(1)
            stop = start + len(pin)
            out[start: stop] = 2.0 / h * (moved_rows / h - jvp[start: stop])
        return out

    def _exact_hessian_diag(self, res, wi, wj):
        """Second-order part of the pose Hessian: only the rotations, (S, A)."""
        s_count, n = len(res), self.n_arms
        a = -(res * wi).sum(-1) / self.rho[self.arm_i] ** 2
        b = (res * wj).sum(-1) / self.rho[self.arm_j] ** 2
        off = n * np.arange(s_count)[:, None]
        tgt = np.concatenate([self.arm_i[None] + off, self.arm_j[None] + off], axis=1)
        return np.bincount(tgt.reshape(-1), weights=np.concatenate([a, b], axis=1).reshape(-1),
                           minlength=s_count * n).reshape(s_count, n)

    def envelope_rows(self, v, dv, batch: PoseBatch, k: int, pin: np.ndarray,
                      direction: np.ndarray) -> np.ndarray:
        """Total derivatives d(u_r . w_pin_r)/dg of envelope pins at sample k; (R, n_geo).

        ``pin`` (R,) indexes the envelope, ``direction`` (R, 2) are the unit vectors u_r.
        Implicit differentiation of the pose optimality, dx/dg = -H^-1 H_xg with the exact
        Hessian of 0.5 |D|^2, applied by one adjoint solve per row; H_xg is assembled as
        a sparse matrix so a row costs O(connections).
        """
        idx = np.array([k])
        x = batch.x[k: k + 1]
        res, wi, wj = self._residual(v, x, idx)
        ab, _ = self._normal(*self._slopes(wi, wj), res, self._exact_hessian_diag(res, wi, wj))
        factor, _ = self._factor(ab)
        if factor is None:
            raise StructureError("structure: the pose Hessian is singular (a locked pose)")
        theta = x[0, : self.n_arms] / self.rho
        h_xg = self._mixed_hessian(res[0], wi[0], wj[0], dv, theta)
        ea, ep = self.env_arm[pin], self.env_pin[pin]
        n_rows = len(pin)
        w_rot = _rot(theta[ea], v[ea, ep])
        # b_r = (dw/dx)^T u_r: the rotation entry and, for free arms, the translation.
        rhs = np.zeros((1, self.n_vars, n_rows))
        rows = np.arange(n_rows)
        rhs[0, ea, rows] = (_perp(w_rot) * direction).sum(axis=1) / self.rho[ea]
        tcol = self._tcol[ea]
        fr = np.flatnonzero(tcol >= 0)
        rhs[0, tcol[fr], fr] = direction[fr, 0]
        rhs[0, tcol[fr] + 1, fr] = direction[fr, 1]
        z = self._solve(factor, rhs)[0]  # (n, R)
        out = -(h_xg.T @ z).T
        dw = _rot(theta[ea, None], dv[ea, ep])  # (R, P, 2)
        out[rows[:, None], self._geo_cols[ea]] += (dw * direction[:, None]).sum(axis=2)
        return out

    def _mixed_hessian(self, res, wi, wj, dv, theta):
        """Sparse H_xg = J_x^T J_g + sum r . d^2 r / dx dg of one sample, (n_vars, n_geo)."""
        import scipy.sparse as sp
        c = self.n_conn
        npa = self.n_per_arm
        gi = _rot(theta[self.arm_i, None], dv[self.arm_i, self.pin_i])  # (C, P, 2)
        gj = -_rot(theta[self.arm_j, None], dv[self.arm_j, self.pin_j])
        blocks = self._blocks(wi[None], wj[None])[0]  # (C, 2, 6)
        # J_x^T J_g per connection: (6 pose columns) x (P geometry columns of arm i, of j).
        vi = np.einsum("ckq,cpk->cqp", blocks, gi)
        vj = np.einsum("ckq,cpk->cqp", blocks, gj)
        # Second order: only the rotations carry it, r . perp(dD/dg) / rho.
        vi[:, 0] += np.einsum("ck,cpk->cp", res, _perp(gi)) / self.rho[self.arm_i, None]
        vj[:, 3] += np.einsum("ck,cpk->cp", res, _perp(gj)) / self.rho[self.arm_j, None]
        rows = np.broadcast_to(self.cols[:, :, None], (c, 6, npa))
        ci = np.broadcast_to(self._geo_cols[self.arm_i][:, None, :], (c, 6, npa))
        cj = np.broadcast_to(self._geo_cols[self.arm_j][:, None, :], (c, 6, npa))
        r = np.concatenate([rows, rows]).reshape(-1)
        col = np.concatenate([ci, cj]).reshape(-1)
        val = np.concatenate([vi, vj]).reshape(-1)
        ok = r >= 0
        return sp.csr_matrix((val[ok], (r[ok], col[ok])), shape=(self.n_vars, self.n_geo))

    def gradient(self, g: np.ndarray, batch: PoseBatch) -> np.ndarray:
        """Exact dE/dg at solved poses (n_geo,)."""
        model = self.least_squares_model(g, batch)
        return model.jac.T @ model.f

    # -- validity ------------------------------------------------------------------------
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
        rc = _rot(angles, self.pivot0[None])
        tau = offsets + rc - self.pivot0[None]
        x[:, self.n_arms:] = tau[:, self.free].reshape(s_count, -1)
        return x
