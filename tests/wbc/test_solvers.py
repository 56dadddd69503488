"""Solvers on small systems against exact solutions computed independently."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import lsq_linear

from wbc.problem import Level, Problem
from wbc.solvers import HLSSolver, QPSolver, adaptive_damping


def _problem(levels, n, bounds=None, eq=None):
    lv = [
        Level(k, np.array(A, float), np.array(b, float), np.array(w, float))
        for k, (A, b, w) in enumerate(levels)
    ]
    p = Problem.empty(n, lv, bounds=bounds is not None)
    if bounds is not None:
        p.lb[:], p.ub[:] = bounds
    if eq is not None:
        p.A, p.b = np.array(eq[0], float), np.array(eq[1], float)
    return p


def _solvers():
    return [HLSSolver(damping=0.0), QPSolver(eps_abs=1e-12)]


RNG = np.random.default_rng(7)
A_TALL = RNG.normal(size=(6, 4))
B_TALL = RNG.normal(size=6)
W_TALL = np.array([1.0, 2.0, 0.5, 1.0, 3.0, 1.5])


@pytest.mark.parametrize("solver", _solvers(), ids=["hls", "qp"])
def test_cost_only_weighted_least_squares(solver):
    p = _problem([(A_TALL, B_TALL, W_TALL)], 4)
    x = solver.solve(p)
    x_ref = np.linalg.lstsq(W_TALL[:, None] * A_TALL, W_TALL * B_TALL, rcond=None)[0]
    assert np.abs(x - x_ref).max() < 1e-9
    assert not solver.info.fallback


@pytest.mark.parametrize("solver", _solvers(), ids=["hls", "qp"])
def test_equality_constraint_is_exact(solver):
    E, e = RNG.normal(size=(2, 4)), RNG.normal(size=2)
    p = _problem([(A_TALL, B_TALL, np.ones(6))], 4, eq=(E, e))
    x = solver.solve(p)
    # KKT of min ||A x - b||^2 s.t. E x = e
    K = np.block([[A_TALL.T @ A_TALL, E.T], [E, np.zeros((2, 2))]])
    x_ref = np.linalg.solve(K, np.concatenate([A_TALL.T @ B_TALL, e]))[:4]
    assert np.abs(E @ x - e).max() < 1e-9
    assert np.abs(x - x_ref).max() < 1e-9


def test_box_bounds_qp_matches_bounded_least_squares():
    lb, ub = np.full(4, -0.3), np.full(4, 0.2)
    p = _problem([(A_TALL, 3 * B_TALL, np.ones(6))], 4, bounds=(lb, ub))
    solver = QPSolver(eps_abs=1e-12)
    x = solver.solve(p)
    ref = lsq_linear(A_TALL, 3 * B_TALL, bounds=(lb, ub), method="bvls", tol=1e-14)
    assert (np.abs(x - ub) < 1e-9).any() or (np.abs(x - lb) < 1e-9).any()  # bounds active
    assert np.abs(x - ref.x).max() < 1e-9
    assert (x >= lb - 1e-12).all() and (x <= ub + 1e-12).all()


def _hierarchy_reference(levels, n):
    """Strict levels by explicit null-space bases (independent of both solvers)."""
    x = np.zeros(n)
    N = np.eye(n)
    for A, b, w in levels:
        Aw, bw = w[:, None] * A, w * b
        z = np.linalg.lstsq(Aw @ N, bw - Aw @ x, rcond=None)[0]
        x = x + N @ z
        N = N @ null_space(Aw @ N) if N.shape[1] else N
    return x


def _three_levels():
    rng = np.random.default_rng(11)
    L1 = (rng.normal(size=(2, 5)), rng.normal(size=2), np.ones(2))
    L2 = (rng.normal(size=(2, 5)), rng.normal(size=2), np.array([1.0, 2.0]))
    L3 = (rng.normal(size=(3, 5)), rng.normal(size=3), np.ones(3))  # 1 dof left: conflicts
    return [L1, L2, L3]


@pytest.mark.parametrize("solver", _solvers(), ids=["hls", "qp"])
@pytest.mark.parametrize("n_levels", [2, 3])
def test_strict_levels_match_nullspace_reference(solver, n_levels):
    levels = _three_levels()
    if n_levels == 2:
        merged_A = np.vstack([levels[1][0], levels[2][0]])
        merged_b = np.concatenate([levels[1][1], levels[2][1]])
        levels = [levels[0], (merged_A, merged_b, np.ones(5))]
    p = _problem(levels, 5)
    x = solver.solve(p)
    x_ref = _hierarchy_reference(
        [(np.asarray(A), np.asarray(b), np.asarray(w)) for A, b, w in levels], 5
    )
    assert np.abs(x - x_ref).max() < 1e-9
    # the first level is feasible and met exactly
    assert np.abs(levels[0][0] @ x - levels[0][1]).max() < 1e-9


@pytest.mark.parametrize("solver", _solvers(), ids=["hls", "qp"])
def test_lower_level_does_not_change_higher_residual(solver):
    rng = np.random.default_rng(2)
    A1, b1 = rng.normal(size=(4, 3)), rng.normal(size=4)  # infeasible: residual > 0
    A2, b2 = rng.normal(size=(2, 3)), 10 * rng.normal(size=2)
    n = 5
    A1 = np.hstack([A1, np.zeros((4, 2))])
    A2 = np.hstack([A2, rng.normal(size=(2, 2))])
    alone = solver.solve(_problem([(A1, b1, np.ones(4))], n))
    both = solver.solve(_problem([(A1, b1, np.ones(4)), (A2, b2, np.ones(2))], n))
    r_alone, r_both = A1 @ alone - b1, A1 @ both - b1
    assert np.linalg.norm(r_alone) > 0.1
    assert np.abs(r_both - r_alone).max() < 1e-9
    assert np.abs(both - alone).max() > 0.1  # the lower level did act


@pytest.mark.parametrize("solver", _solvers(), ids=["hls", "qp"])
def test_zero_weight_row_is_ignored(solver):
    A = np.vstack([A_TALL[:3], RNG.normal(size=(1, 4))])
    b = np.concatenate([B_TALL[:3], [1e3]])
    p = _problem([(A, b, [1.0, 1.0, 1.0, 0.0])], 4)
    p.regularization[:] = 1e-12  # the QP's tie-break towards the minimum-norm solution
    x = solver.solve(p)
    x_ref = np.linalg.pinv(A[:3]) @ b[:3]
    assert np.abs(A[:3] @ x - b[:3]).max() < 1e-9
    assert np.abs(x - x_ref).max() < 1e-9


def test_adaptive_damping_a14():
    q_max = 2.0
    assert adaptive_damping(0.6, q_max) == 0.0
    assert adaptive_damping(0.5, q_max) == 0.0
    assert adaptive_damping(0.1, q_max) == 0.25
    assert adaptive_damping(0.25, q_max) == pytest.approx(0.25)  # continuous at 1/(2 q_max)
    assert adaptive_damping(0.4, q_max) == pytest.approx(np.sqrt(0.4 * 0.1))


def test_hls_damping_bounds_solution_near_singularity():
    A = np.array([[1.0, 0.0], [0.0, 1e-6]])
    b = np.array([0.0, 1.0])
    undamped = HLSSolver(damping=0.0).solve(_problem([(A, b, [1, 1])], 2))
    hls = HLSSolver(max_solution_norm=10.0)
    damped = hls.solve(_problem([(A, b, [1, 1])], 2))
    assert undamped[1] == pytest.approx(1e6)
    lam = 1 / 20
    assert damped[1] == pytest.approx(1e-6 / (1e-12 + lam**2), rel=1e-12)  # A.13
    assert hls.last_damping == [lam]


def test_hls_joint_weights_lock_and_scale():
    A = np.array([[1.0, 1.0, 1.0]])
    b = np.array([3.0])
    p = _problem([(A, b, [1.0])], 3)
    p.joint_weights[:] = [1.0, 2.0, 0.0]
    x = HLSSolver(damping=0.0).solve(p)
    # min x1^2 + (x2/2)^2 s.t. x1 + x2 = 3, x3 locked -> x = (3/5, 12/5, 0)
    assert np.abs(x - [0.6, 2.4, 0.0]).max() < 1e-12


def test_infeasible_qp_falls_back_and_counts():
    # x = 1 and 0 <= x <= 0.5 contradict: proxsuite cannot solve it
    p = _problem(
        [(np.eye(2), np.ones(2), np.ones(2))],
        2,
        bounds=(np.zeros(2), np.full(2, 0.5)),
        eq=(np.array([[1.0, 0.0]]), np.array([1.0])),
    )
    solver = QPSolver(max_iter=200)
    x = solver.solve(p)
    assert solver.fallback_count == 1 and solver.info.fallback
    assert np.abs(x - [0.5, 0.5]).max() < 1e-12  # least squares (1, 1) clipped to the bounds
    p.levels[0].b[:] = np.nan
    x = solver.solve(p)
    assert solver.fallback_count == 2 and np.isfinite(x).all()


def test_solver_settings_are_validated():
    with pytest.raises(ValueError, match="damping"):
        HLSSolver(damping=-1.0)
    with pytest.raises(ValueError, match="max_solution_norm"):
        HLSSolver(max_solution_norm=0.0)
    with pytest.raises(ValueError, match="eps_abs"):
        QPSolver(eps_abs=-1.0)
