"""The design step of the build: construct (§5), optimise (§6), share parts, check.

:func:`design_structure` turns a design into the structure to make, with its Table 2
report; it writes nothing. The bars it holds the result to are in :mod:`.acceptance`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Mapping

from .acceptance import check_coarse_grids, check_ends, check_envelope, structure_metrics
from .construction import construct_and_fit
from .core.optimisation.table2 import DENSE_SAMPLES
from .errors import BuildError, Code, Problem
from .io.design_file import load_design
from .line_chains import falls_back_to_line_chain
from .part_sharing import (keep_constructed, run_constructed, share_parts,
                           tries_constructed_first)

__all__ = ["DesignOutcome", "design_structure", "optimizer_separation"]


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
        K of Eq. 12, overriding ``[optimize] samples`` (D_max: over :data:`DENSE_SAMPLES`).
    require_parts : bool
        Refuse, before optimising, printed parts that cannot be made at the drawn size
        (:class:`~.errors.SizeError`, saying at which scale they can).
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
        See ``require_parts``.
    """
    design = load_design(design)
    say = progress or (lambda stage, info=None: None)
    opts = dict(design.optimize)
    t0 = time.perf_counter()
    samples = int(samples if samples is not None else opts.get("samples", 100))
    weight = float(opts.get("weight", 1e-3))
    con, structure0, (before, dep0), measuring = _measured_construction(
        design, samples=samples, weight=weight, require_parts=require_parts,
        constructed=constructed, say=say)
    # time_limit bounds the whole step: the optimiser gets what is left, less a dense check.
    left = float(opts.get("time_limit") or 300.0) - (time.perf_counter() - t0) - measuring
    messages = list(con.messages)
    straight = bool(opts.get("straight_arms", False))
    if design.topology.get("method") == "line-chain":
        # straight, open and on both shapes already: nothing for the optimiser to improve
        optimize = straight = False
        messages.append("line chain: the optimiser is not run (straight arms, open chain, "
                        "envelope on both shapes)")
    optimiser = dict(samples=samples, weight=weight, optimizer=optimizer or opts.get(
        "optimizer", "fast"), max_iterations=opts.get("max_iterations"))
    share_options = dict(samples=samples, weight=weight, straight_arms=straight,
                         **optimizer_separation(design, structure0))
    early, kept = None, None  # early: the construction's tied run (False: refused)
    if (optimize or straight) and optimiser["optimizer"] == "fast":
        early, kept = _constructed_first(design, con, structure0, (before, dep0),
                                         options=share_options, time_left=0.5 * left, say=say)
    if kept is not None and isinstance(early, tuple):
        messages += [f"optimised with the shapes tied: {early[0].message}", kept.message]
        return _checked_outcome(design, con, (structure0, before, dep0),
                                (kept.structure, kept.after, kept.deployment),
                                result=early[0], parts=kept, straight=straight,
                                messages=messages)
    left = float(opts.get("time_limit") or 300.0) - (time.perf_counter() - t0) - measuring
    result, structure, after, dep = _optimise(
        design, structure0, (before, dep0), run=optimize or straight, straight=straight,
        options=dict(optimiser, time_limit=max(left, 1e-6)), say=say)
    if result is not None:
        messages.append(result.message)
    if result is None or result.structure is structure0:
        check_ends(design, dep, optimised=result is not None)
    parts = None
    if result is not None and result.optimizer == "fast":
        left = float(opts.get("time_limit") or 300.0) - (time.perf_counter() - t0)
        parts, structure, after, dep = _share(
            design, con, structure, after, dep, say=say, time_left=left, options=share_options,
            constructed_run=early or None, try_constructed=early is not False)
        messages.append(parts.message)
    return _checked_outcome(design, con, (structure0, before, dep0), (structure, after, dep),
                            result=result, parts=parts, straight=straight, messages=messages)


def _checked_outcome(design, con, topology: tuple, designed: tuple, *, result, parts,
                     straight: bool, messages: list) -> DesignOutcome:
    """The :class:`DesignOutcome` of the ``(structure, Table 2 row, deployment)`` of the
    construction and of the design, once the designed one passes the build's bars."""
    structure0, before, dep0 = topology
    structure, after, dep = designed
    if parts is None or not parts.tolerance:
        check_coarse_grids(design, structure)  # a shared structure passed it in _share
    metrics = structure_metrics(structure, after, dep, con)
    check_envelope(design, structure, metrics, con.quality, straight=straight)
    structure = structure.with_records(fabrication=design.fabrication.to_dict(),
                                       metrics=metrics)
    structure0 = structure0.with_records(metrics=structure_metrics(structure0, before, dep0,
                                                                   con))
    report = _report(design, before, after, result, parts, messages)
    return DesignOutcome(structure=structure, topology=structure0, construction=con,
                         optimization=result, deployment=dep, topology_deployment=dep0,
                         report=report, messages=tuple(messages))


