"""``scissorfab coupon --out DIR``: a clearance calibration coupon to print once."""

from __future__ import annotations

import argparse

from .fabricate import add_fabrication_options, overrides

EXAMPLES = """examples:
  scissorfab coupon --out output/coupon
  scissorfab coupon --out output/coupon --hole-clearance 0.3 --steps 7

Writes coupon.3mf and coupon.stl: a bar as wide and thick as the arms with holes whose
clearance per side steps by --step around --hole-clearance (each engraved beside its
hole), one pin and its cap. Print it like the parts; the tightest hole in which the pin
turns freely is the --hole-clearance to use.

With --pin-kind snap (or a structure whose pin_kind is "snap") it is two bars to stack and
one snap pin per hole, sized for that hole; a pin's head has one notch per hole counted
from the tightest. The tightest pair of holes that its pin snaps through and turns in is
the --hole-clearance to use.
"""


def register(sub) -> None:
    p = sub.add_parser("coupon", help="write a hole-clearance calibration coupon",
                       description="Write a printable coupon with holes of stepped "
                                   "clearance and one pin, to choose hole_clearance.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--structure", default=None,
                   help="take the fabrication parameters from this structure file")
    p.add_argument("--steps", type=int, default=5, help="number of holes (default 5)")
    p.add_argument("--step", type=float, default=0.05,
                   help="clearance step between holes (mm, default 0.05)")
    add_fabrication_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..fab.printed.coupon import write_coupon
    from ..fab.params import FabricationParams

    record = {}
    if args.structure:
        from ..io.structure_file import read_structure

        record = dict(read_structure(args.structure).fabrication)
    params = FabricationParams.from_mapping(record, **overrides(args))
    result = write_coupon(params, args.out, steps=args.steps, step=args.step)
    holes = ", ".join(f"{c:.2f}" for c in result.clearances)
    kind = "snap pins" if params.pin_kind == "snap" else "pin"
    print(f"coupon: {kind} {params.pin_diameter:g} mm, clearances per side {holes} mm "
          f"(holes {', '.join(f'{d:.2f}' for d in result.hole_diameters)} mm)")
    for f in result.files:
        print(f"  wrote {f}")
    return 0
