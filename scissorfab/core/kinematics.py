"""Arm poses and connection residuals: the least-squares problem of Eq. 7.

Every arm k moves rigidly: a pin p (t = 0 position) goes to

    w = R(theta_k) (p - c_k) + c_k + tau_k

with pivot c_k. The two anchor arms pivot on their anchor pin, whose placement at time t is
prescribed (Eq. 3), so their translations are not unknowns: the anchor constraint holds
exactly and the solver only spreads deflection over the connections (Eq. 4 at revolute
joints, Eq. 5 between the units of a segment, Eq. 6 across joint unit lines).
Rotations are solved as s_k = theta_k * rho_k, in length units (docs/paper-notes.md §9).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, reverse_cuthill_mckee

from ..errors import StructureError
from .structure import Structure

__all__ = ["PoseProblem", "anchor_placement"]


def anchor_placement(structure: Structure, t: float) -> np.ndarray:
    """Positions of the two anchor pins at time ``t`` (the right-hand sides of Eq. 3); shape
    (2, 2).

    The anchor line's length is u(t) = (1 - t) u0 + t u1, its midpoint moves linearly and
    its direction turns linearly the shorter way round (docs/formats.md).
    """
    (ax0, ay0), (bx0, by0) = structure.anchor_t0.tolist()
    (ax1, ay1), (bx1, by1) = structure.anchor_t1.tolist()
    u0, u1 = math.hypot(bx0 - ax0, by0 - ay0), math.hypot(bx1 - ax1, by1 - ay1)
    al0, al1 = math.atan2(by0 - ay0, bx0 - ax0), math.atan2(by1 - ay1, bx1 - ax1)
    turn = (al1 - al0 + math.pi) % (2 * math.pi) - math.pi
    u = (1.0 - t) * u0 + t * u1
    mx = (1.0 - t) * (ax0 + bx0) / 2 + t * (ax1 + bx1) / 2
    my = (1.0 - t) * (ay0 + by0) / 2 + t * (ay1 + by1) / 2
    ex, ey = math.cos(al0 + t * turn) * u / 2, math.sin(al0 + t * turn) * u / 2
    return np.array([[mx - ex, my - ey], [mx + ex, my + ey]])


class PoseProblem:
    """The pose least-squares problem of one structure, with its sparsity precomputed.

    Parameters
    ----------
    structure : Structure

    Notes
    -----
    The unknown vector x holds the scaled rotations s (A,) followed by the translations of
    the free (non-anchor) arms, (A - 2) * 2 values. The normal matrix is assembled straight
    into LAPACK band storage under a reverse Cuthill-McKee ordering: chains and rings of
    scissor units have a small bandwidth, so each Gauss-Newton step costs O(n b^2).
    """

    def __init__(self, structure: Structure):
        top = structure.topology
        pins = structure.pins
        n_arms = top.n_arms
        self.structure = structure
        self.n_arms = n_arms
        conn = top.connections
        if conn.shape[0] == 0:
            raise StructureError("connections: a structure needs at least one connection")
        arms = conn // 3
        graph = sp.coo_matrix((np.ones(len(conn)), (arms[:, 0], arms[:, 1])),
                              shape=(n_arms, n_arms))
        n_parts, labels = connected_components(graph, directed=False)
        if n_parts > 1:
            lone = int(np.flatnonzero(labels != labels[top.anchor[0] // 3])[0])
            raise StructureError(f"connections: arm {lone} is not connected to the anchor arms")
        ka, kb = (int(p) // 3 for p in top.anchor)
        self.anchor_arms = (ka, kb)
        flat = pins.reshape(-1, 2)
        pivots = pins.mean(axis=1)
        pivots[ka], pivots[kb] = flat[top.anchor[0]], flat[top.anchor[1]]
        self.pivots = pivots
        local = pins - pivots[:, None, :]
        self.local = local
        rho = np.sqrt((local ** 2).sum(axis=2).mean(axis=1))
        self.rho = np.maximum(rho, 1e-3 * max(rho.max(), 1e-12))
        self.length_scale = float(np.median(structure.beam_lengths))

        free = np.ones(n_arms, dtype=bool)
        free[[ka, kb]] = False
        self.free = free
        tcol = -np.ones(n_arms, dtype=np.int64)
        tcol[free] = n_arms + 2 * np.arange(free.sum())
        self.n_vars = n_arms + 2 * int(free.sum())
        i, j = arms[:, 0], arms[:, 1]
        self.arm_i, self.arm_j = i, j
        self.pin_i, self.pin_j = conn[:, 0] % 3, conn[:, 1] % 3
        self.v_i = local[i, self.pin_i]
        self.v_j = local[j, self.pin_j]
        # The hot evaluations in complex form: a pin is v_x + i v_y, a rotation e^(i theta).
        # Both ends of every connection are stacked, the i ends first.
        self._ends = np.concatenate([i, j])
        self._v_ends = _complex(np.concatenate([self.v_i, self.v_j]))
        self._slope_ends = 1j / self.rho[self._ends]
        self._pivots_c = _complex(pivots)
        self._free_arms = np.flatnonzero(free)
        # cross(R(a) u, R(b) w) = Im(conj(u) w e^(i (b - a))): the beam crossings of a unit
        # (see simulate.unit_crossings) from its two arms' angles.
        units = top.units
        diffs = pins[:, [0, 2]] - pins[:, [1, 1]]
        self._unit_arms = units
        self._cross_t0 = (np.conj(_complex(diffs[units[:, 0]]))
                          * _complex(diffs[units[:, 1]]))
        # Columns of the 2 x 6 block of every connection: s_i, tx_i, ty_i, s_j, tx_j, ty_j.
        cols = np.stack([i, tcol[i], tcol[i] + 1, j, tcol[j], tcol[j] + 1], axis=1)
        cols[:, [2, 5]] = np.where(cols[:, [1, 4]] < 0, -1, cols[:, [2, 5]])
        self.cols = cols
        self._prepare_band()

    # -- sparsity ------------------------------------------------------------------------
    def _prepare_band(self) -> None:
        cols, n = self.cols, self.n_vars
        a = np.repeat(cols, 6, axis=1).reshape(-1)
        b = np.tile(cols, (1, 6)).reshape(-1)
        ok = (a >= 0) & (b >= 0)
        pattern = sp.coo_matrix((np.ones(ok.sum()), (a[ok], b[ok])), shape=(n, n)).tocsr()
        perm = reverse_cuthill_mckee(pattern, symmetric_mode=True).astype(np.int64)
        inv = np.empty(n, dtype=np.int64)
        inv[perm] = np.arange(n)
        na, nb = np.where(ok, inv[np.maximum(a, 0)], 0), np.where(ok, inv[np.maximum(b, 0)], 0)
        upper = ok & (na <= nb)
        band = int((nb - na)[upper].max()) if upper.any() else 0
        self.perm, self.inv, self.bandwidth = perm, inv, band
        self._band_sel = np.flatnonzero(upper)
        tpl = np.zeros((6, 6))
        for a_, b_, v in ((1, 1, 1), (2, 2, 1), (4, 4, 1), (5, 5, 1), (1, 4, -1), (4, 1, -1),
                          (2, 5, -1), (5, 2, -1)):
            tpl[a_, b_] = v
        pairs = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (1, 3), (2, 3), (3, 3),
                 (3, 4), (3, 5)]
        vary_ab = [6 * p + q for p, q in pairs]
        vary_ba = [6 * q + p for p, q in pairs]
        # Fortran-ordered band storage, as LAPACK takes it without a copy.
        target = (nb * (band + 1) + band + na - nb)[upper]
        slot = self._band_sel % 36
        column = -np.ones(36, dtype=np.int64)
        column[vary_ab], column[vary_ba] = np.arange(11), np.arange(11)
        k = column[slot]
        varies = k >= 0
        size = (band + 1) * n
        # the translation part of every block is constant: summed once here
        self._ab_const = np.bincount(target[~varies], weights=tpl.reshape(-1)[slot[~varies]],
                                     minlength=size)
        self._vary_sel = (self._band_sel // 36 * 11 + k)[varies]
        self._vary_target = target[varies]
        self._grad_sel = cols.reshape(-1) >= 0
        self._grad_target = cols.reshape(-1)[self._grad_sel]

    # -- evaluation ----------------------------------------------------------------------
    def split(self, x: np.ndarray, t: float, anchor: np.ndarray | None = None):
        """Rotation angles (A,) and world offsets c + tau (A, 2) for unknowns ``x``."""
        theta = x[: self.n_arms] / self.rho
        offs = self.pivots.copy()
        offs[self.free] += x[self.n_arms:].reshape(-1, 2)
        if anchor is None:
            anchor = anchor_placement(self.structure, t)
        ka, kb = self.anchor_arms
        offs[ka], offs[kb] = anchor[0], anchor[1]
        return theta, offs

    def arm_pins(self, x: np.ndarray, t: float, anchor=None) -> np.ndarray:
        """World positions of every arm's pins, shape (A, 3, 2)."""
        theta, offs = self.split(x, t, anchor)
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        v = self.local
        out = np.empty_like(v)
        out[..., 0] = c * v[..., 0] - s * v[..., 1] + offs[:, None, 0]
        out[..., 1] = s * v[..., 0] + c * v[..., 1] + offs[:, None, 1]
        return out

    def _offsets_c(self, x: np.ndarray, t: float, anchor) -> np.ndarray:
        """World offsets c + tau (A,) in complex form, as :meth:`split`."""
        n = self.n_arms
        offs = self._pivots_c.copy()
        offs[self._free_arms] += x[n::2] + 1j * x[n + 1::2]
        if anchor is None:
            anchor = anchor_placement(self.structure, t)
        ka, kb = self.anchor_arms
        offs[ka], offs[kb] = complex(anchor[0, 0], anchor[0, 1]), complex(*anchor[1])
        return offs

    def residual_and_slopes(self, x: np.ndarray, t: float, anchor=None):
        """Residuals (C, 2) and the rotation columns g_i, g_j (C, 2) of every block."""
        c = len(self.arm_i)
        turn = np.exp(1j * (x[: self.n_arms] / self.rho))
        w = turn[self._ends] * self._v_ends
        at = w + self._offsets_c(x, t, anchor)[self._ends]
        res = _pairs(at[:c] - at[c:])
        slopes = _pairs(w * self._slope_ends)
        return res, slopes[:c], slopes[c:]

    def residual_change(self, x: np.ndarray, x_new: np.ndarray) -> np.ndarray:
        """D(x_new) - D(x), shape (C, 2), from the increments (same t).

        e^(i (a + d)) - e^(i a) is 2 i sin(d / 2) e^(i (a + d / 2)), so the change keeps its
        digits when the two residuals agree in most of theirs.
        """
        n, c = self.n_arms, len(self.arm_i)
        theta = x[:n] / self.rho
        d = x_new[:n] / self.rho - theta
        turn = np.exp(1j * (theta + 0.5 * d)) * (2j * np.sin(0.5 * d))
        shift = np.zeros(n, dtype=complex)
        shift[self._free_arms] = (x_new[n::2] - x[n::2]) + 1j * (x_new[n + 1::2] - x[n + 1::2])
        moved = turn[self._ends] * self._v_ends + shift[self._ends]
        return _pairs(moved[:c] - moved[c:])

    def crossings(self, x: np.ndarray) -> np.ndarray:
        """The beam crossings of every unit (U, 2) at unknowns ``x``, as
        :func:`.simulate.unit_crossings` of the posed arms."""
        theta = x[: self.n_arms] / self.rho
        a, b = self._unit_arms[:, 0], self._unit_arms[:, 1]
        return (np.exp(1j * (theta[b] - theta[a]))[:, None] * self._cross_t0).imag

    def residual_blocks(self, x: np.ndarray, t: float, anchor=None):
        """Residuals (C, 2) and Jacobian blocks (C, 2, 6) at ``x``."""
        res, gi, gj = self.residual_and_slopes(x, t, anchor)
        blocks = np.zeros((len(res), 2, 6))
        blocks[:, :, 0] = gi
        blocks[:, 0, 1] = blocks[:, 1, 2] = 1.0
        blocks[:, :, 3] = -gj
        blocks[:, 0, 4] = blocks[:, 1, 5] = -1.0
        return res, blocks

    def residual(self, x: np.ndarray, t: float, anchor=None) -> np.ndarray:
        """Flat residual vector D (2C,) of Eq. 7: M_i p_i - M_j p_j at every connection, which
        is Eq. 4 at a revolute joint, Eq. 5 between two units of a segment and Eq. 6 across a
        joint unit line."""
        return self.residual_and_slopes(x, t, anchor)[0].reshape(-1)

    def jacobian(self, x: np.ndarray, t: float, anchor=None) -> sp.csr_matrix:
        """Sparse Jacobian dD/dx, shape (2C, n_vars)."""
        _, blocks = self.residual_blocks(x, t, anchor)
        c = len(blocks)
        rows = np.repeat(np.arange(2 * c).reshape(c, 2, 1), 6, axis=2)
        cols = np.broadcast_to(self.cols[:, None, :], (c, 2, 6))
        ok = cols >= 0
        return sp.csr_matrix((blocks[ok], (rows[ok], cols[ok])), shape=(2 * c, self.n_vars))

    def normal_equations(self, res: np.ndarray, gi: np.ndarray, gj: np.ndarray):
        """J^T J in upper band storage (permuted, Fortran-ordered) and J^T D (unpermuted).

        A block row is [g_i, e_r, -g_j, -e_r] (columns s_i, tau_i, s_j, tau_j), so the
        6 x 6 product B^T B has a constant translation part and 11 nonzero entries that vary.
        """
        n, band = self.n_vars, self.bandwidth
        gix, giy, gjx, gjy = gi[:, 0], gi[:, 1], gj[:, 0], gj[:, 1]
        vary = np.empty((len(gi), 11))
        vary[:, 0] = gix * gix + giy * giy
        vary[:, 1:3] = gi
        vary[:, 3] = -(gix * gjx + giy * gjy)
        vary[:, 4:6] = -gi
        vary[:, 6:8] = -gj
        vary[:, 8] = gjx * gjx + gjy * gjy
        vary[:, 9:11] = gj
        ab = np.bincount(self._vary_target, weights=vary.reshape(-1)[self._vary_sel],
                         minlength=len(self._ab_const))
        ab += self._ab_const
        return ab.reshape(n, band + 1).T, self.gradient(res, gi, gj)

    def gradient(self, res: np.ndarray, gi: np.ndarray, gj: np.ndarray) -> np.ndarray:
        """J^T D (n_vars,), unpermuted, from the residuals and slopes of every block."""
        g = np.empty((len(res), 6))
        g[:, 0] = (gi * res).sum(1)
        g[:, 1:3] = res
        g[:, 3] = -(gj * res).sum(1)
        g[:, 4:6] = -res
        return np.bincount(self._grad_target, weights=g.reshape(-1)[self._grad_sel],
                           minlength=self.n_vars)


def _complex(v: np.ndarray) -> np.ndarray:
    """Points (..., 2) as complex numbers (...)."""
    return v[..., 0] + 1j * v[..., 1]


def _pairs(z: np.ndarray) -> np.ndarray:
    """Complex numbers (C,) as points (C, 2), without a copy."""
    return z.view(np.float64).reshape(-1, 2)
