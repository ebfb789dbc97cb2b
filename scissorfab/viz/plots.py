"""Hand-written SVG plots of a deployment's deflection (no plotting library)."""

from __future__ import annotations

from html import escape

import numpy as np

from .drawing import STYLE, path_data, svg_document
from ..core.kinematics.simulate import Deployment
from ..core.model.tolerance import TOL
from ..errors import Code, Problem, StructureError

__all__ = ["nice_ticks", "deflection_series", "deflection_svg"]

_AFTER = "#0072b2"
_BEFORE = "#cc79a7"
_FONT = STYLE.font
# Smallest y range drawn: an exact mechanism has deflections at round-off level.
_TINY = 1e-12


def nice_ticks(lo: float, hi: float, *, count: int = 5) -> np.ndarray:
    """Round tick values (1, 2 or 5 times a power of ten) covering [lo, hi]."""
    lo, hi = float(lo), float(hi)
    if not hi > lo:
        hi = lo + max(abs(lo), 1.0)
    raw = (hi - lo) / max(count, 1)
    # TOL.relative below absorbs float round-off in raw and lo / step (fractions of a step),
    # not a geometric tolerance
    power = 10.0 ** np.floor(np.log10(raw))
    step = power * next(m for m in (1, 2, 2.5, 5, 10) if m * power >= raw * (1 - TOL.relative))
    first = np.floor(lo / step + TOL.relative) * step
    last = np.ceil(hi / step - TOL.relative) * step
    ticks = first + step * np.arange(int(round((last - first) / step)) + 1)
    return np.where(np.abs(ticks) < TOL.relative * step, 0.0, ticks)


def deflection_series(deployment: Deployment) -> dict:
    """Per-sample figures of a deployment.

    Returns
    -------
    dict
        ``t`` (K,), ``d_max`` (K,): the largest connection deflection at each sample (mm),
        ``energy`` (K,): D(t)^T D(t) (mm^2), whose mean is ``E_conn`` (Eq. 12), and the
        scalars ``D_max``, ``E_conn``.
    """
    d = np.asarray(deployment.deflections, float)
    if d.ndim != 2 or d.shape[0] != np.asarray(deployment.times).shape[0]:
        raise StructureError(Problem(
            "deployment", "deflections must have one row per simulated time", Code.VALUE))
    d_max = d.max(axis=1) if d.shape[1] else np.zeros(d.shape[0])
    return {"t": np.asarray(deployment.times, float), "d_max": d_max,
            "energy": (d ** 2).sum(axis=1), "D_max": deployment.D_max,
            "E_conn": deployment.E_conn}


def _fmt(v: float) -> str:
    if v == 0:
        return "0"
    if 1e-3 <= abs(v) < 1e4:
        return f"{v:.4g}"
    mant, exp = f"{v:.2e}".split("e")
    return f"{float(mant):g}e{int(exp)}"


def _panel(box, series, key: str, ylabel: str, *, mean_key: str | None = None) -> str:
    """One plot panel: frame, ticks, grid, one polyline per series (and mean lines)."""
    left, top, width, height = box
    ymax = max([float(s[key].max()) for s, *_ in series if s[key].size] + [_TINY])
    yt = nice_ticks(0.0, ymax)
    y_hi = float(yt[-1])
    xt = np.linspace(0.0, 1.0, 6)

    def px(t, v):
        return np.stack([left + width * np.asarray(t, float),
                         top + height * (1.0 - np.asarray(v, float) / y_hi)], axis=-1)

    out = [f'<g class="panel {key}">',
           f'<rect x="{left}" y="{top}" width="{width}" height="{height}" fill="none" '
           'stroke="#444" stroke-width="1"/>']
    for v in yt:
        y = float(px(0, v)[1])
        out.append(f'<line x1="{left}" y1="{y:.2f}" x2="{left + width}" y2="{y:.2f}" '
                   'stroke="#e3e3e3" stroke-width="1"/>' if 0 < v < y_hi else "")
        out.append(f'<line x1="{left - 5}" y1="{y:.2f}" x2="{left}" y2="{y:.2f}" stroke="#444"/>')
        out.append(f'<text class="ytick" x="{left - 8}" y="{y + 4:.2f}" text-anchor="end" '
                   f'font-family="{_FONT}" font-size="11" fill="#222">{_fmt(v)}</text>')
    for t in xt:
        x = float(px(t, 0)[0])
        out.append(f'<line x1="{x:.2f}" y1="{top + height}" x2="{x:.2f}" '
                   f'y2="{top + height + 5}" stroke="#444"/>')
        out.append(f'<text class="xtick" x="{x:.2f}" y="{top + height + 18}" '
                   f'text-anchor="middle" font-family="{_FONT}" font-size="11" '
                   f'fill="#222">{t:g}</text>')
    out.append(f'<text x="{left - 52}" y="{top + height / 2}" text-anchor="middle" '
               f'font-family="{_FONT}" font-size="12" fill="#222" '
               f'transform="rotate(-90 {left - 52} {top + height / 2})">{escape(ylabel)}</text>')
    for s, name, colour, dash in series:
        pts = px(s["t"], s[key])
        cls = f"series {key} {name}"
        if len(pts) == 1:
            x, y = pts[0]
            out.append(f'<circle class="{cls}" cx="{x:.2f}" cy="{y:.2f}" r="2.5" '
                       f'fill="{colour}"/>')
        else:
            out.append(f'<path class="{cls}" d="{path_data(pts)}" fill="none" '
                       f'stroke="{colour}" stroke-width="1.8" stroke-dasharray="{dash}" '
                       'stroke-linejoin="round"/>')
        if mean_key is not None:
            y = float(px(0, s[mean_key])[1])
            out.append(f'<line class="mean {name}" x1="{left}" y1="{y:.2f}" '
                       f'x2="{left + width}" y2="{y:.2f}" stroke="{colour}" '
                       'stroke-width="1" stroke-dasharray="2 3" opacity="0.9"/>')
        if s["lock"] is not None:
            x, y = pts[-1]
            out.append(f'<path class="lock {name}" d="M{x - 4:.2f} {y - 4:.2f} L{x + 4:.2f} '
                       f'{y + 4:.2f} M{x - 4:.2f} {y + 4:.2f} L{x + 4:.2f} {y - 4:.2f}" '
                       f'stroke="{colour}" stroke-width="2"/>')
            out.append(f'<text x="{x + 7:.2f}" y="{max(y, top + 12) :.2f}" '
                       f'font-family="{_FONT}" font-size="11" fill="{colour}">'
                       f'{escape(s["lock"])}</text>')
    out.append("</g>")
    return "\n".join(o for o in out if o)


