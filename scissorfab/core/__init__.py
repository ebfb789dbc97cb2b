"""The solver core, by the paper's sections: :mod:`.model` (§3.1), :mod:`.kinematics`
(§3.2), :mod:`.construction` (§5) and :mod:`.optimisation` (§6-7). numpy and scipy only.

Nothing here does file I/O, prints, imports a CAD package or anything of scissorfab but
the core and :mod:`scissorfab.errors`.
"""

from .model.assembly import arm_id, assemble, chain_topology
from .model.geometry import Curve, point_polyline_distance
from .kinematics.kinematics import PoseProblem, anchor_placement
from .kinematics.simulate import Deployment, Lock, PoseSolution, SolverOptions, simulate, solve_pose
from .model.structure import PIN_NAMES, Arm, ScissorUnit, Structure, Topology, pin_index, pin_label
from .model.tolerance import TOL, Tolerance
from .model.units import generalised_unit, isogonal_unit, parallel_unit, symmetric_unit, unit_kinds

__all__ = [
    "PIN_NAMES", "TOL", "Arm", "Curve", "Deployment", "Lock", "PoseProblem", "PoseSolution",
    "ScissorUnit", "SolverOptions", "Structure", "Tolerance", "Topology", "anchor_placement",
    "arm_id", "assemble", "chain_topology", "generalised_unit", "isogonal_unit",
    "parallel_unit", "pin_index", "pin_label", "point_polyline_distance", "simulate",
    "solve_pose", "symmetric_unit", "unit_kinds",
]
