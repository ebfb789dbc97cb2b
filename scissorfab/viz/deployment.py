"""Pictures of a deployment: frames side by side (paper Fig. 13) and an animated GIF."""

from __future__ import annotations

import io

import numpy as np

from .drawing import (STYLE, Style, View, arm_entries, interpolated_pins, legend_group,
                            structure_bounds, structure_group, svg_document)
from ..core.model.geometry import rotation
from ..core.kinematics.simulate import Deployment
from ..core.model.structure import Structure
from ..core.model.tolerance import TOL
from ..errors import Code, Problem, StructureError

__all__ = ["FIG13_TIMES", "all_poses", "check_deployment", "with_envelope_curves",
           "deployment_svg", "gif_times", "deployment_gif"]

FIG13_TIMES = (0.0, 0.25, 0.5, 0.75, 1.0)

# A drawing wider than this (width / height) is stacked in a column instead of a row.
_WIDE = 2.2


def all_poses(structure: Structure, deployment: Deployment) -> np.ndarray:
    """World pins at every simulated sample; shape (K, A, 3, 2)."""
    rot = rotation(deployment.angles)
    return (np.einsum("kaij,apj->kapi", rot, structure.pins)
            + deployment.offsets[:, :, None, :])


def with_envelope_curves(structure: Structure, deployment: Deployment) -> Structure:
    """``structure`` with its envelope polyline at the first and last simulated time as
    source and target, where it has none (for structures made without a design)."""
    from dataclasses import replace

    from ..core.model.geometry import Curve

    env = structure.topology.envelope
    first = all_poses(structure, deployment)[[0, -1]].reshape(2, -1, 2)[:, env]
    return replace(structure,
                   source=structure.source or Curve(first[0], structure.closed),
                   target=structure.target or Curve(first[1], structure.closed))


def check_deployment(structure: Structure, deployment: Deployment) -> None:
    """Refuse a deployment that is not of ``structure`` or holds no time
    (:class:`StructureError`): every drawing and the viewer start here."""
    if deployment.angles.shape[1:] != (structure.n_arms,):
        raise StructureError(Problem(
            "deployment", f"simulated {deployment.angles.shape[1]} arms, "
                          f"the structure has {structure.n_arms}", Code.VALUE))
    if deployment.times.size == 0:
        raise StructureError(Problem("deployment", "holds no simulated time", Code.VALUE))


def _not_reached(deployment: Deployment) -> str:
    if deployment.locks:
        lock = deployment.locks[0]
        return f"not reached: stops at t = {lock.t:.3g} ({lock.kind})"
    return f"not reached: simulated up to t = {deployment.times[-1]:.3g}"


