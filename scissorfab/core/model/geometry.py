"""Planar geometry helpers: curves, distances, intersections. Vectorised numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import Code, DesignError, Problem
from .tolerance import TOL

__all__ = [
    "Curve",
    "nearest_on_polyline",
    "rotation",
    "rotate",
    "perp",
    "cross2",
    "segment_distances",
    "douglas_peucker",
    "douglas_peucker_closed",
    "point_polyline_distance",
    "segments_intersect",
    "curve_problems",
    "curve_issue",
    "CurveIssue",
]


def rotation(theta) -> np.ndarray:
    """Rotation matrices; ``theta`` of shape S gives an array of shape S + (2, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotate(v: np.ndarray, angle) -> np.ndarray:
    """Vectors ``v`` (..., 2) turned by ``angle`` (...) counter-clockwise."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of every point (n, 2) from the segment a-b; shape (n,)."""
    d = b - a
    dd = float(d @ d)
    rel = points - a
    if dd == 0.0:
        return np.linalg.norm(rel, axis=1)
    s = np.clip(rel @ d / dd, 0.0, 1.0)
    return np.linalg.norm(rel - s[:, None] * d, axis=1)


def douglas_peucker(points: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the vertices (n, 2) of an open polyline that Douglas-Peucker keeps
    within ``tol``: both ends, and every vertex farther than ``tol`` from the chord of the
    part it splits; ascending."""
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        dist = segment_distances(points[i + 1:j], points[i], points[j])
        k = int(np.argmax(dist))
        if dist[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    return np.flatnonzero(keep)


def douglas_peucker_closed(points: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the vertices (n, 2) of a closed polyline (first vertex not repeated) that
    Douglas-Peucker keeps within ``tol``; ascending.

    The loop is split at vertex 0 and the vertex farthest from it, and each half is
    simplified as an open polyline, so both split vertices survive. All vertices at one
    point keep only vertex 0.
    """
    far = int(np.argmax(np.linalg.norm(points - points[0], axis=1)))
    if far == 0:
        return np.array([0])
    first = douglas_peucker(points[: far + 1], tol)
    second = far + douglas_peucker(np.concatenate([points[far:], points[:1]]), tol)
    return np.concatenate([first, second[1:-1]])


def perp(v: np.ndarray) -> np.ndarray:
    """Vectors turned by +90 degrees; shape (..., 2) in and out."""
    return np.stack([-v[..., 1], v[..., 0]], -1)


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of 2D vectors, broadcasting over (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@dataclass(frozen=True, slots=True)
class Curve:
    """A planar polyline, open or closed.

    Attributes
    ----------
    points : ndarray, shape (n, 2)
        Vertices in order (mm). A closed curve does not repeat its first vertex.
    closed : bool
        Whether the last vertex joins the first.
    """

    points: np.ndarray
    closed: bool

    def __post_init__(self):
        pts = np.array(self.points, dtype=float, copy=True)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise DesignError(Problem(
                "points", f"must be a list of [x, y] pairs, got shape {pts.shape}", Code.VALUE))
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "closed", bool(self.closed))

    @property
    def edges(self) -> np.ndarray:
        """ndarray, shape (m, 2, 2): start and end of every edge."""
        p = self.points
        q = np.roll(p, -1, axis=0) if self.closed else p[1:]
        return np.stack([p[: len(q)], q], axis=1)

    @property
    def edge_lengths(self) -> np.ndarray:
        """ndarray, shape (m,)."""
        e = self.edges
        return np.linalg.norm(e[:, 1] - e[:, 0], axis=1)

    @property
    def length(self) -> float:
        return float(self.edge_lengths.sum())

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal (mm)."""
        return float(np.linalg.norm(self.points.max(0) - self.points.min(0)))

    def problems(self, *, tol: float = TOL.zero_edge) -> list:
        """Every rule the curve breaks, as short sentences (empty when valid)."""
        return curve_problems(self.points, self.closed, tol=tol)

    def sample(self, spacing: float) -> np.ndarray:
        """Points along the curve no farther than ``spacing`` apart; shape (k, 2)."""
        e = self.edges
        out = [self.points[:1]]
        for (a, b), n in zip(e, np.ceil(self.edge_lengths / spacing).astype(int)):
            s = np.linspace(0.0, 1.0, max(n, 1) + 1)[1:, None]
            out.append(a + s * (b - a))
        return np.concatenate(out)


@dataclass(frozen=True, slots=True)
class CurveIssue:
    """The first rule a polyline breaks (:func:`curve_issue`).

    Attributes
    ----------
    message : str
        The rule, as a short sentence.
    edges : tuple of int or None
        The two non-adjacent edges ``(i, j)``, ``i < j``, that touch or cross, when that
        is the rule broken; else None.
    """

    message: str
    edges: tuple[int, int] | None = None


def curve_issue(points: np.ndarray, closed: bool, *,
                tol: float = TOL.zero_edge) -> CurveIssue | None:
    """The first rule a polyline breaks (enough vertices, finite, no zero edge, no
    self-crossing, in that order), or None when it is a valid curve."""
    pts = np.asarray(points, dtype=float)
    need = 3 if closed else 2
    if pts.ndim != 2 or pts.shape[1:] != (2,):
        return CurveIssue("must be a list of [x, y] pairs")
    if len(pts) < need:
        return CurveIssue(f"{'a closed' if closed else 'an open'} curve needs at least "
                          f"{need} vertices, got {len(pts)}")
    if not np.all(np.isfinite(pts)):
        return CurveIssue("coordinates must be finite numbers (no NaN or infinity)")
    q = np.roll(pts, -1, axis=0) if closed else pts[1:]
    lengths = np.linalg.norm(q - pts[: len(q)], axis=1)
    bad = np.flatnonzero(lengths <= tol)
    if bad.size:
        k = int(bad[0])
        return CurveIssue(f"edge {k} (vertex {k} to {(k + 1) % len(pts)}) has zero length: "
                          "duplicated vertex")
    hit = _first_crossing(pts[: len(q)], q, closed)
    if hit is not None:
        return CurveIssue(f"edges {hit[0]} and {hit[1]} cross: the curve must be simple", hit)
    return None


def curve_problems(points: np.ndarray, closed: bool, *, tol: float = TOL.zero_edge) -> list:
    """Check a polyline: enough vertices, finite, no zero edge, no self-crossing; the
    first rule broken (:func:`curve_issue`) as a one-sentence list, empty when valid."""
    issue = curve_issue(points, closed, tol=tol)
    return [] if issue is None else [issue.message]


def _first_crossing(a: np.ndarray, b: np.ndarray, closed: bool):
    """First pair of non-adjacent edges that touch or cross, or None."""
    m = len(a)
    i, j = np.triu_indices(m, k=1)
    adjacent = (j == i + 1) | (closed & (i == 0) & (j == m - 1))
    hit = segments_intersect(a[i], b[i], a[j], b[j])
    hit &= ~adjacent
    # Adjacent edges may still fold back onto each other (a spike).
    ij = np.flatnonzero(adjacent)
    if ij.size:
        ii, jj = i[ij], j[ij]
        first, second = np.where(jj == ii + 1, ii, jj), np.where(jj == ii + 1, jj, ii)
        u = b[first] - a[first]
        v = b[second] - a[second]
        fold = (np.abs(cross2(u, v)) <= 1e-12 * np.linalg.norm(u, axis=1)
                * np.linalg.norm(v, axis=1)) & (np.einsum("ij,ij->i", u, v) < 0)
        hit[ij] |= fold
    k = np.flatnonzero(hit)
    return None if k.size == 0 else (int(i[k[0]]), int(j[k[0]]))


def segments_intersect(p1, p2, q1, q2) -> np.ndarray:
    """Whether segments p1–p2 and q1–q2 touch or cross; arrays of shape (n, 2)."""
    d1 = cross2(q2 - q1, p1 - q1)
    d2 = cross2(q2 - q1, p2 - q1)
    d3 = cross2(p2 - p1, q1 - p1)
    d4 = cross2(p2 - p1, q2 - p1)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)

    def on_segment(a, b, c, d):
        return (np.abs(d) <= 1e-12 * (1 + np.abs(a).max(initial=0.0))) & np.all(
            (np.minimum(a, b) - 1e-12 <= c) & (c <= np.maximum(a, b) + 1e-12), axis=-1)

    touch = (on_segment(q1, q2, p1, d1) | on_segment(q1, q2, p2, d2)
             | on_segment(p1, p2, q1, d3) | on_segment(p1, p2, q2, d4))
    return proper | touch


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


def point_polyline_distance(points: np.ndarray, curve: Curve) -> np.ndarray:
    """Distance from each point to the polyline; ``points`` (k, 2) gives (k,)."""
    return nearest_on_polyline(points, curve.points, curve.closed)[0]
