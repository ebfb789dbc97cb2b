"""Reference structures with known motion: Hoberman rings, lazy tongs, single units.

They serve as golden cases for tests and benchmarks, since their motion has closed forms.
"""

from __future__ import annotations

import numpy as np

from ...errors import Code, Problem, StructureError
from .assembly import assemble
from .geometry import cross2
from .structure import ScissorUnit, Structure

__all__ = ["hoberman_pins", "hoberman_ring", "lazy_tong_pins", "lazy_tong", "unit_structure"]


def _e(angle) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def hoberman_pins(n: int, beam: float, joint_radius: float) -> np.ndarray:
    """Pins of a ring of ``n`` angulated (isogonal and symmetric) units; shape (n, 2, 3, 2).

    Unit k has its left unit line on the ray at 2 pi k / n and its revolute joint at
    ``joint_radius`` on the bisecting ray. Both beams of every arm have length ``beam``;
    the pin radii R solve R^2 - 2 R_o cos(pi/n) R + R_o^2 - beam^2 = 0. The arm chord is
    2 beam cos(pi/n) whatever R_o is, so the family is an exact mechanism.
    """
    h = np.pi / n
    disc = beam ** 2 - (joint_radius * np.sin(h)) ** 2
    r_in = joint_radius * np.cos(h) - np.sqrt(max(disc, 0.0))
    if disc <= 0 or r_in <= 0:
        raise StructureError(Problem(
            "joint_radius", "no ring of these arms has its joint there", Code.VALUE))
    r_out = joint_radius * np.cos(h) + np.sqrt(disc)
    th = 2 * h * np.arange(n)
    th1 = th + 2 * h
    o = joint_radius * _e(th + h)
    a1 = np.stack([r_out * _e(th), o, r_in * _e(th1)], axis=1)
    a2 = np.stack([r_in * _e(th), o, r_out * _e(th1)], axis=1)
    return np.stack([a1, a2], axis=1)


def hoberman_ring(n: int = 12, *, beam: float = 30.0, radii=(40.0, 100.0),
                  straight: bool = False) -> Structure:
    """A closed ring of ``n`` units deploying between joint radii ``radii``.

    With ``straight=True`` every arm keeps its l and r pins but its joint moves to where
    the straight arms cross: no longer isogonal, the ring cannot stay closed in between.
    """
    p0 = hoberman_pins(n, beam, radii[0])
    p1 = hoberman_pins(n, beam, radii[1])
    if straight:
        p0 = p0.copy()
        l1, r1, l2, r2 = p0[:, 0, 0], p0[:, 0, 2], p0[:, 1, 0], p0[:, 1, 2]
        d1, d2 = r1 - l1, r2 - l2
        s = cross2(l2 - l1, d2) / cross2(d1, d2)
        p0[:, :, 1] = (l1 + s[:, None] * d1)[:, None, :]
    return assemble([p0], closed=True, anchor_t1=[p1[0, 0, 0], p1[0, 1, 0]])


def lazy_tong_pins(n: int, half: float, u: float) -> np.ndarray:
    """Closed form of an open lazy tong with straight arms of half-length ``half``.

    Unit i spans x from 2 i h to 2 (i + 1) h with h = sqrt(half^2 - u^2 / 4), its unit
    lines vertical and of length ``u``, its left unit line centred on the origin for i = 0.
    Returns shape (n, 2, 3, 2).
    """
    if not 0 < u < 2 * half:
        raise StructureError(Problem(
            "u", "a lazy tong's unit line must lie between 0 and 2 * half", Code.VALUE))
    h = np.sqrt(half ** 2 - u ** 2 / 4)
    x0 = 2 * h * np.arange(n)
    y = np.full(n, u / 2)
    a1 = np.stack([np.stack([x0, y], -1), np.stack([x0 + h, 0 * y], -1),
                   np.stack([x0 + 2 * h, -y], -1)], axis=1)
    a2 = np.stack([np.stack([x0, -y], -1), np.stack([x0 + h, 0 * y], -1),
                   np.stack([x0 + 2 * h, y], -1)], axis=1)
    return np.stack([a1, a2], axis=1)


def lazy_tong(n: int = 6, *, half: float = 30.0, lines=(40.0, 20.0)) -> Structure:
    """An open lazy tong whose anchor line shrinks from ``lines[0]`` to ``lines[1]``."""
    p0 = lazy_tong_pins(n, half, lines[0])
    p1 = lazy_tong_pins(n, half, lines[1])
    return assemble([p0], closed=False, anchor_t1=[p1[0, 0, 0], p1[0, 1, 0]])


def unit_structure(unit: ScissorUnit, *, left_line: float) -> Structure:
    """A one-unit structure driven by its left unit line to length ``left_line`` at t = 1.

    The anchor line keeps its midpoint and direction, so the unit only opens or closes.
    """
    pins = np.stack([unit.a1.pins, unit.a2.pins])[None]
    a, b = unit.a1.l, unit.a2.l
    m, d = (a + b) / 2, (b - a) / np.hypot(*(b - a))
    t1 = [m - d * left_line / 2, m + d * left_line / 2]
    return assemble([pins], closed=False, anchor_t1=t1)
