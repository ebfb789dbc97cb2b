"""Deployment simulator (paper §3.2): golden mechanisms with known motion."""

from __future__ import annotations

import numpy as np
import pytest

from scissorfab.core import PoseProblem, simulate
from scissorfab.core.model.examples import (hoberman_pins, hoberman_ring, lazy_tong, lazy_tong_pins,
                                      unit_structure)
from scissorfab.core.model.geometry import cross2
from scissorfab.core.kinematics.kinematics import anchor_placement
from scissorfab.core.model.units import isogonal_unit, parallel_unit, symmetric_unit, unit_kinds
from scissorfab.errors import StructureError


def test_hoberman_ring_of_angulated_units_deploys_without_deflection():
    ring = hoberman_ring(12, beam=30.0, radii=(40.0, 100.0))
    dep = simulate(ring, samples=101)
    assert dep.success and not dep.locks
    assert dep.D_max < 1e-8
    assert dep.E_conn < 1e-16


def test_hoberman_ring_follows_its_closed_form():
    ring = hoberman_ring(8, beam=30.0, radii=(35.0, 70.0))
    dep = simulate(ring, samples=11)
    final = dep.arm_pins(ring.pins, len(dep.times) - 1)
    exact = hoberman_pins(8, 30.0, 70.0).reshape(-1, 3, 2)
    assert np.abs(final - exact).max() < 1e-8


def test_same_ring_with_straight_arms_has_clear_deflection():
    ring = hoberman_ring(12, beam=30.0, radii=(40.0, 60.0), straight=True)
    dep = simulate(ring, samples=51)
    assert dep.D_max > 0.1


def test_straight_ring_jam_is_reported_not_passed_through():
    ring = hoberman_ring(12, beam=30.0, radii=(40.0, 60.0), straight=True)
    dep = simulate(ring, samples=51)
    assert not dep.success and dep.status == 2
    assert dep.locks and dep.locks[0].kind == "jump"
    assert "jams" in dep.message
    assert 0.3 < dep.locks[0].t < 0.8
    # The march stops there: no sample beyond it.
    assert dep.times.max() < dep.locks[0].t


def test_unit_whose_right_beams_meet_locks_at_the_predicted_time():
    from scissorfab.core.model.units import generalised_unit

    # Right-side beam angle = opening + phi1 - phi2 = opening - 0.5: it closes at 0.5.
    unit = generalised_unit(30.0, np.pi - 0.5, 30.0, 30.0, np.pi, 30.0, opening=1.0)
    u0, u1, u_lock = (60 * np.sin(a / 2) for a in (1.0, 0.3, 0.5))
    structure = unit_structure(unit, left_line=u1)
    dep = simulate(structure, samples=101)
    assert dep.status == 2 and [lk.kind for lk in dep.locks] == ["lock"]
    assert dep.locks[0].unit == 0
    assert dep.locks[0].t == pytest.approx((u0 - u_lock) / (u0 - u1), abs=1e-4)
    assert "locks" in dep.message


def test_open_lazy_tong_matches_closed_form_pins():
    tong = lazy_tong(6, half=30.0, lines=(40.0, 20.0))
    dep = simulate(tong, samples=21)
    assert dep.success and dep.D_max < 1e-9
    for k, t in enumerate(dep.times):
        u = (1 - t) * 40.0 + t * 20.0
        exact = lazy_tong_pins(6, 30.0, u).reshape(-1, 3, 2)
        assert np.abs(dep.arm_pins(tong.pins, k) - exact).max() < 1e-8


def test_anchor_motion_is_as_formats_states():
    tong = lazy_tong(3)
    a0, a1 = tong.anchor_t0, tong.anchor_t1
    mid = anchor_placement(tong, 0.5)
    assert np.allclose(mid.mean(0), (a0.mean(0) + a1.mean(0)) / 2)
    u = np.hypot(*(mid[1] - mid[0]))
    assert u == pytest.approx(0.5 * np.hypot(*(a0[1] - a0[0])) + 0.5 * np.hypot(*(a1[1] - a1[0])))
    assert np.allclose(anchor_placement(tong, 0.0), a0)
    assert np.allclose(anchor_placement(tong, 1.0), a1)


def test_anchor_direction_turns_the_shorter_way():
    from scissorfab.core.model.assembly import assemble

    tong = lazy_tong(2)
    # Rotate the t = 1 anchor by 350 degrees: the shorter way is -10 degrees.
    c, s = np.cos(np.radians(350)), np.sin(np.radians(350))
    t1 = tong.anchor_t0 @ np.array([[c, s], [-s, c]])
    turned = assemble([tong.pins.reshape(-1, 2, 3, 2)], closed=False, anchor_t1=t1)
    half = anchor_placement(turned, 0.5)
    d0, dh = tong.anchor_t0[1] - tong.anchor_t0[0], half[1] - half[0]
    angle = np.degrees(np.arctan2(cross2(d0, dh), d0 @ dh))
    assert angle == pytest.approx(-5.0)


