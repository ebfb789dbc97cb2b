"""Clearance over the deployment: do the printed parts hit each other?

Every part is a stack of prisms over z-ranges (an arm: its layer; a joint: shaft, heads,
washers, nut), so two parts can only touch where their z-ranges overlap, and there the
question is exactly a 2D one: the plan views intersect. An arm's plan view is the union of
two capsules about its beams, a joint's is a disc; so every piece is a segment swept by a
disc and the gap between two pieces is a segment–segment distance minus the two radii.

At each sampled time every piece is moved by the simulated arm transforms
(``Deployment.angles``, ``.offsets``):

1. broad phase: bounding circles of all pieces at all times in one k-d tree, with the
   samples stacked along a third axis far enough apart never to pair across samples;
2. narrow phase: vectorised exact segment distances, for pairs whose bounding circles come
   within ``search_length`` of each other (the bound on ``min_gap`` search, docs/paper-notes.md);
3. a pair that overlaps is confirmed with a manifold3d CrossSection intersection of the
   two placed polygons (the outlines that are actually printed); the minimum gap is
   cross-checked with ``Manifold.min_gap`` on the two placed prisms, with a search length
   just above it.

Square-ended arms (``square_ends``, wooden slats for hand sawing) are rectangles: each of
their beams is swept out to the far edge, half an arm width past the end pin, which holds
the rectangle (its corners lie on the end arcs) and overshoots only straight past the
ends; the confirmation and the mesh gap use the rectangles themselves.

Pairs never tested: an arm and its own joints (the pin goes through its hole) and parts
whose z-ranges do not overlap. Arms of different layers never overlap in z; pin heads,
caps, snap pins' barbs (a disc of the barb's radius from the top face to the tip, which
holds the seat's play and the lead-in), washers and nuts lie outside the stack, so
against arms they are exempt by z as well, and are tested against each other (head on
head, barb on barb). With four layers
(:mod:`.layers`) a joint's shaft and spacer span only its own layers, and flush hardware
stays inside its arms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import manifold3d as m3d
import numpy as np
from scipy.spatial import cKDTree

from ..core.model.geometry import perp, rotation
from ..core.optimisation.separation import segment_distance
from ..core.kinematics.simulate import Deployment, simulate
from ..core.model.structure import Structure
from ..core.model.tolerance import TOL
from ..errors import Code, FabricationError, Problem
from .params import MM, FabricationParams
from .layers import arm_layers, layer_bottoms
from .pins import PinPlan, plan_pins
from .solids import arm_footprint, check_structure, circle_points

__all__ = ["SEARCH_LENGTH", "AREA_TOL", "RATIO_WARNING", "Collision", "ClearanceResult",
           "sample_times", "segment_distances", "check_clearance", "deflection_ratio",
           "clearance_report"]

SEARCH_LENGTH = 5.0 * MM   # gaps larger than this are not measured
RATIO_WARNING = 0.5   # D_max / hole_clearance above this: the play may not absorb deflection
AREA_TOL = 1e-6            # mm^2: an overlap smaller than 1 um x 1 um is a touch


@dataclass(frozen=True, slots=True)
class Collision:
    """Two parts that overlap during the deployment.

    Attributes
    ----------
    a, b : str
        Part ids (arm ids, or joint ids ``"J007"`` for a pin and its heads).
    kind : str
        ``"arm-arm"``, ``"arm-pin"`` or ``"pin-pin"``.
    t : float
        First sampled time at which they overlap.
    t_last : float
        Last sampled time at which they overlap.
    depth : float
        Largest overlap of their ideal outlines over the samples (mm).
    samples : int
        Number of sampled times at which they overlap.
    area : float
        Area of the overlap of the printed outlines at ``t`` (mm^2).
    """

    a: str
    b: str
    kind: str
    t: float
    t_last: float
    depth: float
    samples: int
    area: float

    def describe(self) -> str:
        return (f"{self.a} x {self.b} ({self.kind}) from t = {self.t:.4g} to "
                f"{self.t_last:.4g}, {self.depth:.3g} mm deep")


@dataclass(frozen=True, slots=True)
class ClearanceResult:
    """Outcome of :func:`check_clearance`.

    Attributes
    ----------
    times : ndarray, shape (K,)
        Times checked (those the deployment reached).
    collisions : tuple of Collision
        Sorted by first time, deepest first, then ids.
    min_gap : float or None
        Smallest gap between any two parts over all times (mm), negative when parts
        overlap; None when no two parts come within ``search_length``. Measured on the
        ideal round outlines: the printed polygons lie inside them by at most
        :data:`~scissorfab.fab.solids.CHORD`.
    min_gap_parts : tuple of str or None
        The two parts at ``min_gap``.
    min_gap_t : float or None
    min_gap_mesh : float or None
        ``Manifold.min_gap`` of the two printed prisms at ``min_gap_t`` (mm), searched up
        to ``min_gap + 1 mm``; None when ``min_gap`` is None or negative.
    search_length : float
    pairs_tested : int
        Piece pairs that reached the narrow phase, over all times.
    D_max : float
        Largest connection deflection over the checked times (mm).
    complete : bool
        Whether the deployment reached every requested time.
    deployment_message : str
    success : bool
        No collision and a complete deployment.
    status : int
        0 clear, 1 collisions, 2 deployment stopped early (clear up to there).
    message : str
    """

    times: np.ndarray
    collisions: tuple
    min_gap: float | None
    min_gap_parts: tuple | None
    min_gap_t: float | None
    min_gap_mesh: float | None
    search_length: float
    pairs_tested: int
    D_max: float
    complete: bool
    deployment_message: str
    success: bool
    status: int
    message: str

    def __post_init__(self):
        times = np.array(self.times, dtype=float)
        times.setflags(write=False)
        object.__setattr__(self, "times", times)


def sample_times(samples: int) -> np.ndarray:
    """``samples`` evenly spaced interior times plus t = 0 and t = 1; shape (samples + 2,)."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise FabricationError(Problem("samples", "must be a whole number of interior times, "
                                                  f"got {samples!r}", Code.VALUE))
    return np.linspace(0.0, 1.0, int(samples) + 2)


