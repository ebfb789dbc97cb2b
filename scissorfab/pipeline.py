"""The whole job as one Python call: design -> optimise -> simulate -> fabricate -> pictures.

This is the edge of the package: it reads and writes files, but never prints; progress
goes to an optional callback, and the CLI decides what to show.

    >>> import scissorfab
    >>> result = scissorfab.build("designs/circle-star.toml")      # doctest: +SKIP
    >>> result.metrics["D_max"], result.paths                       # doctest: +SKIP
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping

# The bars live in .acceptance; the names stay importable from here for tools and tests.
from .acceptance import (COARSE_GRIDS, COVER_BAR, END_DEFLECTION, SHAPE_BAR,  # noqa: F401
                         STRAIGHT_COVER_BAR, STRAIGHT_SHAPE_BAR)
from .acceptance import check_coarse_grids as _check_coarse_grids
from .acceptance import check_ends as _check_ends
from .acceptance import check_envelope as _check_envelope
from .acceptance import structure_metrics as _metrics
from .core.optimize import DENSE_SAMPLES
from .errors import BuildError, FabricationError
from .io.staging import move_in, staging_folder
from .construction import (construct_and_fit, construct_design,  # noqa: F401
                           default_design_path, fit_as_drawn, fit_to_parts)
from .construction import load_design as _load
from .line_chains import falls_back_to_line_chain
from .part_sharing import share_parts

__all__ = ["DesignOutcome", "Result", "BuildError", "construct_design", "design_structure",
           "build", "check_build_folder", "default_design_path", "DENSE_SAMPLES"]


@dataclass(frozen=True, slots=True)
class DesignOutcome:
    """A designed (and possibly optimised) structure with its Table 2 report.

    Attributes
    ----------
    structure : Structure
        The structure to write, with ``metrics`` and ``fabrication`` filled.
    topology : Structure
        The structure as topology construction made it.
    construction : Construction
    optimization : OptimizeResult or None
        None with ``optimize=False``.
    deployment, topology_deployment : Deployment
        Dense simulations of ``structure`` and of ``topology``.
    report : Mapping
        The ``report.json`` object (Table 2 columns for both results).
    messages : tuple of str
    """

    structure: object
    topology: object
    construction: object
    optimization: object
    deployment: object
    topology_deployment: object
    report: Mapping
    messages: tuple = ()


@dataclass(frozen=True, slots=True)
class Result:
    """What :func:`build` made.

    Attributes
    ----------
    name : str
    out_dir : Path
    structure : Structure
    outcome : DesignOutcome
    metrics : Mapping
        D_max (dense grid), E_shape, E_conn, units, arms, collisions.
    paths : tuple of Path
        Every file written.
    fabrication : object
        The print or wood result (``PrintResult`` or list of paths).
    bom : BomResult
    """

    name: str
    out_dir: Path
    structure: object
    outcome: DesignOutcome
    metrics: Mapping
    paths: tuple
    fabrication: object = None
    bom: object = None
    warnings: tuple = field(default_factory=tuple)


def design_structure(design, *, optimize: bool = True, optimizer: str | None = None,
                     samples: int | None = None, require_parts: bool = False,
                     constructed: tuple | None = None,
                     progress: Callable | None = None) -> DesignOutcome:
    """Topology construction (§5), then geometry optimisation (§6), verified densely.

    Parameters
    ----------
    design : Design or path
    optimize : bool
        Run the optimiser (open structures skip it: they deploy with D = 0).
    optimizer : {"fast", "paper"}, optional
        Overrides ``[optimize] optimizer``.
    samples : int, optional
        K of Eq. 12; overrides ``[optimize] samples``. D_max is always measured over
        :data:`DENSE_SAMPLES` samples.
    require_parts : bool
        Refuse, before optimising, a printed design whose constructed parts overlap or
        whose beams cannot carry their holes (:class:`~.errors.SizeError`, saying at which
        scale it builds).
    constructed : tuple, optional
        ``(construction, fit)`` of this very design from
        ``construct_and_fit(design, measure=True)``, used instead of constructing again.
    progress : callable, optional
        ``progress(stage, info)`` with ``info`` a dict (iteration, E, D_max for the optimiser).

    Raises
    ------
    BuildError
        When neither the optimised nor the constructed structure is valid.
    SizeError
        With ``require_parts``, when the parts cannot be made at the drawn size.
    """
    from .core.optimize import measure

    design = _load(design)
    say = progress or (lambda stage, info=None: None)
    opts = dict(design.optimize)
    say("topology", {"name": design.name})
    t0 = time.perf_counter()
    con = _construct_checked(design, require_parts=require_parts, constructed=constructed)
    build_ms = (time.perf_counter() - t0) * 1e3
    samples = int(samples if samples is not None else opts.get("samples", 100))
    weight = float(opts.get("weight", 1e-3))
    fab = design.fabrication.to_dict()
    structure0 = con.structure.with_records(fabrication=fab)
    say("simulate", {"samples": DENSE_SAMPLES})
    t_measure = time.perf_counter()
    before, dep0 = measure(structure0, samples=samples, weight=weight, dense=DENSE_SAMPLES,
                           time_ms=build_ms)
    # time_limit bounds the whole step: the optimiser gets what is left, less a dense check.
    now = time.perf_counter()
    left = float(opts.get("time_limit") or 300.0) - (now - t0) - (now - t_measure)
    messages = list(con.messages)
    straight = bool(opts.get("straight_arms", False))
    if design.topology.get("method") == "line-chain":
        # straight, open and on both shapes already: nothing for the optimiser to improve
        optimize = straight = False
        messages.append("line chain: the optimiser is not run (straight arms, open chain, "
                        "envelope on both shapes)")
    result, structure, after, dep = _optimise(
        design, structure0, (before, dep0), run=optimize or straight, straight=straight,
        options=dict(samples=samples, weight=weight, time_limit=max(left, 1e-6),
                     optimizer=optimizer or opts.get("optimizer", "fast"),
                     max_iterations=opts.get("max_iterations")), say=say)
    if result is not None:
        messages.append(result.message)
    if result is None or result.structure is structure0:
        _check_ends(design, dep, optimised=result is not None)
    parts = None
    if result is not None and result.optimizer == "fast":
        left = float(opts.get("time_limit") or 300.0) - (time.perf_counter() - t0)
        parts, structure, after, dep = _share(
            design, con, structure, after, dep, say=say, time_left=left, options=dict(
                samples=samples, weight=weight, straight_arms=straight,
                **_separation(design, structure0)))
        messages.append(parts.message)
    if parts is None or not parts.tolerance:
        _check_coarse_grids(design, structure)  # a shared structure passed it in _share
    metrics = _metrics(structure, after, dep, con)
    _check_envelope(design, structure, metrics, con.quality, straight=straight)
    structure = structure.with_records(fabrication=fab, metrics=metrics)
    structure0 = structure0.with_records(metrics=_metrics(structure0, before, dep0, con))
    report = _report(design, before, after, result, parts, messages)
    return DesignOutcome(structure=structure, topology=structure0, construction=con,
                         optimization=result, deployment=dep, topology_deployment=dep0,
                         report=report, messages=tuple(messages))


def _construct_checked(design, *, require_parts: bool, constructed=None):
    """The design's construction (``constructed``'s when given); with ``require_parts``,
    refused (:class:`SizeError`) when its printed parts cannot be made at the drawn size."""
    con, fit = constructed or construct_and_fit(design, measure=require_parts)
    if require_parts and fit is not None and fit.need.overlaps:
        from .errors import SizeError
        from .fitting import size_advice

        raise SizeError(size_advice(design, fit))
    return con


def _optimise(design, structure0, measured, *, run: bool, straight: bool, options: dict,
              say):
    """Geometry optimisation (§6) of the constructed structure, or the structure as
    constructed; ``(result or None, structure, after, deployment)``.

    Raises
    ------
    BuildError
        When the optimiser finds no valid structure, or (not optimised) the constructed
        one does not deploy.
    """
    from .core.optimize import optimize as run_optimizer

    before, dep0 = measured
    if not run:
        if not dep0.success:
            # Locks, jumps, or poses the solver could not settle: either way no deployment
            # to stand behind (a ring near a bifurcation locks on one grid, not another).
            raise BuildError(f"{design.name}: the constructed structure does not deploy: "
                             f"{dep0.message}")
        return None, structure0, before, dep0
    say("optimize", {"units": structure0.n_units})
    result = run_optimizer(
        structure0, straight_arms=straight, measured=measured,
        progress=lambda it, e, d: say("iteration", {"iteration": it, "E": e, "D_max": d}),
        **options, **_separation(design, structure0))
    if not result.valid:
        raise BuildError(f"{design.name}: the optimiser could not produce a valid "
                         f"structure: {result.message}")
    return result, result.structure, result.after, result.deployment


def _report(design, before, after, result, parts, messages) -> dict:
    """The ``report.json`` object of the design step: Table 2 columns for both results,
    the optimiser's verdict, the part sharing and every message."""
    from .core.optimize import table2_report

    report = dict(table2_report(before, after))
    report["name"] = design.name
    report["optimized_run"] = result is not None
    if result is not None:
        report["optimizer"] = {"name": result.optimizer, "success": result.success,
                               "status": result.status, "message": result.message}
    if parts is not None:
        report["parts"] = parts.to_dict()
    report["messages"] = messages
    return report