@pytest.mark.parametrize("make", [lambda: hoberman_ring(10, radii=(40.0, 80.0)),
                                  lambda: hoberman_ring(10, radii=(40.0, 60.0), straight=True),
                                  lambda: lazy_tong(5)])
def test_analytic_jacobian_equals_finite_differences(make):
    structure = make()
    prob = PoseProblem(structure)
    rng = np.random.default_rng(7)
    x = rng.normal(scale=0.3, size=prob.n_vars)
    t = 0.37
    jac = prob.jacobian(x, t).toarray()
    h = 1e-6
    fd = np.empty_like(jac)
    for k in range(prob.n_vars):
        e = np.zeros(prob.n_vars)
        e[k] = h
        fd[:, k] = (prob.residual(x + e, t) - prob.residual(x - e, t)) / (2 * h)
    assert np.abs(jac - fd).max() < 1e-6 * max(1.0, np.abs(jac).max())


def test_normal_equations_match_the_sparse_jacobian():
    structure = hoberman_ring(9, radii=(40.0, 70.0), straight=True)
    prob = PoseProblem(structure)
    x = np.random.default_rng(1).normal(scale=0.2, size=prob.n_vars)
    res, gi, gj = prob.residual_and_slopes(x, 0.3)
    ab, grad = prob.normal_equations(res, gi, gj)
    jac = prob.jacobian(x, 0.3).toarray()
    full = (jac.T @ jac)[np.ix_(prob.perm, prob.perm)]
    band = prob.bandwidth
    for d in range(band + 1):
        assert np.allclose(ab[band - d, d:], np.diagonal(full, d))
    assert np.allclose(grad, jac.T @ res.reshape(-1))


def _line_angle(p, q):
    d = q - p
    return np.arctan2(d[..., 1], d[..., 0])


def _unit_lines(structure, dep):
    pins = np.stack([dep.arm_pins(structure.pins, k) for k in range(len(dep.times))])
    left = pins[:, 1, 0] - pins[:, 0, 0]
    right = pins[:, 1, 2] - pins[:, 0, 2]
    return left, right


def test_parallel_unit_keeps_its_unit_lines_parallel():
    unit = parallel_unit(20.0, 30.0, 40.0, 60.0, opening=1.2)
    assert "parallel" in unit_kinds(unit)
    structure = unit_structure(unit, left_line=unit.left_line * 1.6)
    dep = simulate(structure, samples=41)
    assert dep.success
    left, right = _unit_lines(structure, dep)
    sin = cross2(left, right) / np.linalg.norm(left, axis=1) / np.linalg.norm(right, axis=1)
    assert np.abs(sin).max() < 1e-9
    assert np.ptp(np.linalg.norm(left, axis=1)) > 5.0  # it really moved


def test_isogonal_unit_keeps_the_angle_between_unit_lines():
    unit = isogonal_unit(25.0, 35.0, 2.7, 2.7, opening=1.0)
    assert "isogonal" in unit_kinds(unit)
    structure = unit_structure(unit, left_line=unit.left_line * 0.6)
    dep = simulate(structure, samples=41)
    assert dep.success
    left, right = _unit_lines(structure, dep)
    angle = np.arctan2(cross2(left, right), np.einsum("ij,ij->i", left, right))
    assert np.ptp(angle) < 1e-9
    assert abs(angle[0]) > 0.1


def test_symmetric_unit_keeps_its_unit_lines_equal():
    unit = symmetric_unit(25.0, 35.0, 2.8, opening=1.0)
    assert "symmetric" in unit_kinds(unit)
    structure = unit_structure(unit, left_line=unit.left_line * 0.5)
    dep = simulate(structure, samples=41)
    assert dep.success
    left, right = _unit_lines(structure, dep)
    assert np.abs(np.linalg.norm(left, axis=1) - np.linalg.norm(right, axis=1)).max() < 1e-9
    angle = np.arctan2(cross2(left, right), np.einsum("ij,ij->i", left, right))
    assert np.ptp(angle) > 0.05  # its unit-line angle does change


