"""Structure-segment layout in one state (paper §5.1): joint unit lines and segment axes.

The structure's body lies on the right of the direction of travel; its envelope pins (A1.l
of every unit) follow the curve. In each state, every matched vertex j carries a joint unit
line on the vertex's angle bisector b_j (docs/paper-notes.md §3-4): its envelope pin is
P_j = V_j + s_j b_j and its body-side pin P_j + u b_j. Segment j runs from the joint line at
vertex j to the one at vertex j + 1: a symmetric joint unit at each end, and between them
parallel units whose lines are perpendicular to the segment's axis.

With the joint lines fixed, the axis of segment j is turned by a small tilt psi_j from the
edge so that the envelope pins where the two joint units end (Q_a and Q_b) lie on one line
along the axis, which the parallel units need. The tilt is the root of
g(psi) = angle(Q_b(psi) - Q_a(psi)) - angle(edge) - psi. Q moves by about e * dpsi / 2, so
g' = h' - 1 with |h'| ~ e / L: small on long edges, but near -1 where a short edge meets a
sharp corner, and there the plain fixed-point iteration psi <- psi + g(psi) only
oscillates slowly towards the root (a 42 mm edge with e = 12.8 mm at an 80 degree reflex
joint still missed by 4e-4 rad after 60 steps), and past -1 (a span of a few mm between
large joint units) it diverges to the clip and the edge was refused as too short. Whatever
tilt is left over becomes a gap between the last parallel unit and the last joint unit, so
the root is found by Newton's method inside a bracket that bisection keeps, to round-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.geometry import cross2, rotate
from .joint_units import trapezoid_frame
from ..model.tolerance import TOL

__all__ = ["Frames", "edge_frames", "SegmentAxes", "solve_axes", "pin_offsets",
           "PIN_SHIFT"]

_TILT_ITERATIONS = 100
_MAX_TILT = np.pi / 3
#: Newton stops when its step in the tilt is below this (rad); bisection alone gets there
#: from the whole bracket (2 _MAX_TILT) in about 50 halvings.
_TILT_STEP = 1e-15
#: Forward-difference step for g'(psi) (rad); the root's accuracy does not depend on it.
_SLOPE_STEP = 1e-7
#: A joint line's envelope pin moves along its bisector by at most this times e.
PIN_SHIFT = 0.5


@dataclass(frozen=True, slots=True)
class Frames:
    """Edge directions and vertex bisectors of a matched polyline in one state.

    Attributes
    ----------
    points : ndarray, shape (K, 2)
        Matched vertices (a loop side repeats its first vertex at the end).
    d, n : ndarray, shape (m, 2)
        Unit direction of every edge, and its right normal (towards the body).
    b : ndarray, shape (K, 2)
        Unit bisector at every vertex, towards the body; the edge normal at an open end.
    lengths : ndarray, shape (m,)
    """

    points: np.ndarray
    d: np.ndarray
    n: np.ndarray
    b: np.ndarray
    lengths: np.ndarray


def edge_frames(points: np.ndarray, *, closed: bool, loop: bool) -> Frames:
    """Frames of a matched polyline.

    Parameters
    ----------
    points : ndarray, shape (K, 2)
    closed : bool
        The structure is closed (m = K edges, the last joining vertex K - 1 to 0).
    loop : bool
        An open chain whose ends meet (its last point repeats the first): its end
        vertices take the bisector of the closed curve it was cut from.
    """
    p = np.asarray(points, float)
    q = np.roll(p, -1, axis=0) if closed else p[1:]
    e = q - p[: len(q)]
    lengths = np.linalg.norm(e, axis=1)
    d = e / lengths[:, None]
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)
    if closed:
        n_in, n_out = np.roll(n, 1, axis=0), n
    else:
        n_in = np.concatenate([n[:1], n])
        n_out = np.concatenate([n, n[-1:]])
        if loop:
            n_in[0] = n[-1]
            n_out[-1] = n[0]
    b = n_in + n_out
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return Frames(points=p, d=d, n=n, b=b, lengths=lengths)


@dataclass(frozen=True, slots=True)
class SegmentAxes:
    """Solved axes of every segment in one state.

    Attributes
    ----------
    tilt : ndarray, shape (m,)
        psi: the axis turned from the edge (rad).
    d, n : ndarray, shape (m, 2)
        Axis direction and its normal towards the body.
    q_a, q_b : ndarray, shape (m, 2)
        Envelope pins where the first joint unit ends and where the last one begins.
    e_first, e_last : ndarray, shape (m,)
        Top sides of the two joint units.
    theta_first, theta_last : ndarray, shape (m,)
        Signed angle between the unit lines of the two joint units.
    frame_first, frame_last : tuple of ndarray
        (t_hat, m_hat) of the two joint units, each (m, 2).
    span : ndarray, shape (m,)
        |Q_b - Q_a|, what the parallel units must span; <= 0 when the joint units overlap.
    miss : ndarray, shape (m,)
        Distance of Q_b from the axis line through Q_a (mm): the gap the parallel units
        would leave at the last joint unit; round-off once the tilt is solved.
    converged : bool
        Every segment's ``miss`` is within ``TOL.length``.
    """

    tilt: np.ndarray
    d: np.ndarray
    n: np.ndarray
    q_a: np.ndarray
    q_b: np.ndarray
    e_first: np.ndarray
    e_last: np.ndarray
    theta_first: np.ndarray
    theta_last: np.ndarray
    frame_first: tuple
    frame_last: tuple
    span: np.ndarray
    miss: np.ndarray
    converged: bool


def _segment_ends(frames: Frames, ends, top_sides, tilt: np.ndarray):
    """Axis, joint-unit frames, top sides and Q_a, Q_b of every segment for given tilts."""
    b_a, b_b, p_a, p_b = ends
    d = rotate(frames.d, tilt)
    n = rotate(frames.n, tilt)
    t_f, m_f, th_f = trapezoid_frame(b_a, n)
    t_l, m_l, th_l = trapezoid_frame(n, b_b)
    e_f, e_l = top_sides(th_f, th_l)
    q_a = p_a + e_f[:, None] * t_f
    q_b = p_b - e_l[:, None] * t_l
    return d, n, (t_f, m_f, th_f), (t_l, m_l, th_l), e_f, e_l, q_a, q_b


def _tilt_misfit(frames: Frames, ends, top_sides, tilt: np.ndarray) -> np.ndarray:
    """g(psi): the angle of Q_b - Q_a from the axis (rad), its target clipped to the bracket.

    Past a third of a turn the joint units overlap (span < 0, refused by the caller); the
    clip keeps a sign change inside [-_MAX_TILT, _MAX_TILT] and the trapezoid frames
    defined.
    """
    *_, q_a, q_b = _segment_ends(frames, ends, top_sides, tilt)
    gap = q_b - q_a
    angle = np.arctan2(cross2(frames.d, gap), np.einsum("ij,ij->i", frames.d, gap))
    return np.clip(angle, -_MAX_TILT, _MAX_TILT) - tilt


def _solve_tilts(frames: Frames, ends, top_sides) -> np.ndarray:
    """Roots of g in [-_MAX_TILT, _MAX_TILT]: Newton from psi = 0, bisection as the guard.

    g(-_MAX_TILT) >= 0 >= g(_MAX_TILT) by the clip, so the bracket always holds a root;
    a Newton step that leaves it (or a slope of the wrong sign) is replaced by bisection.
    """
    m = len(frames.d)
    lo, hi = np.full(m, -_MAX_TILT), np.full(m, _MAX_TILT)
    tilt = np.zeros(m)
    active = np.ones(m, dtype=bool)
    for _ in range(_TILT_ITERATIONS):
        g = _tilt_misfit(frames, ends, top_sides, tilt)
        lo = np.where(g >= 0, tilt, lo)
        hi = np.where(g <= 0, tilt, hi)
        slope = (_tilt_misfit(frames, ends, top_sides, tilt + _SLOPE_STEP) - g) / _SLOPE_STEP
        downhill = slope < 0
        newton = tilt - g / np.where(downhill, slope, -1.0)
        inside = downhill & (newton >= lo) & (newton <= hi)
        new = np.where(inside, newton, 0.5 * (lo + hi))
        new = np.where(g == 0, tilt, new)
        moved = np.abs(new - tilt)
        tilt = np.where(active, new, tilt)
        active &= moved > _TILT_STEP
        if not active.any():
            break
    return tilt


def solve_axes(frames: Frames, pins: np.ndarray, top_sides, *, closed: bool) -> SegmentAxes:
    """Tilt every segment's axis so that its parallel units fit between its joint units.

    Parameters
    ----------
    frames : Frames
    pins : ndarray, shape (K, 2)
        P_j, the envelope pin of every joint line.
    top_sides : callable
        ``top_sides(theta_first, theta_last) -> (e_first, e_last)``, each (m,): the joint
        units' top sides, which at t = 1 depend on the angles (Eq. 9).
    closed : bool

    Notes
    -----
    A segment whose Q_b misses the axis line through Q_a by more than ``TOL.length``
    (no root of the tilt equation: the gap turns backwards, i.e. the joint units overlap)
    gets a negative span, which the layout refuses, rather than units that do not meet.
    """
    m = len(frames.d)
    j0 = np.arange(m)
    j1 = (j0 + 1) % len(pins) if closed else j0 + 1
    ends = (frames.b[j0], frames.b[j1], pins[j0], pins[j1])
    tilt = _solve_tilts(frames, ends, top_sides)
    d, n, (t_f, m_f, th_f), (t_l, m_l, th_l), e_f, e_l, q_a, q_b = _segment_ends(
        frames, ends, top_sides, tilt)
    span = np.einsum("ij,ij->i", q_b - q_a, d)
    miss = np.abs(cross2(d, q_b - q_a))
    meets = miss <= TOL.length
    # A gap pointing backwards along the edge means the joint units overlap.
    span = np.where((np.abs(tilt) < _MAX_TILT) & meets, span, -np.abs(span))
    return SegmentAxes(tilt=tilt, d=d, n=n, q_a=q_a, q_b=q_b, e_first=e_f, e_last=e_l,
                       theta_first=th_f, theta_last=th_l, frame_first=(t_f, m_f),
                       frame_last=(t_l, m_l), span=span, miss=miss,
                       converged=bool(meets.all()))


def pin_offsets(frames: Frames, e_first: np.ndarray, e_last: np.ndarray, *, closed: bool,
                loop: bool) -> np.ndarray:
    """s_j: where each joint line's envelope pin sits on its bisector; shape (K,).

    At s = 0 the pin is the vertex, and the joint unit's top side, turned by theta/2 from
    the edge, puts the next envelope pin e sin(theta/2) off the edge. At s* (from each
    adjacent joint unit, averaged) that next pin lies on the edge and the vertex pin moves
    by s* instead; s* grows like 1/cos(theta) at sharp corners, so it is capped at
    ``PIN_SHIFT`` x e, which keeps the envelope within a fraction of e of the curve.

    Parameters
    ----------
    frames : Frames
    e_first, e_last : ndarray, shape (m,)
        Top sides of the first and last joint unit of every segment.
    closed, loop : bool
        As in :func:`edge_frames`.
    """
    k = len(frames.points)
    m = len(frames.d)
    j = np.arange(m)
    j1 = (j + 1) % k if closed else j + 1
    t_f, _, _ = trapezoid_frame(frames.b[j], frames.n)
    s_f = -e_first * np.einsum("ij,ij->i", t_f, frames.n) / np.einsum(
        "ij,ij->i", frames.b[j], frames.n)
    t_l, _, _ = trapezoid_frame(frames.n, frames.b[j1])
    s_l = e_last * np.einsum("ij,ij->i", t_l, frames.n) / np.einsum(
        "ij,ij->i", frames.b[j1], frames.n)
    total, weight, e_sum = np.zeros(k), np.zeros(k), np.zeros(k)
    np.add.at(total, j, s_f)
    np.add.at(total, j1, s_l)
    np.add.at(weight, j, 1.0)
    np.add.at(weight, j1, 1.0)
    np.add.at(e_sum, j, e_first)
    np.add.at(e_sum, j1, e_last)
    if loop and not closed:
        # Both ends of the chain are one vertex of the closed curve.
        for arr in (total, weight, e_sum):
            arr[0] = arr[-1] = arr[0] + arr[-1]
    weight = np.maximum(weight, 1.0)
    cap = PIN_SHIFT * e_sum / weight
    return np.clip(total / weight, -cap, cap)
