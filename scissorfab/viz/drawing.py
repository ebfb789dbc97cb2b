"""SVG text of scissor structures: pure string generation, no file I/O.

World coordinates are millimetres with y up; SVG pixels have y down, so every drawing
goes through a :class:`View`. Arms are drawn as the polyline l–o–r, the bottom layer
(A2) first so that the top layer (A1) covers it, as on the real object (paper §7).
"""

from __future__ import annotations

from dataclasses import dataclass
from html import escape
from typing import TYPE_CHECKING

import numpy as np

from ..errors import Code, Problem, StructureError
from ..core.model.geometry import Curve, rotation
from ..core.model.tolerance import TOL

if TYPE_CHECKING:
    from ..core.model.structure import Structure

__all__ = [
    "arm_entries",
    "Style",
    "STYLE",
    "View",
    "structure_bounds",
    "interpolated_pins",
    "path_data",
    "structure_group",
    "legend_group",
    "svg_document",
    "structure_svg",
]


@dataclass(frozen=True, slots=True)
class Style:
    """Colours (Okabe-Ito, safe for colour-blind readers) and pixel sizes of a drawing."""

    a1: str = "#0072b2"
    a2: str = "#d55e00"
    source: str = "#6f6f6f"
    target: str = "#009e73"
    anchor: str = "#222222"
    halo: str = "#f0e442"
    pin_fill: str = "#ffffff"
    pin_stroke: str = "#333333"
    arm_width: float = 2.6
    pin_radius: float = 2.2
    curve_width: float = 1.4
    font: str = "Helvetica, Arial, sans-serif"

    def layer_colour(self, side: int) -> str:
        """Colour of an arm of layer ``side`` (1 = A1 = top, 2 = A2 = bottom)."""
        return self.a1 if side == 1 else self.a2


STYLE = Style()


@dataclass(frozen=True, slots=True)
class View:
    """Maps world points (mm, y up) onto SVG pixels (y down).

    Attributes
    ----------
    scale : float
        Pixels per millimetre.
    origin : ndarray, shape (2,)
        World point drawn at ``corner``: the top-left of the world box.
    corner : ndarray, shape (2,)
        Pixel position of ``origin``.
    """

    scale: float
    origin: np.ndarray
    corner: np.ndarray

    @classmethod
    def fit(cls, lo, hi, *, box, margin: float = 0.0) -> "View":
        """Largest uniform view of world box ``lo``–``hi`` centred in pixel ``box``.

        ``box`` is (left, top, width, height) in pixels; ``margin`` pixels stay empty on
        every side.
        """
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        left, top, width, height = (float(v) for v in box)
        size = np.maximum(hi - lo, TOL.length)
        room = np.maximum(np.array([width, height]) - 2 * margin, 1.0)
        scale = float(np.min(room / size))
        used = size * scale
        corner = np.array([left + (width - used[0]) / 2, top + (height - used[1]) / 2])
        return cls(scale, np.array([lo[0], hi[1]]), corner)

    def __call__(self, points) -> np.ndarray:
        """Pixel positions of world ``points`` of shape (..., 2)."""
        p = np.asarray(points, float) - self.origin
        return self.corner + self.scale * np.stack([p[..., 0], -p[..., 1]], axis=-1)


def structure_bounds(structure: Structure, poses=(), *, curves: bool = True):
    """World box ``(lo, hi)`` holding every pose in ``poses`` (each (A, 3, 2)) and the curves.

    With no pose, the t = 0 pins are used.
    """
    sets = [np.asarray(p, float).reshape(-1, 2) for p in poses if p is not None]
    if not sets:
        sets = [structure.pin_positions]
    if curves:
        sets += [c.points for c in (structure.source, structure.target) if c is not None]
    allp = np.concatenate(sets)
    return allp.min(axis=0), allp.max(axis=0)


