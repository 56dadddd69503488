"""Scenes on the real robots: feasibility, weights, hierarchy, constraints, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.robot_model import RobotModel
from wbc.scenes import VelocityQPScene, VelocityScene
from wbc.solvers import HLSSolver, QPSolver
from wbc.tasks import CartesianTask, JointTask

V_D = np.array([0.05, -0.02, 0.03, 0.1, -0.05, 0.08])


def _pair(robot, tasks, **qp_kwargs):
    model = RobotModel(robot)
    model.update(robot.q0)
    return [
        (VelocityScene(model, tasks), HLSSolver(damping=0.0)),
        (VelocityQPScene(model, tasks, **qp_kwargs), QPSolver(eps_abs=1e-12)),
    ]


@pytest.mark.parametrize("kind", ["velocity", "velocity_qp"])
def test_feasible_tasks_are_met(dual_panda, kind):
    tasks = [
        CartesianTask("left", "world", "left_hand"),
        CartesianTask("rel", "left_hand", "right_hand", ref_frame="base"),
    ]
    tasks[0].set_reference(V_D)
    tasks[1].set_reference(-0.5 * V_D)
    scene, solver = _pair(dual_panda, tasks)[0 if kind == "velocity" else 1]
    x = solver.solve(scene.build_problem())
    J_left = scene.model.relative_jacobian("world", "left_hand")
    J_rel = scene.model.relative_jacobian("left_hand", "right_hand", "base")
    assert np.abs(J_left @ x - V_D).max() < 1e-8
    assert np.abs(J_rel @ x + 0.5 * V_D).max() < 1e-8
    assert max(np.abs(r).max() for r in scene.task_residuals(x).values()) < 1e-8


def test_zero_weight_variables_are_ignored(panda):
    ee = CartesianTask("ee", "base", "hand", weights=[1, 1, 1, 0, 0, 0])
    ee.set_reference([0.05, 0.0, -0.02, 50.0, -80.0, 30.0])  # rotation part: nonsense, ignored
    for scene, solver in _pair(panda, [ee], regularization=1e-14):
        x = solver.solve(scene.build_problem())
        J = scene.model.relative_jacobian("base", "hand")
        x_ref = np.linalg.pinv(J[:3]) @ ee.reference[:3]
        assert np.abs(x - x_ref).max() < 1e-8, type(scene).__name__


def _overconstrained(robot, rng, posture_priority):
    ee = CartesianTask("ee", "base", "hand", priority=0)
    ee.set_reference(V_D)
    joints = JointTask("joints", robot.actuated_joints[:4], priority=0)
    joints.set_reference(rng.normal(size=4))  # conflicts with ee: 10 rows > 9 dof in level 0
    posture = JointTask("posture", robot.actuated_joints, priority=posture_priority)
    posture.set_reference(rng.normal(size=len(robot.actuated_joints)))
    return ee, joints, posture


def test_lower_level_keeps_higher_residual(panda):
    rng = np.random.default_rng(4)
    ee, joints, posture = _overconstrained(panda, rng, posture_priority=1)
    for (scene1, s1), (scene2, s2) in zip(
        _pair(panda, [ee, joints]), _pair(panda, [ee, joints, posture]), strict=True
    ):
        r1 = scene1.build_problem().residuals(s1.solve(scene1.problem))[0]
        x2 = s2.solve(scene2.build_problem())
        r2 = scene2.problem.residuals(x2)[0]
        assert np.linalg.norm(r1) > 1e-3  # the top level is over-constrained
        assert np.abs(r2 - r1).max() < 1e-9, type(scene1).__name__
        assert np.abs(scene2.task_residuals(x2)["posture"]).max() > 1e-3  # they conflict


def test_equal_soft_weights_share_residual_as_least_squares(panda):
    rng = np.random.default_rng(9)
    ee, joints, posture = _overconstrained(panda, rng, posture_priority=0)
    limits_off = dict(regularization=0.0, position_limits=False, velocity_limits=False)
    for scene, solver in _pair(panda, [ee, joints, posture], **limits_off):
        p = scene.build_problem()
        x = solver.solve(p)
        A, b = p.levels[0].A, p.levels[0].b
        x_ls = np.linalg.lstsq(A, b, rcond=None)[0]
        assert np.abs(x - x_ls).max() < 1e-9, type(scene).__name__


def test_qp_scene_enforces_position_and_velocity_limits(panda):
    model = RobotModel(panda)
    q = panda.q0.copy()
    lo, hi = panda.position_limits
    q[3] = hi[3] - 0.001  # joint 4 just below its upper limit
    model.update(q)
    ee = CartesianTask("ee", "base", "hand")
    ee.set_reference([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    j4 = JointTask("j4", [panda.actuated_joints[3]], priority=0)
    j4.set_reference([5.0])  # towards the limit, beyond the velocity limit
    scene = VelocityQPScene(model, [ee, j4], dt=0.002, limit_gain=0.5)
    x = QPSolver(eps_abs=1e-10).solve(scene.build_problem())
    assert x[3] == pytest.approx(0.5 * 0.001 / 0.002, abs=1e-8)  # position bound active
    assert (np.abs(x[panda.actuated_v]) <= panda.velocity_limit + 1e-9).all()
    j4.set_reference([-5.0])
    x = QPSolver(eps_abs=1e-10).solve(scene.build_problem())
    assert x[3] == pytest.approx(-panda.velocity_limit[3], abs=1e-8)  # velocity bound active


def test_qp_scene_rigid_contact_holds_frame(dual_panda):
    model = RobotModel(dual_panda)
    model.update(dual_panda.q0)
    rel = CartesianTask("rel", "left_hand", "right_hand")
    rel.set_reference(V_D)
    scene = VelocityQPScene(model, [rel], contacts=["left_hand"])
    x = QPSolver(eps_abs=1e-12).solve(scene.build_problem())
    assert np.abs(model.relative_jacobian("world", "left_hand", "world") @ x).max() < 1e-9
    assert np.abs(model.relative_jacobian("left_hand", "right_hand") @ x - V_D).max() < 1e-8
    assert scene.problem.A.shape == (6, model.nv)


def test_problem_is_exposed_and_consistent(panda):
    ee = CartesianTask("ee", "base", "hand", weights=[1, 2, 3, 1, 1, 1])
    ee.set_reference(V_D)
    posture = JointTask("posture", panda.actuated_joints, weights=0.1)
    scene = _pair(panda, [ee, posture])[1][0]
    p = scene.build_problem()
    W2 = np.diag(p.levels[0].w ** 2)
    A, b = p.levels[0].A, p.levels[0].b
    assert np.abs(p.H - (A.T @ W2 @ A + 1e-12 * np.eye(p.n))).max() < 1e-12
    assert np.abs(p.g + A.T @ W2 @ b).max() < 1e-12
    assert p.lb.shape == p.ub.shape == (p.n,)
    d = p.to_dict()
    assert d["levels"][0]["tasks"] == [["ee", 0, 6], ["posture", 6, 15]]


def test_weights_and_activation_change_without_rebuilding(panda):
    ee = CartesianTask("ee", "base", "hand")
    ee.set_reference(V_D)
    scene, solver = _pair(panda, [ee])[0]
    A_before = scene.problem.levels[0].A
    ee.activation = 0.0
    x = solver.solve(scene.build_problem())
    assert np.abs(x).max() == 0.0
    ee.activation = 0.5
    ee.weights = [1, 1, 1, 0, 0, 0]
    p = scene.build_problem()
    assert p.levels[0].A is A_before
    assert np.abs(p.levels[0].w - [0.5, 0.5, 0.5, 0, 0, 0]).max() == 0


def test_bad_configuration_names_the_field(panda):
    model = RobotModel(panda)
    with pytest.raises(KeyError, match="tip"):
        VelocityScene(model, [CartesianTask("ee", "base", "gripper")])
    with pytest.raises(KeyError, match="joints"):
        VelocityScene(model, [JointTask("j", ["nope"])])
    with pytest.raises(ValueError, match="weights: must have length 6"):
        CartesianTask("ee", "base", "hand", weights=[1, 1, 1])
    with pytest.raises(ValueError, match=r"weights: must be in \[0, 10000\]"):
        CartesianTask("ee", "base", "hand", weights=-1.0)
    with pytest.raises(ValueError, match="activation"):
        CartesianTask("ee", "base", "hand", activation=2.0)
    with pytest.raises(ValueError, match="priority"):
        CartesianTask("ee", "base", "hand", priority=-1)
    ee = CartesianTask("ee", "base", "hand")
    with pytest.raises(ValueError, match="reference of task 'ee': must be finite"):
        ee.set_reference([np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="weights: must be finite"):
        ee.weights = [np.inf, 1, 1, 1, 1, 1]
    with pytest.raises(ValueError, match="duplicate task name"):
        VelocityScene(model, [ee, CartesianTask("ee", "world", "hand")])
    with pytest.raises(KeyError, match="contacts"):
        VelocityQPScene(model, [ee], contacts=["foot"])
    with pytest.raises(ValueError, match="dt"):
        VelocityQPScene(model, [ee], dt=0.0)


def test_potential_field_binding_writes_reference_and_activation(panda):
    from wbc.bindings import PotentialFieldBinding
    from wbc.controllers import RadialPotentialField, sigmoid

    model = RobotModel(panda)
    model.update(panda.q0)
    avoid = CartesianTask("avoid", "base", "hand", ref_frame="hand", weights=2.0)
    field = RadialPotentialField(kp=0.5, influence_distance=0.3)
    p = model.relative_pose("base", "hand").translation
    center = p + np.array([0.0, 0.1, 0.0])  # obstacle 10 cm to the side, in base coordinates
    binding = PotentialFieldBinding(avoid, field, model, center=center)
    scene = VelocityScene(model, [avoid])
    assert binding.update(model)
    R = model.relative_pose("base", "hand").rotation  # base axes -> hand axes: R^T
    expected = R.T @ (0.5 * np.array([0.0, -1.0, 0.0]) * sigmoid(0.1, 0.3))
    assert np.abs(avoid.reference[:3] - expected).max() < 1e-12
    assert np.abs(avoid.weights - np.array([2 * 2 / 3] * 3 + [0.0] * 3)).max() < 1e-12  # 5.3
    p_ = scene.build_problem()
    assert np.abs(p_.levels[0].w - avoid.weights).max() == 0
    binding.set_target(center=p + np.array([0.0, 0.5, 0.0]))  # out of range: switched off
    binding.update(model)
    assert (avoid.weights == 0).all() and (avoid.reference == 0).all()
