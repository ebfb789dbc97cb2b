"""The bars a designed structure must pass before anything is written.

``design_structure`` (:mod:`.pipeline`) refuses, with a :class:`~.errors.BuildError`, a
structure that reaches its shapes only on one time grid, that does not reach its own two
states, or whose envelope misses a shape; and it records both ends of the deployment in the
structure file's ``metrics``. :func:`check_build` runs the gates on any structure, for
tools and benchmarks, and says which pass instead of raising.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .core.model.bars import (ENVELOPE_COVERAGE, ENVELOPE_SHAPE, ENVELOPE_SLACK,
                              EXACT_DEFLECTION)
from .core.optimisation.optimize import DENSE_SAMPLES
from .errors import BuildError, Code, Problem

__all__ = ["SHAPE_BAR", "COVER_BAR", "STRAIGHT_SHAPE_BAR", "STRAIGHT_COVER_BAR", "COARSE_GRIDS",
           "END_DEFLECTION", "BuildCheck", "check_build", "check_coarse_grids", "check_ends",
           "check_envelope", "structure_metrics"]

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
            if value > allowed * (1 + ENVELOPE_SLACK):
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
    last = len(dep.times) - 1
    reached = bool(dep.times[last] == 1.0)
    (e0, c0), end1 = _end_figures(structure, dep)
    e1, c1 = end1 if end1 is not None else (None, None)
    return {"D_max": row.D_max, "D_max_t": dep.D_max_t, "E_shape": row.E_shape,
            "E_shape_t0": e0, "E_shape_t1": e1,
            "E_conn": row.E_conn, "E_overall": row.E_overall,
            "D_t0": float(dep.deflections[0].max()),
            "D_t1": float(dep.deflections[last].max()) if reached else None,
            "coverage_t0": c0, "coverage_t1": c1,
            "L_max_arm": row.L_max_arm, "units": structure.n_units, "arms": structure.n_arms,
            "dense_samples": int(len(dep.times)), "target_scale": con.target_scale,
            "u0": con.u0, "u1": con.u1,
            "locks": [{"unit": lk.unit, "t": lk.t, "kind": lk.kind} for lk in dep.locks]}


@dataclass(frozen=True, slots=True)
class BuildCheck:
    """The gates of :func:`check_build` on one structure.

    The gates run in order and stop at the first that fails, which is then ``False``; the
    gates after it, and their figures, are None.

    Attributes
    ----------
    deployment : Deployment
        The simulation over ``times``.
    times : ndarray, shape (K,)
        The times checked: the clearance check's (:func:`.fab.clearance.sample_times`).
    deploys : bool
        It deploys from t = 0 to t = 1 at every one of ``times``, without a lock.
    envelope : bool or None
        At t = 0 and t = 1 the envelope's E_shape and coverage are within the envelope
        bar (fractions of each shape's diagonal); True for a structure without shapes.
    missed : tuple of int
        The ends (0, 1) at which the envelope misses its shape.
    clears : bool or None
        No two parts collide over ``times`` (None without fabrication parameters).
    E_shape, coverage : tuple of (float or None), shape (2,), or None
        The Eq. 13 mean distance D(S, P) and the coverage distance (mm) at t = 0 and
        t = 1 (None at an end without its shape).
    clearance : ClearanceResult or None
        The clearance check (``min_gap``, ``collisions``, ``message``).
    D_max : float
        The largest connection deflection over ``times`` (mm).
    closes : bool
        ``D_max`` is at most the closure bar
        (:func:`.core.optimisation.validity.closure_bar`), closed; at most
        :data:`END_DEFLECTION`, open (which deploys with D = 0 up to rounding).
    """

    deployment: Any
    times: np.ndarray
    deploys: bool
    envelope: bool | None
    missed: tuple
    clears: bool | None
    E_shape: tuple | None
    coverage: tuple | None
    clearance: Any
    D_max: float
    closes: bool

    @property
    def passed(self) -> bool:
        """Every gate that ran passed (the deployment, the envelope, the clearance)."""
        return self.deploys and self.envelope is not False and self.clears is not False


def check_build(structure, params=None, *, samples: int = 51, straight: bool = False,
                deployment=None) -> BuildCheck:
    """The gates of a build that need no design file, on any structure, writing nothing.

    They are the deployment over the clearance check's times, the fixed envelope bar at
    t = 0 and t = 1, and the clearance of the parts. The build holds a designed structure
    to more than this: its deployment on the dense grid and on the coarse grids
    (:func:`check_coarse_grids`), its own two states (:func:`check_ends`), and the envelope
    bar or its construction's fit, whichever is looser, up to ``ENVELOPE_SLACK``
    (:func:`check_envelope`). So a structure that passes here may still be refused there,
    and the strict bar here may refuse one the build would accept.

    Parameters
    ----------
    structure : Structure
    params : FabricationParams, optional
        The parts (a design's ``[fabrication]``); without them no clearance is checked.
    samples : int
        Interior times, t = 0 and t = 1 added, as the build's clearance check.
    straight : bool
        Straight arms (§7): the looser envelope bar.
    deployment : Deployment, optional
        The simulation over those times when the caller has it already.

    Returns
    -------
    BuildCheck
        The envelope gate is the fixed bar (:data:`SHAPE_BAR`, :data:`COVER_BAR`, or the
        straight ones), without the allowance :func:`check_envelope` gives a construction
        that misses its shapes by more.

    Raises
    ------
    FabricationError
        ``params`` that give no parts, or ``samples`` that is not a count of times (from
        the clearance check).
    """
    from .core.kinematics.simulate import simulate
    from .core.optimisation.validity import closure_bar
    from .fab.clearance import check_clearance, sample_times

    times = sample_times(samples)
    dep = deployment if deployment is not None else simulate(structure, times=times)
    bar = closure_bar(structure) if structure.closed else END_DEFLECTION
    checked: dict[str, Any] = dict(
        deployment=dep, times=times, D_max=dep.D_max, closes=bool(dep.D_max <= bar),
        envelope=None, missed=(), clears=None, E_shape=None, coverage=None, clearance=None)
    if dep.locks or not dep.success or len(dep.times) != len(times):
        return BuildCheck(deploys=False, **checked)
    figures = _end_figures(structure, dep)
    curves = (structure.source, structure.target)
    bars = (STRAIGHT_SHAPE_BAR, STRAIGHT_COVER_BAR) if straight else (SHAPE_BAR, COVER_BAR)
    missed = tuple(end for end, (f, curve) in enumerate(zip(figures, curves))
                   if f is not None and (f[0] > bars[0] * curve.diagonal
                                         or f[1] > bars[1] * curve.diagonal))
    checked.update(E_shape=tuple(None if f is None else f[0] for f in figures),
                   coverage=tuple(None if f is None else f[1] for f in figures),
                   envelope=not missed, missed=missed)
    if missed or params is None:
        return BuildCheck(deploys=True, **checked)
    clearance = check_clearance(structure, params, times=times, deployment=dep)
    checked.update(clearance=clearance, clears=not clearance.collisions)
    return BuildCheck(deploys=True, **checked)


def _end_figures(structure, dep) -> tuple:
    """``(E_shape, coverage)`` (mm) of the envelope at t = 0 and at t = 1 (the last sample,
    when the deployment reached it): None at an end without its shape or not reached."""
    from .core.model.metrics import coverage, shape_error

    out: list = []
    for end, curve in enumerate((structure.source, structure.target)):
        if curve is None or (end == 1 and dep.times[-1] != 1.0):
            out.append(None)
            continue
        pins = dep.arm_pins(structure.pins, 0 if end == 0 else len(dep.times) - 1)
        out.append((shape_error(structure, pins, curve), coverage(structure, pins, curve)))
    return tuple(out)
