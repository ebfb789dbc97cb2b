"""Pictures of a deployment: frames (SVG), motion (GIF), deflection plot, browser viewer.

Drawing itself is string generation in :mod:`scissorfab.viz.drawing`; this package adds
the raster GIF (Pillow), the plots and the viewer page, and writes files atomically.
"""

from __future__ import annotations

from pathlib import Path

from ..core.kinematics.simulate import Deployment
from ..core.model.structure import Structure
from ..errors import Code, Problem, StructureError
from ..atomic import write_bytes, write_text
from .deployment import deployment_gif, deployment_svg, with_envelope_curves
from .plots import deflection_svg
from .viewer import viewer_html

__all__ = ["PICTURES", "deployment_svg", "deployment_gif", "deflection_svg", "viewer_html",
           "with_envelope_curves", "write_pictures"]

PICTURES = ("deployment.svg", "deployment.gif", "deflection.svg", "viewer.html")


def write_pictures(structure: Structure, deployment: Deployment, out_dir, *,
                   before=None, title: str | None = None) -> list[Path]:
    """Write deployment.svg, deployment.gif, deflection.svg and viewer.html into ``out_dir``.

    Parameters
    ----------
    structure : Structure
    deployment : Deployment
        :func:`scissorfab.core.kinematics.simulate.simulate` of ``structure``.
    out_dir : path-like
        Created when missing.
    before : (Structure, Deployment), optional
        The unoptimised result; its deflections join the plot as "before optimisation".
    title : str, optional
        Title of the pictures (default: the directory name).

    Returns
    -------
    list of Path
        The files written, in the order of :data:`PICTURES`.
    """
    if not isinstance(structure, Structure):
        raise StructureError(Problem("structure", "must be a Structure", Code.VALUE))
    if not isinstance(deployment, Deployment):
        raise StructureError(Problem(
            "deployment", "must be a Deployment from simulate()", Code.VALUE))
    before_dep = None
    if before is not None:
        if (not isinstance(before, (tuple, list)) or len(before) != 2
                or not isinstance(before[1], Deployment)):
            raise StructureError(Problem(
                "before", "must be a (structure, deployment) pair", Code.VALUE))
        before_dep = before[1]
    out = Path(out_dir)
    name = title or out.resolve().name
    texts = {
        "deployment.svg": deployment_svg(structure, deployment, title=f"{name}: deployment"),
        "deflection.svg": deflection_svg(deployment, before=before_dep,
                                         title=f"{name}: connection deflection"),
        "viewer.html": viewer_html(structure, deployment, title=f"{name}: deployment viewer"),
    }
    gif = deployment_gif(structure, deployment)
    paths = []
    for file in PICTURES:
        path = out / file
        if file in texts:
            write_text(path, texts[file])
        else:
            write_bytes(path, gif)
        paths.append(path)
    return paths
