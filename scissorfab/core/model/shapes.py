"""Built-in shapes for design files: circles, polygons, stars, lines, arcs. numpy only.

Every shape is centred on ``center`` (default the origin; for an arc, the centre of its
circle). Closed shapes run counter-clockwise and start at the angle ``rotation``
(radians from the +x axis; default pi/2, the top), so a star or a triangle points up.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import DesignError, Problem
from .geometry import Curve

__all__ = ["circle", "ellipse", "regular_polygon", "star", "rectangle", "line", "arc",
           "transform_points"]

_UP = math.pi / 2


def _refused(key: str, rule: str) -> DesignError:
    """The error of one parameter that breaks ``rule``."""
    problem = Problem(key, rule)
    return DesignError(str(problem), [problem])


def _positive(name: str, value) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.floating))
            or not math.isfinite(value) or value <= 0):
        raise _refused(name, f"must be a positive number, got {value!r}")
    return float(value)


def _count(name: str, value, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise _refused(name, f"must be a whole number of at least {least}, got {value!r}")
    return int(value)


def _angle(name: str, value) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.floating))
            or not math.isfinite(value)):
        raise _refused(name, f"must be a finite angle in radians, got {value!r}")
    return float(value)


def _center(value) -> np.ndarray:
    c = np.asarray(value, dtype=float)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise _refused("center", f"must be [x, y], two finite numbers, got {value!r}")
    return c


def _on_ellipse(rx: float, ry: float, angles: np.ndarray) -> np.ndarray:
    return np.stack([rx * np.cos(angles), ry * np.sin(angles)], axis=1)


def ellipse(rx: float, ry: float, *, n: int = 12, rotation: float = _UP,
            center=(0.0, 0.0)) -> Curve:
    """An ellipse's inscribed polygon: ``n`` vertices at equal parameter steps.

    Parameters
    ----------
    rx, ry : float
        Semi-axes along x and y (mm).
    n : int
        Number of vertices (at least 3).
    rotation : float
        Parameter angle of the first vertex (radians from +x).
    center : array_like, shape (2,)
        Centre (mm).

    Returns
    -------
    Curve
        Closed, counter-clockwise, points of shape (n, 2).
    """
    rx, ry = _positive("rx", rx), _positive("ry", ry)
    n = _count("vertices", n, 3)
    a = _angle("rotation", rotation) + 2 * np.pi * np.arange(n) / n
    return Curve(_on_ellipse(rx, ry, a) + _center(center), True)


def circle(radius: float, *, n: int = 12, rotation: float = _UP,
           center=(0.0, 0.0)) -> Curve:
    """A circle's inscribed regular polygon with ``n`` vertices (closed, counter-clockwise)."""
    radius = _positive("radius", radius)
    return ellipse(radius, radius, n=n, rotation=rotation, center=center)


def regular_polygon(n: int, radius: float, *, rotation: float = _UP,
                    center=(0.0, 0.0)) -> Curve:
    """A regular polygon with ``n`` vertices on a circle of ``radius`` (circumradius, mm)."""
    n = _count("vertices", n, 3)
    return circle(radius, n=n, rotation=rotation, center=center)


def star(points: int, outer: float, inner: float, *, rotation: float = _UP,
         center=(0.0, 0.0)) -> Curve:
    """A star with ``points`` tips on radius ``outer`` and notches on radius ``inner``.

    Returns
    -------
    Curve
        Closed, counter-clockwise, ``2 * points`` vertices alternating tip and notch,
        starting with the tip at angle ``rotation``.
    """
    points = _count("tips", points, 3)
    outer, inner = _positive("outer", outer), _positive("inner", inner)
    if inner >= outer:
        raise _refused("inner", f"must be smaller than outer ({outer:g}), got {inner:g}")
    a = _angle("rotation", rotation) + np.pi * np.arange(2 * points) / points
    r = np.where(np.arange(2 * points) % 2 == 0, outer, inner)
    pts = r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
    return Curve(pts + _center(center), True)


def rectangle(width: float, height: float, *, center=(0.0, 0.0)) -> Curve:
    """An axis-aligned rectangle, counter-clockwise from its bottom-left corner."""
    w, h = _positive("width", width) / 2, _positive("height", height) / 2
    return Curve(np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) + _center(center), True)


def line(length: float, *, n: int = 8, center=(0.0, 0.0)) -> Curve:
    """An open straight line along +x through ``center`` (its midpoint), with ``n``
    evenly spaced vertices."""
    half = _positive("length", length) / 2
    n = _count("vertices", n, 2)
    x = np.linspace(-half, half, n)
    return Curve(np.stack([x, np.zeros(n)], axis=1) + _center(center), False)


def arc(radius: float, angle: float, *, n: int = 8, rotation: float = 0.0,
        center=(0.0, 0.0)) -> Curve:
    """An open circular arc about the origin.

    Parameters
    ----------
    radius : float
        Radius (mm).
    angle : float
        Sweep in radians, 0 < |angle| < 2 pi; positive runs counter-clockwise.
    n : int
        Number of vertices (at least 2), evenly spaced along the arc, both ends included.
    rotation : float
        Angle of the first vertex (radians from +x).
    center : array_like, shape (2,)
        Centre of the arc's circle (mm).
    """
    radius = _positive("radius", radius)
    angle = _angle("angle", angle)
    if not 0 < abs(angle) < 2 * np.pi:
        raise _refused("angle", f"an arc sweeps more than 0 and less than 2 pi radians "
                                f"(use a circle for a full turn), got {angle:g}")
    n = _count("vertices", n, 2)
    a = _angle("rotation", rotation) + np.linspace(0.0, angle, n)
    return Curve(_on_ellipse(radius, radius, a) + _center(center), False)


def transform_points(points: np.ndarray, *, scale: float = 1.0, rotate: float = 0.0,
                     offset=(0.0, 0.0)) -> np.ndarray:
    """Scale about the origin, then rotate about it (radians, counter-clockwise), then shift.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
    scale : float
    rotate : float
    offset : array_like, shape (2,)

    Returns
    -------
    ndarray, shape (n, 2)
    """
    c, s = math.cos(rotate), math.sin(rotate)
    m = scale * np.array([[c, -s], [s, c]])
    return np.asarray(points, dtype=float) @ m.T + np.asarray(offset, dtype=float)