def deployment_svg(structure: Structure, deployment: Deployment, *, times=FIG13_TIMES,
                   frame_size: float = 230.0, style: Style = STYLE,
                   title: str | None = None) -> str:
    """The structure at each of ``times`` side by side, like the paper's Fig. 13.

    The first frame shows the source curve, the last the target curve. Frames share one
    scale, so the growth or shrinkage is visible. A drawing much wider than tall (a lazy
    tong, a line) stacks its frames in a column. Times the simulation did not reach (a
    lock) are drawn as an empty frame saying so.

    Parameters
    ----------
    structure : Structure
    deployment : Deployment
        From :func:`scissorfab.core.kinematics.simulate.simulate` on ``structure``.
    times : sequence of float
        Times to draw, in [0, 1].
    frame_size : float
        Pixel width of a frame in a row (its height follows the aspect ratio); in a
        column, frames are three times as wide.

    Returns
    -------
    str
        An SVG document.
    """
    check_deployment(structure, deployment)
    times = [float(t) for t in times]
    if not times or any(not 0.0 <= t <= 1.0 for t in times):
        raise StructureError(Problem("times", "need at least one time, each in [0, 1]", Code.VALUE))
    poses = [interpolated_pins(deployment, structure.pins, t) for t in times]
    lo, hi = structure_bounds(structure, poses)
    size = np.maximum(hi - lo, TOL.length)
    column = size[0] / size[1] > _WIDE
    margin, label_h, legend_h = 10.0, 22.0, 30.0
    fw = 3 * frame_size if column else frame_size
    fh = float(np.clip(fw * size[1] / size[0], 50.0, 2.5 * fw)) + 2 * margin
    n = len(times)
    cols, rows = (1, n) if column else (n, 1)
    width, height = cols * fw, rows * (fh + label_h) + legend_h
    # Labels go above frames in a column, below them in a row (as in Fig. 13).
    parts = []
    for i, (t, pose) in enumerate(zip(times, poses)):
        x0 = (i % cols) * fw
        y0 = (i // cols) * (fh + label_h)
        frame_top = y0 + (label_h if column else 0.0)
        label_y = y0 + 15 if column else y0 + fh + 15
        view = View.fit(lo, hi, box=(x0, frame_top, fw, fh), margin=margin)
        name = f"t = {t:g}"
        if pose is None:
            parts.append(f'<g class="frame missing"><text x="{x0 + fw / 2:.1f}" '
                         f'y="{frame_top + fh / 2:.1f}" text-anchor="middle" '
                         f'font-family="{style.font}" font-size="12" fill="#a00">'
                         f'{_not_reached(deployment)}</text>'
                         f'<text x="{x0 + fw / 2:.1f}" y="{label_y:.1f}" text-anchor="middle" '
                         f'font-family="{style.font}" font-size="13" fill="#222">{name}</text>'
                         '</g>')
            continue
        if t == times[0] and structure.source is not None:
            name += " (source)"
        if t == times[-1] and structure.target is not None:
            name += " (target)"
        parts.append(structure_group(structure, pose, view, style=style,
                                     source=(i == 0), target=(i == n - 1),
                                     label=name, label_at=(x0 + fw / 2, label_y)))
    entries = arm_entries(structure) + [("anchor", "anchor unit")]
    entries += [(k, f"{k} curve") for k, c in (("source", structure.source),
                                                ("target", structure.target)) if c is not None]
    spacing = min(150.0, (width - 20) / len(entries))
    parts.append(legend_group(entries, at=(12, height - legend_h / 2), style=style,
                              spacing=spacing))
    return svg_document(width, height, "\n".join(parts), title=title)


def gif_times(deployment: Deployment, frames: int) -> np.ndarray:
    """Times of the GIF frames: ``frames`` from the start to the last simulated time,
    then back, without repeating either end (the GIF loops)."""
    t0, t1 = float(deployment.times[0]), float(deployment.times[-1])
    forward = np.linspace(t0, t1, frames)
    return np.concatenate([forward, forward[-2:0:-1]]) if frames > 1 else forward


_LIGHT = {"source": "#b8b8b8", "target": "#8fd9c0"}


def _palette(style: Style, *, levels: int) -> list:
    """Flat RGB palette: white, every colour drawn, and ``levels - 1`` blends of each
    towards white for anti-aliased edges. A fixed palette keeps the colours exact."""
    base = [style.a1, style.a2, style.anchor, style.halo, style.pin_stroke, "#222222",
            *_LIGHT.values()]
    rgb = np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in base], float)
    mix = np.linspace(0.0, 1.0, levels + 1)[:-1]
    ramp = rgb[:, None] * (1 - mix[None, :, None]) + 255.0 * mix[None, :, None]
    colours = np.vstack([[[255, 255, 255]], ramp.reshape(-1, 3)])
    return np.round(colours).astype(int).ravel().tolist()


