"""What a sweep leaves for a person: ``sweep.csv``, ``pareto.svg`` and the best candidates
as design files ready for ``scissorfab build``.

The Pareto front is taken over three things to keep small, among the candidates that
built: the fit (E_shape, mm), the distinct parts to make, and the deployed size (the
target's diagonal, mm). A candidate is on the front when no other is at least as good in
all three and better in one.
"""

from __future__ import annotations

import csv
import io
from html import escape
from pathlib import Path

import numpy as np

from ..fab.cells import csv_cell
from .evaluate import RECORD_FIELDS

__all__ = ["OBJECTIVES", "pareto_front", "csv_text", "pareto_svg", "write_sweep"]

OBJECTIVES = ("E_shape", "distinct_parts", "diagonal")


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return " ".join(_cell(x) for x in v)
    return str(csv_cell(v))


def pareto_front(records: dict) -> list:
    """Indices of the built candidates on the Pareto front, best fit first."""
    built = {k: r for k, r in records.items() if r["status"] == "built"
             and all(r.get(o) is not None for o in OBJECTIVES)}
    if not built:
        return []
    keys = sorted(built)
    cost = np.array([[float(built[k][o]) for o in OBJECTIVES] for k in keys])
    no_worse = (cost[:, None, :] <= cost[None, :, :]).all(axis=2)
    better = (cost[:, None, :] < cost[None, :, :]).any(axis=2)
    dominated = (no_worse & better).any(axis=0)
    front = [keys[i] for i in np.flatnonzero(~dominated)]
    return sorted(front, key=lambda k: tuple(built[k][o] for o in OBJECTIVES) + (k,))


def csv_text(candidates, records: dict, keys) -> str:
    """One row per candidate in order; an unfinished candidate has status ``not run``."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["candidate", *keys, *RECORD_FIELDS])
    for c in candidates:
        r = records.get(c.index) or {**dict.fromkeys(RECORD_FIELDS), "status": "not run"}
        w.writerow([c.index, *(_cell(c.values[k]) for k in keys),
                    *(_cell(r[f]) for f in RECORD_FIELDS)])
    return out.getvalue()


def pareto_svg(records: dict, front, *, title: str) -> str:
    """Fit against distinct parts, each built candidate a disc sized by its diagonal; the
    front's discs are filled and numbered."""
    built = {k: r for k, r in records.items() if r["status"] == "built"
             and all(r.get(o) is not None for o in OBJECTIVES)}
    width, height, pad = 640, 440, 60
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
             f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">',
             '<rect width="100%" height="100%" fill="white"/>',
             f'<text x="{width / 2}" y="22" text-anchor="middle" font-size="15">'
             f'{escape(title)}</text>']
    refused = len(records) - len(built)
    if not built:
        parts.append(f'<text x="{width / 2}" y="{height / 2}" text-anchor="middle">no '
                     f'candidate built ({refused} refused)</text></svg>')
        return "\n".join(parts) + "\n"
    e = np.array([built[k]["E_shape"] for k in built], dtype=float)
    n = np.array([built[k]["distinct_parts"] for k in built], dtype=float)
    d = np.array([built[k]["diagonal"] for k in built], dtype=float)

    def scale(v, lo_px, hi_px):
        lo, hi = float(v.min()), float(v.max())
        if hi == lo:
            return lambda x: (lo_px + hi_px) / 2
        return lambda x: lo_px + (x - lo) / (hi - lo) * (hi_px - lo_px)

    # The fit often spans orders of magnitude (an exact line chain beside a bent one).
    log = bool(e.min() > 0 and e.max() > 100 * e.min())
    ex = np.log10(e) if log else e
    to_x = scale(ex, pad, width - pad)
    sx = (lambda v: to_x(np.log10(v))) if log else to_x
    sy = scale(n, height - pad, pad)
    dmin, dmax = float(d.min()), float(d.max())
    parts += [f'<line x1="{pad}" y1="{height - pad}" x2="{width - pad}" y2="{height - pad}" '
              'stroke="black"/>',
              f'<line x1="{pad}" y1="{pad}" x2="{pad}" y2="{height - pad}" stroke="black"/>',
              f'<text x="{width / 2}" y="{height - 18}" text-anchor="middle">E_shape (mm'
              f'{", log scale" if log else ""}): {e.min():.3g} to {e.max():.3g}, smaller fits '
              'better</text>',
              f'<text x="18" y="{height / 2}" text-anchor="middle" transform="rotate(-90 18 '
              f'{height / 2})">distinct parts: {n.min():.0f} to {n.max():.0f}</text>',
              f'<text x="{width - pad}" y="44" text-anchor="end">disc size: deployed '
              f'diagonal {dmin:.0f} to {dmax:.0f} mm; filled: Pareto front; {refused} '
              'refused</text>']
    on_front = set(front)
    for k, r in sorted(built.items(), key=lambda kv: kv[0] in on_front):
        radius = 4 + 10 * ((r["diagonal"] - dmin) / (dmax - dmin) if dmax > dmin else 0.5)
        x, y = sx(r["E_shape"]), sy(r["distinct_parts"])
        fill = "#d62728" if k in on_front else "none"
        parts.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{radius:.1f}" fill="{fill}" '
                     f'fill-opacity="0.7" stroke="#d62728"><title>candidate {k}: E_shape '
                     f'{r["E_shape"]:.3g} mm, {r["distinct_parts"]} parts, diagonal '
                     f'{r["diagonal"]:.0f} mm</title></circle>')
        if k in on_front:
            parts.append(f'<text x="{x + radius + 2:.1f}" y="{y - radius:.1f}">{k}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def write_sweep(stage, candidates, records: dict, keys, *, title: str, best: int = 3,
                header: str = "") -> list:
    """Write sweep.csv, pareto.svg and ``best-K.toml`` into ``stage``; returns the paths.

    ``best`` design files are the first of the Pareto front (best fit first); ``header``
    is a comment put at the top of each.
    """
    from ..atomic import write_text

    stage = Path(stage)
    front = pareto_front(records)
    paths = [write_text(stage / "sweep.csv", csv_text(candidates, records, keys)),
             write_text(stage / "pareto.svg", pareto_svg(records, front, title=title))]
    by_index = {c.index: c for c in candidates}
    for rank, k in enumerate(front[:best], start=1):
        r = records[k]
        values = ", ".join(f"{key} = {by_index[k].values[key]!r}" for key in keys)
        note = (f"# {header}best {rank} of the sweep's Pareto front: candidate {k} "
                f"({values})\n# E_shape {r['E_shape']:.4g} mm, {r['distinct_parts']} distinct "
                f"parts, deployed diagonal {r['diagonal']:.0f} mm, {r['units']} units, "
                f"D_max {r['D_max']:.3g} mm, least gap "
                f"{'-' if r['least_gap'] is None else format(r['least_gap'], '.3g')} mm\n")
        paths.append(write_text(stage / f"best-{rank}.toml", note + by_index[k].text))
    return paths
