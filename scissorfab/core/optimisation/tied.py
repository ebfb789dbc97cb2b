"""Arms that share one shape, optimised together (few distinct parts).

The objective's geometry is per arm, g_a = (b_l, b_r, psi ell_a) (:mod:`.objective`). Arms
of one shape group share h_G = (short beam, long beam, phi ell_G), phi the unsigned bend in
[0, pi]: each arm takes the short beam on whichever side it had it, and its bend or the
mirror image of it (a flat part can be turned over), so g = M h + c with M having one
entry per row. The fast method then runs unchanged on h through :class:`TiedObjective`,
which maps every geometry argument to g and every geometry Jacobian to J M.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...errors import Code, Problem, StructureError

__all__ = ["ShapeTie", "TiedObjective"]


@dataclass(frozen=True, slots=True)
class ShapeTie:
    """The affine map g = matrix @ h + offset from shared shapes to per-arm geometry.

    Attributes
    ----------
    labels : ndarray of int, shape (A,)
        Shape group of every arm.
    matrix : ndarray, shape (n_geo, n_h)
        One nonzero per row: the group parameter an arm parameter follows, and how.
    offset : ndarray, shape (n_geo,)
        2 pi ell_a for the bends of mirrored arms, else 0.
    """

    labels: np.ndarray
    matrix: np.ndarray
    offset: np.ndarray

    @classmethod
    def of(cls, obj, g: np.ndarray, labels: np.ndarray) -> "ShapeTie":
        """The tie of objective ``obj`` at geometry ``g`` (n_geo,) for groups ``labels``."""
        labels = np.asarray(labels, dtype=np.int64)
        n_arms, per = obj.n_arms, obj.n_per_arm
        if labels.shape != (n_arms,) or labels.min() < 0:
            raise StructureError(Problem(
                "shapes", f"needs one group number >= 0 per arm ({n_arms})", Code.VALUE))
        groups = int(labels.max()) + 1
        if np.setdiff1d(np.arange(groups), labels).size:
            raise StructureError(Problem(
                "shapes", "group numbers must run 0, 1, ... without a gap", Code.VALUE))
        gg = np.asarray(g, dtype=float).reshape(n_arms, per)
        matrix = np.zeros((n_arms * per, groups * per))
        offset = np.zeros(n_arms * per)
        arms = np.arange(n_arms)
        long_first = (gg[:, 0] > gg[:, 1]).astype(np.int64)
        matrix[arms * per + long_first, labels * per] = 1.0
        matrix[arms * per + 1 - long_first, labels * per + 1] = 1.0
        if per == 3:
            ell = obj.ell
            ell_group = np.bincount(labels, weights=ell) / np.bincount(labels)
            ratio = ell / ell_group[labels]
            mirrored = gg[:, 2] / ell > np.pi
            matrix[arms * per + 2, labels * per + 2] = np.where(mirrored, -ratio, ratio)
            offset[arms * per + 2] = np.where(mirrored, 2.0 * np.pi * ell, 0.0)
        for arr in (labels, matrix, offset):
            arr.setflags(write=False)
        return cls(labels=labels, matrix=matrix, offset=offset)

    @property
    def n_h(self) -> int:
        return int(self.matrix.shape[1])

    def expand(self, h: np.ndarray) -> np.ndarray:
        """Per-arm geometry g (n_geo,) of shared shapes ``h`` (n_h,)."""
        return self.matrix @ h + self.offset

    def reduce(self, g: np.ndarray) -> np.ndarray:
        """The shared shapes h (n_h,) closest to ``g`` in least squares (a weighted mean of
        the members, since every row of the matrix has one entry)."""
        m = self.matrix
        return (m.T @ (np.asarray(g, dtype=float) - self.offset)) / (m * m).sum(axis=0)

    def bounds(self, lo: np.ndarray, hi: np.ndarray) -> tuple:
        """Bounds of h that keep every member inside its own ``lo``, ``hi`` (n_geo,).

        A member's bound is not relaxed for the group: a beam the input already had short
        is held at least at its own length by its own floor, and the shared beam must
        respect every member's floor, or the result would shorten that beam after all.
        """
        rows, cols = np.nonzero(self.matrix)
        coef = self.matrix[rows, cols]
        with np.errstate(invalid="ignore"):
            a = (lo[rows] - self.offset[rows]) / coef
            b = (hi[rows] - self.offset[rows]) / coef
        low, high = np.minimum(a, b), np.maximum(a, b)
        lo_h = np.full(self.n_h, -np.inf)
        hi_h = np.full(self.n_h, np.inf)
        np.maximum.at(lo_h, cols, np.nan_to_num(low, nan=-np.inf))
        np.minimum.at(hi_h, cols, np.nan_to_num(high, nan=np.inf))
        # members whose own bounds leave no common value: the group stays where it starts
        crossed = lo_h > hi_h
        mid = 0.5 * (lo_h + hi_h)
        return np.where(crossed, mid, lo_h), np.where(crossed, mid, hi_h)


class TiedObjective:
    """A :class:`.objective.DeploymentObjective` seen through a :class:`ShapeTie`.

    Every method the fast method calls with a geometry takes h instead of g, and every
    geometry Jacobian it returns is J M; everything else is the objective's own.
    """

    def __init__(self, obj, tie: ShapeTie):
        self._obj = obj
        self._tie = tie
        self._latest = None   # (tied model, untied model) of the last least_squares_model
        self.n_geo = tie.n_h

    def __getattr__(self, name):
        return getattr(self._obj, name)

    @property
    def tie(self) -> ShapeTie:
        """The shared shapes' map."""
        return self._tie

    def least_squares_model(self, h, batch):
        lsq = self._obj.least_squares_model(self._tie.expand(h), batch)
        tied = replace(lsq, jac=lsq.jac @ self._tie.matrix)
        # shape_curvature needs the untied rows of the model it is given: the latest one
        # (the fast method may append hinge rows, which keep its shape_maps)
        self._latest = (tied, lsq)
        return tied

    def shape_curvature(self, h, batch, model, step, **kw):
        g = self._tie.expand(h)
        dg = self._tie.matrix @ step
        latest = self._latest
        if latest is not None and latest[0].shape_maps is model.shape_maps:
            base = latest[1]
        else:
            base = self._obj.least_squares_model(g, batch)
        out = np.zeros(len(model.f))
        part = self._obj.shape_curvature(g, batch, base, dg, **kw)
        out[: len(part)] = part
        return out

    def predict_poses(self, h, batch, step):
        return self._obj.predict_poses(self._tie.expand(h), batch, self._tie.matrix @ step)

    def local_pins(self, h):
        return self._obj.local_pins(self._tie.expand(h))

    def solve_poses(self, h, x0, idx=None, **kw):
        return self._obj.solve_poses(self._tie.expand(h), x0, idx, **kw)

    def distance_rows(self, h, *args):
        return self._obj.distance_rows(self._tie.expand(h), *args) @ self._tie.matrix

    def value(self, batch):
        return self._obj.value(batch)
