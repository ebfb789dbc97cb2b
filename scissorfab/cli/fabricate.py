"""``scissorfab fabricate STRUCTURE.json --out DIR``: the files to make a structure."""

from __future__ import annotations

import argparse
import sys

from ..errors import Code, FabricationError, located, summary

EXAMPLES = """examples:
  scissorfab fabricate designs/lazy-tong.structure.json --out output/lazy-tong
  scissorfab fabricate ring.structure.json --out build --arm-width 5 --pin-diameter 2.5 \\
      --head-diameter 4.5
  scissorfab fabricate chair.structure.json --out build --process wood --kerf 0.25

print writes plate.3mf and plate.stl (plate-2.* ... when the parts need more plates),
assembly.stl, assembly.step, clearance.json, structure.json (with the parameters in its
fabrication record), bom.csv, bom.md and assembly.pdf (the assembly guide). A collision
during the deployment is a failure (exit 1, only clearance.json written) unless
--allow-collisions is given.
wood writes clearance.json (the same check, exit 1 on a collision), the DXF layout and
cut list, the BOM and assembly.pdf.
"""

SHOWN = 5

# flag -> FabricationParams field, type
OVERRIDES = (
    ("--arm-width", "arm_width", float, "width of every beam (mm)"),
    ("--thickness", "thickness", float, "thickness of every arm (mm)"),
    ("--pin-diameter", "pin_diameter", float, "pin or screw shank diameter (mm)"),
    ("--hole-clearance", "hole_clearance", float, "play per side between pin and hole (mm)"),
    ("--layer-gap", "layer_gap", float, "gap between the two layers (mm)"),
    ("--head-diameter", "head_diameter", float, "printed pin head diameter (mm)"),
    ("--head-height", "head_height", float, "printed pin head height (mm)"),
    ("--engrave-depth", "engrave_depth", float, "depth of the engraved arm ids (mm), 0 for none"),
    ("--kerf", "kerf", float, "wood: width of the cut (mm)"),
    ("--spacing", "spacing", float, "gap between laid-out parts (mm)"),
    ("--material", "material", str, "material name for the BOM"),
)


def add_fabrication_options(p) -> None:
    """The ``[fabrication]`` overrides shared by ``fabricate`` and ``coupon``."""
    from ..fab.params import PIN_KINDS
    from ..fab.printers import PRINTERS

    g = p.add_argument_group("fabrication parameters (override the structure's record)")
    for flag, dest, kind, text in OVERRIDES:
        g.add_argument(flag, dest=dest, type=kind, default=None, help=text)
    g.add_argument("--pin-kind", dest="pin_kind", choices=PIN_KINDS,
                   default=None, help="printed pins with caps, one-piece printed snap pins, "
                   "M3 screws, washers and lock nuts, or M2 screws, washers and nuts "
                   "(with --pin-diameter 2)")
    g.add_argument("--printer", dest="printer", default=None, metavar="NAME",
                   help="printer whose bed the plates are laid out for: "
                        + ", ".join(("custom",) + tuple(PRINTERS)) + " (custom: --plate)")
    g.add_argument("--plate", dest="plate", type=float, nargs=2, metavar=("W", "D"),
                   default=None, help="printer build plate (mm), for --printer custom")
    g.add_argument("--sheet", dest="sheet", type=float, nargs=2, metavar=("W", "H"),
                   default=None, help="wood: stock sheet (mm)")


def overrides(args) -> dict:
    """The fabrication values given on the command line."""
    names = [o[1] for o in OVERRIDES] + ["pin_kind", "printer", "plate", "sheet", "process"]
    out: dict = {n: getattr(args, n, None) for n in names}
    for n in ("plate", "sheet"):
        if out[n] is not None:
            out[n] = tuple(out[n])
    return {k: v for k, v in out.items() if v is not None}


def _params(path, record: dict, flags: dict):
    """The structure's fabrication record with the flags applied; a bad value is named by
    its flag when a flag gave it, else by the file and its key."""
    from ..fab.params import FabricationParams

    try:
        return FabricationParams.from_mapping(record, **flags)
    except FabricationError as exc:
        raise _named(exc, path, flags) from None