#: Distance between segments, pairwise (the core's, which the optimiser keeps arms apart by).
segment_distances = segment_distance


@dataclass(frozen=True, slots=True)
class _Pieces:
    """Every piece (swept-disc segment over a z-range) of every part."""

    ends: np.ndarray      # (E, 2) indices into the moving point table
    radius: np.ndarray    # (E,)
    z: np.ndarray         # (E, 2)
    part: np.ndarray      # (E,) part number: arms 0..A-1, joints A..A+C-1
    arm: np.ndarray       # (E,) arm number or -1
    joint: np.ndarray     # (E,) joint number or -1
    reach: np.ndarray     # (E,) bounding-circle radius about the segment's midpoint


def _far_ends(pins: np.ndarray, params: FabricationParams) -> np.ndarray:
    """Square ends: l and r of ``pins`` (A, 3, 2) moved out along their beams by half the
    arm width (the middle of each end's straight edge); shape (A, 2, 2)."""
    ends = pins[:, [0, 2]]
    d = ends - pins[:, 1:2]
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return ends + (params.arm_width / 2) * d / np.where(n > 0, n, 1.0)


def _pieces(structure: Structure, params: FabricationParams, plan: PinPlan) -> _Pieces:
    a, c = structure.n_arms, plan.n_joints
    t = params.thickness
    k = np.arange(a)
    arm_ends = np.stack([3 * k + 1, 3 * k, 3 * k + 1, 3 * k + 2], axis=1).reshape(-1, 2)
    flat = structure.pin_positions
    if params.square_ends:
        # the far ends follow the joints in the point table (:func:`_point_table`)
        far = 3 * a + c + np.stack([2 * k, 2 * k + 1], axis=1).reshape(-1)
        arm_ends = np.stack([arm_ends[:, 0], far], axis=1)
        far_flat = _far_ends(structure.pins, params).reshape(-1, 2)
        flat = np.concatenate([flat, np.zeros((c, 2)), far_flat])
    bottom = np.repeat(layer_bottoms(params)[arm_layers(structure, params.layers)], 2)
    arm_z = np.stack([bottom, bottom + t], axis=1)
    zones = plan.joint_zones.reshape(-1, 3)
    z_n = plan.joint_zones.shape[1]
    joint_pt = np.repeat(3 * a + np.arange(c), z_n)
    ends = np.concatenate([arm_ends, np.stack([joint_pt, joint_pt], axis=1)])
    radius = np.concatenate([np.full(2 * a, params.arm_width / 2), zones[:, 2]])
    z = np.concatenate([arm_z, zones[:, :2]])
    part = np.concatenate([np.repeat(k, 2), a + np.repeat(np.arange(c), z_n)])
    arm = np.concatenate([np.repeat(k, 2), np.full(c * z_n, -1)])
    joint = np.concatenate([np.full(2 * a, -1), np.repeat(np.arange(c), z_n)])
    half = np.concatenate([np.hypot(*(flat[arm_ends[:, 1]] - flat[arm_ends[:, 0]]).T) / 2,
                           np.zeros(c * z_n)])
    return _Pieces(ends, radius, z, part, arm, joint, half + radius)


