"""Both states of a construction, and the feasibility of the target (paper §5, §5.2).

:class:`MatchedPair` holds the matched vertices in the order the structure runs (its body
on their right). :func:`layout` places, in each state, every joint line's envelope pin and
every segment's axis (:mod:`.segments`) with the joint units' top sides following Eq. 9,
and scales the target up just enough for every segment to deploy: a segment needs an ideal
unit count N >= ``MIN_IDEAL_COUNT`` (:mod:`.parallel_units`), which in particular makes
every source edge shorter than its target edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import Code, Problem, TopologyError
from ..model.geometry import Curve
from .joint_units import solve_joint_units, trapezoid_frame
from .parallel_units import MIN_IDEAL_COUNT, ideal_count
from .segments import SegmentAxes, edge_frames, pin_offsets, solve_axes

__all__ = ["MatchedPair", "SegmentLayout", "layout", "needed_scale", "MAX_SCALE"]

#: Largest automatic scaling of the target.
MAX_SCALE = 100.0


@dataclass(frozen=True, slots=True)
class MatchedPair:
    """Matched vertices in the order the structure runs (its body on their right).

    Attributes
    ----------
    source, target : ndarray, shape (K, 2)
        A loop side (an open chain cut from a closed curve) repeats its first vertex.
    closed, source_loop, target_loop : bool
    target_centre : ndarray, shape (2,)
        The point the target is scaled about (the centre of the user's target's bounding box).
    """

    source: np.ndarray
    target: np.ndarray
    closed: bool
    source_loop: bool
    target_loop: bool
    target_centre: np.ndarray

    def reversed(self) -> "MatchedPair":
        if self.closed:
            s = np.roll(self.source[::-1], 1, axis=0)
            t = np.roll(self.target[::-1], 1, axis=0)
        else:
            s, t = self.source[::-1], self.target[::-1]
        return MatchedPair(s.copy(), t.copy(), self.closed, self.source_loop,
                           self.target_loop, self.target_centre)

    @property
    def n_segments(self) -> int:
        return len(self.source) if self.closed else len(self.source) - 1

    def next_vertex(self, j):
        return (np.asarray(j) + 1) % len(self.source) if self.closed else np.asarray(j) + 1

    def curve(self, points, loop) -> Curve:
        if self.closed or loop:
            return Curve(points[:-1] if loop else points, closed=True)
        return Curve(points, closed=False)

    def scale_about_centre(self, points: np.ndarray, scale: float) -> np.ndarray:
        return self.target_centre + scale * (np.asarray(points) - self.target_centre)

    def scaled_target(self, scale: float) -> np.ndarray:
        return self.scale_about_centre(self.target, scale)

    def edge_name(self, j: int) -> str:
        return f"edge {j} (matched vertex {j} to {int(self.next_vertex(j))})"

    @property
    def shortest_source_edge(self) -> float:
        q = np.roll(self.source, -1, axis=0) if self.closed else self.source[1:]
        return float(np.linalg.norm(q - self.source[: len(q)], axis=1).min())


@dataclass(frozen=True, slots=True)
class SegmentLayout:
    """Both states: the target scale, and per state (t = 0, t = 1) the frames, the joint
    lines' envelope pins P (K, 2) and the segment axes."""

    scale: float
    frames: tuple          # Frames at t = 0 and t = 1
    pins: tuple            # joint-line envelope pins P at t = 0 and t = 1, each (K, 2)
    axes: tuple            # SegmentAxes at t = 0 and t = 1


def _source_state(match: MatchedPair, e_f: np.ndarray, e_l: np.ndarray):
    frames = edge_frames(match.source, closed=match.closed, loop=match.source_loop)
    s = pin_offsets(frames, e_f, e_l, closed=match.closed, loop=match.source_loop)
    pins = match.source + s[:, None] * frames.b
    axes = solve_axes(frames, pins, lambda a, b: (e_f, e_l), closed=match.closed)
    return frames, pins, axes