def _flag_of(problem, flags) -> str | None:
    """The flag that gave the value ``problem`` is about, or None (the file gave it)."""
    name = getattr(problem, "key", "").removeprefix("fabrication.")
    if name not in flags:
        return None
    return {dest: f for f, dest, *_ in OVERRIDES}.get(name, "--" + name.replace("_", "-"))


def _named(exc, path, flags):
    """A fabrication error led by the flag that gave the value, else by the file."""
    if _flag_of(exc.problems[0], flags) is None:
        return exc.located(path)
    named = [p.restated(key=flag) if (flag := _flag_of(p, flags)) else located(p, path)
             for p in exc.problems]
    return type(exc)(summary(named), named)


def _check_before_simulating(structure, params, path, flags) -> None:
    """Everything about the parts that needs no simulation: the arms against the
    parameters, every arm against the plate (print) or the sheet (wood)."""
    try:
        if params.process == "wood":
            from ..fab.wood.wood import plan_wood

            plan_wood(structure, params)
        else:
            from ..fab.printed.layout import check_plate
            from ..fab.solids import check_structure

            check_structure(structure, params)
            check_plate(structure.pins, structure.topology.ids, params)
    except FabricationError as exc:
        if exc.code is Code.BENT_ARM:  # the structure's arms, not a parameter
            raise exc.located(path) from None
        raise _named(exc, path, flags) from None


def register(sub) -> None:
    p = sub.add_parser("fabricate", help="write the files to print or cut a structure",
                       description="Make a structure: solids with pin holes and engraved ids, "
                                   "plates, assembly, STEP and a clearance check over the "
                                   "deployment (print), or DXF and cut list (wood); and a BOM.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("structure", help="a scissorfab/structure@1 JSON file")
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--process", choices=("print", "wood"), default=None,
                   help="3D printing or woodwork (default: the structure's record, else print)")
    p.add_argument("--allow-collisions", action="store_true",
                   help="build even when parts collide during the deployment")
    p.add_argument("--samples", type=int, default=51,
                   help="interior times of the clearance check, plus t = 0 and 1 (default 51)")
    p.add_argument("--no-slice", action="store_true",
                   help="do not slice the plates with PrusaSlicer for the BOM's print time "
                        "and filament (sliced when prusa-slicer is installed)")
    add_fabrication_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from ..io.output_paths import BUILD_OUTPUTS, check_output_folder
    from ..io.staging import move_in, staging_folder
    from ..io.structure_file import read_structure
    from .limits import check_samples

    out = check_output_folder(Path(args.out), flag="--out", outputs=BUILD_OUTPUTS,
                              inputs=[args.structure])
    structure = read_structure(args.structure)
    check_samples(args.samples, least=0, error=FabricationError)
    flags = overrides(args)
    params = _params(args.structure, dict(structure.fabrication), flags)
    _check_before_simulating(structure, params, args.structure, flags)
    name = Path(args.structure).name.split(".")[0]
    # Everything is made in a staging folder and moved in at the end: an interrupted or
    # failed run leaves the folder's earlier outputs as they were.
    with staging_folder(out) as stage:
        if params.process == "wood":
            from ..fab.wood.wood import check_wood_clearance, write_wood_outputs

            try:
                checked = check_wood_clearance(structure, params, stage, samples=args.samples,
                                               allow_collisions=args.allow_collisions)
                if not checked.success:
                    (kept,) = move_in(stage, out, [checked.path])
                    _report_wood_collisions(args.structure, checked, kept)
                    return 1
                files = [checked.path] + list(write_wood_outputs(structure, params, stage,
                                                                 name=name))
            except FabricationError as exc:
                if exc.code is Code.BENT_ARM:  # the structure's arms, not a parameter
                    raise exc.located(args.structure) from None
                raise
            pin_volume = None
            lines = [f"{args.structure}: {structure.n_arms} arms, wood"]
            lines += [f"  warning     {w}" for w in checked.warnings]
        else:
            from ..fab.printed.print_job import fabricate_print

            result = fabricate_print(structure, params, stage,
                                     allow_collisions=args.allow_collisions,
                                     samples=args.samples,
                                     progress=lambda msg: print(f"  {msg}", file=sys.stderr))
            if not result.success:
                (kept,) = move_in(stage, out, result.files[:1])
                _report_print(args.structure, structure, params, result, kept)
                return 1
            lines = _report_print(args.structure, structure, params, result, None)
            files = list(result.files)
            pin_volume = (result.pin_volume if params.pin_kind in ("printed", "snap")
                          else None)
        from ..fab.bom import write_bom
        from ..fab.guide import write_assembly_guide
        from ..fab.printed.slicer import slice_for_bom

        estimate = [] if args.no_slice else slice_for_bom(
            files, params, progress=lambda n: print(f"  slicing {n}", file=sys.stderr))
        bom = write_bom(structure, params, stage, name=name, pin_volume=pin_volume,
                        extra_lines=estimate)
        guide = write_assembly_guide(structure, params, stage, name=name)
        paths = move_in(stage, out, files + list(bom.paths) + [guide])
    for line in lines:
        print(line)
    print(bom.table)
    for f in paths:
        print(f"  wrote {f}")
    return 0