def _point_table(structure: Structure, params: FabricationParams, dep: Deployment,
                 plan: PinPlan) -> np.ndarray:
    """World positions of every arm pin and every joint at every sample, then (square
    ends) every arm's two far ends; (K, 3A + C, 2) or (K, 3A + C + 2A, 2)."""
    rot = rotation(dep.angles.reshape(-1)).reshape(*dep.angles.shape, 2, 2)
    pins = np.einsum("kaij,apj->kapi", rot, structure.pins) + dep.offsets[:, :, None]
    n_k = len(dep.times)
    conn = structure.topology.connections
    flat = pins.reshape(n_k, -1, 2)
    joints = (flat[:, conn[:, 0]] + flat[:, conn[:, 1]]) / 2
    table = [flat, joints]
    if params.square_ends:
        far = np.einsum("kaij,apj->kapi", rot, _far_ends(structure.pins, params))
        table.append((far + dep.offsets[:, :, None]).reshape(n_k, -1, 2))
    return np.concatenate(table, axis=1)


def _candidates(centres: np.ndarray, reach: np.ndarray, groups, search: float):
    """Piece pairs (k, i, j) whose bounding circles come within ``search`` at sample k.

    ``centres`` (K, E, 2); ``groups`` lists index arrays of pieces with similar reach, so
    that small pieces are not queried with the largest radius of all.
    """
    n_k = centres.shape[0]
    # samples sit this far apart along a third axis: farther than any query radius
    step = 4.0 * (2 * float(reach.max()) + search) + 1.0
    stacked = {}
    for name, idx in groups.items():
        if len(idx) == 0:
            continue
        pts = np.concatenate([centres[:, idx].reshape(-1, 2),
                              np.repeat(np.arange(n_k) * step, len(idx))[:, None]], axis=1)
        stacked[name] = (idx, cKDTree(pts))
    out = []
    names = list(stacked)
    for ii, gi in enumerate(names):
        for gj in names[ii:]:
            idx_i, tree_i = stacked[gi]
            idx_j, tree_j = stacked[gj]
            r = float(reach[idx_i].max() + reach[idx_j].max() + search)
            if gi == gj:
                pairs = tree_i.query_pairs(r, output_type="ndarray")
                u, v = pairs[:, 0], pairs[:, 1]
            else:
                sdm = tree_i.sparse_distance_matrix(tree_j, r, output_type="ndarray")
                u, v = sdm["i"].astype(np.int64), sdm["j"].astype(np.int64)
            k = u // len(idx_i)
            out.append(np.stack([k, idx_i[u % len(idx_i)], idx_j[v % len(idx_j)]], axis=1))
    return np.concatenate(out) if out else np.empty((0, 3), dtype=np.int64)


def _near_pieces(structure, params, dep, plan, search_length, *, pieces=None):
    """Pieces, point table, every piece pair (k, i, j, gap) of different parts whose
    z-ranges overlap and whose gap is at most ``search_length`` at sample k, and how many
    pairs the narrow phase measured. ``pieces`` (:func:`_pieces` of the same structure,
    parameters and plan) is reused when given."""
    pieces = pieces if pieces is not None else _pieces(structure, params, plan)
    table = _point_table(structure, params, dep, plan)
    p_ends = table[:, pieces.ends[:, 0]]
    q_ends = table[:, pieces.ends[:, 1]]
    centres = (p_ends + q_ends) / 2
    groups = {"arms": np.flatnonzero(pieces.arm >= 0), "joints": np.flatnonzero(pieces.arm < 0)}
    cand = _candidates(centres, pieces.reach, groups, search_length)
    k, i, j = cand.T
    keep = pieces.part[i] != pieces.part[j]
    keep &= (np.minimum(pieces.z[i, 1], pieces.z[j, 1])
             - np.maximum(pieces.z[i, 0], pieces.z[j, 0])) > TOL.length
    own = np.zeros(len(cand), dtype=bool)
    ji, jj = pieces.joint[i], pieces.joint[j]
    ai, aj = pieces.arm[i], pieces.arm[j]
    own |= (ai >= 0) & (jj >= 0) & (plan.arms[np.maximum(jj, 0)] == ai[:, None]).any(axis=1)
    own |= (aj >= 0) & (ji >= 0) & (plan.arms[np.maximum(ji, 0)] == aj[:, None]).any(axis=1)
    keep &= ~own
    k, i, j = k[keep], i[keep], j[keep]
    dist = np.hypot(*(centres[k, i] - centres[k, j]).T)
    near = dist <= pieces.reach[i] + pieces.reach[j] + search_length
    k, i, j = k[near], i[near], j[near]
    gap = (segment_distances(p_ends[k, i], q_ends[k, i], p_ends[k, j], q_ends[k, j])
           - pieces.radius[i] - pieces.radius[j])
    found = gap <= search_length
    return pieces, table, (k[found], i[found], j[found], gap[found]), len(gap)


