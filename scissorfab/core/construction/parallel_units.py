"""Parallel units along an edge (paper §5.2.2, Eq. 10 in the form of docs/paper-notes.md §5).

Between the two joint units of a segment the unit lines are perpendicular to the segment's
axis in both states. n straight units span the axis: a transition unit with half-beams a
(left) and b (right), n - 2 units with half-beams b, and a mirrored transition (b, a).
Measuring phi from the unit line, in each state t:

    u^t = 2 a cos(phi^t)                                 (the lines at both ends)
    L^t = 2 a sin(phi^t) + 2 (n - 1) b sin(phi^t)        (the span)

Four equations in (a, b, phi^0, phi^1). Their solution has ``a`` equal to the half-beam of
the ideal chain of N = sqrt((L1^2 - L0^2) / (u0^2 - u1^2)) equal units (the paper's n*
before rounding) and b = a (N - 1) / (n - 1); every unit is a parallel unit (b1l b2r =
b1r b2l) with straight arms, so its two unit lines stay parallel while it deploys.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MIN_IDEAL_COUNT", "ParallelSolution", "ideal_count", "choose_count",
           "solve_parallel", "parallel_pins"]

#: Least ideal count N a segment may have: with n = 2 units, b = (N - 1) a >= a / 2.
MIN_IDEAL_COUNT = 1.5


@dataclass(frozen=True, slots=True)
class ParallelSolution:
    """Eq. 10 solved for every segment.

    Attributes
    ----------
    ideal : ndarray, shape (m,)
        N, the real number of equal units that would span the segment exactly.
    count : ndarray of int, shape (m,)
        n, the number of parallel units used (at least 2).
    a, b : ndarray, shape (m,)
        Half-beams of the transition units' outer and inner beams (mm).
    phi0, phi1 : ndarray, shape (m,)
        Beam angle from the unit line at t = 0 and t = 1.
    """

    ideal: np.ndarray
    count: np.ndarray
    a: np.ndarray
    b: np.ndarray
    phi0: np.ndarray
    phi1: np.ndarray


def ideal_count(span0, span1, u0, u1) -> np.ndarray:
    """N = sqrt((L1^2 - L0^2) / (u0^2 - u1^2)); NaN where L1 <= L0 (the §5.2 n* unrounded)."""
    span0, span1 = np.asarray(span0, float), np.asarray(span1, float)
    num = span1 ** 2 - span0 ** 2
    # Both spans must be positive: a negative L1 (joint units overlapping on a short target
    # edge) would otherwise pass through its square.
    ok = (num > 0) & (span0 > 0) & (span1 > 0)
    return np.where(ok, np.sqrt(np.where(ok, num, 1.0) / (u0 ** 2 - u1 ** 2)), np.nan)


def choose_count(ideal) -> np.ndarray:
    """n from N: of floor(N) and ceil(N), the one that shifts the middle pins least.

    The paper rounds up (n* = ceil N). With n units the middle unit lines differ from the
    end lines by a factor (N - 1) / (n - 1), which moves the middle envelope pins sideways
    by (u / 2) |n - N| / (n - 1); the nearer count keeps them closer to the edge.
    """
    ideal = np.asarray(ideal, float)
    lo = np.maximum(np.floor(ideal), 2.0)
    hi = np.maximum(np.ceil(ideal), 2.0)
    shift_lo = np.abs(lo - ideal) / (lo - 1)
    shift_hi = np.abs(hi - ideal) / (hi - 1)
    return np.where(shift_lo <= shift_hi, lo, hi).astype(np.int64)


def solve_parallel(span0, span1, u0, u1, count=None) -> ParallelSolution:
    """Solve the four equations of Eq. 10 (docs/paper-notes.md §5) for every segment, vectorised.

    Parameters
    ----------
    span0, span1 : ndarray, shape (m,)
        Distance between the two end unit lines at t = 0 and t = 1 (mm).
    u0, u1 : float
        Length of those end lines at t = 0 and t = 1, u0 > u1.
    count : ndarray of int, shape (m,), optional
        Units per segment; by default :func:`choose_count` of the ideal count.
    """
    span0, span1 = np.asarray(span0, float), np.asarray(span1, float)
    n_ideal = ideal_count(span0, span1, u0, u1)
    n = choose_count(n_ideal) if count is None else np.asarray(count, dtype=np.int64)
    # From the ratio of the span equations: 4 a^2 (L1^2 - L0^2) = L1^2 u0^2 - L0^2 u1^2.
    a = 0.5 * np.sqrt((span1 ** 2 * u0 ** 2 - span0 ** 2 * u1 ** 2) / (span1 ** 2 - span0 ** 2))
    b = a * (n_ideal - 1) / (n - 1)
    phi0 = np.arccos(np.clip(u0 / (2 * a), -1.0, 1.0))
    phi1 = np.arccos(np.clip(u1 / (2 * a), -1.0, 1.0))
    return ParallelSolution(ideal=n_ideal, count=n, a=a, b=b, phi0=phi0, phi1=phi1)


def parallel_pins(top_left, d_hat, n_hat, *, a: float, b: float, phi: float,
                  count: int) -> np.ndarray:
    """Pins of one segment's parallel units in one state; shape (count, 2, 3, 2).

    Parameters
    ----------
    top_left : ndarray, shape (2,)
        Envelope pin of the first unit line (where the first joint unit ends).
    d_hat, n_hat : ndarray, shape (2,)
        Unit vectors along the axis and towards the body side.
    a, b, phi : float
        Eq. 10 solution in this state.
    count : int
        Number of units n >= 2.
    """
    left = np.full(count, b)
    right = np.full(count, b)
    left[0] = a
    right[-1] = a
    # Unit-line k sits at x_k; its half-length is the half-beam of the units meeting there.
    half = np.concatenate([[a], right[:-1], [a]])
    x = np.concatenate([[0.0], np.cumsum((left + right) * np.sin(phi))])
    centre = np.asarray(top_left) + half[0] * np.cos(phi) * np.asarray(n_hat)
    line = centre[None] + x[:, None] * d_hat[None]
    top = line - (half * np.cos(phi))[:, None] * n_hat[None]
    bottom = line + (half * np.cos(phi))[:, None] * n_hat[None]
    o = centre[None] + (x[:-1] + left * np.sin(phi))[:, None] * d_hat[None]
    a1 = np.stack([top[:-1], o, bottom[1:]], axis=1)
    a2 = np.stack([bottom[:-1], o, top[1:]], axis=1)
    return np.stack([a1, a2], axis=1)
