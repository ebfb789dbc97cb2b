"""Table 2 of the paper (§8) for one structure: the figures every optimiser result reports.

:func:`measure` simulates a structure with the plain simulator over the dense grid
(D_max, at least :data:`DENSE_SAMPLES` times) merged with the K + 1 objective samples
(Ê_conn of Eq. 12 and E_shape of Eq. 14 at t = 0 and 1), and
:func:`never_worse_problems` compares two such rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.metrics import shape_error
from .objective import TIME_DIGITS
from ..kinematics.simulate import simulate
from ..model.structure import Structure
from ..model.tolerance import TOL
from .validity import distinct_digits

__all__ = ["Table2Row", "measure", "measure_times", "table2_report", "never_worse_problems",
           "DENSE_SAMPLES"]

#: Dense grid on which D_max is verified and reported (at least 1,001 samples).
DENSE_SAMPLES = 1001


@dataclass(frozen=True, slots=True)
class Table2Row:
    """The Table 2 columns of one structure (paper §8).

    Attributes
    ----------
    units, iterations : int
    time_ms : float
    L_max_arm : float
        Largest b_l + b_r (mm).
    E_overall : float
        Ê_conn + λ E_shape, with the first-power E_shape (Eq. 15).
    D_max : float
        Largest connection deflection over the dense grid (mm).
    E_shape : float
        Eq. 14, first-power mean distances (mm).
    E_conn : float
        Ê_conn of Eq. 12 over the K + 1 samples (mm^2).
    locks : tuple of str
        Descriptions of locks or jumps the dense simulation met (empty when none).
    """

    units: int
    iterations: int
    time_ms: float
    L_max_arm: float
    E_overall: float
    D_max: float
    E_shape: float
    E_conn: float
    locks: tuple = ()

    def to_dict(self) -> dict:
        """Plain JSON values; a measure the simulation could not reach is None."""
        def num(v):
            return float(v) if math.isfinite(v) else None
        return {"units": self.units, "iterations": self.iterations,
                "time_ms": round(self.time_ms, 3), "L_max_arm": num(self.L_max_arm),
                "E_overall": num(self.E_overall), "D_max": num(self.D_max),
                "E_shape": num(self.E_shape), "E_conn": num(self.E_conn),
                "locks": list(self.locks)}



def measure(structure: Structure, *, samples: int = 100, weight: float = 1e-3,
            dense: int = DENSE_SAMPLES, iterations: int = 0, time_ms: float = 0.0):
    """Table 2 of ``structure`` by the plain simulator, and the dense deployment.

    Ê_conn and E_shape use the K + 1 objective samples, D_max the ``dense`` grid (the
    two grids are merged into one simulation). Returns ``(Table2Row, Deployment)``.
    """
    k_times = np.linspace(0.0, 1.0, samples + 1)
    dep = simulate(structure, times=measure_times(samples, dense))
    reached = np.isin(np.round(k_times, TIME_DIGITS), dep.times)
    pick = np.flatnonzero(np.isin(dep.times, np.round(k_times, TIME_DIGITS)))
    e_conn = float((dep.deflections[pick] ** 2).sum(axis=1).mean()) if pick.size else math.inf
    e_shape = 0.0
    for curve, k, ok in ((structure.source, 0, reached[0]),
                         (structure.target, len(dep.times) - 1, reached[-1])):
        if curve is not None:
            e_shape += (shape_error(structure, dep.arm_pins(structure.pins, k), curve)
                        if ok else math.inf)
    if not reached.all():
        e_conn = math.inf
    row = Table2Row(units=structure.n_units, iterations=int(iterations),
                    time_ms=float(time_ms), L_max_arm=structure.max_arm_length,
                    E_overall=e_conn + weight * e_shape, D_max=dep.D_max, E_shape=e_shape,
                    E_conn=e_conn, locks=tuple(lk.describe() for lk in dep.locks))
    return row, dep


def measure_times(samples: int, dense: int = DENSE_SAMPLES) -> np.ndarray:
    """The times :func:`measure` simulates: the dense grid merged with the K + 1 samples."""
    return np.unique(np.round(np.concatenate([np.linspace(0.0, 1.0, dense),
                                              np.linspace(0.0, 1.0, samples + 1)]),
                              TIME_DIGITS))


def table2_report(before: Table2Row, after: Table2Row) -> dict:
    """The ``report.json`` object: Table 2 columns for the topology and optimised results."""
    columns = ["units", "iterations", "time_ms", "L_max_arm", "E_overall", "D_max",
               "E_shape", "E_conn"]
    return {"columns": columns, "topology": before.to_dict(), "optimized": after.to_dict(),
            "units_of_measure": {"time_ms": "ms", "L_max_arm": "mm", "D_max": "mm",
                                 "E_shape": "mm", "E_conn": "mm^2", "E_overall": "mixed"}}


def never_worse_problems(row: Table2Row, reference: Table2Row, *,
                         shape: bool = True, rounding: float = 0.0) -> list:
    """How ``row`` is worse than ``reference`` in E_shape or the dense D_max (empty: not).

    The optimised structure may not fit its shapes worse than the topology
    result, and a result that closes worse than its input is no optimisation.
    ``shape=False`` leaves E_shape out (straight arms trade the fit for flat stock, as
    the envelope guard already allows). A D_max up to ``rounding`` (mm) is never worse:
    an open structure deflects by solver rounding only
    (:func:`.validity.deflection_rounding`).
    """
    p = []
    for name in ("E_shape", "D_max") if shape else ("D_max",):
        new, old = getattr(row, name), getattr(reference, name)
        if name == "D_max":
            old = max(old, rounding)
        if math.isfinite(old) and not new <= old * (1 + TOL.relative) + TOL.length:
            a, b = distinct_digits(new, old)
            p.append(f"{name} {a} mm is worse than the input's {b} mm")
    return p
