"""The bars a designed structure must pass before anything is written.

``design_structure`` (:mod:`.pipeline`) refuses, with a :class:`~.errors.BuildError`, a
structure that reaches its shapes only on one time grid, that does not reach its own two
states, or whose envelope misses a shape; and it records both ends of the deployment in the
structure file's ``metrics``.
"""

from __future__ import annotations

from .core.model.bars import ENVELOPE_COVERAGE, ENVELOPE_SHAPE, EXACT_DEFLECTION
from .core.optimisation.optimize import DENSE_SAMPLES
from .errors import BuildError, Code, Problem

__all__ = ["SHAPE_BAR", "COVER_BAR", "STRAIGHT_SHAPE_BAR", "STRAIGHT_COVER_BAR", "COARSE_GRIDS",
           "END_DEFLECTION", "check_coarse_grids", "check_ends", "check_envelope",
           "structure_metrics"]

#: The envelope bar (E_shape and coverage distance, fractions of each shape's diagonal).
SHAPE_BAR, COVER_BAR = ENVELOPE_SHAPE, ENVELOPE_COVERAGE
#: The same for straight arms (§7), which trade the fit for flat stock (the line -> chair
#: ends 0.7 % and 6.3 % of its target's diagonal off); far beyond these the structure
#: deploys into another shape (a lazy tong where a star was asked for).
STRAIGHT_SHAPE_BAR, STRAIGHT_COVER_BAR = 0.05, 0.25


#: Sample counts a user's ``scissorfab simulate`` and the checks commonly use; the dense
#: grid's deployment must hold on them too.
COARSE_GRIDS = (101, 201)


def check_coarse_grids(design, structure) -> None:
    """Refuse a structure whose deployment holds on the dense grid only.

    Near a bifurcation (many units of a ring flipping together) the pose continuation can
    take the other branch when its steps are coarser: such a structure deploys one way or
    another depending on the time step, and so, when built, depending on how it is pushed.
    """
    from .core.kinematics.simulate import simulate

    for n in COARSE_GRIDS:
        dep = simulate(structure, samples=n)
        if not dep.success:
            raise BuildError(Problem(
                "", f"the deployment depends on the time step: with {n} samples {dep.message}, "
                    f"with {DENSE_SAMPLES} it does not; it passes close to a bifurcation: "
                    "change the shapes or [topology] u0", Code.DEPLOYMENT, where=design.name))


#: The end-deflection bar: the constructed structure, driven only by its anchor, reproduces its
#: constructed states to this connection deflection at t = 0 and t = 1 (mm).
END_DEFLECTION = EXACT_DEFLECTION


def check_ends(design, dep, *, optimised: bool) -> None:
    """Refuse a constructed structure that does not reach its own two states.

    A closed ring can be bistable: the least-squares deployment driven by the anchor then
    ends on another branch, open at t = 1, and the envelope misses the target. Only the
    optimiser may trade exact ends for closure along the way.
    """
    last = len(dep.times) - 1
    for k, end, shape in ((0, 0, "source"), (last, 1, "target")):
        if dep.times[k] != float(end):
            continue
        gap = float(dep.deflections[k].max())
        if gap > END_DEFLECTION:
            fix = ("the optimiser did not find a valid structure either" if optimised
                   else "optimise it (leave out --no-optimize)")
            raise BuildError(Problem(
                "", f"the constructed structure does not reach its {shape}: driven by its "
                    f"anchor it is {gap:.3g} mm open at t = {end} (it deploys on another "
                    f"branch); {fix}, or change the shapes or [topology] u0", Code.DEPLOYMENT,
                where=design.name))


def check_envelope(design, structure, metrics, quality, *, straight: bool) -> None:
    """Refuse a structure whose envelope misses a shape at t = 0 or t = 1.

    Construction puts the envelope on the shapes in its own two states (``quality``: its
    E_shape and coverage there, mm); the deployment driven by the anchor can still end
    elsewhere (a bistable ring, which the optimiser cannot always repair). The envelope may
    miss a shape by the envelope bar or by as much as the construction did (a user's large
    ``u0`` gives a coarser envelope), not more. Straight arms (§7) have looser bars.
    """
    bars = ((STRAIGHT_SHAPE_BAR, STRAIGHT_COVER_BAR) if straight else (SHAPE_BAR, COVER_BAR))
    # an open pair's straight units can be solved onto both shapes instead (line chain)
    chain = ('[topology] method = "line-chain", ' if all(
        c is not None and not c.closed for c in (structure.source, structure.target)) else "")
    for end, shape, curve in ((0, "source", structure.source), (1, "target", structure.target)):
        if curve is None or metrics.get(f"E_shape_t{end}") is None:
            continue
        for what, bar in zip(("E_shape", "coverage"), bars):
            value = metrics[f"{what}_t{end}"]
            allowed = max(bar * curve.diagonal, quality.get(f"{what}_t{end}", 0.0))
            if value > allowed * (1 + 1e-6):
                why = ("; with straight arms it deploys into another shape): set "
                       f"{chain}[optimize] straight_arms = false or change the shapes"
                       if straight else
                       "): driven by its anchor the line chain deploys on another branch; "
                       "change [topology] u0, ratio or units_per_edge"
                       if design.topology.get("method") == "line-chain" else
                       "): driven by its anchor it does not reach that shape; change the "
                       "shapes or [topology] u0")
                raise BuildError(Problem(
                    "", f"the structure does not reach its {shape}: at t = {end} its {what} "
                        f"is {value / curve.diagonal:.1%} of the shape's diagonal (at most "
                        f"{allowed / curve.diagonal:.1%}{why}", Code.DEPLOYMENT,
                    where=design.name))


def structure_metrics(structure, row, dep, con) -> dict:
    """The structure file's ``metrics``: Table 2 figures plus both ends of the deployment."""
    from .core.model.metrics import coverage, shape_error

    last = len(dep.times) - 1
    reached = bool(dep.times[last] == 1.0)
    pins0 = dep.arm_pins(structure.pins, 0)
    pins1 = dep.arm_pins(structure.pins, last) if reached else None
    return {"D_max": row.D_max, "D_max_t": dep.D_max_t, "E_shape": row.E_shape,
            "E_shape_t0": shape_error(structure, pins0, structure.source),
            "E_shape_t1": shape_error(structure, pins1, structure.target) if reached else None,
            "E_conn": row.E_conn, "E_overall": row.E_overall,
            "D_t0": float(dep.deflections[0].max()),
            "D_t1": float(dep.deflections[last].max()) if reached else None,
            "coverage_t0": coverage(structure, pins0, structure.source),
            "coverage_t1": coverage(structure, pins1, structure.target) if reached else None,
            "L_max_arm": row.L_max_arm, "units": structure.n_units, "arms": structure.n_arms,
            "dense_samples": int(len(dep.times)), "target_scale": con.target_scale,
            "u0": con.u0, "u1": con.u1,
            "locks": [{"unit": lk.unit, "t": lk.t, "kind": lk.kind} for lk in dep.locks]}
