"""The geometry-optimisation objective (paper Eqs. 11-15), batched over the sampled times.

Geometry. Arm a keeps a fixed reference frame (its t = 0 orientation alpha_a and pivot) and
is described by its intrinsic shape g_a = (b_l, b_r, psi * ell_a): the beam lengths and the
bend psi, the counter-clockwise angle from beam o-l to beam o-r (pi for a straight arm),
scaled by a length ell_a so that every parameter is in mm. A rigid motion of an arm's pins
is absorbed by its poses, so three numbers per arm are the whole shape (two with
``straight_arms``, where psi = pi is not a parameter and arms cannot bend).

Poses. Every sample time holds the pose unknowns of :class:`..kinematics.batch_poses.BatchedPoses`,
solved for all samples in one band system.

Objective. E = mean_k |D_k|^2 + weight * (mean_e h(d_e(0)) + mean_e h(d_e(1))), with D_k the
least-squares deflections at t_k (Eq. 12 read as a mean, docs/paper-notes.md §7) and d_e the
distance of envelope pin e to P^0 or P^1 (Eqs. 13-14). h(d) = sqrt(d^2 + delta^2) - delta is a
smooth stand-in for the first-power distance (docs/paper-notes.md §6); the first-power value is
reported.

Derivatives are exact: D_k minimises |D|^2 over the poses, so dE_conn/dg needs no pose
derivative (envelope theorem), and the envelope pins' pose derivatives come from implicit
differentiation of the optimality condition with the exact pose Hessian (an adjoint solve).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ...errors import Code, Problem, StructureError
from ..kinematics.batch_poses import BatchedPoses, PoseBatch
from ..model.geometry import cross2, nearest_on_polyline, perp, rotate
from ..kinematics.simulate import simulate
from ..model.structure import Structure

__all__ = ["DeploymentObjective", "PoseBatch", "LeastSquaresModel", "initial_poses",
           "layout_of", "TIME_DIGITS"]

# Times of two grids are matched (and merged) after rounding to this many digits.
TIME_DIGITS = 12

# Fixed pseudo-random probe vectors span the deflection space of a closed chain.
_PROBE_SEED = 20150504
# Per-sample pose Hessians kept by DeploymentObjective._sample_hessian.
_HESSIANS = 16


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


class DeploymentObjective(BatchedPoses):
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
        super().__init__(structure, np.linspace(0.0, 1.0, samples + 1))
        n_arms = self.n_arms
        self.weight = float(weight)
        self.straight = bool(straight_arms)
        self.smoothing = float(smoothing)
        pins = structure.pins
        dl, dr = pins[:, 0] - pins[:, 1], pins[:, 2] - pins[:, 1]
        self.alpha = np.arctan2(dl[:, 1], dl[:, 0])
        self.ell = np.maximum(np.linalg.norm(dr, axis=1), 1e-3 * self.problem.length_scale)
        self.n_per_arm = 2 if self.straight else 3
        self.n_geo = self.n_per_arm * n_arms
        env = structure.topology.envelope
        self.env_arm, self.env_pin = env // 3, env % 3
        # Deflection space of one sample: 2C residuals minus the pose unknowns.
        self.n_defl = max(2 * self.n_conn - self.n_vars, 0)
        rng = np.random.default_rng(_PROBE_SEED)
        self._probes = rng.standard_normal((self.n_conn, 2, self.n_defl))
        self._geo_cols = (self.n_per_arm * np.arange(n_arms)[:, None]
                          + np.arange(self.n_per_arm)[None])
        # predict_poses' factor of the pose Hessian at the latest (batch, g)
        self._prediction: tuple | None = None
        # _sample_hessian's (batch, v, dv) and its results by sample
        self._hessians: tuple = (None, None, None, {})

    # -- geometry ------------------------------------------------------------------------
    def initial_geometry(self, pins: np.ndarray | None = None) -> np.ndarray:
        """Parameters g (n_geo,) of arm pins (A, 3, 2); straight mode straightens them."""
        pins = self.structure.pins if pins is None else pins
        dl, dr = pins[:, 0] - pins[:, 1], pins[:, 2] - pins[:, 1]
        b_l, b_r = np.linalg.norm(dl, axis=1), np.linalg.norm(dr, axis=1)
        if self.straight:
            return np.stack([b_l, b_r], axis=1).reshape(-1)
        psi = np.mod(np.arctan2(cross2(dl, dr), (dl * dr).sum(axis=1)), 2 * np.pi)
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
            dq[:, 2, 2] = b_r[:, None] * perp(e) / self.ell[:, None]
        ar = np.arange(n)
        q = q - q[ar, self.pivot_pin][:, None]
        dq = dq - dq[ar, self.pivot_pin][:, None]
        v = rotate(q, self.alpha[:, None])
        dv = rotate(dq, self.alpha[:, None, None])
        return v, dv

    # -- poses ---------------------------------------------------------------------------
    def solve_poses(self, g: np.ndarray, x0: np.ndarray, idx=None, *,
                    max_iterations: int = 40, loose: bool = False) -> PoseBatch:
        """Least-squares poses of samples ``idx`` (default all) for geometry g, from x0.

        ``loose``: the samples between the two ends stop at the looser step tolerance of
        :meth:`.BatchedPoses.solve` (a trial step: its E_conn is then exact to 1e-10
        relative, while the envelope pins at the ends are as exact as ever).
        """
        mask = None
        if loose:
            ids = np.arange(self.n_samples) if idx is None else np.asarray(idx)
            mask = (ids != 0) & (ids != self.n_samples - 1)
        return self.solve(self.local_pins(g)[0], x0, idx, max_iterations=max_iterations,
                          loose=mask)

    def predict_poses(self, g: np.ndarray, batch: PoseBatch, step: np.ndarray) -> np.ndarray:
        """First-order poses (S, n_vars) for geometry g + step: x - H^-1 H_xg step.

        A warm start for re-solving after a geometry step: long chains have soft pose
        modes, along which the old poses are a poor start.
        """
        cached = self._prediction
        if cached is None or cached[0] is not batch or not np.array_equal(cached[1], g):
            # The pose Hessian and the geometry blocks depend on (g, batch) only: the
            # trial steps of one outer iteration (three on average) share them.
            v, dv = self.local_pins(g)
            idx = np.arange(self.n_samples)
            res, wi, wj = self._residual(v, batch.x, idx)
            gi, gj = self._geometry_blocks(dv, batch.x, idx)  # (S, C, P, 2)
            slopes = self.rotation_slopes(wi, wj)
            ab, _ = self.normal_band(*slopes, np.zeros(wi.shape),
                                     self._exact_hessian_diag(res, wi, wj))
            band = self.problem.bandwidth
            dmax = np.abs(ab[band]).reshape(self.n_samples, -1).max(axis=1)
            ab[band] += np.repeat(1e-10 * dmax, self.n_vars)
            factor, _ = self._factor(ab)
            cached = (batch, g.copy(), res, gi, gj, slopes, factor)
            self._prediction = cached
        _, _, res, gi, gj, slopes, factor = cached
        if factor is None:
            return batch.x
        per_arm = step.reshape(self.n_arms, self.n_per_arm)
        du_i = np.einsum("scpk,cp->sck", gi, per_arm[self.arm_i])
        du_j = np.einsum("scpk,cp->sck", gj, per_arm[self.arm_j])
        rhs = self.gradients(slopes[0], slopes[1], du_i + du_j)
        # Mixed second derivatives of r . r / 2 act on the rotations only.
        off = self.n_arms * np.arange(self.n_samples)[:, None]
        mi = (res * perp(du_i)).sum(-1)
        mj = (res * perp(du_j)).sum(-1)
        mixed = np.bincount(
            np.concatenate([self.arm_i[None] + off, self.arm_j[None] + off], 1).reshape(-1),
            weights=np.concatenate([mi / self.rho[self.arm_i], mj / self.rho[self.arm_j]],
                                   1).reshape(-1),
            minlength=self.n_samples * self.n_arms).reshape(self.n_samples, self.n_arms)
        rhs[:, : self.n_arms] += mixed
        return batch.x - self._solve(factor, rhs)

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
        """E of Eq. 15 and its parts at solved poses: smooth E, E_conn (Eq. 12), E_shape
        (Eq. 14; first power, smooth)."""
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
        gi = rotate(dv[self.arm_i, self.pin_i][None], theta[:, self.arm_i, None])
        gj = -rotate(dv[self.arm_j, self.pin_j][None], theta[:, self.arm_j, None])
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
        ab, _ = self.normal_band(*self.rotation_slopes(wi, wj), np.zeros(wi.shape))
        factor, _ = self._factor(ab)
        if factor is None:
            raise StructureError(Problem(
                "structure", "the pose Jacobian is singular (a locked pose)", Code.LOCKED))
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

    def envelope_rows(self, v, dv, batch: PoseBatch, k: int, pin: np.ndarray,
                      direction: np.ndarray) -> np.ndarray:
        """Total derivatives d(u_r . w_pin_r)/dg of envelope pins at sample k; (R, n_geo).

        ``pin`` (R,) indexes the envelope, ``direction`` (R, 2) are the unit vectors u_r.
        """
        return self.pin_rows(v, dv, batch, k, self.env_arm[pin], self.env_pin[pin],
                             direction)

    def distance_rows(self, g: np.ndarray, batch: PoseBatch, sample: np.ndarray,
                      arms: np.ndarray, pins: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Total derivatives (P, n_geo) of P functions of the world pins at solved poses.

        Function p at sample ``sample[p]`` has the gradient ``weights[p, m]`` (2,) with
        respect to world pin ``pins[p, m]`` of arm ``arms[p, m]`` (m over the last axis of
        the (P, M) arrays): e.g. the distance between two beams (separation.Approach).
        """
        v, dv = self.local_pins(g)
        n_f, n_m = pins.shape
        out = np.zeros((n_f, self.n_geo))
        for k in np.unique(sample):
            rows = np.flatnonzero(sample == k)
            w = weights[rows].reshape(-1, 2)
            size = np.linalg.norm(w, axis=1)
            unit = w / np.where(size > 0, size, 1.0)[:, None]
            part = self.pin_rows(v, dv, batch, int(k), arms[rows].reshape(-1),
                                 pins[rows].reshape(-1), unit)
            out[rows] = (size[:, None] * part).reshape(len(rows), n_m, -1).sum(axis=1)
        return out

    def _sample_hessian(self, v, dv, batch: PoseBatch, k: int):
        """``(factor, H_xg, theta)`` of the pose optimality of sample k at ``batch`` for
        arm-frame pins ``v`` (their derivatives ``dv``): the banded factor of the exact
        pose Hessian, the sparse mixed Hessian and the arm angles.

        Kept for the latest few samples of the latest batch and geometry: the envelope
        rows, the separation's hinge and look-ahead rows and the entering pairs of one
        iteration are mostly at the same samples (two thirds of blob-star's
        factorisations repeated one already made).
        """
        at, v_at, dv_at, kept = self._hessians
        if not (at is batch and np.array_equal(v_at, v) and np.array_equal(dv_at, dv)):
            # another iterate: the rows of an iteration are all at its own, and the
            # entries of earlier ones would hold their poses (tens of MB at 1,000 units)
            kept = {}
            self._hessians = (batch, v.copy(), dv.copy(), kept)
        if k in kept:
            return kept[k]
        idx = np.array([k])
        x = batch.x[k: k + 1]
        res, wi, wj = self._residual(v, x, idx)
        slopes, second = self.rotation_slopes(wi, wj), self._exact_hessian_diag(res, wi, wj)
        ab, _ = self.normal_band(*slopes, res, second)
        band = self.problem.bandwidth
        dmax = float(np.abs(ab[band]).max())
        factor, _ = self._factor(ab.copy())
        shift = 1e-12 * dmax
        # A pose at (or within rounding of) a degenerate minimum: its exact Hessian is only
        # semi-definite. The smallest shift that factors it changes the derivative by
        # about that shift's relative size.
        while factor is None and shift <= 1e-4 * dmax:
            trial = ab.copy()
            trial[band] += shift
            factor, _ = self._factor(trial)
            shift *= 100
        if factor is None:
            raise StructureError(Problem(
                "structure", "the pose Hessian is not positive definite "
                             "(the pose is not a minimum of D^T D)", Code.LOCKED))
        theta = x[0, : self.n_arms] / self.rho
        out = (factor, self._mixed_hessian(res[0], wi[0], wj[0], dv, theta), theta)
        if len(kept) >= _HESSIANS:
            kept.pop(next(iter(kept)))
        kept[k] = out
        return out

    def pin_rows(self, v, dv, batch: PoseBatch, k: int, ea: np.ndarray, ep: np.ndarray,
                 direction: np.ndarray) -> np.ndarray:
        """Total derivatives d(u_r . w_r)/dg of world pins ``ep`` (R,) of arms ``ea`` (R,)
        at sample k along unit vectors ``direction`` (R, 2); (R, n_geo).

        Implicit differentiation of the pose optimality, dx/dg = -H^-1 H_xg with the exact
        Hessian of 0.5 |D|^2, applied by one adjoint solve per row; H_xg is assembled as
        a sparse matrix so a row costs O(connections).
        """
        factor, h_xg, theta = self._sample_hessian(v, dv, batch, k)
        n_rows = len(ea)
        w_rot = rotate(v[ea, ep], theta[ea])
        # b_r = (dw/dx)^T u_r: the rotation entry and, for free arms, the translation.
        rhs = np.zeros((1, self.n_vars, n_rows))
        rows = np.arange(n_rows)
        rhs[0, ea, rows] = (perp(w_rot) * direction).sum(axis=1) / self.rho[ea]
        tcol = self._tcol[ea]
        fr = np.flatnonzero(tcol >= 0)
        rhs[0, tcol[fr], fr] = direction[fr, 0]
        rhs[0, tcol[fr] + 1, fr] = direction[fr, 1]
        z = self._solve(factor, rhs)[0]  # (n, R)
        out = -(h_xg.T @ z).T
        dw = rotate(dv[ea, ep], theta[ea, None])  # (R, P, 2)
        out[rows[:, None], self._geo_cols[ea]] += (dw * direction[:, None]).sum(axis=2)
        return out

    def _mixed_hessian(self, res, wi, wj, dv, theta):
        """Sparse H_xg = J_x^T J_g + sum r . d^2 r / dx dg of one sample, (n_vars, n_geo)."""
        c = self.n_conn
        npa = self.n_per_arm
        gi = rotate(dv[self.arm_i, self.pin_i], theta[self.arm_i, None])  # (C, P, 2)
        gj = -rotate(dv[self.arm_j, self.pin_j], theta[self.arm_j, None])
        blocks = self._blocks(wi[None], wj[None])[0]  # (C, 2, 6)
        # J_x^T J_g per connection: (6 pose columns) x (P geometry columns of arm i, of j).
        vi = np.einsum("ckq,cpk->cqp", blocks, gi)
        vj = np.einsum("ckq,cpk->cqp", blocks, gj)
        # Second order: only the rotations carry it, r . perp(dD/dg) / rho.
        vi[:, 0] += np.einsum("ck,cpk->cp", res, perp(gi)) / self.rho[self.arm_i, None]
        vj[:, 3] += np.einsum("ck,cpk->cp", res, perp(gj)) / self.rho[self.arm_j, None]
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


def layout_of(obj: DeploymentObjective, structure: Structure, g: np.ndarray) -> Structure:
    """``structure`` with the t = 0 pins of geometry g (every arm at its reference frame)."""
    v, _ = obj.local_pins(g)
    return structure.with_pins(v + obj.pivot0[:, None])


def initial_poses(obj: DeploymentObjective, g: np.ndarray, layout: Structure,
                  dep=None) -> PoseBatch:
    """Poses of every sample: the simulator's continuation, then (past a lock) our own.

    ``dep`` may be a deployment of ``layout`` already simulated over a grid that holds the
    objective's samples.
    """
    if dep is None:
        dep = simulate(layout, times=obj.times)
    pick = np.flatnonzero(np.isin(np.round(dep.times, TIME_DIGITS),
                                  np.round(obj.times, TIME_DIGITS)))
    got = len(pick)
    x = np.zeros((obj.n_samples, obj.n_vars))
    x[:got] = obj.pose_from_deployment(dep.angles[pick], dep.offsets[pick])
    for k in range(got, obj.n_samples):
        guess = 2 * x[k - 1] - x[k - 2] if k >= 2 else x[k - 1]
        x[k] = obj.solve_poses(g, guess[None], [k]).x[0]
    return obj.solve_poses(g, x)
