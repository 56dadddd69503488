"""RobotModel: relative poses, Jacobians, drift and manipulability against independent numbers."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.robot_model import RobotModel

CHAINS = {
    "panda": [
        ("world", "hand", None),
        ("base", "hand", None),
        ("base", "hand", "hand"),
        ("hand", "base", "world"),
    ],
    "dual_panda": [
        ("left_hand", "right_hand", None),
        ("left_hand", "right_hand", "base"),
        ("right_hand", "left_hand", "right_hand"),
        ("world", "left_hand", "right_hand"),
    ],
}


def _random_q(robot, rng):
    lo, hi = robot.position_limits
    q = robot.q0.copy()
    q[robot.actuated_q] = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
    return q


def _rel_pose(model: RobotModel, q, root, tip):
    model.update(q)
    return model.relative_pose(root, tip)


@pytest.mark.parametrize("name", ["panda", "dual_panda"])
def test_relative_jacobian_matches_finite_differences(name, request):
    robot = request.getfixturevalue(name)
    model = RobotModel(robot)
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(2):
        q = _random_q(robot, rng)
        for root, tip, ref in CHAINS[name]:
            model.update(q)
            J = model.relative_jacobian(root, tip, ref).copy()
            ref_frame = root if ref is None else ref
            # Axes of ref_frame relative to root: ref_R_root (constant over the FD step,
            # the Jacobian expresses an instantaneous twist).
            R_ref_root = model.rotation(ref_frame).T @ model.rotation(root)
            M0 = model.relative_pose(root, tip)
            J_fd = np.zeros_like(J)
            for i in range(model.nv):
                dq = np.zeros(model.nv)
                dq[i] = eps
                Mp = _rel_pose(model, pin.integrate(robot.model, q, dq), root, tip)
                Mm = _rel_pose(model, pin.integrate(robot.model, q, -dq), root, tip)
                lin = (Mp.translation - Mm.translation) / (2 * eps)
                ang = pin.log3(Mp.rotation @ Mm.rotation.T) / (2 * eps)
                J_fd[:3, i] = R_ref_root @ lin
                J_fd[3:, i] = R_ref_root @ ang
            assert np.abs(J - J_fd).max() < 1e-6, (root, tip, ref)
            assert np.abs(M0.homogeneous - _rel_pose(model, q, root, tip).homogeneous).max() == 0


def test_relative_pose_is_root_inverse_times_tip(dual_panda):
    model = RobotModel(dual_panda)
    q = _random_q(dual_panda, np.random.default_rng(0))
    model.update(q)
    expected = model.frame_pose("left_hand").inverse() * model.frame_pose("right_hand")
    got = model.relative_pose("left_hand", "right_hand")
    assert np.abs(got.homogeneous - expected.homogeneous).max() < 1e-12
    assert (
        np.abs(
            model.relative_pose("world", "left_hand").homogeneous
            - model.frame_pose("left_hand").homogeneous
        ).max()
        < 1e-15
    )


def test_jdot_qdot_matches_finite_difference_of_jacobian(dual_panda):
    model = RobotModel(dual_panda)
    rng = np.random.default_rng(5)
    q = _random_q(dual_panda, rng)
    qd = rng.normal(size=model.nv) * 0.5
    eps = 1e-6
    for root, tip, ref in CHAINS["dual_panda"]:
        model.update(q, qd)
        a = model.jdot_qdot(root, tip, ref).copy()
        model.update(pin.integrate(dual_panda.model, q, qd * eps), qd)
        Jp = model.relative_jacobian(root, tip, ref).copy()
        model.update(pin.integrate(dual_panda.model, q, -qd * eps), qd)
        Jm = model.relative_jacobian(root, tip, ref).copy()
        a_fd = (Jp - Jm) @ qd / (2 * eps)
        assert np.abs(a - a_fd).max() < 1e-6, (root, tip, ref)


def test_twist_and_manipulability(panda):
    model = RobotModel(panda)
    rng = np.random.default_rng(1)
    q = _random_q(panda, rng)
    qd = rng.normal(size=model.nv)
    model.update(q, qd)
    J = model.relative_jacobian("base", "hand")
    assert np.abs(model.relative_twist("base", "hand") - J @ qd).max() < 1e-14
    s = np.linalg.svd(J, compute_uv=False)
    assert model.manipulability("base", "hand") == pytest.approx(np.prod(s), rel=1e-9)


def test_dynamics_quantities_match_pinocchio(panda):
    model = RobotModel(panda)
    rng = np.random.default_rng(2)
    q, qd = _random_q(panda, rng), rng.normal(size=panda.nv)
    model.update(q, qd)
    data = panda.model.createData()
    M = pin.crba(panda.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.abs(model.mass_matrix() - M).max() < 1e-12
    assert np.abs(model.mass_matrix() - model.mass_matrix().T).max() == 0
    h = pin.rnea(panda.model, data, q, qd, np.zeros(panda.nv))
    assert np.abs(model.bias_forces() - h).max() < 1e-10
    # Kinematics are untouched by the dynamics computations.
    J = model.relative_jacobian("base", "hand").copy()
    model.com_jacobian()
    assert np.abs(model.relative_jacobian("base", "hand") - J).max() == 0


def test_bad_input_names_the_field(panda):
    model = RobotModel(panda)
    with pytest.raises(KeyError, match="nowhere"):
        model.relative_jacobian("base", "nowhere")
    with pytest.raises(ValueError, match="q must"):
        model.update(np.full(panda.nq, np.nan))
    with pytest.raises(ValueError, match="qd must"):
        model.update(panda.q0, np.zeros(3))
    with pytest.raises(KeyError, match="elbow"):
        model.joint_v_indices(["elbow"])


def test_all_terms_update_equals_separate_pinocchio_passes(g1):
    # One computeAllTerms per update must give what the separate passes give.
    model = RobotModel(g1)
    model.compute_all_terms()
    rng = np.random.default_rng(3)
    m = g1.model
    for _ in range(3):
        q = pin.integrate(m, g1.q0, rng.normal(size=m.nv) * 0.3)
        qd = rng.normal(size=m.nv)
        model.update(q, qd)
        ref = m.createData()
        M = pin.crba(m, ref, q)
        assert np.abs(model.mass_matrix() - (np.triu(M) + np.triu(M, 1).T)).max() < 1e-10
        assert np.abs(model.bias_forces() - pin.nonLinearEffects(m, ref, q, qd)).max() < 1e-10
        assert np.abs(model.com() - pin.centerOfMass(m, ref, q)).max() < 1e-14
        assert np.abs(model.com_jacobian() - pin.jacobianCenterOfMass(m, ref, q)).max() < 1e-12
        pin.centerOfMass(m, ref, q, qd, np.zeros(m.nv))
        assert np.abs(model.com_drift() - ref.acom[0]).max() < 1e-12
        # frame Jacobians and the J̇ q̇ drift against a plain kinematic model
        plain = RobotModel(g1)
        plain.update(q, qd)
        for root, tip in (("world", "left_hand"), ("world", "torso"), ("torso", "right_hand")):
            assert (
                np.abs(
                    model.relative_jacobian(root, tip) - plain.relative_jacobian(root, tip)
                ).max()
                < 1e-12
            )
            assert np.abs(model.jdot_qdot(root, tip) - plain.jdot_qdot(root, tip)).max() < 1e-10
        assert np.abs(model.com_drift() - plain.com_drift()).max() < 1e-12
