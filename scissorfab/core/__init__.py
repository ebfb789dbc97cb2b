"""The solver core: geometry, units, structure, simulation. numpy and scipy only.

Nothing here does file I/O, prints, or imports a CAD package.
"""

from .assembly import arm_id, assemble, chain_topology
from .geometry import Curve, point_polyline_distance
from .kinematics import PoseProblem, anchor_placement
from .simulate import Deployment, Lock, PoseSolution, SolverOptions, simulate, solve_pose
from .structure import PIN_NAMES, Arm, ScissorUnit, Structure, Topology, pin_index, pin_label
from .tolerance import TOL, Tolerance
from .units import generalised_unit, isogonal_unit, parallel_unit, symmetric_unit, unit_kinds

__all__ = [
    "PIN_NAMES", "TOL", "Arm", "Curve", "Deployment", "Lock", "PoseProblem", "PoseSolution",
    "ScissorUnit", "SolverOptions", "Structure", "Tolerance", "Topology", "anchor_placement",
    "arm_id", "assemble", "chain_topology", "generalised_unit", "isogonal_unit",
    "parallel_unit", "pin_index", "pin_label", "point_polyline_distance", "simulate",
    "solve_pose", "symmetric_unit", "unit_kinds",
]
