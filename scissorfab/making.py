"""The make step of the build: fabrication files, bill of materials, assembly guide,
pictures, the structure file and the report, written into one folder.

:func:`make_outputs` takes the design step's :class:`.designing.DesignOutcome`; a part
that cannot be made raises :class:`~.errors.BuildError` before anything is kept.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import BuildError, Code, Problem

__all__ = ["make_outputs", "named"]


def make_outputs(design, outcome, out_dir: Path, *, samples, allow_collisions, pictures, say,
                 slice_plates=True):
    """Write every output of ``outcome`` into ``out_dir``.

    Returns
    -------
    tuple
        ``(structure, fabrication result, BOM, collisions, paths, warnings)``.
    """
    from .fab.bom import write_bom
    from .fab.guide import write_assembly_guide

    params = design.fabrication
    say("fabricate", {"process": params.process, "arms": outcome.structure.n_arms})
    make = _make_wood if params.process == "wood" else _make_print
    made = make(design, outcome, out_dir, samples=samples, allow_collisions=allow_collisions,
                say=say)
    structure, paths = made.structure, list(made.paths)
    warnings = list(outcome.messages) + list(made.warnings)
    estimate = []
    if slice_plates:
        from .fab.printed.slicer import slice_for_bom

        estimate = slice_for_bom(paths, params, progress=lambda n: say("slice", {"plate": n}))
    bom = write_bom(structure, params, out_dir, name=design.name, pin_volume=made.pin_volume,
                    extra_lines=estimate)
    paths += list(bom.paths)
    paths.append(write_assembly_guide(structure, params, out_dir, name=design.name))
    paths += _write_records(design, outcome, made, out_dir, pictures=pictures,
                            warnings=warnings, say=say)
    return structure, made.result, bom, made.collisions, paths, warnings


@dataclass(frozen=True, slots=True)
class _Made:
    """What one process made.

    Attributes
    ----------
    structure : Structure
        The structure built, with the process's fabrication record.
    deployment : Deployment
    built : str
        "optimized", or "topology" when the constructed geometry was built.
    result : object
        The process's result (``PrintResult``, or the wood files).
    paths : list of Path
    warnings : list of str
    collisions : int
    pin_volume : float or None
        Printed pins' volume (mm^3), for the BOM.
    """

    structure: Any
    deployment: Any
    built: str
    result: Any
    paths: list
    warnings: list
    collisions: int
    pin_volume: float | None = None


def _built(outcome) -> str:
    return "optimized" if outcome.optimization is not None else "topology"


def _make_wood(design, outcome, out_dir: Path, *, samples, allow_collisions, say) -> _Made:
    """Cut list, DXF and the clearance report of a wooden structure."""
    from .fab.wood.wood import check_wood_clearance, write_wood_outputs

    params, structure = design.fabrication, outcome.structure
    # Wooden slats of one layer that overlap cannot fold either: the print check.
    say("fabricate", {"stage": f"checking clearance at {samples + 2} times"})
    checked = check_wood_clearance(structure, params, out_dir, samples=samples,
                                   allow_collisions=allow_collisions)
    if not checked.success:
        raise BuildError(Problem(
            "", f"{checked.message}"
                f"{_describe_packing(design, structure)} (pass --allow-collisions "
                "to build anyway)", Code.COLLISION, where=design.name))
    files = write_wood_outputs(structure, params, out_dir, name=design.name)
    return _Made(structure, outcome.deployment, _built(outcome), files,
                 [checked.path] + list(files), list(checked.warnings),
                 len(checked.clearance.collisions))


def _make_print(design, outcome, out_dir: Path, *, samples, allow_collisions, say) -> _Made:
    """Printed solids, plates, STEP and the clearance report; the constructed geometry
    when the optimised one collides and it clears."""
    from .fab.printed.print_job import fabricate_print

    params = design.fabrication
    structure, deployment, built = outcome.structure, outcome.deployment, _built(outcome)
    warnings = []

    def make(candidate):
        return fabricate_print(candidate, params, out_dir, samples=samples,
                               allow_collisions=allow_collisions,
                               progress=lambda s: say("fabricate", {"stage": s}))

    fab_result = make(structure)
    if not fab_result.success and outcome.optimization is not None:
        # The optimiser knows nothing of arm widths: when its geometry collides and the
        # constructed one clears, build the constructed one and say what it costs.
        first = fab_result.message
        fallback = make(outcome.topology)
        if fallback.success:
            fab_result, structure, built = fallback, outcome.topology, "topology"
            deployment = outcome.topology_deployment
            warnings.append(
                f"the optimised geometry collides ({first}); built the constructed "
                f"geometry, which clears: D_max {structure.metrics['D_max']:.3g} mm, "
                f"{structure.metrics['D_max'] / max(params.hole_clearance, 1e-12):.2g} of "
                "the hole clearance")
    if not fab_result.success:
        raise BuildError(Problem(
            "", f"{fab_result.message}"
                f"{_describe_packing(design, structure)} (pass --allow-collisions "
                "to build anyway)", Code.COLLISION, where=design.name))
    return _Made(fab_result.structure.with_records(metrics=structure.metrics), deployment,
                 built, fab_result, list(fab_result.files),
                 warnings + list(fab_result.warnings), len(fab_result.clearance.collisions),
                 fab_result.pin_volume)


def _write_records(design, outcome, made: _Made, out_dir: Path, *, pictures, warnings,
                   say) -> list:
    """The pictures, structure.json and report.json of what was made."""
    from .io.atomic import write_text
    from .io.structure_file import write_structure

    paths = []
    if pictures:
        from .viz import write_pictures

        say("pictures", {})
        before = None
        if made.built == "optimized":
            before = (outcome.topology, outcome.topology_deployment)
        paths += list(write_pictures(made.structure, made.deployment, out_dir, before=before,
                                     title=design.name))
    paths.append(write_structure(made.structure, out_dir / "structure.json"))
    report = dict(outcome.report)
    report["built"] = made.built
    report["notes"] = [w for w in warnings if w]
    paths.append(write_text(out_dir / "report.json",
                            json.dumps(report, indent=1, default=float) + "\n"))
    return paths


def named(design, exc):
    """A fabrication error of a design's parameters, led by the design file."""
    where = str(design.path) if design.path is not None else design.name
    return exc if exc.where == where else exc.located(where)


def _describe_packing(design, structure) -> str:
    """Why arms collide whatever the optimiser does: at t = 0 the units stand closer than an
    arm is wide (the source's length shared among them; with four layers, same-layer arms
    are two units apart), or "" when they do not."""
    if structure.source is None:
        return ""
    params = design.fabrication
    apart = 2 if params.layers == 4 else 1
    spacing = structure.source.length / structure.n_units
    width = params.arm_width
    if apart * spacing >= width:
        return ""
    more = ("; or set fabrication.layers = 4, so that neighbouring units are on different "
            "layers" if params.process == "wood" and params.layers == 2
            and params.pin_kind == "m3" else "")
    return (f"; at t = 0 its {structure.n_units} units stand {spacing:.3g} mm apart along "
            f"the source on average, closer than fabrication.arm_width {width:g} mm: make "
            f"the arms narrower or the shapes larger{more}")