def interpolated_pins(deployment, pins: np.ndarray, t: float):
    """Pins (A, 3, 2) at time ``t``, interpolating rotations and offsets between samples.

    Linear interpolation of the angle and offset of a rigid arm keeps it rigid. Returns
    None when ``t`` lies outside the simulated times (for example after a lock).
    """
    times = np.asarray(deployment.times, float)
    if times.size == 0:
        return None
    # the simulator resolves no time step finer than this
    slack = TOL.min_time_step
    if t < times[0] - slack or t > times[-1] + slack:
        return None
    if times.size == 1:
        angle, offset = deployment.angles[0], deployment.offsets[0]
    else:
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2))
        w = float(np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        angle = (1 - w) * deployment.angles[k] + w * deployment.angles[k + 1]
        offset = (1 - w) * deployment.offsets[k] + w * deployment.offsets[k + 1]
    return np.einsum("aij,apj->api", rotation(angle), pins) + offset[:, None]


def _num(v: float) -> str:
    return f"{v:.2f}".rstrip("0").rstrip(".") if np.isfinite(v) else "0"


def path_data(pixels: np.ndarray, *, closed: bool = False) -> str:
    """SVG path ``d`` of the polyline through ``pixels`` (n, 2)."""
    pts = " L".join(f"{_num(x)} {_num(y)}" for x, y in np.asarray(pixels, float))
    return f"M{pts}{' Z' if closed else ''}"


def _curve_element(curve: Curve, view: View, colour: str, width: float, cls: str) -> str:
    return (f'<path class="{cls}" d="{path_data(view(curve.points), closed=curve.closed)}" '
            f'fill="none" stroke="{colour}" stroke-width="{_num(width)}" '
            f'stroke-dasharray="6 4" stroke-linejoin="round"/>')


def _pin_sites(structure: Structure, arm_pins: np.ndarray) -> np.ndarray:
    """World positions of every joint (connection midpoints) and of every free pin."""
    flat = arm_pins.reshape(-1, 2)
    conn = structure.topology.connections
    joined = np.zeros(len(flat), bool)
    joined[conn.ravel()] = True
    mids = (flat[conn[:, 0]] + flat[conn[:, 1]]) / 2
    return np.concatenate([mids, flat[~joined]])


def structure_group(structure: Structure, arm_pins: np.ndarray, view: View, *,
                    style: Style = STYLE, source: bool = True, target: bool = True,
                    label: str | None = None, label_at=None) -> str:
    """One pose as an SVG ``<g class="frame">``: curves, anchor unit, arms, pins, label.

    Parameters
    ----------
    structure : Structure
    arm_pins : ndarray, shape (A, 3, 2)
        World pins of the pose (mm).
    view : View
    source, target : bool
        Whether to draw the structure's source and target curves (when it has them).
    label : str, optional
        Text drawn at pixel ``label_at`` (x, y), centred.
    """
    top = structure.topology
    px = view(arm_pins)
    out = ['<g class="frame">']
    for show, curve, colour, cls in ((source, structure.source, style.source, "source"),
                                     (target, structure.target, style.target, "target")):
        if show and curve is not None:
            out.append(_curve_element(curve, view, colour, style.curve_width, cls))
    a, b = top.anchor
    anchor_arms = np.flatnonzero(np.isin(top.units, [a // 3, b // 3]).any(axis=1))
    for arm in top.units[anchor_arms].ravel():
        out.append(f'<path class="anchor-halo" d="{path_data(px[arm])}" fill="none" '
                   f'stroke="{style.halo}" stroke-width="{_num(style.arm_width * 3.2)}" '
                   'stroke-linecap="round" stroke-linejoin="round"/>')
    order = np.argsort(-top.arm_side, kind="stable")
    for arm in order:
        side = int(top.arm_side[arm])
        pid = escape(top.ids[arm])
        layer = "top" if side == 1 else "bottom"
        out.append(f'<path class="arm a{side}" data-id="{pid}" d="{path_data(px[arm])}" '
                   f'fill="none" stroke="{style.layer_colour(side)}" '
                   f'stroke-width="{_num(style.arm_width)}" stroke-linecap="round" '
                   f'stroke-linejoin="round"><title>{pid} (A{side}, {layer})</title></path>')
    ends = view(arm_pins.reshape(-1, 2)[[a, b]])
    out.append(f'<path class="anchor" d="{path_data(ends)}" stroke="{style.anchor}" '
               f'stroke-width="{_num(style.arm_width * 0.9)}" stroke-dasharray="3 2"/>')
    for x, y in view(_pin_sites(structure, arm_pins)):
        out.append(f'<circle class="pin" cx="{_num(x)}" cy="{_num(y)}" '
                   f'r="{_num(style.pin_radius)}" fill="{style.pin_fill}" '
                   f'stroke="{style.pin_stroke}" stroke-width="0.8"/>')
    for x, y in ends:
        s = style.pin_radius * 1.6
        out.append(f'<rect class="anchor-pin" x="{_num(x - s)}" y="{_num(y - s)}" '
                   f'width="{_num(2 * s)}" height="{_num(2 * s)}" fill="{style.anchor}"/>')
    if label is not None:
        lx, ly = label_at
        out.append(f'<text x="{_num(lx)}" y="{_num(ly)}" text-anchor="middle" '
                   f'font-family="{style.font}" font-size="13" fill="#222">'
                   f'{escape(label)}</text>')
    out.append("</g>")
    return "\n".join(out)


def arm_entries(structure: Structure) -> list:
    """Legend entries of the two arm colours: A1 over A2, within each pair of layers when
    the structure's fabrication record stacks four."""
    if structure.fabrication.get("layers", 2) == 4:
        return [("a1", "A1 (upper of a pair)"), ("a2", "A2 (lower of a pair)")]
    return [("a1", "A1 (top)"), ("a2", "A2 (bottom)")]


def legend_group(entries, *, at, style: Style = STYLE, spacing: float = 150.0) -> str:
    """A row of legend entries at pixel ``at``; ``entries`` are (kind, text) pairs.

    ``kind`` is one of ``"a1"``, ``"a2"``, ``"source"``, ``"target"``, ``"anchor"``.
    """
    x, y = (float(v) for v in at)
    out = ['<g class="legend">']
    for kind, text in entries:
        if kind in ("a1", "a2"):
            colour = style.a1 if kind == "a1" else style.a2
            out.append(f'<line x1="{_num(x)}" y1="{_num(y)}" x2="{_num(x + 22)}" '
                       f'y2="{_num(y)}" stroke="{colour}" stroke-width="{_num(style.arm_width)}" '
                       'stroke-linecap="round"/>')
        elif kind in ("source", "target"):
            colour = style.source if kind == "source" else style.target
            out.append(f'<line x1="{_num(x)}" y1="{_num(y)}" x2="{_num(x + 22)}" '
                       f'y2="{_num(y)}" stroke="{colour}" stroke-width="{_num(style.curve_width)}" '
                       'stroke-dasharray="6 4"/>')
        else:
            out.append(f'<line x1="{_num(x)}" y1="{_num(y)}" x2="{_num(x + 22)}" '
                       f'y2="{_num(y)}" stroke="{style.halo}" '
                       f'stroke-width="{_num(style.arm_width * 3.2)}" '
                       'stroke-linecap="round"/>'
                       f'<line x1="{_num(x)}" y1="{_num(y)}" x2="{_num(x + 22)}" '
                       f'y2="{_num(y)}" stroke="{style.anchor}" '
                       f'stroke-width="{_num(style.arm_width * 0.9)}" '
                       'stroke-dasharray="3 2"/>')
        out.append(f'<text x="{_num(x + 28)}" y="{_num(y + 4)}" font-family="{style.font}" '
                   f'font-size="12" fill="#222">{escape(text)}</text>')
        x += spacing
    out.append("</g>")
    return "\n".join(out)


def svg_document(width: float, height: float, body: str, *, title: str | None = None) -> str:
    """A standalone SVG document of ``width`` x ``height`` pixels around ``body``."""
    head = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{_num(width)}" '
            f'height="{_num(height)}" viewBox="0 0 {_num(width)} {_num(height)}">')
    parts = [head]
    if title:
        parts.append(f"<title>{escape(title)}</title>")
    parts.append('<rect width="100%" height="100%" fill="#ffffff"/>')
    parts.append(body)
    parts.append("</svg>\n")
    return "\n".join(parts)


def structure_svg(structure: Structure, arm_pins: np.ndarray | None = None, *,
                  source: bool = True, target: bool = True, width: float = 480.0,
                  height: float | None = None, margin: float = 14.0,
                  style: Style = STYLE, title: str | None = None,
                  legend: bool = True) -> str:
    """An SVG of one pose of ``structure``.

    Parameters
    ----------
    structure : Structure
    arm_pins : ndarray, shape (A, 3, 2), optional
        World pins of the pose (mm); the t = 0 pins when omitted.
    source, target : bool
        Whether to draw the source and target curves when the structure has them.
    width, height : float
        Size in pixels; ``height`` follows the drawing's aspect ratio when omitted.
    margin : float
        Empty pixels around the drawing.
    style : Style
    title : str, optional
        Document title (shown as a tooltip by browsers).
    legend : bool
        Whether to add a legend row under the drawing.

    Returns
    -------
    str
        A complete ``<svg>`` document.
    """
    pose = structure.pins if arm_pins is None else np.asarray(arm_pins, float)
    if pose.shape != structure.pins.shape:
        raise StructureError(Problem(
            "arm_pins", f"must have shape {structure.pins.shape}, got {pose.shape}", Code.VALUE))
    shown = [c for c, on in ((structure.source, source), (structure.target, target))
             if on and c is not None]
    sets = [pose.reshape(-1, 2)] + [c.points for c in shown]
    allp = np.concatenate(sets)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    size = np.maximum(hi - lo, TOL.length)
    room = width - 2 * margin
    if height is None:
        height = float(np.clip(room * size[1] / size[0], 40.0, 4 * width)) + 2 * margin
    legend_h = 26.0 if legend else 0.0
    view = View.fit(lo, hi, box=(0, 0, width, height), margin=margin)
    body = structure_group(structure, pose, view, style=style, source=source, target=target)
    if legend:
        entries = arm_entries(structure) + [("anchor", "anchor unit")]
        entries += [(k, k) for k, c, on in (("source", structure.source, source),
                                             ("target", structure.target, target))
                    if on and c is not None]
        spacing = min(118.0, (width - 2 * margin) / len(entries))
        body += "\n" + legend_group(entries, at=(margin, height + legend_h / 2 - 2),
                                    style=style, spacing=spacing)
    return svg_document(width, height + legend_h, body, title=title)