def deflection_svg(deployment: Deployment, *, before: Deployment | None = None,
                   width: float = 640.0, height: float = 480.0,
                   title: str | None = None, labels: tuple | None = None) -> str:
    """Plot of D_max(t) and of D(t)^T D(t) with its mean E_conn, before and after.

    Parameters
    ----------
    deployment : Deployment
        The simulated deployment (after optimisation when ``before`` is given).
    before : Deployment, optional
        The deployment of the unoptimised structure.
    width, height : float
        Pixels.
    labels : (str, str), optional
        Legend names of ``before`` and ``deployment`` (default "before optimisation" and
        "after optimisation", or "simulated" alone).

    Returns
    -------
    str
        An SVG document with two panels over t in [0, 1] and a legend giving D_max and
        E_conn of each deployment. A deployment that stopped early (a lock) ends its
        curves with a cross.
    """
    runs = [(before, "before", _BEFORE, "6 4"), (deployment, "after", _AFTER, "none")]
    series = []
    for dep, name, colour, dash in runs:
        if dep is None:
            continue
        s = deflection_series(dep)
        s["lock"] = None
        if dep.locks:
            lk = dep.locks[0]
            s["lock"] = f"stops at t = {lk.t:.3g} ({lk.kind})"
        series.append((s, name, colour, dash))
    if labels is None:
        labels = ("before optimisation",
                  "after optimisation" if before is not None else "simulated")
    label = dict(zip(("before", "after"), labels))
    left, right, top, gap = 80.0, 20.0, 40.0, 46.0
    bottom = 50.0 + 18.0 * len(series)
    ph = (height - top - gap - bottom) / 2
    pw = width - left - right
    parts = [f'<text x="{left}" y="22" font-family="{_FONT}" font-size="14" fill="#222">'
             f'{escape(title or "Connection deflection during deployment")}</text>']
    parts.append(_panel((left, top, pw, ph), series, "d_max", "D_max(t) (mm)"))
    parts.append(_panel((left, top + ph + gap, pw, ph), series, "energy",
                        "D(t)ᵀD(t) (mm²)", mean_key="E_conn"))
    parts.append(f'<text x="{left + pw / 2}" y="{top + 2 * ph + gap + 36}" '
                 f'text-anchor="middle" font-family="{_FONT}" font-size="12" '
                 f'fill="#222">deployment time t</text>')
    y = top + 2 * ph + gap + 60
    x = left
    for s, name, colour, dash in series:
        text = (f"{label[name]}: D_max = {_fmt(s['D_max'])} mm, "
                f"E_conn = {_fmt(s['E_conn'])} mm²")
        parts.append(f'<g class="legend {name}"><line x1="{x}" y1="{y - 4}" x2="{x + 24}" '
                     f'y2="{y - 4}" stroke="{colour}" stroke-width="1.8" '
                     f'stroke-dasharray="{dash}"/><text x="{x + 30}" y="{y}" '
                     f'font-family="{_FONT}" font-size="11" fill="#222">{escape(text)}</text></g>')
        y += 18
    parts.append(f'<text x="{left + pw}" y="{top + ph + gap - 8}" text-anchor="end" '
                 f'font-family="{_FONT}" font-size="10" fill="#555">dotted: E_conn, '
                 'the mean of D(t)ᵀD(t) over the samples (Eq. 12)</text>')
    return svg_document(width, height, "\n".join(parts), title=title)
