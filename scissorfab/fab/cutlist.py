"""Group identical arms into parts, and write the woodwork cut list (CSV and Markdown).

Two arms are the same part when their beams and their l–r chord agree within a tolerance
(default 0.1 mm): three lengths fix a rigid arm up to a rigid motion or a flip, and a flat
part can be turned over. So an arm and its end-for-end reverse are one part.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..core.model.structure import Structure
from ..core.optimisation.sharing import greedy_clusters
from ..errors import Code, FabricationError, Problem
from .cells import compact_ids, csv_cell, md_cell
from .params import MM, FabricationParams

__all__ = ["GROUP_TOL", "Part", "PartGroups", "arm_signatures", "group_parts",
           "cutlist_rows", "write_cutlist"]

GROUP_TOL = 0.1 * MM
CSV_COLUMNS = ("part", "qty", "L_mm", "W_mm", "T_mm", "holes_from_end_mm",
               "hole_diameter_mm", "ends", "material", "arms")


@dataclass(frozen=True, slots=True)
class Part:
    """One distinct part: every arm of ``arms`` matches it within the grouping tolerance.

    Attributes
    ----------
    name : str
        ``"P1"``, ``"P2"``, ... in order of first appearance.
    arms : ndarray of int, shape (q,)
        Arm numbers of the members.
    ids : tuple of str
        Their part ids (``"S01U03A1"``), in the same order.
    beams : ndarray, shape (2,)
        Short and long beam (mm) of the representative arm, the short one first.
    chord : float
        Distance l–r of the representative arm (mm); beams[0] + beams[1] when straight.
    """

    name: str
    arms: np.ndarray
    ids: tuple
    beams: np.ndarray
    chord: float

    @property
    def qty(self) -> int:
        return int(self.arms.size)

    @property
    def straight(self) -> bool:
        return bool(abs(self.beams.sum() - self.chord) <= GROUP_TOL)

    def holes_from_end(self, arm_width: float) -> np.ndarray:
        """Hole centres from the end nearer the short beam (mm); shape (3,). Straight parts."""
        a, b = self.beams
        return arm_width / 2 + np.array([0.0, a, a + b])

    def length(self, arm_width: float) -> float:
        """Overall length L of a straight part, along the grain (mm)."""
        return float(self.beams.sum() + arm_width)


@dataclass(frozen=True, slots=True)
class PartGroups:
    """Arms grouped into distinct parts.

    Attributes
    ----------
    parts : tuple of Part
    part_of : ndarray of int, shape (A,)
        Index into ``parts`` of every arm.
    tol : float
        Grouping tolerance (mm).
    """

    parts: tuple
    part_of: np.ndarray
    tol: float

    @property
    def n_arms(self) -> int:
        return int(self.part_of.size)

    @property
    def n_distinct(self) -> int:
        return len(self.parts)


def arm_signatures(pins: np.ndarray) -> np.ndarray:
    """Shape of every arm as (short beam, long beam, chord l–r) in mm.

    Parameters
    ----------
    pins : ndarray, shape (A, 3, 2)

    Returns
    -------
    ndarray, shape (A, 3)
    """
    pins = np.asarray(pins, dtype=float)
    b = np.linalg.norm(pins[:, [0, 2]] - pins[:, [1]], axis=2)
    chord = np.linalg.norm(pins[:, 2] - pins[:, 0], axis=1)
    return np.column_stack([b.min(axis=1), b.max(axis=1), chord])


def group_parts(structure: Structure, *, tol: float = GROUP_TOL) -> PartGroups:
    """Group the arms of ``structure`` into parts identical within ``tol`` mm.

    Greedy in lexicographic order of the signatures: the smallest unassigned arm becomes a
    part's representative and takes every unassigned arm within ``tol`` of it in each of
    the three lengths. So every member is within ``tol`` of the dimensions the cut list
    prints, and the result does not depend on the order of the arms in the file.
    """
    if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol >= 0):
        raise FabricationError(Problem(
            "tolerance", f"must be zero or a positive number of mm, got {tol!r}", Code.VALUE))
    sig = arm_signatures(structure.pins)
    # Parts are numbered by their first arm in the file, so P1 is where assembly starts.
    part_of, reps = greedy_clusters(sig, tol)
    ids = structure.topology.ids
    parts = []
    for g, k in enumerate(reps):
        members = np.flatnonzero(part_of == g)
        parts.append(Part(name=f"P{g + 1}", arms=members, ids=tuple(ids[m] for m in members),
                          beams=sig[k, :2].copy(), chord=float(sig[k, 2])))
    part_of.setflags(write=False)
    return PartGroups(parts=tuple(parts), part_of=part_of, tol=float(tol))


def _fmt(x: float) -> str:
    return f"{x:.2f}"


def cutlist_rows(groups: PartGroups, params: FabricationParams) -> list:
    """One dict per distinct part with the columns of ``cutlist.csv`` (lengths in mm)."""
    w, t = params.arm_width, params.thickness
    rows = []
    for part in groups.parts:
        if not part.straight:
            raise FabricationError(Problem(
                f"{part.ids[0]}", "a cut list needs straight arms", Code.BENT_ARM))
        rows.append({
            "part": part.name,
            "qty": part.qty,
            "L_mm": _fmt(part.length(w)),
            "W_mm": _fmt(w),
            "T_mm": _fmt(t),
            "holes_from_end_mm": " / ".join(_fmt(x) for x in part.holes_from_end(w)),
            "hole_diameter_mm": _fmt(params.hole_diameter),
            "ends": "square" if params.square_ends else "rounded",
            "material": params.material,
            "arms": " ".join(part.ids),
        })
    return rows


def _csv_text(rows: list) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: csv_cell(v) for k, v in row.items()} for row in rows)
    return buf.getvalue()


def _md_text(rows: list, groups: PartGroups, params: FabricationParams, name: str) -> str:
    n, m = groups.n_arms, groups.n_distinct
    lines = [
        f"# Cut list: {name}",
        "",
        f"{n} arms in **{m} distinct part{'s' * (m != 1)}** (arms identical within "
        f"{groups.tol:g} mm share a row): "
        + (f"{m} part{'s' * (m != 1)} to set up instead of {n}." if m < n else
           "no two arms are alike, so each is set up on its own."),
        "",
        f"Material: {md_cell(params.stock)}. L runs along the grain. "
        f"Hole positions are centres measured from one end along the part's axis; drill "
        f"{params.hole_diameter:g} mm for {params.pin_diameter:g} mm pins. "
        f"Ends: {'square (hand sawing)' if params.square_ends else 'rounded'}.",
        "",
        "| part | qty | L × W × T (mm) | holes from one end (mm) | hole Ø (mm) | material | arms |",
        "|---|---:|---|---|---:|---|---|",
    ]
    for row in rows:
        shown = compact_ids(row["arms"].split())
        lines.append(f"| {md_cell(row['part'])} | {row['qty']} | {row['L_mm']} × "
                     f"{row['W_mm']} × {row['T_mm']} | {row['holes_from_end_mm']} | "
                     f"{row['hole_diameter_mm']} | {md_cell(row['material'])} | "
                     f"{md_cell(shown)} |")
    lines.append(f"| **total** | **{n}** | | | | | |")
    lines += ["", "Arm ids are listed in order; `S01U02A1/2` stands for S01U02A1 and S01U02A2. "
              "cutlist.csv lists every id in full, and each part carries its id and part "
              "name on the ENGRAVE layer of cutlist.dxf."]
    return "\n".join(lines) + "\n"


def write_cutlist(groups: PartGroups, params: FabricationParams, out_dir, *,
                  name: str = "scissorfab", notes=None) -> list:
    """Write ``cutlist.csv`` and ``cutlist.md`` into ``out_dir``; returns their paths.

    ``notes`` (lines of Markdown) are appended to ``cutlist.md``.
    """
    out_dir = Path(out_dir)
    rows = cutlist_rows(groups, params)
    md = _md_text(rows, groups, params, name)
    if notes:
        md += "\n".join(notes) + "\n"
    return [write_text(out_dir / "cutlist.csv", _csv_text(rows)),
            write_text(out_dir / "cutlist.md", md)]
