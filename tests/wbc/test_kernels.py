"""Compiled kernels against pinocchio and plain numpy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc import kernels


def test_log3_matches_exact_rotation_vectors_everywhere():
    rng = np.random.default_rng(1)
    out = np.zeros(3)
    worst = 0.0
    for k in range(1500):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        theta = [
            np.pi - 10 ** rng.uniform(-9, -1),
            rng.uniform(0, np.pi),
            10 ** rng.uniform(-9, -3),
        ][k % 3]
        w = axis * theta
        kernels.log3(pin.exp3(w), out)
        worst = max(worst, np.abs(out - w).max())
    assert worst < 1e-10
    kernels.log3(np.eye(3), out)
    assert np.abs(out).max() == 0.0
    kernels.log3(pin.exp3(np.array([0.0, 0.0, np.pi])), out)  # θ = π exactly: either sign
    assert np.abs(np.abs(out) - [0, 0, np.pi]).max() < 1e-12


def test_stacked_cost_and_bounds_kernels():
    rng = np.random.default_rng(2)
    Ab, w = rng.normal(size=(7, 5)), rng.random(7)
    H, g, Abw, reg = np.zeros((4, 4)), np.zeros(4), np.zeros((7, 5)), np.full(4, 1e-3)
    kernels.stacked_cost(Ab, w, Abw, reg, H, g)
    A, b = Ab[:, :4], Ab[:, 4]
    assert np.abs(H - (A.T @ np.diag(w**2) @ A + 1e-3 * np.eye(4))).max() < 1e-14
    assert np.abs(g + A.T @ (w**2 * b)).max() < 1e-14
    q = np.array([0.0, 0.95, -1.2])
    lb, ub = np.zeros(3), np.zeros(3)
    k = 0.5 / 0.002
    idx = np.arange(3)
    kernels.velocity_bounds(
        q, idx, idx, k * np.full(3, -1.0), k * np.full(3, 1.0), k, np.full(3, 2.0), True, lb, ub
    )
    assert np.allclose(lb, [-2.0, -2.0, 2.0]) and np.allclose(ub, [2.0, 2.0, 2.0])
    q[1] = 0.999  # 1 mm below the upper limit: gamma * distance / dt binds
    kernels.velocity_bounds(
        q, idx, idx, k * np.full(3, -1.0), k * np.full(3, 1.0), k, np.full(3, 2.0), True, lb, ub
    )
    assert ub[1] == np.float64(k * 1.0) - k * 0.999
    assert kernels.finite_pose(np.eye(3), np.zeros(3))
    assert not kernels.finite_pose(np.eye(3), np.array([np.nan, 0, 0]))
    assert not kernels.finite_pose(2 * np.eye(3), np.zeros(3))


def test_internal_force_projector_matches_the_projection_formula():
    from wbc.kernels import internal_force_projector

    rng = np.random.default_rng(5)
    eye = np.eye(12)
    out = np.zeros((12, 12))
    for scale in (1e-3, 1.0, 1e3):
        G = rng.normal(size=(12, 6)).T * scale  # the transposed layout the scene passes
        assert internal_force_projector(G, 1e-5, out)
        ref = 1e-5 * (eye - G.T @ np.linalg.solve(G @ G.T, G))
        assert np.abs(out - ref).max() < 1e-12 * 1e-5
    G[3] = G[1]  # rank deficient: refused, out untouched
    out[:] = 7.0
    assert not internal_force_projector(G, 1.0, out) and (out == 7.0).all()


def test_se3_log_and_contact_feedback_match_pinocchio_log6():
    rng = np.random.default_rng(4)
    out, E, r = np.zeros(6), np.zeros((3, 3)), np.zeros(3)
    worst = 0.0
    for k in range(900):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        # both sides of the series switch, small angles and large ones
        theta = [1e-9, 1e-5, 9.9e-3, 1.01e-2, 0.3, 2.0, rng.uniform(0, 3.0)][k % 7]
        M = pin.SE3(pin.exp3(theta * axis), rng.normal(size=3))
        kernels.se3_log(M.rotation, M.translation, out)
        worst = max(worst, np.abs(out - pin.log6(M).vector).max())
    assert worst < 1e-12
    for _ in range(50):
        M, anchor = pin.SE3.Random(), pin.SE3.Random()
        kernels.contact_feedback(
            M.rotation, M.translation, anchor.rotation, anchor.translation, 400.0, E, r, out
        )
        expected = 400.0 * pin.log6(M.actInv(anchor)).vector
        assert np.abs(out - expected).max() < 1e-9 * np.abs(expected).max()


def test_cartesian_acceleration_kernel_is_the_pd_law_of_2_21():
    from wbc.controllers.cartesian import pose_error

    rng = np.random.default_rng(5)
    error, E, out = np.zeros(6), np.zeros((3, 3)), np.zeros(6)
    for inv_max in (np.zeros(6), np.full(6, 1.0 / 3.0)):
        ref, pose = pin.SE3.Random(), pin.SE3.Random()
        kp, kd = rng.uniform(1, 100, 6), rng.uniform(1, 20, 6)
        twist, v_r, a_r = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        kernels.cartesian_acceleration(
            ref.rotation, ref.translation, pose.rotation, pose.translation,
            kp, kd, twist, v_r, a_r, inv_max, error, E, out,
        )  # fmt: skip
        e = pose_error(ref, pose)
        u = kp * e + kd * (v_r - twist) + a_r
        scale = max(1.0, np.abs(u * inv_max).max())
        assert np.abs(error - e).max() < 1e-12
        assert np.abs(out - u / scale).max() < 1e-10 * np.abs(u).max()
        if inv_max.any():
            assert scale > 1.0 and np.abs(out).max() == pytest.approx(3.0)


def test_joint_acceleration_kernel_is_the_pd_law_of_2_22_on_indexed_joints():
    rng = np.random.default_rng(6)
    q, qd = rng.normal(size=9), rng.normal(size=8)
    qi, vi = np.array([8, 2, 5]), np.array([7, 1, 4])
    q_r, v_r, a_r = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    kp, kd = rng.uniform(1, 100, 3), rng.uniform(1, 20, 3)
    error, out = np.zeros(3), np.zeros(3)
    for inv_max in (np.zeros(3), np.full(3, 0.5)):
        kernels.joint_acceleration(q_r, q, qi, qd, vi, kp, kd, v_r, a_r, inv_max, error, out)
        u = kp * (q_r - q[qi]) + kd * (v_r - qd[vi]) + a_r
        scale = max(1.0, np.abs(u * inv_max).max())
        assert np.abs(error - (q_r - q[qi])).max() == 0.0
        assert np.abs(out - u / scale).max() < 1e-12 * np.abs(u).max()
        if inv_max.any():
            assert scale > 1.0 and np.abs(out).max() == pytest.approx(2.0)
