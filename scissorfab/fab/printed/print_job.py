"""3D-print fabrication of a structure: every print output in one call.

:func:`fabricate_print` checks the parameters and the joints, simulates the deployment,
checks clearance over it and writes ``clearance.json``; unless a collision stops it
(``allow_collisions=False``), it then builds every solid and writes ``plate.3mf``,
``plate.stl`` (more plates as ``plate-2.*``...), ``assembly.stl``, ``assembly.step`` and
``structure.json`` (the structure with these parameters in its ``fabrication`` record).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from ...atomic import write_text
from ...core.kinematics.simulate import simulate
from ...core.model.structure import Structure
from ...structure_json import write_structure
from ..clearance import (RATIO_WARNING, ClearanceResult, check_clearance, clearance_report,
                        deflection_ratio, sample_times)
from .layout import PlateLayout, lay_out
from .mesh_export import write_assembly_stl, write_plates
from ..params import FabricationParams
from ..pins import PinPlan, joint_parts, plan_pins
from .slicer import material_warning, project_config
from ..solids import build_arms, check_structure, unmarked_warnings
from .step import write_step

__all__ = ["PrintResult", "fabricate_print"]


@dataclass(frozen=True, slots=True)
class PrintResult:
    """What :func:`fabricate_print` made.

    Attributes
    ----------
    out_dir : Path
    files : tuple of Path
        Every file written, ``clearance.json`` first.
    structure : Structure
        The input with ``params`` recorded in its ``fabrication`` object.
    params : FabricationParams
    clearance : ClearanceResult
    plan : PinPlan
    layout : PlateLayout or None
        None when a collision stopped the build.
    n_parts : int
        Parts to print.
    n_plates : int
    deflection_ratio : float
        D_max / hole_clearance (inf when the clearance is 0 and the structure deflects).
    pin_volume : float
        Volume of one joint's printed parts (pin and cap, or snap pin), 0 for hardware
        (mm^3).
    warnings : tuple of str
    timings : Mapping of str to float
        Seconds per stage.
    success : bool
        Outputs written and no collision (or collisions allowed).
    status : int
        0 built, 1 stopped by collisions.
    message : str
    """

    out_dir: Path
    files: tuple
    structure: Structure
    params: FabricationParams
    clearance: ClearanceResult
    plan: PinPlan
    layout: PlateLayout | None
    n_parts: int
    n_plates: int
    deflection_ratio: float
    pin_volume: float
    warnings: tuple
    timings: Mapping
    success: bool
    status: int
    message: str


def fabricate_print(structure: Structure, params: FabricationParams, out_dir, *,
                    allow_collisions: bool = False, samples: int = 51,
                    progress: Callable[[str], None] | None = None) -> PrintResult:
    """Make every 3D-print output of ``structure`` in ``out_dir``.

    Parameters
    ----------
    structure : Structure
    params : FabricationParams
    out_dir : path
    allow_collisions : bool
        Build even when parts collide during the deployment.
    samples : int
        Interior times of the clearance check; t = 0 and t = 1 are added.
    progress : callable, optional
        Called with a short description of each stage as it starts.

    Returns
    -------
    PrintResult
        A collision is reported in the result (``status`` 1), not raised; invalid
        parameters raise :class:`~scissorfab.errors.FabricationError`.
    """
    say = progress or (lambda _msg: None)
    out_dir = Path(out_dir)
    timings = {}
    clock = time.perf_counter()

    def lap(name):
        nonlocal clock
        now = time.perf_counter()
        timings[name] = now - clock
        clock = now

    check_structure(structure, params)
    plan = plan_pins(structure, params)
    out_dir.mkdir(parents=True, exist_ok=True)
    with _StepWriter(structure, params, plan, out_dir / "assembly.step") as step:
        return _fabricate(structure, params, out_dir, plan, step, allow_collisions=allow_collisions,
                          samples=samples, say=say, timings=timings, lap=lap)


def _fabricate(structure, params, out_dir, plan, step, *, allow_collisions, samples, say,
               timings, lap) -> PrintResult:
    """:func:`fabricate_print` once the joints are planned and ``step`` is under way."""
    say(f"simulating and checking clearance at {samples + 2} times")
    times = sample_times(samples)
    dep = simulate(structure, times=times)
    clearance = check_clearance(structure, params, times=times, deployment=dep, plan=plan)
    lap("clearance")
    ratio = deflection_ratio(clearance.D_max, params.hole_clearance)
    warnings = list(plan.problems) + [w for w in (material_warning(params),) if w]
    if ratio > RATIO_WARNING:
        warnings.append(f"deflection: D_max {clearance.D_max:.3g} mm is {ratio:.3g} x the "
                        f"hole clearance {params.hole_clearance:g} mm (above "
                        f"{RATIO_WARNING:g}): the pin play may not absorb it")
    if not clearance.complete:
        warnings.append(f"deployment: {clearance.deployment_message}; clearance was checked "
                        f"up to t = {clearance.times[-1]:.4g} only")
    if clearance.collisions and allow_collisions:
        warnings.append(f"collisions: {len(clearance.collisions)} colliding pair(s) allowed")
    report_path = out_dir / "clearance.json"

    def report():
        return json.dumps(clearance_report(clearance, params, plan, warnings), indent=1) + "\n"

    files = [write_text(report_path, report())]
    recorded = structure.with_records(fabrication=params.to_dict())
    if clearance.collisions and not allow_collisions:
        return PrintResult(out_dir, tuple(files), recorded, params, clearance, plan, None, 0, 0,
                           ratio, 0.0, tuple(warnings), MappingProxyType(timings), False, 1,
                           f"not built: {clearance.message}")
    say(f"building {structure.n_arms} arms and {plan.n_joints} joints")
    arms = build_arms(structure, params)
    joints = joint_parts(plan, params)
    warnings += unmarked_warnings(arms)
    parts = arms + joints
    printed = [p for p in parts if p.printed]
    per_joint = len(joints) // max(plan.n_joints, 1)       # pin and cap, or one snap pin
    pin_volume = float(sum(p.volume for p in joints[:per_joint] if p.printed)) if joints else 0.0
    lap("solids")
    say(f"laying {len(printed)} parts on {params.plate[0]:g} x {params.plate[1]:g} mm plates")
    outlines = [np.asarray(p.solid.to_mesh64().vert_properties)[:, :2] for p in printed]
    layout = lay_out(outlines, [p.id for p in printed], plate=params.plate,
                     spacing=params.spacing, headings=[p.text_angle for p in printed])
    files += write_plates(printed, layout, out_dir, config=project_config(params))
    lap("plates")
    say("writing assembly.stl")
    files.append(write_assembly_stl(parts, out_dir / "assembly.stl"))
    lap("assembly_stl")
    say("writing assembly.step (OpenCASCADE)")
    files.append(step.finish())
    lap("step")
    files.append(write_structure(recorded, out_dir / "structure.json"))
    write_text(report_path, report())          # with the warnings found while building
    lap("records")
    message = (f"{len(printed)} parts on {layout.n_plates} plate(s); "
               f"{clearance.message}")
    return PrintResult(out_dir, tuple(files), recorded, params, clearance, plan, layout,
                       len(printed), layout.n_plates, ratio, pin_volume, tuple(warnings),
                       MappingProxyType(timings), True, 0, message)


class _StepWriter:
    """``assembly.step``, written by a forked process while the rest is made.

    The STEP export (OpenCASCADE, about half of the fabrication, a good part of it the
    import of build123d) needs only the structure, the parameters and the joint plan, so
    it runs beside the clearance check, the solids and the plates, in a forked process
    while this one has not loaded OpenCASCADE itself. The child writes into a private
    folder of ``path``'s; :meth:`finish` waits for it and moves the file into
    place, or writes it here when the child failed (which raises the child's error) or
    processes cannot be forked. Leaving the ``with`` block ends a child still running and
    removes its folder, so that a refused or interrupted build leaves no partial file.
    """

    def __init__(self, structure, params, plan, path):
        self.path, self.args = Path(path), (structure, params, plan)
        self.proc, self.folder = None, None

    def __enter__(self):
        import multiprocessing
        import sys

        # OpenCASCADE keeps a thread pool once used: a process forked after that waits
        # for threads it does not have (a second STEP export in one session), so fork
        # only while this process has not loaded it; the command line never has.
        if "fork" in multiprocessing.get_all_start_methods() and "OCP" not in sys.modules:
            self.folder = Path(tempfile.mkdtemp(prefix=".step.", dir=self.path.parent))
            self.proc = multiprocessing.get_context("fork").Process(
                target=_write_step_child, args=self.args + (self.folder / self.path.name,),
                daemon=True)
            self.proc.start()
        return self

    def finish(self) -> Path:
        """The written file: the child's, else written in turn."""
        if self.proc is not None:
            self.proc.join()
            made = self.folder / self.path.name
            if self.proc.exitcode == 0 and made.is_file():
                os.replace(made, self.path)
                return self.path
        structure, params, plan = self.args
        return write_step(structure, params, plan, self.path)

    def __exit__(self, *exc):
        if self.proc is not None:
            if self.proc.is_alive():
                self.proc.terminate()
            self.proc.join()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
        return False


def _write_step_child(structure, params, plan, path) -> None:
    """The forked child of :class:`_StepWriter`: its exit status says whether ``path``
    was written; it leaves without the parent's exit handlers or buffered output."""
    try:
        write_step(structure, params, plan, path)
    except BaseException:       # the parent writes it again in turn, and raises there
        os._exit(1)
    os._exit(0)
