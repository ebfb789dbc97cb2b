"""One pose at a time: the continuation's view of the pose model (Eq. 7).

:class:`PoseProblem` is :class:`.pose_model.PoseModel` with every free arm pivoting on the
centroid of its pins, evaluated at one time t: the poses x of shape (n_vars,) and the
residuals of shape (C, 2), as :func:`.simulate.simulate` marches along t. The anchor pins
are placed by Eq. 3 (:func:`anchor_placement`) unless a placement is given.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .pose_model import PoseModel, anchor_placement
from ..model.structure import Structure

__all__ = ["PoseProblem", "anchor_placement"]


class PoseProblem(PoseModel):
    """The pose least-squares problem of one structure at one time.

    Parameters
    ----------
    structure : Structure

    Notes
    -----
    The unknown vector x holds the scaled rotations s (A,) followed by the translations of
    the free (non-anchor) arms, (A - 2) * 2 values; see :mod:`.pose_model`.
    """

    def __init__(self, structure: Structure):
        super().__init__(structure, pivot="centroid")

    def _anchors(self, t: float, anchor) -> np.ndarray:
        """Anchor placements (2, 2) at ``t``, or ``anchor`` when given."""
        return anchor_placement(self.structure, t) if anchor is None else anchor

    def split(self, x: np.ndarray, t: float, anchor: np.ndarray | None = None):
        """Rotation angles (A,) and world offsets c + tau (A, 2) for unknowns ``x``."""
        return self.split_poses(x, self._anchors(t, anchor))

    def arm_pins(self, x: np.ndarray, t: float, anchor=None) -> np.ndarray:
        """World positions of every arm's pins, shape (A, 3, 2)."""
        return self.posed_pins(self.local, x, self._anchors(t, anchor))

    def residual_and_slopes(self, x: np.ndarray, t: float, anchor=None):
        """Residuals (C, 2) and the rotation columns g_i, g_j (C, 2) of every block."""
        return self.residuals_and_slopes(x, self._anchors(t, anchor))

    def residual_change(self, x: np.ndarray, x_new: np.ndarray) -> np.ndarray:
        """D(x_new) - D(x), shape (C, 2), from the increments (same t)."""
        return self.residual_changes(x, x_new)

    def crossings(self, x: np.ndarray) -> np.ndarray:
        """The beam crossings of every unit (U, 2) at unknowns ``x``, as
        :func:`.simulate.unit_crossings` of the posed arms."""
        return self.unit_crossings(x)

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
        """J^T J in upper band storage (permuted, Fortran-ordered) and J^T D (unpermuted)."""
        ab, grad = self.normal_band(gi, gj, res)
        return ab, grad[0]

    def gradient(self, res: np.ndarray, gi: np.ndarray, gj: np.ndarray) -> np.ndarray:
        """J^T D (n_vars,), unpermuted, from the residuals and slopes of every block."""
        return self.gradients(gi, gj, res)[0]