# An open pair whose straight arms the paper's construction cannot give is built as a line
# chain instead (:func:`.line_chains.falls_back_to_line_chain`).
design_structure = falls_back_to_line_chain(design_structure)


def _share(design, con, structure, after, dep, *, options, time_left, say):
    """Few distinct parts (:mod:`.part_sharing`), kept only when the build's own checks
    pass on the shared structure. Returns ``(outcome, structure, after, deployment)``."""
    say("share", {"arms": structure.n_arms})
    parts = share_parts(design, structure, after, dep, say=say, time_left=time_left,
                        optimize_options=options, constructed=con.structure)
    if not parts.tolerance:
        return parts, structure, after, dep
    try:
        _check_coarse_grids(design, parts.structure)
        _check_envelope(design, parts.structure,
                        _metrics(parts.structure, parts.after, parts.deployment, con),
                        con.quality, straight=bool(options.get("straight_arms")))
    except BuildError as err:
        return parts.refused(str(err)), structure, after, dep
    return parts, parts.structure, parts.after, parts.deployment


def _separation(design, structure) -> dict:
    """The optimiser's ``separation`` and ``contact`` for the design's arms (mm).

    Beams of one layer collide when their centre lines come within an arm width
    (fab/clearance.py: gap = distance - the two half widths); the pin play lets an arm
    shift by the hole clearance, kept as margin. Arms whose beams cannot even carry their
    holes get no separation: they cannot be made at this size whatever the optimiser does
    (``build`` says so), and on a structure smaller than one arm width every pair of arms
    would be a candidate.
    """
    params = design.fabrication
    if params.beam_problems(structure.beam_lengths, structure.topology.ids):
        return {}
    return {"separation": params.arm_width + params.hole_clearance,
            "contact": params.arm_width}


