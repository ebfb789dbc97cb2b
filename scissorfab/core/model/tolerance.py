"""One explicit tolerance object instead of magic epsilons (the trimesh convention)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tolerance", "TOL"]


@dataclass(frozen=True, slots=True)
class Tolerance:
    """Tolerances shared by the core: lengths in millimetres, angles in radians, and
    relative ones without a unit.

    Attributes
    ----------
    length : float
        Two points closer than this are the same point (mm).
    zero_edge : float
        An edge shorter than this is degenerate (mm).
    straight : float
        An arm whose r pin lies within this distance of the line l–o is straight (mm).
    constraint : float
        Relative tolerance when checking a unit type's defining equation.
    solver_step : float
        Pose solver stops when the scaled step is below this (mm).
    solver_cost : float
        Pose solver stops when the relative cost decrease is below this.
    max_rotation_step : float
        Largest rotation of any arm between consecutive samples before the step is
        subdivided (rad): larger turns suggest a jump to another branch.
    min_time_step : float
        Smallest deployment time step the branch guard subdivides to.
    relative : float
        Relative slack of a comparison against a bar or a limit (``x <= bar * (1 +
        relative)``, ``x < floor * (1 - relative)``): a figure recomputed in another order
        of operations differs from the one it was compared with by float round-off, which
        must not turn an equal value into a break of the rule.
    """

    length: float = 1e-9
    zero_edge: float = 1e-6
    straight: float = 1e-9
    constraint: float = 1e-9
    solver_step: float = 1e-11
    solver_cost: float = 1e-15
    max_rotation_step: float = 0.25
    min_time_step: float = 1e-6
    relative: float = 1e-9


TOL = Tolerance()
