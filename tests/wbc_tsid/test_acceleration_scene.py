"""``acceleration`` scene on panda: exact task accelerations and the closed-loop reach."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robots
from wbc.bindings import CartesianBinding, JointBinding
from wbc.controllers import CartesianPositionController, JointPositionController
from wbc.controllers.acceleration import (
    CartesianAccelerationController,
    JointAccelerationController,
    critical_damping,
)
from wbc.loop import ControlLoop
from wbc.robot_model import RobotModel
from wbc.scenes.acceleration import AccelerationScene
from wbc.scenes.velocity import VelocityScene
from wbc.sim import Simulation
from wbc.solvers import HLSSolver, QPSolver
from wbc.tasks import CartesianTask, JointTask
from wbc.torque_loop import TorqueLoop

GOAL = np.array([0.08, -0.10, -0.12])  # m, hand displacement in the world


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


def _tasks(robot, posture_priority=1):
    return [
        CartesianTask("hand", "world", "hand", weights=1.0, priority=0),
        JointTask("posture", robot.actuated_joints, weights=1.0, priority=posture_priority),
    ]


@pytest.mark.parametrize("solver", [HLSSolver(), QPSolver(eps_abs=1e-10)], ids=["hls", "qp"])
def test_feasible_task_accelerations_are_exact(panda, solver):
    rng = np.random.default_rng(0)
    model = RobotModel(panda)
    scene = AccelerationScene(model, _tasks(panda, posture_priority=0))
    data = panda.model.createData()
    for _ in range(4):
        q = panda.q0 + rng.uniform(-0.2, 0.2, panda.nq)
        v = rng.normal(size=panda.nv)
        qdd = rng.normal(size=panda.nv)
        model.update(q, v)
        # references from an independent second-order forward pass at (q, q̇, q̈*)
        pin.forwardKinematics(panda.model, data, q, v, qdd)
        pin.updateFramePlacements(panda.model, data)
        fid = panda.frame_id("hand")
        acc = pin.getFrameClassicalAcceleration(
            panda.model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).vector
        scene.task("hand").set_reference(acc)
        scene.task("posture").set_reference(qdd[scene.task("posture").v_indices])
        x = solver.solve(scene.build_problem())
        assert np.abs(scene.accelerations(x) - qdd).max() < 1e-6
        for name, r in scene.task_residuals(x).items():
            assert np.abs(r).max() < 1e-6, name
        # inverse dynamics of the fixed base: τ = H q̈ + h
        tau = scene.joint_torques(x)
        assert np.allclose(tau, pin.rnea(panda.model, data, q, v, qdd)[panda.actuated_v])


def _goal(model):
    start = model.frame_pose("hand")
    return pin.SE3(start.rotation, start.translation + GOAL)


def test_reach_matches_the_velocity_level_loop(panda):
    # velocity level: servo mode, q̇ integrated into the joint references (section 6.2.2)
    sim = Simulation(panda)
    model = RobotModel(panda)
    model.update(sim.q)
    goal = _goal(model)
    scene = VelocityScene(model, _tasks(panda))
    hand, posture = scene.tasks
    bindings = [
        CartesianBinding(hand, CartesianPositionController(kp=4.0), model, target=goal),
        JointBinding(posture, JointPositionController(posture.dim, kp=1.0), model),
    ]
    loop = ControlLoop(sim, scene, HLSSolver(), bindings, rate=500.0)
    loop.run(4.0)
    p_velocity = sim.frame_pose("hand").translation

    # acceleration level: torque mode, τ = H q̈ + h fed forward plus the low-gain PD
    sim = Simulation(panda)
    model = RobotModel(panda)
    model.update(sim.q)
    scene = AccelerationScene(model, _tasks(panda))
    hand, posture = scene.tasks
    kp = 16.0
    bindings = [
        CartesianBinding(hand, CartesianAccelerationController(kp=kp), model, target=goal),
        JointBinding(posture, JointAccelerationController(posture.dim, kp=4.0), model),
    ]
    assert np.allclose(bindings[0].controller.kd, critical_damping(kp))
    tloop = TorqueLoop(sim, scene, HLSSolver(), bindings, rate=1000.0)
    tloop.run(4.0)
    p_accel = sim.frame_pose("hand").translation

    print(
        f"reach error: velocity {np.linalg.norm(p_velocity - goal.translation) * 1e3:.3f} mm, "
        f"acceleration {np.linalg.norm(p_accel - goal.translation) * 1e3:.3f} mm"
    )
    for p in (p_velocity, p_accel):
        assert np.linalg.norm(p - goal.translation) < 1e-3
    assert np.linalg.norm(p_accel - p_velocity) < 1e-3
    R = sim.frame_pose("hand").rotation
    assert np.linalg.norm(pin.log3(R @ goal.rotation.T)) < 1e-2
    assert tloop.fallback_count == 0
    assert np.all(np.abs(tloop.torque) <= panda.effort_limit)