def _target_state(match: MatchedPair, u0, u1, e_f, e_l, axes0: SegmentAxes, scale: float):
    """State t = 1 with the target scaled by ``scale``: the top sides follow Eq. 9."""
    pts = match.scaled_target(scale)
    frames = edge_frames(pts, closed=match.closed, loop=match.target_loop)
    th0_f, th0_l = axes0.theta_first, axes0.theta_last

    def top_sides(th_f, th_l):
        return (solve_joint_units(u0, u1, e_f, th0_f, th_f).e1,
                solve_joint_units(u0, u1, e_l, th0_l, th_l).e1)

    j = np.arange(match.n_segments)
    _, _, th1_f = trapezoid_frame(frames.b[j], frames.n)
    _, _, th1_l = trapezoid_frame(frames.n, frames.b[match.next_vertex(j)])
    s = pin_offsets(frames, *top_sides(th1_f, th1_l), closed=match.closed,
                    loop=match.target_loop)
    pins = pts + s[:, None] * frames.b
    return frames, pins, solve_axes(frames, pins, top_sides, closed=match.closed)


def _units_that_fit(match, u0, u1, e_f, e_l, axes0, scale) -> np.ndarray:
    axes1 = _target_state(match, u0, u1, e_f, e_l, axes0, scale)[2]
    n = ideal_count(axes0.span, axes1.span, u0, u1)
    return np.where(np.isfinite(n), n, 0.0)


def layout(match: MatchedPair, u0, u1, e_f, e_l, *, scale_target: bool) -> SegmentLayout:
    """Both states, with the target scaled up just enough for every segment to deploy."""
    f0, p0, axes0 = _source_state(match, e_f, e_l)
    short = np.flatnonzero(axes0.span <= 0)
    if short.size:
        j = int(short[0])
        raise TopologyError(Problem(
            match.edge_name(j),
            f"the source edge ({f0.lengths[j]:.4g} mm) is {-axes0.span[j]:.3g} mm too short "
            f"for the joint units at its ends (u0 = {u0:.4g} mm, e0 up to "
            f"{max(e_f[j], e_l[j]):.4g} mm); lower u0 and e0", Code.SOURCE_EDGE))
    n1 = _units_that_fit(match, u0, u1, e_f, e_l, axes0, 1.0)
    scale = 1.0
    if np.any(n1 < MIN_IDEAL_COUNT):
        j = int(np.argmin(n1))
        scale = needed_scale(match, u0, u1, e_f, e_l, axes0)
        if not scale_target:
            raise TopologyError(Problem(
                match.edge_name(j),
                f"the target edge is too short to deploy from the source edge ({n1[j]:.3g} "
                f"parallel units fit, at least {MIN_IDEAL_COUNT} are needed); scale the "
                f"target up by {scale:.4g}", Code.TARGET_EDGE))
    f1, p1, axes1 = _target_state(match, u0, u1, e_f, e_l, axes0, scale)
    return SegmentLayout(scale, (f0, f1), (p0, p1), (axes0, axes1))


def needed_scale(match, u0, u1, e_f, e_l, axes0) -> float:
    """Smallest target scale >= 1 with N >= MIN_IDEAL_COUNT on every segment (bisection)."""
    def fits(scale):
        return bool(np.all(_units_that_fit(match, u0, u1, e_f, e_l, axes0, scale)
                           >= MIN_IDEAL_COUNT))

    lo, hi = 1.0, 2.0
    while not fits(hi):
        lo, hi = hi, 2 * hi
        if hi > MAX_SCALE:
            n = _units_that_fit(match, u0, u1, e_f, e_l, axes0, MAX_SCALE)
            j = int(np.argmin(n))
            raise TopologyError(Problem(
                match.edge_name(j),
                f"even with the target scaled by {MAX_SCALE:g} its edge is too short to "
                "deploy from the source edge", Code.TARGET_EDGE))
    while hi - lo > 1e-7 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    return hi