def _measured_construction(design, *, samples: int, weight: float, require_parts: bool,
                           constructed, say):
    """``(construction, structure, (Table 2 row, dense deployment), seconds measuring)``
    of the design's construction, with its fabrication record."""
    from .core.optimisation.table2 import measure

    say("topology", {"name": design.name})
    t0 = time.perf_counter()
    con = _construct_checked(design, require_parts=require_parts, constructed=constructed)
    build_ms = (time.perf_counter() - t0) * 1e3
    structure0 = con.structure.with_records(fabrication=design.fabrication.to_dict())
    say("simulate", {"samples": DENSE_SAMPLES})
    t_measure = time.perf_counter()
    measured = measure(structure0, samples=samples, weight=weight, dense=DENSE_SAMPLES,
                       time_ms=build_ms)
    return con, structure0, measured, time.perf_counter() - t_measure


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
    from .core.optimisation.optimize import optimize as run_optimizer

    before, dep0 = measured
    if not run:
        if not dep0.success:
            # Locks, jumps, or poses the solver could not settle: either way no deployment
            # to stand behind (a ring near a bifurcation locks on one grid, not another).
            raise BuildError(Problem(
                "", "the constructed structure does not deploy: "
                    f"{dep0.message}", Code.DEPLOYMENT, where=design.name))
        return None, structure0, before, dep0
    say("optimize", {"units": structure0.n_units})
    result = run_optimizer(
        structure0, straight_arms=straight, measured=measured,
        progress=lambda it, e, d: say("iteration", {"iteration": it, "E": e, "D_max": d}),
        **options, **optimizer_separation(design, structure0))
    if not result.valid:
        raise BuildError(Problem(
            "", "the optimiser could not produce a valid "
                f"structure: {result.message}", Code.DEPLOYMENT, where=design.name))
    return result, result.structure, result.after, result.deployment


def _report(design, before, after, result, parts, messages) -> dict:
    """The ``report.json`` object of the design step: Table 2 columns for both results,
    the optimiser's verdict, the part sharing and every message."""
    from .core.optimisation.table2 import table2_report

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


def _share(design, con, structure, after, dep, *, options, time_left, say,
           constructed_run=None, try_constructed: bool = True):
    """Few distinct parts (:mod:`.part_sharing`), kept only when the build's own checks
    pass on the shared structure. Returns ``(outcome, structure, after, deployment)``.
    ``try_constructed`` False: the construction's shapes are not tried (the build's bars
    refused them already)."""
    say("share", {"arms": structure.n_arms})
    parts = share_parts(design, structure, after, dep, say=say, time_left=time_left,
                        optimize_options=options,
                        constructed=con.structure if try_constructed else None,
                        constructed_run=constructed_run)
    if not parts.tolerance:
        return parts, structure, after, dep
    try:
        _check_shared(design, con, parts, straight=bool(options.get("straight_arms")))
    except BuildError as err:
        return parts.refused(str(err)), structure, after, dep
    return parts, parts.structure, parts.after, parts.deployment


def _check_shared(design, con, parts, *, straight: bool) -> None:
    """The build's bars on a shared structure (raises :class:`BuildError`)."""
    check_coarse_grids(design, parts.structure)
    check_envelope(design, parts.structure,
                   structure_metrics(parts.structure, parts.after, parts.deployment, con),
                   con.quality, straight=straight)


def _constructed_first(design, con, structure0, measured, *, options, time_left, say):
    """``(run, kept)``: the construction's own shapes tied (:func:`.part_sharing.run_constructed`,
    None when the design sets no ``part_fit``) and, when they meet the design's budgets and
    the build's bars, the sharing outcome that keeps them without an untied optimisation
    (else None). A run the build's bars refuse is ``(False, None)``: sharing after the
    untied optimisation then tries its tolerances, not these shapes again."""
    if not tries_constructed_first(design, structure0):
        return None, None
    say("share", {"arms": structure0.n_arms, "stage": "the construction's shapes first"})
    run = run_constructed(design, structure0, optimize_options=options, time_left=time_left)
    kept = keep_constructed(design, structure0, *measured, run, optimize_options=options)
    if kept is not None:
        try:
            _check_shared(design, con, kept, straight=bool(options.get("straight_arms")))
        except BuildError:
            return False, None
    return run, kept


def optimizer_separation(design, structure) -> dict:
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