def check_clearance(structure: Structure, params: FabricationParams, *, samples: int = 51,
                    times=None, deployment: Deployment | None = None,
                    plan: PinPlan | None = None,
                    search_length: float = SEARCH_LENGTH) -> ClearanceResult:
    """Check every pair of parts for interference over the deployment.

    Parameters
    ----------
    structure : Structure
    params : FabricationParams
    samples : int
        Interior sampled times; t = 0 and t = 1 are added (default 51, so 53 in all).
    times : array_like, optional
        Explicit increasing times in [0, 1] instead of ``samples``.
    deployment : Deployment, optional
        A simulation of ``structure`` at ``times`` to reuse.
    plan : PinPlan, optional
    search_length : float
        Gaps above this are not measured (mm).

    Returns
    -------
    ClearanceResult
        Collisions are in the result, never raised.
    """
    check_structure(structure, params)
    if not search_length > 0:
        raise FabricationError(Problem(
            "search_length", f"must be positive, got {search_length!r}", Code.VALUE))
    plan = plan if plan is not None else plan_pins(structure, params)
    if deployment is None:
        times = sample_times(samples) if times is None else np.asarray(times, dtype=float)
        deployment = simulate(structure, times=times)
    requested = len(times) if times is not None else len(deployment.times)
    dep = deployment
    pieces, table, (k, i, j, gap), tested = _near_pieces(structure, params, dep, plan,
                                                          search_length)
    names = structure.topology.ids + plan.ids
    shapes = _Shapes(structure, params, dep, table, pieces)
    collisions = _collisions(k, i, j, gap, pieces, dep.times, names, shapes)
    min_gap = parts = t_min = mesh_gap = None
    if len(gap):
        m = int(np.argmin(gap))
        min_gap = float(gap[m])
        parts = (names[pieces.part[i[m]]], names[pieces.part[j[m]]])
        t_min = float(dep.times[k[m]])
        if min_gap >= 0:
            mesh_gap = shapes.mesh_gap(int(k[m]), int(i[m]), int(j[m]), min_gap + 1.0 * MM)
    complete = len(dep.times) == requested and dep.status != 2
    reached = (f"{len(dep.times)} sampled times from t = 0 to {dep.times[-1]:.4g}"
               if len(dep.times) else "no sampled time")
    if collisions:
        status = 1
        message = (f"{len(collisions)} colliding pair(s), first "
                   f"{collisions[0].describe()}")
    elif not complete:
        status = 2
        message = f"no collision over {reached}, but {dep.message}"
    else:
        status = 0
        message = f"no collision over {reached}"
    return ClearanceResult(times=dep.times, collisions=tuple(collisions), min_gap=min_gap,
                           min_gap_parts=parts, min_gap_t=t_min, min_gap_mesh=mesh_gap,
                           search_length=float(search_length), pairs_tested=int(tested),
                           D_max=dep.D_max, complete=complete,
                           deployment_message=dep.message, success=status == 0,
                           status=status, message=message)


class _Shapes:
    """Placed printed polygons of pieces, for the boolean confirmation and mesh gap."""

    def __init__(self, structure, params, dep, table, pieces):
        self.structure, self.params, self.dep = structure, params, dep
        self.table, self.pieces = table, pieces
        self._arm = {}

    def section(self, k: int, e: int) -> m3d.CrossSection:
        pc = self.pieces
        a = int(pc.arm[e])
        if a < 0:
            x, y = self.table[k, pc.ends[e, 0]]
            return m3d.CrossSection([circle_points((x, y), float(pc.radius[e]))])
        if a not in self._arm:
            self._arm[a] = _footprint(self.structure.pins[a], self.params)
        c, s = np.cos(self.dep.angles[k, a]), np.sin(self.dep.angles[k, a])
        tx, ty = self.dep.offsets[k, a]
        return self._arm[a].transform(np.array([[c, -s, tx], [s, c, ty]]))

    def overlap(self, k: int, i: int, j: int) -> float:
        return float((self.section(k, i) ^ self.section(k, j)).area())

    def mesh_gap(self, k: int, i: int, j: int, search: float) -> float:
        solids = []
        for e in (i, j):
            z0, z1 = self.pieces.z[e]
            solids.append(self.section(k, e).extrude(float(z1 - z0)).translate((0, 0, float(z0))))
        return float(solids[0].min_gap(solids[1], search))


