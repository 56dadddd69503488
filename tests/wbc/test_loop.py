"""ControlLoop in closed loop on MuJoCo: reaching, relative pose holding, limits, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.bindings import CartesianBinding, JointBinding, JointLimitBinding
from wbc.controllers import (
    CartesianPositionController,
    JointLimitAvoidance,
    JointPositionController,
)
from wbc.loop import ControlLoop
from wbc.robot_model import RobotModel
from wbc.scenes import VelocityQPScene, VelocityScene
from wbc.sim import Simulation
from wbc.solvers import HLSSolver, QPSolver
from wbc.tasks import CartesianTask, JointTask


def _reach_setup(robot, scene_cls, solver):
    model = RobotModel(robot)
    sim = Simulation(robot)
    model.update(sim.q)
    ee = CartesianTask("ee", "base", "hand", priority=0)
    posture = JointTask("posture", robot.actuated_joints, weights=0.1, priority=1)
    n = len(robot.actuated_joints)
    bindings = [
        CartesianBinding(ee, CartesianPositionController(kp=6.0, max_output=0.5), model),
        JointBinding(posture, JointPositionController(n, kp=1.0), model),
    ]
    return sim, ControlLoop(sim, scene_cls(model, [ee, posture]), solver, bindings)


@pytest.mark.parametrize("kind", ["velocity_qp", "velocity"])
def test_panda_reaches_goal_20cm_away(panda, kind):
    scene_cls, solver = {
        "velocity_qp": (VelocityQPScene, QPSolver()),
        "velocity": (VelocityScene, HLSSolver()),
    }[kind]
    sim, loop = _reach_setup(panda, scene_cls, solver)
    goal = loop.bindings["ee"].target.copy()
    offset = 0.2 * np.array([0.5, 0.5, -np.sqrt(0.5)])
    assert np.linalg.norm(offset) == pytest.approx(0.2, abs=0.001)
    goal.translation = goal.translation + offset
    assert loop.set_target("ee", pose=goal)
    errors = []
    for _ in range(int(3.0 * loop.rate)):
        loop.step()
        # measured by MuJoCo, independent of the controller's own model
        actual = sim.frame_pose("base").actInv(sim.frame_pose("hand"))
        errors.append(np.linalg.norm(actual.translation - goal.translation))
    errors = np.array(errors)
    assert errors[0] > 0.19
    settled = np.flatnonzero(errors >= 1e-3)
    t_settle = (settled[-1] + 1) / loop.rate
    assert t_settle < 3.0 and errors[-1] < 1e-3, (t_settle, errors[-1])
    assert errors[-200:].max() < 1e-3
    assert loop.fallback_count == 0 and not loop.events


def test_dual_panda_holds_relative_pose_while_left_circles(dual_panda):
    robot = dual_panda
    model = RobotModel(robot)
    sim = Simulation(robot)
    model.update(sim.q)
    left = CartesianTask("left", "world", "left_hand", priority=0)
    rel = CartesianTask("rel", "left_hand", "right_hand", priority=0)
    posture = JointTask("posture", robot.actuated_joints, weights=0.1, priority=1)
    n = len(robot.actuated_joints)
    lb = CartesianBinding(left, CartesianPositionController(kp=5.0, max_output=0.5), model)
    rb = CartesianBinding(rel, CartesianPositionController(kp=20.0, max_output=0.5), model)
    jb = JointBinding(posture, JointPositionController(n, kp=1.0), model)
    loop = ControlLoop(sim, VelocityQPScene(model, [left, rel, posture]), QPSolver(), [lb, rb, jb])
    start, rel_target = lb.target.copy(), rb.target.copy()
    radius, period = 0.05, 2.0
    w = 2 * np.pi / period
    rel_err, left_err = [], []
    for k in range(int(2.5 * loop.rate)):
        t = k * loop.dt
        c, s = np.cos(w * t), np.sin(w * t)
        target = start.copy()
        target.translation = start.translation + radius * np.array([0.0, c - 1.0, s])
        twist = np.array([0.0, -radius * w * s, radius * w * c, 0.0, 0.0, 0.0])
        loop.set_target("left", pose=target, twist=twist)
        loop.step()
        actual_rel = sim.frame_pose("left_hand").actInv(sim.frame_pose("right_hand"))
        rel_err.append(np.linalg.norm(actual_rel.translation - rel_target.translation))
        left_err.append(
            np.linalg.norm(sim.frame_pose("left_hand").translation - target.translation)
        )
    rel_err, left_err = np.array(rel_err), np.array(left_err)
    moved = np.linalg.norm(sim.frame_pose("left_hand").translation - start.translation)
    assert rel_err.max() < 2e-3, rel_err.max()
    assert left_err[100:].max() < 5e-3  # the circle is followed
    assert moved > 0.02  # and the hands really moved
    assert loop.fallback_count == 0


def _drive_to_limit(robot, with_avoidance: bool) -> float:
    model = RobotModel(robot)
    sim = Simulation(robot)
    lo, hi = robot.position_limits
    j = 3  # panda_joint4, upper limit -0.0698 rad
    q0 = robot.q0.copy()
    q0[j] = -0.6
    sim.reset(q0)
    model.update(sim.q)
    arm = robot.actuated_joints[:7]
    drive = JointTask("drive", arm, priority=1)
    target = q0[:7].copy()
    target[j] = hi[j] + 0.5  # beyond the limit
    tasks, bindings = (
        [drive],
        [JointBinding(drive, JointPositionController(7, kp=2.0, max_output=1.0), model, target)],
    )
    if with_avoidance:
        limits = JointTask("limits", arm, priority=0)
        avoid = JointLimitAvoidance(lo[:7], hi[:7], kp=1.0, influence_distance=0.2)
        tasks.append(limits)
        bindings.append(JointLimitBinding(limits, avoid, model))
    loop = ControlLoop(sim, VelocityScene(model, tasks), HLSSolver(), bindings)
    closest = np.inf
    for _ in range(int(2.0 * loop.rate)):
        loop.step()
        q = sim.q[:7]
        closest = min(closest, float(np.min(np.minimum(q - lo[:7], hi[:7] - q))))
    return closest


def test_joint_limit_avoidance_keeps_joints_inside(panda):
    with_avoidance = _drive_to_limit(panda, True)
    without = _drive_to_limit(panda, False)
    assert without < 2e-3  # driven into the limit (held there only by the clamp)
    assert with_avoidance > 0.05  # the repulsive task stops it well inside


def test_bad_targets_at_run_time_are_held_and_reported(panda):
    sim, loop = _reach_setup(panda, VelocityQPScene, QPSolver())
    goal = loop.bindings["ee"].target.copy()
    goal.translation = goal.translation + [0.05, 0.0, 0.0]
    assert loop.set_target("ee", pose=goal)
    for _ in range(50):
        loop.step()
    bad = pin.SE3(goal.rotation, np.array([np.nan, 0.0, 0.0]))
    assert not loop.set_target("ee", pose=bad)
    assert not loop.set_target("ee", pose=np.full((4, 4), np.inf))
    assert not loop.set_target("ee", twist=[0.0, 0.0, 1.0])  # wrong length
    assert not loop.set_target("posture", q=np.full(9, np.nan))
    kinds = [(e.task, e.kind) for e in loop.events]
    assert kinds == [("ee", "rejected_target")] * 3 + [("posture", "rejected_target")]
    assert "finite" in loop.events[0].message and "length 6" in loop.events[2].message
    for _ in range(int(1.5 * loop.rate)):  # keeps running towards the last valid goal
        loop.step()
    actual = sim.frame_pose("base").actInv(sim.frame_pose("hand"))
    assert np.linalg.norm(actual.translation - goal.translation) < 1e-3
    assert np.isfinite(loop.solution).all()
    with pytest.raises(KeyError, match="no controller bound"):
        loop.set_target("elbow", q=[0.0])


def test_loop_configuration_errors(panda):
    model = RobotModel(panda)
    sim = Simulation(panda)
    ee = CartesianTask("ee", "base", "hand")
    scene = VelocityScene(model, [ee])
    with pytest.raises(ValueError, match="rate"):
        ControlLoop(sim, scene, HLSSolver(), rate=300.0)
    other = CartesianTask("ee", "base", "hand")
    binding = CartesianBinding(other, CartesianPositionController(), model)
    with pytest.raises(ValueError, match="not the scene's task"):
        ControlLoop(sim, scene, HLSSolver(), [binding])
    with pytest.raises(ValueError, match="target pose"):
        CartesianBinding(ee, CartesianPositionController(), model, target=np.eye(3))


def test_infeasible_qp_in_the_loop_falls_back_and_keeps_running(panda):
    model = RobotModel(panda)
    sim = Simulation(panda)
    lo, hi = panda.position_limits
    q = panda.q0.copy()
    q[[0, 2, 4, 6]] = hi[[0, 2, 4, 6]] + 0.2  # four joints past their upper limits
    sim.reset(q)
    model.update(sim.q)
    ee = CartesianTask("ee", "base", "hand")
    # hand held fixed (6 equalities) while the bounds force those four joints back at
    # full speed: 10 conditions on 9 dofs, the QP is infeasible
    scene = VelocityQPScene(model, [ee], contacts=["hand"])
    binding = CartesianBinding(ee, CartesianPositionController(kp=1.0), model)
    loop = ControlLoop(sim, scene, QPSolver(max_iter=200), [binding])
    for _ in range(20):
        loop.step()
    assert loop.fallback_count >= 1 and loop.solver.info.fallback
    assert np.isfinite(loop.solution).all()
    p = scene.problem
    assert (loop.solution >= p.lb - 1e-12).all() and (loop.solution <= p.ub + 1e-12).all()