def build(design=None, *, out=None, process: str | None = None, optimize: bool = True,
          samples: int = 51, allow_collisions: bool = False, pictures: bool = True,
          slice_plates: bool = True, fit: bool = False,
          progress: Callable | None = None) -> Result:
    """Run the whole job and write every output into ``out`` (default ``output/<name>/``).

    Parameters
    ----------
    design : Design, path or None
        None builds the default design shipped in the package.
    out : path, optional
    process : {"print", "wood"}, optional
        Overrides ``[fabrication] process``.
    optimize : bool
    samples : int
        Interior times of the clearance check (both processes).
    allow_collisions : bool
        Write print files even when parts collide; also skips the refusal, before
        optimising, of printed parts that cannot be made at the drawn size.
    pictures : bool
        Write deployment.svg/.gif, deflection.svg and viewer.html.
    slice_plates : bool
        Slice the plates with PrusaSlicer, when installed, for the BOM's print time and
        filament (:mod:`scissorfab.fab.slicer`; seconds to minutes a plate).
    fit : bool
        Build a printed design whose parts cannot be made at its drawn size at the least
        scale at which they can (:func:`fit_to_parts`), and say so in the warnings.
    progress : callable, optional
        ``progress(stage, info)``.

    Raises
    ------
    SizeError
        A printed design whose parts cannot be made at its drawn size (without ``fit``
        or ``allow_collisions``), or at any size.
    """
    from .fab.params import FabricationParams

    design = _load(design)
    say = progress or (lambda stage, info=None: None)
    if process is not None and process != design.fabrication.process:
        # A process switch takes that process's own material defaults (PLA, plywood).
        params = FabricationParams.from_mapping(
            {k: v for k, v in design.fabrication.to_dict().items()
             if k not in ("material", "density")}, process=process)
        design = replace(design, fabrication=params)
    out_dir = check_build_folder(design, out)
    fitted, constructed = "", None
    if fit and design.fabrication.process == "print":
        design, fitted, constructed = fit_to_parts(design, say=say)
    elif design.fabrication.process == "print" and not allow_collisions:
        design, fitted, constructed = fit_as_drawn(design)
    outcome = design_structure(design, optimize=optimize, progress=progress,
                               require_parts=not allow_collisions, constructed=constructed)
    if fitted:
        report = dict(outcome.report, messages=[fitted] + list(outcome.report["messages"]))
        outcome = replace(outcome, messages=(fitted,) + tuple(outcome.messages), report=report)
    # Everything is made in a staging folder beside out_dir and moved in at the end, so an
    # interrupted or failed build leaves the previous outputs as they were.
    with staging_folder(out_dir) as stage:
        try:
            structure, fab_result, bom, collisions, files, warnings = _make_outputs(
                design, outcome, stage, samples=samples, allow_collisions=allow_collisions,
                pictures=pictures, say=say, slice_plates=slice_plates)
        except FabricationError as exc:
            raise _named(design, exc) from None
        paths = move_in(stage, out_dir, files)
    metrics = dict(structure.metrics)
    metrics["collisions"] = collisions
    return Result(name=design.name, out_dir=out_dir, structure=structure, outcome=outcome,
                  metrics=metrics, paths=tuple(dict.fromkeys(paths)), fabrication=fab_result,
                  bom=bom, warnings=tuple(warnings))


