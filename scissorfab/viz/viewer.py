"""``viewer.html``: one self-contained page to play a deployment in a browser.

The simulated poses (angle and offset of every arm at every sample) are embedded as JSON;
the page interpolates them linearly, as :func:`scissorfab.viz.drawing.interpolated_pins`
does, so it needs no server, no network and no library.
"""

from __future__ import annotations

import json
import re
from html import escape
from importlib import resources

import numpy as np

from .drawing import arm_entries, structure_bounds
from ..core.kinematics.simulate import Deployment
from ..core.model.structure import Structure
from .deployment import all_poses, check_deployment

__all__ = ["viewer_data", "viewer_html"]

_PLACEHOLDER = re.compile(r"/\*SCISSORFAB_DATA\*/null|__TITLE__|__A1__|__A2__")
# Deflections above this fraction of the drawing's size are ringed in the viewer: far
# above the solver's round-off, so an exact mechanism shows no ring.
_VISIBLE = 1e-6


def _sig(values, digits: int = 4) -> list:
    return [float(f"{v:.{digits}g}") for v in np.asarray(values, float).ravel()]


def _curve(curve) -> dict | None:
    if curve is None:
        return None
    return {"points": np.round(curve.points, 4).tolist(), "closed": bool(curve.closed)}


def viewer_data(structure: Structure, deployment: Deployment, *, title: str = "") -> dict:
    """The JSON object the viewer page reads: topology, t = 0 pins and every sample.

    Angles are rounded to 1e-7 rad and lengths to 1e-4 mm, which moves no pin by more
    than about 1e-4 mm on a metre-sized structure.
    """
    check_deployment(structure, deployment)
    top = structure.topology
    d = np.asarray(deployment.deflections, float)
    lo, hi = structure_bounds(structure, all_poses(structure, deployment))
    a, b = top.anchor
    anchor_units = np.isin(top.units, [a // 3, b // 3]).any(axis=1)
    has_conn = d.shape[1] > 0
    return {
        "title": title,
        "ids": list(top.ids),
        "side": top.arm_side.tolist(),
        "units": int(structure.n_units),
        "pins": np.round(structure.pins, 4).tolist(),
        "conn": top.connections.tolist(),
        "anchor": [int(a), int(b)],
        "anchorArms": top.units[anchor_units].ravel().tolist(),
        "times": np.round(deployment.times, 7).tolist(),
        "angles": np.round(deployment.angles, 7).tolist(),
        "offsets": np.round(deployment.offsets, 4).tolist(),
        "dmax": _sig(d.max(axis=1) if has_conn else np.zeros(len(d))),
        "worst": (d.argmax(axis=1) if has_conn else np.zeros(len(d), int)).tolist(),
        "energy": _sig((d ** 2).sum(axis=1)),
        "D_max": float(f"{deployment.D_max:.4g}"),
        "E_conn": float(f"{deployment.E_conn:.4g}"),
        "visible": _VISIBLE * max(1.0, float(np.linalg.norm(hi - lo))),
        "source": _curve(structure.source),
        "target": _curve(structure.target),
        "bounds": np.round(np.concatenate([lo, hi]), 4).tolist(),
        "status": int(deployment.status),
        "message": deployment.message,
    }


def viewer_html(structure: Structure, deployment: Deployment, *,
                title: str = "scissorfab deployment") -> str:
    """The viewer page for ``deployment`` of ``structure``, as one HTML string.

    The page has a slider for t, play/pause, the arms of both layers, the source and
    target curves, the part id under the pointer and the deflection at the current t.
    """
    data = json.dumps(viewer_data(structure, deployment, title=title),
                      separators=(",", ":"), allow_nan=False)
    # "</" would end the script element early.
    data = data.replace("</", "<\\/")
    template = resources.files("scissorfab").joinpath("data/viewer.html").read_text("utf-8")
    (_, a1), (_, a2) = arm_entries(structure)
    values = {"__TITLE__": escape(title), "__A1__": escape(a1), "__A2__": escape(a2)}
    return _PLACEHOLDER.sub(lambda m: values.get(m.group(0), data), template)