def _draw_frame(draw, structure: Structure, pose: np.ndarray, view: View, style: Style,
                ss: int) -> None:
    top = structure.topology
    for key, curve in (("source", structure.source), ("target", structure.target)):
        if curve is not None:
            pts = view(curve.points)
            if curve.closed:
                pts = np.vstack([pts, pts[:1]])
            draw.line([tuple(p) for p in pts], fill=_LIGHT[key], width=max(1, int(1.5 * ss)),
                      joint="curve")
    px = view(pose)
    a, b = top.anchor
    anchor_units = np.isin(top.units, [a // 3, b // 3]).any(axis=1)
    for arm in top.units[anchor_units].ravel():
        draw.line([tuple(p) for p in px[arm]], fill=style.halo, width=int(7 * ss),
                  joint="curve")
    for arm in np.argsort(-top.arm_side, kind="stable"):
        colour = style.layer_colour(int(top.arm_side[arm]))
        draw.line([tuple(p) for p in px[arm]], fill=colour, width=int(2.4 * ss),
                  joint="curve")
    ends = view(pose.reshape(-1, 2)[[a, b]])
    draw.line([tuple(p) for p in ends], fill=style.anchor, width=int(1.5 * ss))
    flat = view(pose.reshape(-1, 2))
    r = 1.6 * ss
    for x, y in flat[top.connections[:, 0]]:
        draw.ellipse([x - r, y - r, x + r, y + r], fill="#ffffff", outline=style.pin_stroke)
    s = 2.6 * ss
    for x, y in ends:
        draw.rectangle([x - s, y - s, x + s, y + s], fill=style.anchor)


def deployment_gif(structure: Structure, deployment: Deployment, *, frames: int = 30,
                   size: int = 340, frame_ms: int = 70, pause_ms: int = 700,
                   supersample: int = 1, style: Style = STYLE) -> bytes:
    """GIF bytes of the motion from t = 0 to the last simulated time and back, looping.

    Parameters
    ----------
    frames : int
        Frames of the forward half (the way back reuses the same times).
    size : int
        Pixels of the longer side of the drawing (half as much again when that side is
        more than three times the shorter one).
    supersample : int
        Draw this many times larger and reduce, for anti-aliased lines (about 1.6 times
        the file size at 2).
    frame_ms, pause_ms : int
        Duration of a frame, and of the first and the turning frame.

    Returns
    -------
    bytes
        The GIF file, with one fixed palette holding the style's colours exactly.
    """
    from PIL import Image, ImageDraw, ImageFont

    check_deployment(structure, deployment)
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 2:
        raise StructureError(Problem(
            "frames", f"must be an integer of at least 2, got {frames!r}", Code.VALUE))
    if not isinstance(size, (int, np.integer)) or size < 64:
        raise StructureError(Problem(
            "size", f"must be an integer of at least 64 pixels, got {size!r}", Code.VALUE))
    if isinstance(supersample, bool) or supersample not in (1, 2, 3, 4):
        raise StructureError(Problem(
            "supersample", f"must be 1, 2, 3 or 4, got {supersample!r}", Code.VALUE))
    ss, label_h, margin = int(supersample), 20, 8
    lo, hi = structure_bounds(structure, all_poses(structure, deployment))
    ext = np.maximum(hi - lo, TOL.length)
    # A long thin structure (a lazy tong) gets a longer side, to stay legible.
    long_side = int(size * 1.5) if max(ext) > 3 * min(ext) else int(size)
    w = long_side if ext[0] >= ext[1] else int(np.clip(long_side * ext[0] / ext[1], 64, size))
    h = long_side if ext[1] > ext[0] else int(np.clip(long_side * ext[1] / ext[0], 48, size))
    view = View.fit(lo, hi, box=(0, 0, w * ss, h * ss), margin=margin * ss)
    font = ImageFont.load_default()
    times = gif_times(deployment, int(frames))
    images = []
    for t in times:
        pose = interpolated_pins(deployment, structure.pins, float(t))
        img = Image.new("RGB", (w * ss, h * ss), "#ffffff")
        _draw_frame(ImageDraw.Draw(img), structure, pose, view, style, ss)
        if ss > 1:
            img = img.resize((w, h), Image.Resampling.LANCZOS)
        full = Image.new("RGB", (w, h + label_h), "#ffffff")
        full.paste(img, (0, 0))
        ImageDraw.Draw(full).text((margin, h + 4), f"t = {t:.2f}", fill="#222222", font=font)
        images.append(full)
    palette = Image.new("P", (1, 1))
    palette.putpalette(_palette(style, levels=3 if ss > 1 else 1))
    indexed = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    durations = [frame_ms] * len(indexed)
    durations[0] = pause_ms
    durations[int(frames) - 1] = pause_ms
    buf = io.BytesIO()
    indexed[0].save(buf, format="GIF", save_all=True, append_images=indexed[1:],
                    duration=durations, loop=0, optimize=True, disposal=1)
    return buf.getvalue()