def _report_wood_collisions(name, checked, kept) -> None:
    c = checked.clearance
    print(f"  collisions  {len(c.collisions)} colliding pair(s):")
    for col in c.collisions[:SHOWN]:
        print(f"    {col.describe()}")
    if len(c.collisions) > SHOWN:
        print(f"    ... and {len(c.collisions) - SHOWN} more in {kept}")
    print(f"scissorfab fabricate: error: {name}: slats collide during the deployment; "
          f"nothing built but {kept} (use --allow-collisions to build anyway, "
          f"or change --arm-width, --pin-diameter)", file=sys.stderr)


def _report_print(name, structure, params, result, kept) -> list:
    """The summary lines of a print run; for a failed one (``kept`` is the clearance
    report moved in) they are printed with the error, else returned to print later."""
    c = result.clearance
    where = kept if kept is not None else "clearance.json"
    lines = [f"{name}: {structure.n_units} units, {structure.n_arms} arms, "
             f"{result.plan.n_joints} joints ({params.pin_kind} pins)"]
    if c.min_gap is None:
        lines.append(f"  min gap     over {c.search_length:g} mm (no two parts come closer)")
    else:
        mesh = f", printed polygons {c.min_gap_mesh:.4g} mm" if c.min_gap_mesh is not None else ""
        lines.append(f"  min gap     {c.min_gap:.4g} mm between {c.min_gap_parts[0]} and "
                     f"{c.min_gap_parts[1]} at t = {c.min_gap_t:.4g}{mesh}")
    lines.append(f"  deflection  D_max {c.D_max:.3g} mm = {result.deflection_ratio:.3g} x the "
                 f"hole clearance {params.hole_clearance:g} mm")
    lines += [f"  warning     {w}" for w in result.warnings]
    if c.collisions:
        lines.append(f"  collisions  {len(c.collisions)} colliding pair(s):")
        lines += [f"    {col.describe()}" for col in c.collisions[:SHOWN]]
        if len(c.collisions) > SHOWN:
            lines.append(f"    ... and {len(c.collisions) - SHOWN} more in {where}")
    if not result.success:
        for line in lines:
            print(line)
        print(f"scissorfab fabricate: error: {name}: parts collide during the deployment; "
              f"nothing built but {where} (use --allow-collisions to build anyway, "
              f"or change --arm-width, --pin-diameter, --head-diameter)", file=sys.stderr)
        return lines
    lines.append(f"  parts       {result.n_parts} to print on {result.n_plates} plate(s) of "
                 f"{params.plate[0]:g} x {params.plate[1]:g} mm")
    return lines
