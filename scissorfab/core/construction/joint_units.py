"""Symmetric joint units (paper §5.2.1, Eqs. 8-9 with docs/paper-notes.md §2-4).

A joint unit's four pins form an isosceles trapezoid whose legs are its two unit lines
(length u each) and whose top side e joins the two envelope pins p1l and p2r. In the
trapezoid's own frame (x along the top side, y along the symmetry axis towards the body,
origin at the middle of the top side) the pins are::

    p1l = (-e/2, 0)               p2r = (e/2, 0)
    p2l = (-e/2 + u s, u c)       p1r = (e/2 - u s, u c)      s, c = sin, cos(theta/2)
    o   = (0, z)

theta is the signed angle between the two unit lines; theta > 0 when they converge on the
body side (a convex corner on the body's side), theta < 0 at a reflex corner
(docs/paper-notes.md §4).
The arm chord d = |p1l p1r| (Eq. 8) is the same in both states, which gives e at t = 1
(Eq. 9 as corrected in docs/paper-notes.md §2). The revolute joint lies on the symmetry axis in both
states (that makes b1l = b2r and b1r = b2l) and at the same place on the rigid arm; see
:func:`solve_joint_units` for how the four equations are solved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.geometry import cross2, perp

__all__ = ["JointSolution", "REASONS", "solve_joint_units", "joint_health", "joint_unit_pins",
           "trapezoid_frame"]


@dataclass(frozen=True, slots=True)
class JointSolution:
    """Dimensions of J symmetric joint units in both states.

    Attributes
    ----------
    e0, e1 : ndarray, shape (J,)
        Top side |p1l p2r| at t = 0 and t = 1 (mm).
    z0, z1 : ndarray, shape (J,)
        Depth of the revolute joint below the top side's midpoint, along the axis (mm).
    d : ndarray, shape (J,)
        Arm chord |p1l p1r| = |p2l p2r| (Eq. 8, mm).
    ok : ndarray of bool, shape (J,)
        The unit exists and keeps its handedness between the two states.
    failed : ndarray of bool, shape (J, 4)
        Which condition fails, in the order of ``REASONS`` (see :meth:`why`).
    """

    e0: np.ndarray
    e1: np.ndarray
    z0: np.ndarray
    z1: np.ndarray
    d: np.ndarray
    ok: np.ndarray
    failed: np.ndarray

    def why(self, j: int) -> str:
        """Why unit ``j`` does not exist ("" when it does)."""
        hit = np.flatnonzero(self.failed[j])
        return REASONS[int(hit[0])] if hit.size else ""


REASONS = ("the arm chord is shorter than the unit line at t = 1 (Eq. 9 has no real root)",
           "the top side would vanish at t = 1",
           "no revolute joint keeps both arms rigid",
           "the revolute joint would flip the unit between the two states")


def _handedness(e, u, theta, z):
    """cross(p1l - o, p2l - o) / u: its sign must not change between the states."""
    return z * np.sin(theta / 2) - 0.5 * e * np.cos(theta / 2)


def solve_joint_units(u0, u1, e0, theta0, theta1) -> JointSolution:
    """Solve Eqs. 8-9 and the revolute joint of every joint unit, vectorised.

    Parameters
    ----------
    u0, u1 : float or ndarray, shape (J,)
        Unit-line length at t = 0 and t = 1.
    e0 : float or ndarray, shape (J,)
        Top side at t = 0.
    theta0, theta1 : ndarray, shape (J,)
        Signed angle between the two unit lines at t = 0 and t = 1, in (-pi, pi).

    Notes
    -----
    The paper's four equations (b1l = b2r at t = 0 and t = 1, b1l and b1r the same in both
    states) are distances, so they have two roots (§5.2.1 keeps the one nearer the
    trapezoid's centre). One of them is the arm's mirror image: congruent, but no rigid
    motion reaches it, so a structure built with it does not deploy into its constructed
    state; and near a straight arm the two roots merge and a quadratic loses half its
    digits. So we solve in the arm's own frame (origin p1l, x along the chord to p1r):
    rigidity is the same joint position there in both states, and symmetry puts the
    joint on the trapezoid's axis in each state, which is a line in that frame. The joint
    is where the two lines cross: one linear solve giving the root of the four equations
    that keeps the arm's bend. ``tests/test_topology.py`` checks the four equations.
    """
    theta0 = np.asarray(theta0, dtype=float)
    theta1 = np.asarray(theta1, dtype=float)
    shape = np.broadcast(theta0, theta1, np.asarray(u0), np.asarray(u1), np.asarray(e0)).shape
    u0, u1, e0, theta0, theta1 = (np.broadcast_to(np.asarray(v, dtype=float), shape)
                                  for v in (u0, u1, e0, theta0, theta1))
    s0, c0 = np.sin(theta0 / 2), np.cos(theta0 / 2)
    s1, c1 = np.sin(theta1 / 2), np.cos(theta1 / 2)
    d2 = (u0 * c0) ** 2 + (e0 - u0 * s0) ** 2                       # Eq. 8
    under = d2 - (u1 * c1) ** 2
    real = under >= 0
    e1 = np.sqrt(np.where(real, under, 0.0)) + u1 * s1              # Eq. 9 (docs/paper-notes.md §2)
    d = np.sqrt(d2)

    def axis_in_chord_frame(e, u, s, c):
        # Chord p1l -> p1r in the trapezoid frame, and the axis x = 0 seen from p1l.
        cx, cy = (e - u * s) / d, (u * c) / d
        # A point (x, y) relative to p1l = (-e/2, 0) has chord coordinates
        # (x cx + y cy, -x cy + y cx).
        origin = np.stack([0.5 * e * cx, -0.5 * e * cy], axis=-1)
        direction = np.stack([cy, cx], axis=-1)
        return origin, direction

    a0, m0 = axis_in_chord_frame(e0, u0, s0, c0)
    a1, m1 = axis_in_chord_frame(e1, u1, s1, c1)
    # a0 + z0 m0 = a1 + z1 m1
    det = -cross2(m0, m1)
    rhs = a1 - a0
    solvable = np.abs(det) > 1e-12
    det_safe = np.where(solvable, det, 1.0)
    z0 = cross2(rhs, -m1) / det_safe
    z1 = cross2(m0, rhs) / det_safe
    hand0 = _handedness(e0, u0, theta0, z0)
    hand1 = _handedness(e1, u1, theta1, z1)
    keeps = (hand0 * hand1 > 0)
    positive = (e1 > 0) & (e0 > 0)
    ok = real & positive & solvable & keeps
    return JointSolution(e0=np.array(e0), e1=e1, z0=np.where(solvable, z0, 0.0),
                         z1=np.where(solvable, z1, 0.0), d=d, ok=ok,
                         failed=np.stack([~real, ~positive, ~solvable, ~keeps], axis=-1))


def joint_health(sol: JointSolution, u0, u1, theta0, theta1) -> np.ndarray:
    """How far each unit stays from locking: min over both states of |sin| of the angle
    between the beams o-p1l and o-p2l (the right beams mirror them); 0 where not ``ok``.

    A unit locks when these beams meet (paper §3.1); near 0 the least-squares deployment
    of a closed structure can snap a nearly aligned unit through.
    """
    out = []
    for e, u, theta, z in ((sol.e0, u0, theta0, sol.z0), (sol.e1, u1, theta1, sol.z1)):
        e, u, theta, z = np.broadcast_arrays(np.asarray(e, float), np.asarray(u, float),
                                             np.asarray(theta, float), np.asarray(z, float))
        s, c = np.sin(theta / 2), np.cos(theta / 2)
        ax, ay = -e / 2, -z                       # p1l - o
        bx, by = -e / 2 + u * s, u * c - z        # p2l - o
        cross = np.abs(ax * by - ay * bx)
        out.append(cross / np.maximum(np.hypot(ax, ay) * np.hypot(bx, by), 1e-300))
    return np.where(sol.ok, np.minimum(out[0], out[1]), 0.0)


def trapezoid_frame(left_dir: np.ndarray, right_dir: np.ndarray):
    """Frame of a symmetric unit from the directions of its two unit lines.

    Parameters
    ----------
    left_dir, right_dir : ndarray, shape (..., 2)
        Unit vectors from the envelope pin of each unit line towards its body-side pin.

    Returns
    -------
    t_hat, m_hat : ndarray, shape (..., 2)
        Along the top side (from p1l to p2r) and along the axis (towards the body).
    theta : ndarray, shape (...)
        Signed angle between the unit lines (positive when they converge on the body side).

    Notes
    -----
    The structure's body lies on the right of the direction of travel, so the top side
    runs along the axis turned by +90 degrees.
    """
    m = left_dir + right_dir
    m = m / np.linalg.norm(m, axis=-1, keepdims=True)
    t = perp(m)
    half = np.arctan2(np.einsum("...i,...i", left_dir, t), np.einsum("...i,...i", left_dir, m))
    return t, m, 2 * half


def joint_unit_pins(top_left, t_hat, m_hat, e, u, theta, z) -> np.ndarray:
    """World pins of J symmetric units in one state; shape (J, 2, 3, 2) (A1, A2 x l, o, r).

    Parameters
    ----------
    top_left : ndarray, shape (J, 2)
        p1l, the unit's first envelope pin.
    t_hat, m_hat : ndarray, shape (J, 2)
        Frame from :func:`trapezoid_frame`.
    e, u, theta, z : ndarray, shape (J,)
    """
    s, c = np.sin(theta / 2), np.cos(theta / 2)
    mid = top_left + (e / 2)[:, None] * t_hat

    def at(x, y):
        return mid + x[:, None] * t_hat + y[:, None] * m_hat

    zero = np.zeros_like(e)
    p1l = at(-e / 2, zero)
    p2r = at(e / 2, zero)
    p2l = at(-e / 2 + u * s, u * c)
    p1r = at(e / 2 - u * s, u * c)
    o = at(zero, z)
    a1 = np.stack([p1l, o, p1r], axis=1)
    a2 = np.stack([p2l, o, p2r], axis=1)
    return np.stack([a1, a2], axis=1)
