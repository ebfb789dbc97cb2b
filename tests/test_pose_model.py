"""The one pose model (Eq. 7) and its two drivers: the continuation and the batched solver."""

from __future__ import annotations

import numpy as np
import pytest

from scissorfab.core import PoseProblem, simulate
from scissorfab.core.kinematics.batch_poses import BatchedPoses
from scissorfab.core.model.examples import hoberman_ring, lazy_tong
from scissorfab.core.kinematics.pose_model import PoseModel, anchor_placement
from scissorfab.errors import StructureError


@pytest.fixture(scope="module")
def ring():
    return hoberman_ring(8, beam=30.0, radii=(35.0, 70.0))


def _poses(model, count, seed=0):
    rng = np.random.default_rng(seed)
    return 0.3 * rng.standard_normal((count, model.n_vars))


def _anchors(structure, times):
    return np.stack([anchor_placement(structure, float(t)) for t in times])


def test_stacked_samples_evaluate_exactly_as_one_at_a_time(ring):
    model = PoseModel(ring)
    x, anchors = _poses(model, 4), _anchors(ring, [0.0, 0.3, 0.7, 1.0])
    res, gi, gj = model.residuals_and_slopes(x, anchors)
    ab, grad = model.normal_band(gi, gj, res)
    n = model.n_vars
    for k in range(4):
        res_k, gi_k, gj_k = model.residuals_and_slopes(x[k], anchors[k])
        ab_k, grad_k = model.normal_band(gi_k, gj_k, res_k)
        assert np.array_equal(res[k], res_k)
        assert np.array_equal(ab[:, k * n:(k + 1) * n], ab_k)
        assert np.array_equal(grad[k], grad_k[0])


def test_band_normal_matrix_is_the_jacobians_gram_matrix(ring):
    problem = PoseProblem(ring)
    x = _poses(problem, 1)[0]
    res, gi, gj = problem.residual_and_slopes(x, 0.4)
    ab, grad = problem.normal_equations(res, gi, gj)
    jac = problem.jacobian(x, 0.4).toarray()
    band, n = problem.bandwidth, problem.n_vars
    full = np.zeros((n, n))
    for d in range(band + 1):         # upper band storage: ab[band - d, j] = A[j - d, j]
        j = np.arange(d, n)
        full[j - d, j] = ab[band - d, j]
        full[j, j - d] = ab[band - d, j]
    perm = problem.perm
    assert np.allclose(full, (jac.T @ jac)[np.ix_(perm, perm)], rtol=0, atol=1e-9)
    assert np.allclose(grad, jac.T @ res.reshape(-1), rtol=0, atol=1e-9)


def test_the_two_pivots_give_the_same_pins_and_residuals(ring):
    centroid, joint = PoseModel(ring), PoseModel(ring, pivot="joint")
    x = _poses(centroid, 3)
    anchors = _anchors(ring, [0.2, 0.5, 0.9])
    # the same rigid motions about the joints: a free arm's offset is where its o lands
    x_joint = np.empty_like(x)
    x_joint[:, :centroid.n_arms] = x[:, :centroid.n_arms]
    pins_c = centroid.posed_pins(centroid.local, x, anchors)
    world_o = pins_c[:, np.arange(centroid.n_arms), joint.pivot_pin]
    x_joint[:, centroid.n_arms:] = (world_o - joint.pivots)[:, joint.free].reshape(3, -1)
    pins_o = joint.posed_pins(joint.local, x_joint, anchors)
    assert np.abs(pins_o - pins_c).max() < 1e-9
    res_c = centroid.connection_residuals(x, anchors)[0]
    res_o = joint.connection_residuals(x_joint, anchors)[0]
    assert np.abs(res_o - res_c).max() < 1e-9


def test_the_batched_solver_finds_the_poses_the_continuation_found():
    tong = lazy_tong(6)
    dep = simulate(tong, samples=11)
    assert dep.success
    batch = BatchedPoses(tong, dep.times)
    v = tong.pins - batch.pivots[:, None]
    # a start away from the answer, then every sample solved at once
    start = batch.pose_from_deployment(dep.angles, dep.offsets) + 1e-3
    solved = batch.solve(v, start)
    assert solved.converged.all()
    for k in range(len(dep.times)):
        assert np.abs(solved.pins[k] - dep.arm_pins(tong.pins, k)).max() < 1e-7


def test_an_unknown_pivot_is_refused(ring):
    with pytest.raises(StructureError, match="pivot"):
        PoseModel(ring, pivot="middle")
