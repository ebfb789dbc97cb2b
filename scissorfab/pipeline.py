"""The whole job as one Python call: design -> optimise -> simulate -> fabricate -> pictures.

This is the edge of the package: it reads and writes files, but never prints; progress
goes to an optional callback, and the CLI decides what to show. :func:`build` runs the
three steps of the application layer: the construction sized for the parts
(:mod:`.construction`), the design step (:mod:`.designing`: optimise, share parts, check
against :mod:`.acceptance`) and the make step (:mod:`.making`), in a staging folder that
is moved in only when everything was made.

    >>> import scissorfab
    >>> result = scissorfab.build("designs/circle-star.toml")      # doctest: +SKIP
    >>> result.metrics["D_max"], result.paths                       # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping

# The bars live in .acceptance; the names stay importable from here for tools and tests.
from .acceptance import (COARSE_GRIDS, COVER_BAR, END_DEFLECTION, SHAPE_BAR,  # noqa: F401
                         STRAIGHT_COVER_BAR, STRAIGHT_SHAPE_BAR, BuildCheck, check_build)
from .core.optimisation.optimize import DENSE_SAMPLES
from .errors import BuildError, FabricationError
from .io.staging import move_in, staging_folder
from .construction import (construct_and_fit, construct_design,  # noqa: F401
                           default_design_path, fit_as_drawn, fit_to_parts)
from .construction import load_design as _load
from .designing import DesignOutcome, design_structure, optimizer_separation
from .fitting import sizing_of
from .making import make_outputs, named

__all__ = ["DesignOutcome", "Result", "BuildError", "BuildCheck", "construct_design",
           "design_structure", "build", "check_build", "check_build_folder",
           "default_design_path", "optimizer_separation", "DENSE_SAMPLES"]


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
    sizing : str
        How the design was sized for its parts, one of :data:`.fitting.SIZINGS`: "as
        drawn", at its drawn size as a "line chain" or with "smaller parts", or "scaled"
        (``fit``).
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

    @property
    def sizing(self) -> str:
        """How the design was sized for its parts (``report.json``'s ``sizing``)."""
        return self.outcome.report["sizing"]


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
        filament (:mod:`scissorfab.fab.printed.slicer`; seconds to minutes a plate).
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
    report = dict(outcome.report, sizing=sizing_of(fitted))
    if fitted:
        report["messages"] = [fitted] + list(outcome.report["messages"])
        outcome = replace(outcome, messages=(fitted,) + tuple(outcome.messages))
    outcome = replace(outcome, report=report)
    # Everything is made in a staging folder beside out_dir and moved in at the end, so an
    # interrupted or failed build leaves the previous outputs as they were.
    with staging_folder(out_dir) as stage:
        try:
            structure, fab_result, bom, collisions, files, warnings = make_outputs(
                design, outcome, stage, samples=samples, allow_collisions=allow_collisions,
                pictures=pictures, say=say, slice_plates=slice_plates)
        except FabricationError as exc:
            raise named(design, exc) from None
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
