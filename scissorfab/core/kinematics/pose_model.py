"""The pose model of Eq. 7 for S samples at once: arm poses, connection residuals and the
band-stored normal equations.

Every arm k moves rigidly: a pin with arm-frame position v (its t = 0 position less the
arm's pivot c_k) goes to

    w = R(theta_k) v + c_k + tau_k.

The two anchor arms pivot on their anchor pin, whose placement at time t is prescribed
(Eq. 3), so their translations are not unknowns: the anchor constraint holds exactly and
the solvers only spread deflection over the connections (Eq. 4 at revolute joints, Eq. 5
between the units of a segment, Eq. 6 across joint unit lines). Rotations are solved as
s_k = theta_k * rho_k, in length units (docs/paper-notes.md §9). The unknowns of a sample
are the scaled rotations (A,) followed by the translations of the free (non-anchor) arms,
(A - 2) * 2 values.

Every evaluation takes a leading sample axis: poses x of shape (S, n_vars) and anchor
placements of shape (S, 2, 2) (the pose evaluations also take a single pose, (n_vars,) and
(2, 2), without the axis). Two drivers use the model: the continuation along t
(:mod:`.simulate`, one sample at a time, through :class:`.kinematics.PoseProblem`) and the
batched solver of every sampled time (:class:`.batch_poses.BatchedPoses`). They differ only
in the free arms' pivot: their pins' centroid for the continuation, their joint o for the
batched solver (whose geometry changes under the optimiser, its arm frames at o).

The normal matrix is assembled straight into LAPACK band storage under a reverse
Cuthill-McKee ordering: chains and rings of scissor units have a small bandwidth, so each
Gauss-Newton step costs O(n b^2), and the matrix of S stacked samples is one band matrix
of the same bandwidth (the samples are independent).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, reverse_cuthill_mckee

from ...errors import Code, Problem, StructureError
from ..model.geometry import cross2, rotate
from ..model.structure import Structure

__all__ = ["PIVOTS", "PoseModel", "anchor_placement", "beam_crossings"]

#: Where a free arm pivots: the centroid of its pins, or its joint o.
PIVOTS = ("centroid", "joint")
# Entries of B^T B for a block row B = [g_i, I, -g_j, -I] (columns s_i, tx_i, ty_i, s_j,
# tx_j, ty_j): the 11 that vary with the rotations, and the constant translation ones.
_VARYING = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (1, 3), (2, 3), (3, 3), (3, 4),
            (3, 5)]
_CONSTANT = [(1, 1, 1.0), (2, 2, 1.0), (4, 4, 1.0), (5, 5, 1.0), (1, 4, -1.0), (4, 1, -1.0),
             (2, 5, -1.0), (5, 2, -1.0)]
# Scatter targets kept for this many numbers of stacked samples.
_STACKINGS_KEPT = 8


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


def beam_crossings(units: np.ndarray, pins: np.ndarray) -> np.ndarray:
    """Signed crossing of every unit's beams, shape (..., U, 2) for the l and r sides, of
    posed pins (..., A, 3, 2): cross(l1 - o1, l2 - o2) and cross(r1 - o1, r2 - o2).

    A sign change means the two arms of the unit passed through each other: the beams met
    (paper §3.1).
    """
    a1, a2 = pins[..., units[:, 0], :, :], pins[..., units[:, 1], :, :]
    left = cross2(a1[..., 0, :] - a1[..., 1, :], a2[..., 0, :] - a2[..., 1, :])
    right = cross2(a1[..., 2, :] - a1[..., 1, :], a2[..., 2, :] - a2[..., 1, :])
    return np.stack([left, right], axis=-1)


class PoseModel:
    """The pose equations of one structure, with its index tables and band ordering.

    Parameters
    ----------
    structure : Structure
        Fixes the topology, the anchor motion and the arm frames (its t = 0 pins).
    pivot : "centroid" or "joint"
        Where a free arm pivots (module notes).

    Attributes
    ----------
    pivots : ndarray, shape (A, 2)
        Every arm's pivot at t = 0; the anchor arms' is their anchor pin.
    pivot_pin : ndarray of int, shape (A,), or None
        With ``pivot="joint"``, the pin every arm pivots on.
    local : ndarray, shape (A, 3, 2)
        The structure's pins relative to their arm's pivot.
    rho : ndarray, shape (A,)
        Rotation scale of every arm: the RMS distance of its pins from their centroid.
    cols : ndarray of int, shape (C, 6)
        Unknowns of every connection's 2 x 6 Jacobian block (s_i, tx_i, ty_i, s_j, tx_j,
        ty_j), -1 for an anchor arm's translation.
    perm, inv : ndarray of int, shape (n_vars,)
        The band ordering of the unknowns and its inverse.
    bandwidth : int
    """

    def __init__(self, structure: Structure, *, pivot: str = "centroid"):
        if pivot not in PIVOTS:
            raise StructureError(Problem("pivot", f"must be one of {PIVOTS}, got {pivot!r}"))
        top = structure.topology
        pins = structure.pins
        n_arms = top.n_arms
        self.structure = structure
        self.n_arms = n_arms
        conn = top.connections
        if conn.shape[0] == 0:
            raise StructureError(Problem("connections", "a structure needs at least one "
                                         "connection", Code.LINKAGE))
        arms = conn // 3
        graph = sp.coo_matrix((np.ones(len(conn)), (arms[:, 0], arms[:, 1])),
                              shape=(n_arms, n_arms))
        n_parts, labels = connected_components(graph, directed=False)
        if n_parts > 1:
            lone = int(np.flatnonzero(labels != labels[top.anchor[0] // 3])[0])
            raise StructureError(Problem("connections", f"arm {lone} is not connected to the "
                                         "anchor arms", Code.LINKAGE))
        ka, kb = (int(p) // 3 for p in top.anchor)
        self.anchor_arms = (ka, kb)
        centroid = pins.mean(axis=1)
        flat = pins.reshape(-1, 2)
        centroid[ka], centroid[kb] = flat[top.anchor[0]], flat[top.anchor[1]]
        spread = pins - centroid[:, None, :]
        rho = np.sqrt((spread ** 2).sum(axis=2).mean(axis=1))
        self.rho = np.maximum(rho, 1e-3 * max(rho.max(), 1e-12))
        self.length_scale = float(np.median(structure.beam_lengths))
        self.pivot_pin = None
        if pivot == "centroid":
            self.pivots = centroid
        else:
            self.pivot_pin = np.ones(n_arms, dtype=np.int64)
            for p in top.anchor:
                self.pivot_pin[int(p) // 3] = int(p) % 3
            self.pivots = pins[np.arange(n_arms), self.pivot_pin].copy()
        self.local = pins - self.pivots[:, None, :]
        self._index_tables(top)
        self._prepare_band()
        # Rounding of a world coordinate: a few ulps of the structure's extent.
        self._coord_eps = 8 * np.finfo(float).eps * (np.abs(pins).max() + self.length_scale)

    def _index_tables(self, top) -> None:
        """Which arms, pins and unknowns every connection joins."""
        n_arms, (ka, kb) = self.n_arms, self.anchor_arms
        conn = top.connections
        free = np.ones(n_arms, dtype=bool)
        free[[ka, kb]] = False
        self.free = free
        self._free_arms = np.flatnonzero(free)
        tcol = -np.ones(n_arms, dtype=np.int64)
        tcol[free] = n_arms + 2 * np.arange(free.sum())
        self._tcol = tcol
        self.n_vars = n_arms + 2 * int(free.sum())
        i, j = conn[:, 0] // 3, conn[:, 1] // 3
        self.arm_i, self.arm_j = i, j
        self.pin_i, self.pin_j = conn[:, 0] % 3, conn[:, 1] % 3
        self.n_conn = len(conn)
        # The hot evaluations in complex form: a pin is v_x + i v_y, a rotation e^(i theta).
        # Both ends of every connection are stacked, the i ends first.
        self._ends = np.concatenate([i, j])
        self._inv_rho_ends = 1.0 / self.rho[self._ends]
        self._slope_ends = 1j * self._inv_rho_ends
        self._pivots_c = _complex(self.pivots)
        self._local_ends = self.end_points(self.local)
        # cross(R(a) u, R(b) w) = Im(conj(u) w e^(i (b - a))): the beam crossings of a unit
        # (:func:`beam_crossings`) from its two arms' angles.
        units = top.units
        self.units = units
        diffs = self.structure.pins[:, [0, 2]] - self.structure.pins[:, [1, 1]]
        self._cross_t0 = np.conj(_complex(diffs[units[:, 0]])) * _complex(diffs[units[:, 1]])
        cols = np.stack([i, tcol[i], tcol[i] + 1, j, tcol[j], tcol[j] + 1], axis=1)
        cols[:, [2, 5]] = np.where(cols[:, [1, 4]] < 0, -1, cols[:, [2, 5]])
        self.cols = cols

    def _prepare_band(self) -> None:
        """The band ordering and the scatter of every block's B^T B into band storage."""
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
        band_sel = np.flatnonzero(upper)
        tpl = np.zeros((6, 6))
        for p, q, v in _CONSTANT:
            tpl[p, q] = v
        # Fortran-ordered band storage, as LAPACK takes it without a copy.
        target = (nb * (band + 1) + band + na - nb)[upper]
        slot = band_sel % 36
        column = -np.ones(36, dtype=np.int64)
        column[[6 * p + q for p, q in _VARYING]] = np.arange(11)
        column[[6 * q + p for p, q in _VARYING]] = np.arange(11)
        k = column[slot]
        varies = k >= 0
        self._band_size = (band + 1) * n
        # the translation part of every block is constant: summed once here
        self._ab_const = np.bincount(target[~varies], weights=tpl.reshape(-1)[slot[~varies]],
                                     minlength=self._band_size)
        self._vary_sel = (band_sel // 36 * 11 + k)[varies]
        self._vary_target = target[varies]
        self._grad_sel = cols.reshape(-1) >= 0
        self._grad_target = cols.reshape(-1)[self._grad_sel]
        self._stacked: dict = {}

    # -- poses ---------------------------------------------------------------------------
    def split_poses(self, x: np.ndarray, anchors: np.ndarray) -> tuple:
        """Rotation angles (S, A) and world offsets c + tau (S, A, 2) of poses x (S, n_vars)
        with the anchor pins at ``anchors`` (S, 2, 2)."""
        n = self.n_arms
        theta = x[..., :n] / self.rho
        offs = np.broadcast_to(self.pivots, x.shape[:-1] + (n, 2)).copy()
        offs[..., self.free, :] += x[..., n:].reshape(x.shape[:-1] + (-1, 2))
        ka, kb = self.anchor_arms
        offs[..., ka, :], offs[..., kb, :] = anchors[..., 0, :], anchors[..., 1, :]
        return theta, offs

    def posed_pins(self, v: np.ndarray, x: np.ndarray, anchors: np.ndarray) -> np.ndarray:
        """World pins (S, A, 3, 2) of arm-frame pins ``v`` (A, 3, 2) at poses ``x``."""
        theta, offs = self.split_poses(x, anchors)
        return rotate(v, theta[..., None]) + offs[..., None, :]

    def end_points(self, v: np.ndarray) -> np.ndarray:
        """Arm-frame pins ``v`` (A, 3, 2) at both ends of every connection, i ends first, as
        complex numbers (2C,)."""
        return _complex(np.concatenate([v[self.arm_i, self.pin_i], v[self.arm_j, self.pin_j]]))

    def connection_residuals(self, x: np.ndarray, anchors: np.ndarray,
                             ends: np.ndarray | None = None) -> tuple:
        """Residuals D (S, C, 2) of Eq. 7 at every connection, M_i p_i - M_j p_j (Eq. 4 at
        a revolute joint, Eq. 5 between two units of a segment, Eq. 6 across a joint unit
        line), and both rotated pins w_i, w_j (S, C, 2).

        ``ends`` are the arm-frame pins of :meth:`end_points`; default the structure's.
        """
        res, w = self._residuals_c(x, anchors, ends)
        c = self.n_conn
        return res, _pairs(w[..., :c]), _pairs(w[..., c:])

    def residuals_and_slopes(self, x: np.ndarray, anchors: np.ndarray) -> tuple:
        """Residuals D (S, C, 2) of the structure's arms at poses ``x`` and the rotation
        columns g_i, g_j (S, C, 2), as :meth:`connection_residuals` and
        :meth:`rotation_slopes` (the continuation's hot path: one complex product)."""
        res, w = self._residuals_c(x, anchors, None)
        c = self.n_conn
        slopes = w * self._slope_ends
        return res, _pairs(slopes[..., :c]), _pairs(slopes[..., c:])

    def _residuals_c(self, x: np.ndarray, anchors: np.ndarray, ends) -> tuple:
        """Residuals (S, C, 2) and the rotated pins of both ends (S, 2C), complex."""
        n, c = self.n_arms, self.n_conn
        ends = self._local_ends if ends is None else ends
        turn = np.exp(1j * (x[..., :n] / self.rho))
        w = turn[..., self._ends] * ends
        at = w + self._offsets_c(x, anchors)[..., self._ends]
        return _pairs(at[..., :c] - at[..., c:]), w

    def rotation_slopes(self, wi: np.ndarray, wj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotation columns g_i, g_j (S, C, 2) of every block: dw / ds = perp(w) / rho."""
        # the same products as :meth:`residuals_and_slopes`' w * (i / rho), digit for digit
        c = self.n_conn
        out = []
        for w, scale in ((wi, self._inv_rho_ends[:c]), (wj, self._inv_rho_ends[c:])):
            g = np.empty_like(w)
            g[..., 0] = -w[..., 1] * scale
            g[..., 1] = w[..., 0] * scale
            out.append(g)
        return out[0], out[1]

    def _offsets_c(self, x: np.ndarray, anchors: np.ndarray) -> np.ndarray:
        """World offsets c + tau (S, A) in complex form, as :meth:`split_poses`."""
        n = self.n_arms
        offs = np.broadcast_to(self._pivots_c, x.shape[:-1] + (n,)).copy()
        offs[..., self._free_arms] += x[..., n::2] + 1j * x[..., n + 1::2]
        ka, kb = self.anchor_arms
        re, im = offs.real, offs.imag
        re[..., ka], im[..., ka] = anchors[..., 0, 0], anchors[..., 0, 1]
        re[..., kb], im[..., kb] = anchors[..., 1, 0], anchors[..., 1, 1]
        return offs

    def residual_changes(self, x: np.ndarray, x_new: np.ndarray) -> np.ndarray:
        """D(x_new) - D(x), shape (S, C, 2), from the increments (same times).

        e^(i (a + d)) - e^(i a) is 2 i sin(d / 2) e^(i (a + d / 2)), so the change keeps its
        digits when the two residuals agree in most of theirs.
        """
        n, c = self.n_arms, self.n_conn
        theta = x[..., :n] / self.rho
        d = x_new[..., :n] / self.rho - theta
        turn = np.exp(1j * (theta + 0.5 * d)) * (2j * np.sin(0.5 * d))
        shift = np.zeros(x.shape[:-1] + (n,), dtype=complex)
        shift[..., self._free_arms] = ((x_new[..., n::2] - x[..., n::2])
                                       + 1j * (x_new[..., n + 1::2] - x[..., n + 1::2]))
        moved = turn[..., self._ends] * self._local_ends + shift[..., self._ends]
        return _pairs(moved[..., :c] - moved[..., c:])

    def unit_crossings(self, x: np.ndarray) -> np.ndarray:
        """The beam crossings of every unit (S, U, 2) at poses ``x`` of the structure's arms,
        as :func:`beam_crossings` of its posed pins."""
        theta = x[..., : self.n_arms] / self.rho
        a, b = self.units[:, 0], self.units[:, 1]
        return (np.exp(1j * (theta[..., b] - theta[..., a]))[..., None] * self._cross_t0).imag

    # -- normal equations ----------------------------------------------------------------
    def normal_band(self, gi: np.ndarray, gj: np.ndarray, res: np.ndarray,
                    diag_extra: np.ndarray | None = None) -> tuple:
        """J^T J of S stacked samples in upper band storage (permuted, Fortran-ordered,
        shape (bandwidth + 1, S n_vars)), plus ``diag_extra`` (S, A) on the rotations, and
        J^T D (S, n_vars), unpermuted.

        A block row is [g_i, e_r, -g_j, -e_r] (columns s_i, tau_i, s_j, tau_j), so the
        6 x 6 product B^T B has a constant translation part and 11 nonzero entries that vary.
        """
        s_count, n, band = gi.size // (2 * self.n_conn), self.n_vars, self.bandwidth
        gix, giy, gjx, gjy = gi[..., 0], gi[..., 1], gj[..., 0], gj[..., 1]
        vary = np.empty(gi.shape[:-1] + (11,))
        vary[..., 0] = gix * gix + giy * giy
        vary[..., 1:3] = gi
        vary[..., 3] = -(gix * gjx + giy * gjy)
        vary[..., 4:6] = -gi
        vary[..., 6:8] = -gj
        vary[..., 8] = gjx * gjx + gjy * gjy
        vary[..., 9:11] = gj
        size = self._band_size
        target, pick, _, _ = self._targets(s_count)
        ab = np.bincount(target, weights=vary.reshape(-1).take(pick),
                         minlength=s_count * size).reshape(s_count, size)
        ab += self._ab_const
        ab = ab.reshape(s_count * n, band + 1).T
        if diag_extra is not None:
            rows = self.inv[:self.n_arms][None] + n * np.arange(s_count)[:, None]
            ab[band, rows.reshape(-1)] += diag_extra.reshape(-1)
        return ab, self.gradients(gi, gj, res)

    def gradients(self, gi: np.ndarray, gj: np.ndarray, res: np.ndarray) -> np.ndarray:
        """J^T D (S, n_vars), unpermuted, from the slopes and residuals (S, C, 2) of every
        block."""
        s_count = res.size // (2 * self.n_conn)
        g = np.empty(res.shape[:-1] + (6,))
        g[..., 0] = (gi * res).sum(-1)
        g[..., 1:3] = res
        g[..., 3] = -(gj * res).sum(-1)
        g[..., 4:6] = -res
        _, _, target, pick = self._targets(s_count)
        return np.bincount(target, weights=g.reshape(-1).take(pick),
                           minlength=s_count * self.n_vars).reshape(s_count, self.n_vars)

    def _targets(self, s_count: int) -> tuple:
        """Scatter of S stacked samples: band targets and the varying values they take,
        gradient targets and the block values they take (a few kept: the batched solver
        stacks only its unconverged samples, a different number each iteration)."""
        if s_count not in self._stacked:
            slot = np.arange(s_count)[:, None]
            if len(self._stacked) >= _STACKINGS_KEPT:
                self._stacked.pop(next(iter(self._stacked)))
            grad_pick = np.flatnonzero(self._grad_sel)
            self._stacked[s_count] = (
                (self._vary_target[None] + self._band_size * slot).reshape(-1),
                (self._vary_sel[None] + 11 * self.n_conn * slot).reshape(-1),
                (self._grad_target[None] + self.n_vars * slot).reshape(-1),
                (grad_pick[None] + 6 * self.n_conn * slot).reshape(-1))
        return self._stacked[s_count]

    def scatter_columns(self, values: np.ndarray) -> np.ndarray:
        """Sum per-block column values (S, C, 6, m) into unknowns (S, n_vars, m)."""
        s_count, m = len(values), values.shape[-1]
        vals = values.reshape(s_count, -1, m)[:, self._grad_sel]
        _, _, target, _ = self._targets(s_count)
        out = np.empty((s_count, self.n_vars, m))
        for c in range(m):
            out[:, :, c] = np.bincount(target, weights=vals[:, :, c].reshape(-1),
                                       minlength=s_count * self.n_vars).reshape(s_count, -1)
        return out


def _complex(v: np.ndarray) -> np.ndarray:
    """Points (..., 2) as complex numbers (...)."""
    return v[..., 0] + 1j * v[..., 1]


def _pairs(z: np.ndarray) -> np.ndarray:
    """Complex numbers (..., C) as points (..., C, 2), without a copy when contiguous."""
    if not z.flags.c_contiguous:
        z = np.ascontiguousarray(z)
    return z.view(np.float64).reshape(z.shape + (2,))