def _footprint(pins, params: FabricationParams) -> m3d.CrossSection:
    """The arm's outline minus its holes: rounded (:func:`arm_footprint`) or, with
    ``square_ends``, the rectangles of its two beams out to the far ends."""
    if not params.square_ends:
        return arm_footprint(pins, params)
    pins = np.asarray(pins, dtype=float)
    w = params.arm_width / 2
    far = _far_ends(pins[None], params)[0]
    rects = []
    for end in far:
        d = end - pins[1]
        n = perp(d) * (w / max(float(np.hypot(*d)), TOL.length))
        rects.append(np.array([pins[1] - n, end - n, end + n, pins[1] + n]))
    outline = m3d.CrossSection(rects)
    holes = m3d.CrossSection([circle_points(p, params.hole_diameter / 2, outside=True)
                              for p in pins])
    return outline - holes


def _collisions(k, i, j, gap, pieces, times, names, shapes) -> list:
    hit = gap < 0
    if not hit.any():
        return []
    k, i, j, gap = k[hit], i[hit], j[hit], gap[hit]
    pa, pb = pieces.part[i], pieces.part[j]
    swap = pa > pb
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    pa, pb = np.minimum(pa, pb), np.maximum(pa, pb)
    order = np.lexsort((gap, k, pb, pa))
    k, i, j, gap, pa, pb = (x[order] for x in (k, i, j, gap, pa, pb))
    starts = np.flatnonzero(np.r_[True, (pa[1:] != pa[:-1]) | (pb[1:] != pb[:-1])])
    ends = np.r_[starts[1:], len(pa)]
    out = []
    for s, e in zip(starts, ends):
        first = None
        for m in range(s, e):
            if m > s and k[m] == k[m - 1]:
                continue        # one boolean per sample: the deepest piece pair comes first
            area = shapes.overlap(int(k[m]), int(i[m]), int(j[m]))
            if area > AREA_TOL:
                first = (m, area)
                break
        if first is None:
            continue            # the ideal outlines touch but the printed polygons do not
        m, area = first
        kinds = ["arm" if pieces.arm[x] >= 0 else "pin" for x in (i[m], j[m])]
        out.append(Collision(a=names[pa[s]], b=names[pb[s]], kind="-".join(sorted(kinds)),
                             t=float(times[k[m]]), t_last=float(times[k[s:e].max()]),
                             depth=float(-gap[s:e].min()),
                             samples=int(len(np.unique(k[s:e]))), area=area))
    out.sort(key=lambda c: (c.t, -c.depth, c.a, c.b))
    return out


def deflection_ratio(d_max: float, clearance: float) -> float:
    """D_max over the hole clearance: inf when there is no clearance and D_max > 0."""
    if clearance > 0:
        return d_max / clearance
    return math.inf if d_max > 0 else 0.0


def clearance_report(clearance: ClearanceResult, params: FabricationParams, plan: PinPlan,
                     warnings=()) -> dict:
    """The ``clearance.json`` object."""
    ratio = deflection_ratio(clearance.D_max, params.hole_clearance)
    times = clearance.times
    return {
        "format": "scissorfab/clearance@1",
        "units": "mm",
        "success": bool(clearance.success),
        "status": int(clearance.status),
        "message": clearance.message,
        "samples": int(len(times)),
        "t_first": float(times[0]) if len(times) else None,
        "t_last": float(times[-1]) if len(times) else None,
        "deployment_complete": bool(clearance.complete),
        "deployment": clearance.deployment_message,
        "collisions": [{"a": c.a, "b": c.b, "kind": c.kind, "t": c.t, "t_last": c.t_last,
                        "depth": c.depth, "samples": c.samples, "overlap_area": c.area}
                       for c in clearance.collisions],
        "min_gap": clearance.min_gap,
        "min_gap_parts": list(clearance.min_gap_parts) if clearance.min_gap_parts else None,
        "min_gap_t": clearance.min_gap_t,
        "min_gap_mesh": clearance.min_gap_mesh,
        "search_length": clearance.search_length,
        "D_max": clearance.D_max,
        "hole_clearance": params.hole_clearance,
        "deflection_ratio": ratio if math.isfinite(ratio) else None,
        "deflection_warning": bool(ratio > RATIO_WARNING),
        "joint_problems": list(plan.problems),
        "warnings": list(warnings),
    }