def test_unit_constructors_validate_their_defining_constraint():
    with pytest.raises(StructureError, match="b1l\\*b2r"):
        parallel_unit(20.0, 30.0, 40.0, 50.0, opening=1.0)
    with pytest.raises(StructureError, match="b1l"):
        symmetric_unit(-1.0, 30.0, 3.0, opening=1.0)
    assert "parallel" not in unit_kinds(isogonal_unit(20.0, 30.0, 2.5, 2.5, opening=1.0))


def test_simulate_validates_its_inputs():
    tong = lazy_tong(2)
    with pytest.raises(StructureError, match="samples"):
        simulate(tong, samples=1)
    with pytest.raises(StructureError, match="times"):
        simulate(tong, times=[0.5, 0.2])
    with pytest.raises(StructureError, match="times"):
        simulate(tong, times=[0.0, 1.5])


def test_simulate_can_start_after_zero_and_reports_requested_times():
    dep = simulate(lazy_tong(3), times=[0.25, 0.5, 1.0])
    assert np.allclose(dep.times, [0.25, 0.5, 1.0])
    assert dep.deflections.shape[0] == 3


def test_a_long_open_chain_solves_each_state_in_about_one_newton_step():
    """The cost of a deployment is linear in the unit count only if the iterations per
    state do not grow with it: an undamped Gauss-Newton step is exact for an open chain,
    and a floor added to every diagonal (once needed against singular systems) made a
    2,500-unit tong take 2.5 iterations per state and a 5,000-unit one minutes."""
    dep = simulate(lazy_tong(2500), samples=101)
    assert dep.success and dep.D_max < 1e-9
    assert dep.iterations.mean() < 1.2
    assert len(dep.times) == 101


def _straight_ring(n=100):
    r0 = 40.0 / np.sin(np.pi / n) * np.sin(np.pi / 12)
    return hoberman_ring(n, beam=30.0, radii=(r0 * 0.6, r0 * 0.62), straight=True)


def test_the_residual_change_keeps_the_digits_the_difference_of_residuals_loses():
    ring = hoberman_ring(10, radii=(40.0, 60.0), straight=True)
    prob = PoseProblem(ring)
    rng = np.random.default_rng(3)
    x = rng.normal(scale=0.3, size=prob.n_vars)
    direction = rng.normal(size=prob.n_vars)
    t = 0.4
    big = x + 1e-3 * direction
    exact = prob.residual(big, t) - prob.residual(x, t)
    assert np.abs(prob.residual_change(x, big).reshape(-1) - exact).max() < 1e-12
    # a step of 1e-10 mm: D changes by about J dx, which the plain difference gets to a few
    # digits only (the pins are tens of mm from the origin)
    tiny = x + 1e-10 * direction
    linear = prob.jacobian(x, t) @ (tiny - x)
    plain = prob.residual(tiny, t) - prob.residual(x, t)
    change = prob.residual_change(x, tiny).reshape(-1)
    scale = np.abs(linear).max()
    # (to the rounding of theta = s / rho itself, which the residuals use as well)
    assert np.abs(change - linear).max() < 1e-6 * scale
    assert np.abs(plain - linear).max() > 10 * np.abs(change - linear).max()


def test_crossings_from_the_angles_are_those_of_the_posed_arms():
    from scissorfab.core.kinematics.simulate import unit_crossings

    for structure in (hoberman_ring(12, radii=(40.0, 60.0), straight=True),
                      hoberman_ring(9, radii=(40.0, 70.0)), lazy_tong(6)):
        prob = PoseProblem(structure)
        x = np.random.default_rng(5).normal(scale=0.4, size=prob.n_vars)
        posed = unit_crossings(structure, prob.arm_pins(x, 0.6))
        np.testing.assert_allclose(prob.crossings(x), posed,
                                   atol=1e-9 * np.abs(posed).max())


def test_a_pose_at_the_least_squares_minimum_is_not_solved_again():
    """At the minimum of an over-constrained ring the Gauss-Newton step lowers D^T D by less
    than the sum of squares can show: judged by that difference, such steps were refused and
    damped trial after trial (13 residual evaluations here, ~5 a state in a deployment)."""
    from scissorfab.core.kinematics.simulate import solve_pose

    ring = _straight_ring()
    prob = PoseProblem(ring)
    x = solve_pose(ring, 0.5, problem=prob).x
    for _ in range(3):
        x = solve_pose(ring, 0.5, initial=x, problem=prob).x
    calls = []
    real = prob.residual_and_slopes
    prob.residual_and_slopes = lambda *a: calls.append(1) or real(*a)
    sol = solve_pose(ring, 0.5, initial=x, problem=prob)
    assert sol.success
    assert len(calls) <= 3
    assert np.abs(sol.x - x).max() < 1e-9