def check_build_folder(design, out=None) -> Path:
    """The folder ``build`` writes, checked before any work (``io.output_paths``): ``out``,
    else ``output/<name>``; never a folder holding the user's own files or an input."""
    from .io.output_paths import BUILD_OUTPUTS, check_default_folder, check_output_folder

    folder = Path(out) if out is not None else check_default_folder(design.name)
    return check_output_folder(folder, flag="--out" if out is not None else "",
                               outputs=BUILD_OUTPUTS, inputs=design.inputs)


def _named(design, exc):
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


def _make_outputs(design, outcome, out_dir: Path, *, samples, allow_collisions, pictures, say,
                  slice_plates=True):
    """Write every output of ``outcome`` into ``out_dir``; returns what was made."""
    from .fab.bom import write_bom
    from .fab.guide import write_assembly_guide
    from .io.atomic import write_text
    from .io.structure_file import write_structure

    params = design.fabrication
    structure, deployment = outcome.structure, outcome.deployment
    built = "optimized" if outcome.optimization is not None else "topology"
    paths, warnings = [], list(outcome.messages)
    collisions, pin_volume = None, None
    say("fabricate", {"process": params.process, "arms": structure.n_arms})
    if params.process == "wood":
        from .fab.wood import check_wood_clearance, write_wood_outputs

        # Wooden slats of one layer that overlap cannot fold either: the print check.
        say("fabricate", {"stage": f"checking clearance at {samples + 2} times"})
        checked = check_wood_clearance(structure, params, out_dir, samples=samples,
                                       allow_collisions=allow_collisions)
        if not checked.success:
            raise BuildError(f"{design.name}: {checked.message}"
                             f"{_describe_packing(design, structure)} (pass --allow-collisions "
                             "to build anyway)")
        paths.append(checked.path)
        warnings += list(checked.warnings)
        collisions = len(checked.clearance.collisions)
        fab_result = write_wood_outputs(structure, params, out_dir, name=design.name)
        paths += list(fab_result)
    else:
        from .fab.print_job import fabricate_print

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
            raise BuildError(f"{design.name}: {fab_result.message}"
                             f"{_describe_packing(design, structure)} (pass --allow-collisions "
                             "to build anyway)")
        paths += list(fab_result.files)
        warnings += list(fab_result.warnings)
        collisions = len(fab_result.clearance.collisions)
        pin_volume = fab_result.pin_volume
        structure = fab_result.structure.with_records(metrics=structure.metrics)
    estimate = []
    if slice_plates:
        from .fab.slicer import slice_for_bom

        estimate = slice_for_bom(paths, params, progress=lambda n: say("slice", {"plate": n}))
    bom = write_bom(structure, params, out_dir, name=design.name, pin_volume=pin_volume,
                    extra_lines=estimate)
    paths += list(bom.paths)
    paths.append(write_assembly_guide(structure, params, out_dir, name=design.name))
    if pictures:
        from .viz import write_pictures

        say("pictures", {})
        before = None
        if built == "optimized":
            before = (outcome.topology, outcome.topology_deployment)
        paths += list(write_pictures(structure, deployment, out_dir, before=before,
                                     title=design.name))
    paths.append(write_structure(structure, out_dir / "structure.json"))
    report = dict(outcome.report)
    report["built"] = built
    report["notes"] = [w for w in warnings if w]
    paths.append(write_text(out_dir / "report.json",
                            json.dumps(report, indent=1, default=float) + "\n"))
    return structure, fab_result, bom, collisions, paths, warnings
