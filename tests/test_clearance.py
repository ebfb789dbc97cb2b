"""Clearance over the deployment (issue 5 item 4), against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.fab.clearance import check_clearance, sample_times, segment_distances
from scissorfab.fab.params import FabricationParams
from scissorfab.fab.pins import plan_pins
from scissorfab.fab.solids import CHORD

HALF = 30.0
LINES = (58.5, 59.8)   # a lazy tong closing towards its folded state


def tong_offset(u: float) -> float:
    """Distance between the parallel axes of neighbouring same-layer arms of a lazy tong
    whose unit lines are u long: h u / half, with h = sqrt(half^2 - u^2 / 4)."""
    return math.sqrt(HALF ** 2 - u * u / 4) * u / HALF


def onset(distance: float) -> float:
    """Time at which the axes of neighbouring arms come ``distance`` apart."""
    u0, u1 = LINES
    return brentq(lambda t: tong_offset(u0 + (u1 - u0) * t) - distance, 0.0, 1.0, xtol=1e-14)


def point_segment(p, a, b):
    d = b - a
    dd = (d * d).sum(-1)
    t = np.clip(((p - a) * d).sum(-1) / np.where(dd > 0, dd, 1.0), 0, 1)
    return np.hypot(*(p - a - t[..., None] * d).T)


def test_segment_distances_match_dense_sampling():
    rng = np.random.default_rng(5)
    p1, q1, p2, q2 = rng.uniform(-10, 10, (4, 200, 2))
    q1[:20] = p1[:20]                               # points against segments
    p2[20:40] = p1[20:40] + [3.0, 1.0]              # parallel segments
    q2[20:40] = q1[20:40] + [3.0, 1.0]
    got = segment_distances(p1, q1, p2, q2)
    s = np.linspace(0, 1, 4001)
    for k in range(200):
        pts = p1[k] + s[:, None] * (q1[k] - p1[k])
        near = point_segment(pts, p2[k], q2[k]).min()
        pts2 = p2[k] + s[:, None] * (q2[k] - p2[k])
        near = min(near, point_segment(pts2, p1[k], q1[k]).min())
        assert got[k] <= near + 1e-12
        assert got[k] == pytest.approx(near, abs=40 / 4000)
    crossing = segment_distances(np.array([0.0, -1]), np.array([0.0, 1]), np.array([-1.0, 0]),
                                 np.array([1.0, 0]))
    assert crossing == 0.0


def test_sample_times_add_both_ends():
    t = sample_times(51)
    assert len(t) == 53 and t[0] == 0 and t[-1] == 1
    assert np.allclose(np.diff(t), 1 / 52)


def test_a_lazy_tong_with_wide_arms_collides_at_the_predicted_time():
    structure = lazy_tong(6, half=HALF, lines=LINES)
    params = FabricationParams(arm_width=10.0)
    result = check_clearance(structure, params, samples=51)
    times = result.times
    assert result.status == 1 and not result.success
    t_arms = onset(params.arm_width)           # side of one bar meets the next one's side
    t_pins = onset(params.arm_width / 2 + params.pin_diameter / 2)   # a bar meets a pin
    ids = structure.topology.ids
    arm_arm = [c for c in result.collisions if c.kind == "arm-arm"]
    apart = {c: abs(ids.index(c.a) - ids.index(c.b)) for c in arm_arm}
    # neighbouring same-layer arms from t_arms on; next-but-one ones once their axes come
    # within a width of each other, 2 h u / half < w; never arms of different layers
    assert set(apart.values()) == {2, 4}
    first = [c for c in arm_arm if apart[c] == 2]
    assert {(c.a, c.b) for c in first} == {(ids[2 * i + s], ids[2 * i + 2 + s])
                                           for i in range(5) for s in (0, 1)}
    assert 0.45 < t_arms < 0.55
    assert all(c.t == times[times >= t_arms][0] and c.t_last == 1.0 for c in first)
    t_second = onset(params.arm_width / 2)
    assert all(c.t == times[times >= t_second][0] for c in arm_arm if apart[c] == 4)
    assert result.collisions[0].kind == "arm-arm" and result.collisions[0].t == first[0].t
    depth = params.arm_width - tong_offset(LINES[1])
    assert all(c.depth == pytest.approx(depth, abs=1e-6) for c in first)
    arm_pin = [c for c in result.collisions if c.kind == "arm-pin"]
    assert arm_pin and all(c.t == times[times >= t_pins][0] for c in arm_pin)
    assert t_pins > t_arms


def test_collision_time_is_as_fine_as_the_samples():
    structure = lazy_tong(6, half=HALF, lines=LINES)
    params = FabricationParams(arm_width=10.0)
    t_arms = onset(params.arm_width)
    result = check_clearance(structure, params, times=[0.0, t_arms - 1e-6, t_arms + 1e-6])
    assert {c.t for c in result.collisions} == {t_arms + 1e-6}
    before = check_clearance(structure, params, times=[0.0, t_arms - 1e-6])
    assert before.success and before.min_gap == pytest.approx(0.0, abs=1e-4)


def test_min_gap_is_the_exact_distance_of_the_closest_parts():
    structure = lazy_tong(6, half=HALF, lines=LINES)
    params = FabricationParams(arm_width=10.0)
    result = check_clearance(structure, params, times=[0.0])
    gap = tong_offset(LINES[0]) - params.arm_width
    assert result.success
    assert result.min_gap == pytest.approx(gap, abs=1e-9)
    a, b = result.min_gap_parts
    ids = structure.topology.ids
    assert abs(ids.index(a) - ids.index(b)) == 2          # neighbours on the same layer
    assert result.min_gap_mesh == pytest.approx(gap, abs=CHORD)


def test_min_gap_between_bent_arms_agrees_with_manifold_min_gap():
    # the Hoberman ring's inner pins are 5.42 mm apart when compact: narrow arms fit
    structure = hoberman_ring(12)
    params = FabricationParams(arm_width=5.0, pin_diameter=2.5, head_diameter=4.5)
    result = check_clearance(structure, params, samples=11)
    assert result.success
    assert 0 < result.min_gap < params.arm_width
    assert result.min_gap_mesh == pytest.approx(result.min_gap, abs=2 * CHORD)
    assert result.min_gap_t == 0.0                         # the ring is tightest compact


@pytest.mark.parametrize("head, collide", [(5.5, True), (5.3, False)])
def test_pin_heads_collide_when_wider_than_the_pin_spacing(head, collide):
    structure = hoberman_ring(12)
    params = FabricationParams(arm_width=5.0, pin_diameter=2.5, head_diameter=head)
    plan = plan_pins(structure, params)
    d = np.hypot(*(plan.positions[:, None] - plan.positions[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    spacing = d.min()
    assert spacing == pytest.approx(5.4248, abs=1e-4)
    result = check_clearance(structure, params, samples=11)
    heads = [c for c in result.collisions if c.kind == "pin-pin"]
    assert bool(heads) == collide == (head > spacing)
    if collide:
        assert len(heads) == 12                            # each neighbouring inner pair
        assert all(c.t == 0.0 and c.t_last == 0.0 for c in heads)   # the ring opens
        assert all(c.depth == pytest.approx(head - spacing, abs=1e-6) for c in heads)
    assert not [c for c in result.collisions if c.kind != "pin-pin"]


def test_washers_over_foreign_arms_in_plan_are_apart_in_height():
    structure = hoberman_ring(12)
    params = FabricationParams(arm_width=5.1, pin_kind="m3")
    plan = plan_pins(structure, params)
    washer = 3.5
    pins = structure.pins
    nearest = min(min(segment_distances(p, p, pins[a, 1], pins[a, e]) for e in (0, 2))
                  for c, p in enumerate(plan.positions) for a in range(structure.n_arms)
                  if a not in plan.arms[c])
    # in plan view washers and nuts overlap arms that are not their own...
    assert nearest < washer + params.arm_width / 2
    # ...but lie outside the stack of both layers, while the shank clears them
    assert nearest > params.pin_diameter / 2 + params.arm_width / 2
    result = check_clearance(structure, params, samples=11)
    assert {c.kind for c in result.collisions} == {"pin-pin"}   # washer on washer, compact


def test_parts_far_apart_report_no_gap_within_the_search_length():
    result = check_clearance(lazy_tong(4), FabricationParams(), samples=5)
    assert result.success and result.min_gap is None and result.min_gap_parts is None
    wider = check_clearance(lazy_tong(4), FabricationParams(), samples=5, search_length=30.0)
    assert wider.min_gap is not None and 5.0 < wider.min_gap < 30.0


def test_a_deployment_that_locks_is_checked_up_to_the_lock():
    structure = hoberman_ring(12, straight=True)
    dep = simulate(structure, times=sample_times(51))
    assert dep.status == 2
    result = check_clearance(structure, FabricationParams(arm_width=5.0, pin_diameter=2.5,
                                                          head_diameter=4.5),
                             times=sample_times(51), deployment=dep)
    assert not result.complete and not result.success
    assert len(result.times) < 53 and result.times[-1] == dep.times[-1]


def test_result_is_immutable():
    result = check_clearance(lazy_tong(2), FabricationParams(), samples=3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.min_gap = 1.0
    with pytest.raises(ValueError):
        result.times[0] = 0.5
