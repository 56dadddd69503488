"""acceleration_tsid on g1: equations of motion, contacts, wrench and torque bounds (2.16, 2.23)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robots
from wbc.com import CoMBinding, CoMTask
from wbc.contacts import ContactSet, wrench_constraint_matrix
from wbc.controllers.acceleration import CoMPositionController
from wbc.robot_model import RobotModel
from wbc.scenes.acceleration import AccelerationScene
from wbc.scenes.acceleration_tsid import AccelerationTSIDScene
from wbc.scenes.velocity import VelocityScene
from wbc.sim import Simulation
from wbc.solvers import HLSSolver, QPSolver
from wbc.tasks import JointTask
from wbc.torque_loop import TorqueLoop

from .common import FEET, balance_tasks

LOCAL = pin.ReferenceFrame.LOCAL


@pytest.fixture(scope="module")
def g1():
    return robots.load("g1")


def _random_state(robot, rng, dq=0.1, dv=0.3):
    q = robot.q0.copy()
    q[robot.actuated_q] += rng.uniform(-dq, dq, len(robot.actuated_q))
    v = rng.normal(scale=dv, size=robot.nv)
    return q, v


def _scene(robot, reduced, **kw):
    model = RobotModel(robot)
    model.update(robot.q0)
    scene = AccelerationTSIDScene(model, balance_tasks(robot), contacts=FEET, reduced=reduced, **kw)
    return model, scene


def _finite_difference_drift(robot, jacobian, q, v, h=1e-6):
    """d/dt (J(q) v) at constant v by central differences along v."""
    qp = pin.integrate(robot.model, q, v * h)
    qm = pin.integrate(robot.model, q, -v * h)
    return (jacobian(qp) @ v - jacobian(qm) @ v) / (2 * h)


def test_com_task_jacobian_and_drift_match_finite_differences(g1):
    rng = np.random.default_rng(0)
    model = RobotModel(g1)
    task = CoMTask("com")
    task.bind(model)
    data = g1.model.createData()
    for _ in range(3):
        q, v = _random_state(g1, rng)
        model.update(q, v)
        J = task.compute_jacobian(model, np.zeros((3, g1.nv)))
        h = 1e-6
        fd = np.zeros((3, g1.nv))
        for i in range(g1.nv):
            e = np.zeros(g1.nv)
            e[i] = h
            cp = pin.centerOfMass(g1.model, data, pin.integrate(g1.model, q, e))
            cm = pin.centerOfMass(g1.model, data, pin.integrate(g1.model, q, -e))
            fd[:, i] = (cp - cm) / (2 * h)
        assert np.abs(J - fd).max() < 1e-7
        drift = _finite_difference_drift(
            g1, lambda qq: pin.jacobianCenterOfMass(g1.model, data, qq), q, v
        )
        assert np.abs(task.compute_jdot_qdot(model) - drift).max() < 1e-6
        assert np.allclose(task.compute_value(model), J @ v)


def test_contact_jacobian_and_drift_match_finite_differences(g1):
    rng = np.random.default_rng(1)
    model = RobotModel(g1)
    contacts = ContactSet(model, FEET)
    data = g1.model.createData()

    def jac(qq):
        pin.computeJointJacobians(g1.model, data, qq)
        pin.updateFramePlacements(g1.model, data)
        return contacts.jacobian(data, np.zeros((12, g1.nv)))

    for _ in range(3):
        q, v = _random_state(g1, rng)
        Jc = jac(q).copy()
        # J_c q̇ is the body twist of each sole: check against pinocchio's frame velocity
        pin.forwardKinematics(g1.model, data, q, v, np.zeros(g1.nv))
        twist = np.concatenate(
            [pin.getFrameVelocity(g1.model, data, int(f), LOCAL).vector for f in contacts.ids]
        )
        assert np.abs(Jc @ v - twist).max() < 1e-12
        drift = contacts.drift(data, np.zeros(12))
        assert np.abs(drift - _finite_difference_drift(g1, jac, q, v)).max() < 1e-6


def test_wrench_constraints_are_friction_cop_and_torsion():
    mu, X, Y = 0.7, 0.075, 0.02
    C = wrench_constraint_matrix(mu, X, Y)
    rng = np.random.default_rng(2)
    m = mu / np.sqrt(2)
    for _ in range(2000):
        f = rng.normal(size=6) * [40, 40, 1, 4, 4, 1]
        f[2] = abs(f[2]) * 200 + 1e-3
        cop = np.array([-f[4], f[3]]) / f[2]
        inside = (
            abs(f[0]) <= m * f[2]
            and abs(f[1]) <= m * f[2]
            and abs(cop[0]) <= X
            and abs(cop[1]) <= Y
            and abs(f[5]) <= m * min(X, Y) * f[2]
        )
        assert inside == bool(np.all(C @ f <= 0))


@pytest.mark.parametrize("reduced", [False, True], ids=["full", "reduced"])
def test_solution_satisfies_dynamics_contacts_and_bounds(g1, reduced):
    rng = np.random.default_rng(3)
    model, scene = _scene(g1, reduced)
    solver = QPSolver(eps_abs=1e-10)
    data = g1.model.createData()
    limits = g1.effort_limit
    for _ in range(8):
        q, v = _random_state(g1, rng)
        model.update(q, v)
        for t in scene.tasks:
            t.set_reference(rng.normal(scale=2.0, size=t.dim))
        x = solver.solve(scene.build_problem())
        assert not solver.info.fallback
        qdd = scene.accelerations(x)
        f = scene.contact_wrenches(x)
        tau = scene.joint_torques(x)
        # independent: RNEA gives H q̈ + h; the contact wrenches enter through J_cᵀ
        pin.computeJointJacobians(g1.model, data, q)
        pin.updateFramePlacements(g1.model, data)
        gen = pin.rnea(g1.model, data, q, v, qdd).copy()
        for j, fid in enumerate(scene.contacts.ids):
            gen -= pin.getFrameJacobian(g1.model, data, int(fid), LOCAL).T @ f[j]
        s_tau = np.zeros(g1.nv)
        s_tau[g1.actuated_v] = tau
        assert np.abs(gen - s_tau).max() < 1e-6
        assert np.abs(scene.dynamics_residual(x)).max() < 1e-6
        # independent: the soles' spatial accelerations vanish (rigid, non-moving contacts)
        pin.forwardKinematics(g1.model, data, q, v, qdd)
        for fid in scene.contacts.ids:
            a = pin.getFrameAcceleration(g1.model, data, int(fid), LOCAL).vector
            assert np.abs(a).max() < 1e-6
        # friction pyramid, CoP, torsion, unilateral normal force, torque limits
        assert (scene.contacts.wrench_constraints @ f.ravel()).max() < 1e-7
        assert f[:, 2].min() > -1e-7
        assert np.all(np.abs(tau) <= limits + 1e-6)


def test_full_and_reduced_forms_give_the_same_solution(g1):
    rng = np.random.default_rng(4)
    model_f, full = _scene(g1, False)
    model_r, red = _scene(g1, True)
    sf, sr = QPSolver(eps_abs=1e-10), QPSolver(eps_abs=1e-10)
    for _ in range(4):
        q, v = _random_state(g1, rng)
        refs = [rng.normal(size=t.dim) for t in full.tasks]
        out = []
        for model, scene, solver in ((model_f, full, sf), (model_r, red, sr)):
            model.update(q, v)
            for t, r in zip(scene.tasks, refs, strict=True):
                t.set_reference(r)
            x = solver.solve(scene.build_problem())
            out.append((scene.accelerations(x), scene.contact_wrenches(x), scene.joint_torques(x)))
        for a, b in zip(out[0], out[1], strict=True):
            assert np.abs(a - b).max() < 1e-4 * max(1.0, np.abs(a).max())


@pytest.mark.parametrize("reduced", [False, True], ids=["full", "reduced"])
def test_daqp_path_equals_the_proxsuite_answer_on_random_states(g1, reduced):
    # The default solver (daqp, torques substituted out of the full form, equalities
    # in the cost) against the previous path (proxsuite, tight, cold) on the same
    # problems, and the equations of motion and contacts of its answers.
    rng = np.random.default_rng(11)
    model, scene = _scene(g1, reduced)
    solver = QPSolver()
    for _ in range(20):
        q, v = _random_state(g1, rng)
        model.update(q, v)
        for t in scene.tasks:
            t.set_reference(rng.normal(size=t.dim))
        problem = scene.build_problem()
        x = solver.solve(problem).copy()
        assert not solver.info.fallback, solver.info.status
        old = QPSolver(eps_abs=1e-12, backend="proxsuite").solve(problem)
        assert np.linalg.norm(x - old) < 1e-6 * np.linalg.norm(old)
        assert np.abs(scene.dynamics_residual(x)).max() < 1e-6
        assert np.abs(scene.contact_acceleration(x) - scene.contact_reference).max() < 1e-6
        tau = scene.joint_torques(x)
        assert np.all(np.abs(tau) <= scene.torque_limits + 1e-6)


def test_torque_limits_bind(g1):
    model, scene = _scene(g1, False)
    model.update(g1.q0)
    scene.torque_limits = 0.5 * g1.effort_limit
    task = scene.task("com")
    task.set_reference([0.0, 0.0, -9.0])  # drop the CoM: the knees would need more torque
    x = QPSolver(eps_abs=1e-10).solve(scene.build_problem())
    tau = scene.joint_torques(x)
    assert np.all(np.abs(tau) <= 0.5 * g1.effort_limit + 1e-6)
    assert np.abs(tau).max() > 0.1  # the solution is not trivially zero


def _feasible_acceleration(robot, scene, model, rng):
    """A q̈ that keeps the soles fixed and whose internal-force-free wrenches and
    torques satisfy all bounds (rejection sampling): q̈* = −J_c⁺ J̇_c q̇ + N z.

    ``None`` when no sample of this state passes (some states need internal forces).
    """
    Jc, drift = scene._Jc.copy(), scene._drift.copy()
    pinv = np.linalg.pinv(Jc)
    N = np.eye(robot.nv) - pinv @ Jc
    H = model.mass_matrix()
    h = model.bias_forces()
    act, unact = robot.actuated_v, np.arange(6)
    for _ in range(20):
        qdd = -pinv @ drift + N @ rng.normal(scale=0.3, size=robot.nv)
        # the wrenches without internal forces: the least-squares solution of the base rows
        f = np.linalg.pinv(Jc[:, unact].T) @ (H[unact] @ qdd + h[unact])
        tau = H[act] @ qdd + h[act] - Jc[:, act].T @ f
        if (
            (scene.contacts.wrench_constraints @ f).max() < -1e-3
            and f.reshape(-1, 6)[:, 2].min() > 1.0
            and np.all(np.abs(tau) < scene.torque_limits)
        ):
            return qdd
    return None


@pytest.mark.parametrize("reduced", [False, True], ids=["full", "reduced"])
def test_feasible_references_are_tracked_exactly(g1, reduced):
    rng = np.random.default_rng(5)
    model, scene = _scene(g1, reduced)
    solver = QPSolver(eps_abs=1e-10)
    checked = 0
    for _ in range(40):
        q, v = _random_state(g1, rng, dv=0.1)
        model.update(q, v)
        scene.build_problem()
        qdd = _feasible_acceleration(g1, scene, model, rng)
        if qdd is None:
            continue
        checked += 1
        if checked > 4:
            break
        for t in scene.tasks:
            Jt = t.compute_jacobian(model, np.zeros((t.dim, g1.nv)))
            t.set_reference(Jt @ qdd + t.compute_jdot_qdot(model))
        x = solver.solve(scene.build_problem())
        assert not solver.info.fallback
        # the internal-force regularization leaves every task exact
        for name, r in scene.task_residuals(x).items():
            assert np.abs(r).max() < 1e-5, name
        assert np.abs(scene.accelerations(x) - qdd).max() < 1e-5
    assert checked > 4


def test_bad_input_is_rejected_with_the_field_named(g1):
    model = RobotModel(g1)
    model.update(g1.q0)
    tasks = balance_tasks(g1)
    with pytest.raises(KeyError, match="left_shoe"):
        AccelerationTSIDScene(model, tasks, contacts=["left_shoe", "right_foot"])
    with pytest.raises(KeyError, match="not a contact frame"):
        AccelerationTSIDScene(model, tasks, contacts=["left_hand"])
    with pytest.raises(ValueError, match="given twice"):
        AccelerationTSIDScene(model, tasks, contacts=["left_foot", "left_sole"])
    with pytest.raises(ValueError, match="torque_limits must have length 29"):
        AccelerationTSIDScene(model, tasks, contacts=FEET, torque_limits=np.ones(12))
    with pytest.raises(ValueError, match="torque_limits"):
        AccelerationTSIDScene(model, tasks, contacts=FEET, torque_limits=-np.ones(29))
    with pytest.raises(ValueError, match="friction"):
        AccelerationTSIDScene(model, tasks, contacts=FEET, friction=0.0)
    with pytest.raises(ValueError, match="support_margin"):
        AccelerationTSIDScene(model, tasks, contacts=FEET, support_margin=0.05)
    with pytest.raises(ValueError, match="contact_gains"):
        AccelerationTSIDScene(model, tasks, contacts=FEET, contact_gains=(-1.0, 0.0))
    scene = AccelerationTSIDScene(model, tasks, contacts=FEET)
    with pytest.raises(ValueError, match="torque_limits"):
        scene.torque_limits = np.ones(3)
    # a contact requested off the floor: the robot lifted by 5 cm
    q = g1.q0.copy()
    q[2] += 0.05
    model.update(q)
    with pytest.raises(ValueError, match="'left_foot' is off the floor"):
        AccelerationTSIDScene(model, tasks, contacts=FEET)
    model.update(g1.q0)
    # torque loops need acceleration scenes with torques; a floating base needs contacts
    sim = Simulation(g1)
    with pytest.raises(ValueError, match="floating base"):
        TorqueLoop(sim, AccelerationScene(model, balance_tasks(g1)), HLSSolver())
    with pytest.raises(ValueError, match="acceleration scene"):
        TorqueLoop(sim, VelocityScene(model, balance_tasks(g1)), HLSSolver())
    with pytest.raises(ValueError, match="kp"):
        TorqueLoop(sim, scene, QPSolver(), kp=-np.ones(29))
    with pytest.raises(ValueError, match="floating base"):
        AccelerationScene(model, [JointTask("p", g1.actuated_joints)]).joint_torques(
            np.zeros(g1.nv)
        )
    com = CoMTask("com2")
    binding = CoMBinding(com, CoMPositionController(), model)
    with pytest.raises(ValueError, match="position"):
        binding.set_target(position=[0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="velocity"):
        binding.set_target(velocity=[0.0, 0.0])


def test_an_actuation_space_model_is_refused_by_name(g1):
    from wbc.actuation.model import ActuationModel

    model = ActuationModel(g1)
    with pytest.raises(ValueError, match="actuation_tsid"):
        AccelerationTSIDScene(model, [JointTask("posture", g1.actuated_joints)])
