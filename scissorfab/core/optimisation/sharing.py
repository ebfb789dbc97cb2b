"""Few distinct parts: arms whose shapes nearly agree are made one shape.

The optimiser (§6) gives every arm its own dimensions, so congruent arms of the
construction (parallel units of one segment, paper §5) drift apart by tenths of a millimetre
and a 60-unit ring needs dozens of distinct parts. A maker prints or cuts each distinct
part separately, so sharing shapes is worth a little closure: here arms whose shapes agree
within a tolerance get one shape. Snapping alone is not enough (the deployed shape depends
strongly on the arms): the groups are what :mod:`.tied` optimises with shapes tied, and
whether the result is good enough (its deflection within the pin play, its fit to the
shapes) is the caller's policy.

An arm's shape is fixed up to a rigid motion and a flip by its two beams and its bend; a
flat part can be turned over, so an arm and its mirror image are one part (as the cut list
counts them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import Code, Problem, StructureError
from ..model.geometry import cross2
from ..model.tolerance import TOL

__all__ = ["SharedShapes", "greedy_clusters", "shape_coordinates", "share_shapes"]


@dataclass(frozen=True, slots=True)
class SharedShapes:
    """Arms snapped to a few shared shapes.

    Attributes
    ----------
    labels : ndarray of int, shape (A,)
        Shape group of every arm, numbered by first appearance in the arm order.
    shapes : ndarray, shape (G, 3)
        Short beam, long beam and bend of every group, as :func:`shape_coordinates` (mm).
    pins : ndarray, shape (A, 3, 2)
        Every arm given its group's shape and placed on its old pins by the rigid motion
        that fits them best (least squares), at t = 0 (mm).
    moved : float
        Largest distance any pin moved (mm).
    """

    labels: np.ndarray
    shapes: np.ndarray
    pins: np.ndarray
    moved: float

    @property
    def n_shapes(self) -> int:
        return int(self.shapes.shape[0])


def shape_coordinates(pins: np.ndarray) -> np.ndarray:
    """Shape of every arm as (short beam, long beam, bend) in mm.

    The bend is (pi - phi) x the long beam: how far the long beam's end moves when the arm
    is unbent, so that one tolerance in mm bounds how far any pin moves. (The l–r chord,
    which the cut list compares, is a poor coordinate near straight: a 0.1 mm change of
    the chord of a 40 mm arm is a 5 degree bend.)

    Parameters
    ----------
    pins : ndarray, shape (A, 3, 2)

    Returns
    -------
    ndarray, shape (A, 3)
    """
    pins = np.asarray(pins, dtype=float)
    a, c = pins[:, 0] - pins[:, 1], pins[:, 2] - pins[:, 1]
    b = np.column_stack([np.hypot(a[:, 0], a[:, 1]), np.hypot(c[:, 0], c[:, 1])])
    phi = np.arctan2(np.abs(cross2(a, c)), (a * c).sum(axis=1))
    return np.column_stack([b.min(axis=1), b.max(axis=1), (np.pi - phi) * b.max(axis=1)])


def greedy_clusters(coords: np.ndarray, tol: float, *, classes: np.ndarray | None = None
                    ) -> tuple:
    """Greedy groups of rows that agree within ``tol`` in every coordinate.

    The lexicographically smallest free row opens a group and takes every free row (of
    its class) within ``tol`` of it in each coordinate, so the result does not depend on
    the order of the rows. Groups are then numbered by their first row, so that group 0
    holds row 0 (where assembly starts).

    Parameters
    ----------
    coords : ndarray, shape (n, c)
    tol : float
    classes : ndarray, shape (n,), optional
        Rows of different classes never share a group; the class is the first sort key.

    Returns
    -------
    labels : ndarray of int64, shape (n,)
        Group of every row.
    leaders : ndarray of int64, shape (g,)
        The row that opened each group.
    """
    n = coords.shape[0]
    keys = coords.T[::-1]
    if classes is not None:
        keys = np.vstack([keys, classes[None]])
    order = np.lexsort(keys)
    labels = np.full(n, -1, dtype=np.int64)
    leaders: list = []
    for k in order:
        if labels[k] >= 0:
            continue
        near = labels < 0
        if classes is not None:
            near &= classes == classes[k]
        near &= np.all(np.abs(coords - coords[k]) <= tol, axis=1)
        labels[near] = len(leaders)
        leaders.append(k)
    first = np.array([np.flatnonzero(labels == g)[0] for g in range(len(leaders))])
    rank = np.empty(len(leaders), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(leaders))
    return rank[labels], np.array(leaders, dtype=np.int64)[np.argsort(rank)]


def _cluster(coords: np.ndarray, tol: float) -> tuple:
    """Greedy groups of shapes that agree within ``tol`` in every coordinate.

    The smallest free shape (lexicographically) opens a group and takes every free shape
    within ``tol`` of it; the group's shape is the middle of its members' range, so no
    coordinate changes by more than ``tol``. Straight and bent arms are never mixed, so a
    straight arm stays straight (wood needs it).
    """
    straight = coords[:, 2] <= TOL.straight
    labels, leaders = greedy_clusters(coords, tol, classes=straight)
    shapes: list = []
    for g, k in enumerate(leaders):
        members = coords[labels == g]
        centre = 0.5 * (members.min(axis=0) + members.max(axis=0))
        if straight[k]:
            centre[2] = 0.0
        shapes.append(centre)
    return labels, np.asarray(shapes)


def _snapped_pins(pins: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """Arms of the given shapes ((A, 3), as :func:`shape_coordinates`) fitted rigidly onto
    ``pins`` (A, 3, 2), each keeping which beam is l and which way it bends."""
    b = np.linalg.norm(pins[:, [0, 2]] - pins[:, [1]], axis=2)
    l_short = b[:, 0] <= b[:, 1]
    b_l = np.where(l_short, shape[:, 0], shape[:, 1])
    b_r = np.where(l_short, shape[:, 1], shape[:, 0])
    phi = np.pi - shape[:, 2] / shape[:, 1]
    a, c = pins[:, 0] - pins[:, 1], pins[:, 2] - pins[:, 1]
    side = np.where(cross2(a, c) < 0.0, -1.0, 1.0)
    local = np.zeros_like(pins)
    local[:, 0, 0] = b_l
    local[:, 2, 0] = b_r * np.cos(phi)
    local[:, 2, 1] = side * b_r * np.sin(phi)
    # 2D Kabsch: the rotation that best maps the centred new pins onto the centred old ones.
    p = local - local.mean(axis=1, keepdims=True)
    q = pins - pins.mean(axis=1, keepdims=True)
    cross = cross2(p, q).sum(axis=1)
    dot = (p * q).sum(axis=(1, 2))
    turn = np.arctan2(cross, dot)
    cs, sn = np.cos(turn)[:, None], np.sin(turn)[:, None]
    out = np.empty_like(pins)
    out[..., 0] = cs * p[..., 0] - sn * p[..., 1]
    out[..., 1] = sn * p[..., 0] + cs * p[..., 1]
    return out + pins.mean(axis=1, keepdims=True)


def share_shapes(pins: np.ndarray, *, tol: float) -> SharedShapes:
    """Group arms whose shapes agree within ``tol`` mm and give each group one shape.

    Parameters
    ----------
    pins : ndarray, shape (A, 3, 2)
        l, o, r of every arm (mm).
    tol : float
        Largest change of a beam or of the bend coordinate (mm, as
        :func:`shape_coordinates`); 0 merges only equal arms.

    Returns
    -------
    SharedShapes
    """
    if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol >= 0):
        raise StructureError(Problem(
            "tol", f"must be zero or a positive number of mm, got {tol!r}", Code.VALUE))
    pins = np.asarray(pins, dtype=float)
    if pins.ndim != 3 or pins.shape[1:] != (3, 2):
        raise StructureError(Problem(
            "pins", f"must have shape (A, 3, 2), got {pins.shape}", Code.VALUE))
    labels, shapes = _cluster(shape_coordinates(pins), float(tol))
    new = _snapped_pins(pins, shapes[labels])
    for arr in (labels, shapes, new):
        arr.setflags(write=False)
    moved = float(np.linalg.norm(new - pins, axis=2).max()) if pins.size else 0.0
    return SharedShapes(labels=labels, shapes=shapes, pins=new, moved=moved)
