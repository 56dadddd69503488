"""Actuation-space model and scenes (6.1–6.6) on the hybrid robots, and the experiments."""

import numpy as np
import pinocchio as pin
import pytest

from experiments.chapter6 import hybrid as experiments
from robots import hybrid
from robots.hybrid import elbow_arm
from wbc.actuation import ActuationModel, CoMTask
from wbc.bindings import CartesianBinding
from wbc.controllers import CartesianPositionController
from wbc.robot_model import RobotModel
from wbc.scenes import ActuationTSIDScene, ActuationVelocityScene
from wbc.scenes.velocity_qp import VelocityQPScene
from wbc.solvers.qp import QPSolver
from wbc.tasks import CartesianTask, JointTask

FEET = ["left_foot", "right_foot"]


@pytest.fixture(scope="module")
def legs():
    r = hybrid.load("hybrid_ankle_legs")
    return r, hybrid.ClosedLoopKinematics(r)


@pytest.fixture(scope="module")
def arm():
    r = hybrid.load("hybrid_elbow_arm")
    return r, hybrid.ClosedLoopKinematics(r)


def _state(robot, kin, seed, scale=0.1):
    rng = np.random.default_rng(seed)
    y = kin.independent_of(robot.q0) + scale * rng.uniform(-1, 1, len(robot.independent_joints))
    q = kin.inverse(y, robot.q0).q
    ud = rng.normal(0, 0.2, len(robot.u_index))
    return q, ud


def _advance(robot, kin, q, ud, h):
    """Closed-loop configuration after moving ``ũ`` by ``ud·h`` (base twist integrated)."""
    dv = np.zeros(robot.nv)
    nb = len(robot.base_v)
    dv[:nb] = ud[:nb] * h
    u = kin.actuators_of(q) + ud[nb:] * h
    return kin.forward(u, pin.integrate(robot.model, q, dv)).q


@pytest.mark.parametrize("which", ["legs", "arm"])
def test_drifts_match_finite_differences_along_constant_actuator_velocity(which, request):
    robot, kin = request.getfixturevalue(which)
    q, ud = _state(robot, kin, 1)
    frame = "hand" if which == "arm" else "left_foot"
    if which == "legs":
        ud[:6] = 0.0  # base at rest: its twist would rotate with the base otherwise
    m = ActuationModel(robot)
    m.update(q, ud)
    fid = m.frame_index(frame)
    drift = m.jdot_qdot_by_id(0, fid, 0)
    com_drift = m.com_drift()
    h = 1e-5
    twists, coms = [], []
    for s in (1.0, -1.0):
        m.update(_advance(robot, kin, q, ud, s * h), ud)
        twists.append(m.relative_jacobian_by_id(0, fid, 0) @ ud)
        coms.append(m.com_jacobian() @ ud)
    assert np.max(np.abs((twists[0] - twists[1]) / (2 * h) - drift)) < 1e-4
    assert np.max(np.abs((coms[0] - coms[1]) / (2 * h) - com_drift)) < 1e-4


def test_model_quantities_are_the_mapped_tree_quantities(legs):
    robot, kin = legs
    q, ud = _state(robot, kin, 2)
    m = ActuationModel(robot)
    m.update(q, ud)
    G_hat = kin.maps(q).G_hat
    assert m.nv == 18 and np.allclose(m.G_hat, G_hat, atol=1e-12)
    J = m.tree_jacobian("left_foot")
    assert np.allclose(m.relative_jacobian("world", "left_foot", "world"), J @ G_hat, atol=1e-12)
    H_u, h_u, _, _ = kin.actuation_dynamics(q, G_hat @ ud)
    assert np.max(np.abs(m.mass_matrix() - H_u)) < 1e-9
    assert np.max(np.abs(m.bias_forces() - h_u)) < 1e-8
    assert np.allclose(m.tree_velocity, G_hat @ ud)
    # A serial robot: the actuation space is its joint space.
    s = ActuationModel(robot.serial)
    t = RobotModel(robot.serial)
    s.update(robot.serial.q0)
    t.update(robot.serial.q0)
    assert np.allclose(s.mass_matrix(), t.mass_matrix(), atol=1e-12)
    assert np.allclose(s.com_jacobian(), t.com_jacobian(), atol=1e-12)


def test_velocity_scene_tracks_a_feasible_task_with_contacts_and_boxes(legs):
    robot, kin = legs
    m = ActuationModel(robot)
    com = CoMTask("com")
    pelvis = CartesianTask("pelvis", "world", "pelvis", weights=[0, 0, 0, 1, 1, 1])
    scene = ActuationVelocityScene(m, [com, pelvis], dt=0.005, contacts=FEET)
    m.update(robot.q0)
    com.set_reference([0.01, 0.0, -0.05])
    x = QPSolver(eps_abs=1e-9).solve(scene.build_problem())
    assert np.max(np.abs(m.com_jacobian() @ x - [0.01, 0.0, -0.05])) < 1e-6
    for f in FEET:
        assert np.max(np.abs(m.relative_jacobian("world", f, "world") @ x)) < 1e-7
    p = scene.problem
    assert np.all(x >= p.lb - 1e-9) and np.all(x <= p.ub + 1e-9)
    # The tree velocity this implies keeps the loops closed: K q̇ = 0.
    assert np.max(np.abs(kin.constraint_jacobian(robot.q0) @ m.G_hat @ x)) < 1e-10


def test_velocity_scene_never_exceeds_the_actuator_boxes(arm):
    robot, kin = arm
    m = ActuationModel(robot)
    hand = CartesianTask("hand", "world", "hand", weights=[1, 1, 1, 0, 0, 0])
    scene = ActuationVelocityScene(m, [hand], dt=0.002)
    solver = QPSolver(eps_abs=1e-9)
    lo, hi = robot.position_limits
    q = robot.q0.copy()
    saturation = 0.0
    for _ in range(150):
        m.update(q)
        hand.set_reference([3.0, 0.0, 3.0, 0, 0, 0])  # far beyond what the arm can do
        x = solver.solve(scene.build_problem())
        assert np.all(np.abs(x) <= robot.velocity_limit + 1e-7)
        saturation = max(saturation, float(np.max(np.abs(x) / robot.velocity_limit)))
        u = m.actuator_positions + x * 0.002
        assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
        q = kin.forward(u, q).q
    assert solver.fallback_count == 0
    assert saturation > 0.999  # the boxes were active, not merely slack


def test_actuation_scene_on_a_serial_model_equals_the_library_velocity_qp(legs):
    robot, _ = legs
    serial = robot.serial
    w = [0, 0, 0, 1, 1, 1]
    tasks_a = [CoMTask("com"), CartesianTask("pelvis", "world", "pelvis", weights=w)]
    tasks_b = [CoMTask("com"), CartesianTask("pelvis", "world", "pelvis", weights=w)]
    ma, mb = ActuationModel(serial), RobotModel(serial)
    sa = ActuationVelocityScene(ma, tasks_a, dt=0.005, contacts=FEET)
    sb = VelocityQPScene(mb, tasks_b, dt=0.005, contacts=FEET, regularization=1e-9)
    ma.update(serial.q0)
    mb.update(serial.q0)
    for t in (tasks_a[0], tasks_b[0]):
        t.set_reference([0.0, 0.02, -0.3])
    xa = QPSolver(eps_abs=1e-9).solve(sa.build_problem())
    xb = QPSolver(eps_abs=1e-9).solve(sb.build_problem())
    assert np.max(np.abs(xa - xb)) < 1e-6


def test_tsid_solution_matches_pinocchio_constrained_dynamics(legs):
    """Apply the QP's actuator forces to the tree with loops and foot contacts (6.3, 6.6)."""
    robot, kin = legs
    m = ActuationModel(robot)
    com = CoMTask("com")
    pelvis = CartesianTask("pelvis", "world", "pelvis", weights=[0, 0, 0, 1, 1, 1])
    scene = ActuationTSIDScene(m, [com, pelvis], contacts=FEET)
    solver = QPSolver(eps_abs=1e-9)
    m.update(robot.q0)
    com.set_reference([0.2, 0.0, -1.0])
    x = solver.solve(scene.build_problem())
    assert solver.fallback_count == 0
    udd, tau, f = scene.split(x)
    assert scene.eom_residual(x) < 1e-6
    # Weighted against the pelvis task on the same level: close, not exact.
    com_acc = m.com_jacobian() @ udd + m.com_drift()
    assert np.max(np.abs(com_acc - [0.2, 0.0, -1.0])) < 0.05
    assert np.all(f[:, 2] > 0) and np.all(np.abs(tau) < robot.effort_limit)

    model = robot.model
    cms, cds = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for c in robot.constraint_models:
        cms.append(c)
    for foot in FEET:
        fr = model.frames[robot.frame_id(foot)]
        data = model.createData()
        pin.framesForwardKinematics(model, data, robot.q0)
        world = pin.SE3(data.oMf[robot.frame_id(foot)])
        cms.append(
            pin.RigidConstraintModel(
                pin.ContactType.CONTACT_6D,
                model,
                fr.parentJoint,
                fr.placement,
                0,
                world,
                pin.ReferenceFrame.LOCAL,
            )
        )
    for c in cms:
        cds.append(c.createData())
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    tau_tree = np.zeros(model.nv)
    tau_tree[robot.actuated_v] = tau
    a = pin.constraintDynamics(
        model,
        data,
        robot.q0,
        np.zeros(model.nv),
        tau_tree,
        cms,
        cds,
        pin.ProximalSettings(1e-14, 1e-12, 100),
    )
    assert np.max(np.abs(a - m.G_hat @ udd)) < 1e-6


def test_tsid_torques_drive_the_mujoco_loops_to_the_target(arm):
    """Closed loop on MuJoCo in pure torque mode: the loops there are MuJoCo's equalities."""
    from wbc.controllers import CartesianPositionController, JointPositionController
    from wbc.sim import Simulation

    robot, kin = arm
    m = ActuationModel(robot)
    hand = CartesianTask("hand", "world", "hand", weights=[1, 1, 1, 0, 0, 0])
    posture = JointTask("posture", robot.actuated_joints, weights=0.05)
    scene = ActuationTSIDScene(m, [hand, posture])
    solver = QPSolver(eps_abs=1e-9)
    cartesian = CartesianPositionController(kp=60.0, kd=15.0)
    joints = JointPositionController(robot.n_actuators, kp=20.0, kd=9.0)
    sim = Simulation(robot)
    sim.reset(robot.q0)
    m.update(robot.q0)
    target = m.frame_pose("hand").translation + np.array([0.1, 0.05, 0.1])
    u0 = kin.actuators_of(robot.q0)
    errors, eom = [], 0.0
    for _ in range(800):
        measured = sim.q
        q = kin.forward(kin.actuators_of(measured), measured).q
        ud = sim.v[robot.actuated_v]
        m.update(q, ud)
        pose = m.frame_pose("hand")
        errors.append(float(np.linalg.norm(target - pose.translation)))
        hand.set_reference(
            cartesian.compute_acceleration(
                pin.SE3(pose.rotation, target), pose, m.relative_twist("world", "hand")
            )
        )
        posture.set_reference(joints.compute_acceleration(u0, m.actuator_positions, ud))
        x = solver.solve(scene.build_problem())
        eom = max(eom, scene.eom_residual(x))
        sim.set_torque(scene.split(x)[1])
        sim.step(2)
    assert errors[0] > 0.14 and errors[-1] < 5e-3
    assert eom < 1e-6 and solver.fallback_count == 0


def test_singular_mechanism_in_the_loop_gives_a_finite_damped_answer(arm):
    robot, kin = arm
    y = kin.independent_of(robot.q0)
    y[robot.independent_joints.index("elbow")] = np.pi - elbow_arm.CRANK_ANGLE
    q = kin.inverse(y).q
    m = ActuationModel(robot)
    hand = CartesianTask("hand", "world", "hand", weights=[1, 1, 1, 0, 0, 0])
    scene = ActuationVelocityScene(m, [hand])
    m.update(q)
    hand.set_reference([0.1, 0.0, 0.1, 0, 0, 0])
    x = QPSolver(eps_abs=1e-9).solve(scene.build_problem())
    assert m.singular_cycles == 1
    assert np.all(np.isfinite(m.G_hat)) and np.all(np.isfinite(x))
    assert np.all(np.abs(x) <= robot.velocity_limit + 1e-7)


def test_bad_input_names_the_field(arm):
    robot, _ = arm
    m = ActuationModel(robot)
    with pytest.raises(ValueError, match="ActuationModel"):
        ActuationVelocityScene(RobotModel(robot), [CartesianTask("h", "world", "hand")])
    with pytest.raises(KeyError, match="contacts"):
        ActuationVelocityScene(m, [CartesianTask("h", "world", "hand")], contacts=["nowhere"])
    with pytest.raises(KeyError, match="'elbow' is not an actuator"):
        ActuationVelocityScene(m, [JointTask("j", ["elbow"])])
    with pytest.raises(ValueError, match="qd"):
        m.update(robot.q0, np.zeros(3))
    with pytest.raises(ValueError, match="q must"):
        m.update(np.full(robot.nq, np.nan))
    with pytest.raises(ValueError, match="dt"):
        ActuationTSIDScene(m, [CartesianTask("h", "world", "hand")], dt=0.0)


# -- experiments (quick) -----------------------------------------------------------------
@pytest.mark.slow
def test_squat_experiment_hybrid_reaches_lower_inside_the_actuator_box(tmp_path):
    out = experiments.run_squat(tmp_path, quick=True)
    assert all(out["checks"].values()), out["checks"]
    m = out["metrics"]
    assert m["hybrid_com_min"]["value"] < m["serial_com_min"]["value"] - 0.03
    assert m["hybrid_actuator_max"]["value"] <= hybrid.ankle_legs.STROKE[1] + 1e-9
    assert m["serial_ankle_pitch_min"]["value"] >= hybrid.ankle_legs.PITCH_SERIAL[0] - 1e-9
    # MuJoCo in the loop: both stand the whole squat, the CoM at least 5 cm inside the
    # soles' hull, measured strokes inside the box, the hybrid at least 3 cm lower.
    assert m["mujoco_support_margin_min"]["value"] > 0.05
    assert m["mujoco_measured_box_excess_max"]["value"] < 0.0
    assert m["mujoco_hybrid_actuator_max"]["value"] <= hybrid.ankle_legs.STROKE[1]
    assert m["mujoco_hybrid_com_min"]["value"] < m["mujoco_serial_com_min"]["value"] - 0.03
    assert m["mujoco_feet_drift_max"]["value"] < 0.01
    # The catalog's servos (2e5 N/m on the ankle actuators) with the static feed-forward
    # track the commands to below 1 mm.
    assert hybrid.ankle_legs.SERVO_KP_PRISMATIC == 2.0e5
    assert m["mujoco_ankle_tracking_error_max"]["value"] < 1e-3
    # Loops projected closed after every physics step (ClosedLoopSimulation); MuJoCo's
    # soft loops alone open by 8.3e-7 m within one step under the weight.
    assert m["mujoco_loop_residual_max"]["value"] < 1e-9
    assert 0.0 < m["mujoco_step_violation_max"]["value"] < 2e-5
    assert (tmp_path / "squat.png").is_file()


@pytest.mark.slow
def test_elbow_experiment_hybrid_elbow_is_faster_inside_the_actuator_box(tmp_path):
    out = experiments.run_elbow(tmp_path, quick=True)
    assert all(out["checks"].values()), out["checks"]
    m = out["metrics"]
    assert m["serial_peak_elbow_velocity"]["value"] <= elbow_arm.ELBOW_VELOCITY_SERIAL + 1e-7
    assert m["hybrid_peak_actuator_velocity"]["value"] <= elbow_arm.ACT_VELOCITY + 1e-7
    assert m["elbow_velocity_ratio"]["value"] > 1.5
    # MuJoCo in the loop: the measured actuator speed stays in the box, the elbow
    # still beats the conservative joint limit.
    assert m["mujoco_peak_actuator_velocity"]["value"] <= elbow_arm.ACT_VELOCITY
    assert m["mujoco_peak_elbow_velocity"]["value"] > elbow_arm.ELBOW_VELOCITY_SERIAL
    # Projected after every RK4 step: closed to rounding level; MuJoCo's soft loop alone
    # opens by 1.9e-8 m within one step of this motion.
    assert m["mujoco_loop_residual_max"]["value"] < 1e-9
    assert 0.0 < m["mujoco_step_violation_max"]["value"] < 1e-6
    assert m["mujoco_mapping_residual_max"]["value"] < 1e-9


@pytest.mark.slow
def test_cost_experiment_reports_equal_qp_sizes_as_table_6_4(tmp_path):
    out = experiments.run_cost(tmp_path, quick=True)
    assert all(out["checks"].values()), out["checks"]
    m = out["metrics"]
    # Table 6.4, rows 9–12 (both legs): N_q, N_c of (6.1) and (6.3).
    assert m["hybrid_ankle_legs/velocity/N_q_N_c"]["value"] == [18, 12]
    assert m["hybrid_ankle_legs/tsid/N_q_N_c"]["value"] == [42, 30]
    assert m["hybrid_ankle_legs/tsid/N_n_serial_hybrid"]["value"] == [18, 30]


# -- bounds of the velocity scene relative to the servo command ------------------------
def test_velocity_scene_bounds_refer_to_the_command_with_margins_and_rate_limit(arm):
    robot, kin = arm
    m = ActuationModel(robot)
    q = kin.inverse(np.array([-1.3, 0.0, 0.0, -1.9, 0.3])).q
    m.update(q)
    lo, hi = robot.position_limits
    vmax = robot.velocity_limit
    dt, gain = 0.002, 0.5
    margin, vmargin, amax = 0.1 * (hi - lo) / 2, 0.2 * vmax, 5.0
    scene = ActuationVelocityScene(
        m,
        [CartesianTask("hand", "world", "hand")],
        dt=dt,
        limit_gain=gain,
        limit_margin=margin,
        velocity_margin=vmargin,
        acceleration_limit=amax,
    )
    # A command 1 mm/1 mrad below the margin's edge of the upper stroke end.
    u_cmd = hi - margin - 1e-3
    previous = np.linspace(-0.5, 0.5, len(lo)) * vmax
    scene.set_command_positions(u_cmd)
    scene.set_command_velocities(previous)
    p = scene.build_problem()
    box_lo = np.maximum(-(vmax - vmargin), gain * (lo + margin - u_cmd) / dt)
    box_hi = np.minimum(vmax - vmargin, gain * (hi - margin - u_cmd) / dt)
    box_hi = np.maximum(box_hi, box_lo)
    exp_lo = np.clip(previous - amax * dt, box_lo, box_hi)
    exp_hi = np.clip(previous + amax * dt, exp_lo, box_hi)
    np.testing.assert_allclose(p.lb, exp_lo, atol=1e-12)
    np.testing.assert_allclose(p.ub, exp_hi, atol=1e-12)
    assert np.all(p.lb <= p.ub)
    # Every command the QP may give keeps u + u̇ dt inside the box minus the margin.
    assert np.all(u_cmd + p.ub * dt <= hi - margin + 1e-12)
    x = QPSolver(eps_abs=1e-9).solve(p)
    assert np.all(x >= p.lb - 1e-7) and np.all(x <= p.ub + 1e-7)
    scene.set_command_positions(None)  # back to the model's strokes
    p2 = scene.build_problem()
    u = m.actuator_positions
    assert np.all(p2.ub <= np.maximum(gain * (hi - margin - u) / dt, p2.lb) + 1e-12)


def test_velocity_scene_rejects_bad_margins_and_commands(arm):
    robot, _ = arm
    m = ActuationModel(robot)
    tasks = [CartesianTask("hand", "world", "hand")]
    lo, hi = robot.position_limits
    with pytest.raises(ValueError, match="limit_margin"):
        ActuationVelocityScene(m, tasks, limit_margin=hi - lo)
    with pytest.raises(ValueError, match="velocity_margin"):
        ActuationVelocityScene(m, tasks, velocity_margin=-0.1)
    with pytest.raises(ValueError, match="acceleration_limit"):
        ActuationVelocityScene(m, tasks, acceleration_limit=0.0)
    scene = ActuationVelocityScene(m, tasks)
    with pytest.raises(ValueError, match="u must"):
        scene.set_command_positions(np.zeros(len(lo) + 1))
    with pytest.raises(ValueError, match="ud must"):
        scene.set_command_velocities(np.full(len(lo), np.nan))


# -- CoM task: the library's on tree models, the loop drift on actuation models ---------
def test_com_task_is_the_library_task_with_the_actuation_space_drift(legs):
    from wbc import com
    from wbc.controllers.acceleration import CoMPositionController

    robot, kin = legs
    m = ActuationModel(robot)
    q, ud = _state(robot, kin, 7)
    ud[:6] = 0.0
    m.update(q, ud)
    task = CoMTask("com")
    task.bind(m)
    assert isinstance(task, com.CoMTask)
    np.testing.assert_allclose(task.compute_jdot_qdot(m), m.com_drift(), atol=1e-15)
    # The library's task reads the model's own drift, so on the actuation model it is
    # the actuation-space drift too (not a tree pass on the 18 actuation velocities).
    lib = com.CoMTask("com_lib")
    lib.bind(m)
    np.testing.assert_allclose(lib.compute_jdot_qdot(m), m.com_drift(), atol=1e-15)
    # With the tree velocities the library's drift still misses the loop acceleration:
    # ours differs from it by exactly J_com c.
    tree = RobotModel(robot)
    tree.update(q, m.tree_velocity)
    lib_tree = com.CoMTask("com_tree")
    lib_tree.bind(tree)
    loop_part = m.tree.com_jacobian() @ m._loop_bias()
    np.testing.assert_allclose(
        task.compute_jdot_qdot(m) - lib_tree.compute_jdot_qdot(tree), loop_part, atol=1e-10
    )
    assert np.linalg.norm(loop_part) > 1e-4
    # On a tree model it is the library's task.
    mine_tree = CoMTask("com_mine")
    mine_tree.bind(tree)
    np.testing.assert_allclose(
        mine_tree.compute_jdot_qdot(tree), lib_tree.compute_jdot_qdot(tree), atol=1e-15
    )
    # The library's CoM binding drives it on the actuation model.
    binding = com.CoMBinding(
        task, CoMPositionController(kp=2.0), m, target=m.com() + np.array([0.0, 0.0, -0.1])
    )
    assert binding.update(m, "velocity")
    np.testing.assert_allclose(task.reference, [0.0, 0.0, -0.2], atol=1e-12)
    assert binding.update(m, "acceleration")
    vcom = m.com_jacobian() @ m.qd
    kd = binding.controller.kd
    np.testing.assert_allclose(task.reference, 2.0 * np.array([0, 0, -0.1]) - kd * vcom, atol=1e-9)


@pytest.mark.parametrize("which", ["legs", "arm"])
def test_compiled_maps_equal_the_reference_G_G_u_inverse(which, request):
    robot, kin = request.getfixturevalue(which)
    m = ActuationModel(robot)
    for seed in range(5):
        q, ud = _state(robot, kin, 10 + seed, scale=0.3)
        m.update(q, ud)
        K = kin.constraint_jacobian(q)
        maps = kin.maps(q, K=K)
        assert np.max(np.abs(m._K - K)) < 1e-12
        assert np.max(np.abs(m.G_hat - maps.G_hat)) < 1e-10
        assert np.max(np.abs(K @ m.G_hat)) < 1e-12
        assert m.condition < kin.singular_condition and m.singular_cycles == 0
        c = kin.actuation_bias(q, m.tree_velocity, K=K)
        assert np.max(np.abs(m._loop_bias() - c)) < 1e-10


def test_closed_loop_simulation_keeps_mujoco_loops_closed_to_1e_9(arm, legs):
    from wbc.actuation.sim import ClosedLoopSimulation

    robot, kin = arm
    sim = ClosedLoopSimulation(robot)
    sim.reset(robot.q0)
    u0 = kin.actuators_of(robot.q0)
    lo, hi = robot.actuator_limits
    amp = np.array([0.4, 0.3, 0.4, 0.3, 0.04])
    mj_worst = pin_worst = 0.0
    for i in range(400):
        sim.set_position_reference(np.clip(u0 + amp * np.sin(2 * np.pi * 1.5 * i * sim.dt), lo, hi))
        sim.step()
        mj_worst = max(mj_worst, sim.loop_residual())
        pin_worst = max(pin_worst, float(np.max(np.abs(kin.residual(sim.q)))))
        # The projected velocity is a closed-loop motion: K q̇ = 0.
        assert np.max(np.abs(kin.constraint_jacobian(sim.q) @ sim.v)) < 1e-9
    # After every step, in MuJoCo's own equality rows and in the mapping.
    assert mj_worst < 1e-9 and pin_worst < 1e-9
    # What MuJoCo's soft loops leave within one step (RK4, 1 kHz), projected away.
    assert 0.0 < sim.step_violation < 1e-6 and sim.projections == 400
    assert np.ptp(kin.actuators_of(sim.q)) > 0.3
    # Standing legs: the body weight loads the ankle loops.
    robot, kin = legs
    sim = ClosedLoopSimulation(robot, physics_hz=2000.0)
    sim.reset(robot.q0)
    sim.set_position_reference(kin.actuators_of(robot.q0))
    sim.step(400)
    assert sim.loop_residual() < 1e-9 and np.max(np.abs(kin.residual(sim.q))) < 1e-9
    assert sim.step_violation < 2e-5
    with pytest.raises(ValueError, match="hybrid robot"):
        ClosedLoopSimulation(robot.serial)


@pytest.mark.parametrize("which", ["legs", "arm"])
def test_update_actuators_closes_the_loops_like_the_forward_mapping(which, request):
    robot, kin = request.getfixturevalue(which)
    m = ActuationModel(robot)
    q0, _ = _state(robot, kin, 3, scale=0.2)
    lo, hi = robot.actuator_limits
    u = np.clip(kin.actuators_of(q0) + 0.1 * (hi - lo) * np.sin(np.arange(len(lo))), lo, hi)
    ud = np.full(m.nv, 0.05)
    sol = m.update_actuators(u, ud, q0)
    ref = kin.forward(u, q0)
    assert sol.converged and sol.residual < 1e-10 and 0 < sol.iterations <= 8
    assert np.max(np.abs(sol.q - ref.q)) < 1e-9
    assert np.max(np.abs(kin.residual(m.q))) < 1e-10 and np.allclose(m.qd, ud)
    assert np.allclose(m.G_hat, kin.maps(m.q).G_hat, atol=1e-10)
    # From the closed result with the same strokes: one update, no step.
    assert m.update_actuators(u, ud).iterations == 0
    with pytest.raises(ValueError, match="^u must"):
        m.update_actuators(u[:-1])
    bad = u.copy()
    bad[-1] = np.nan
    with pytest.raises(ValueError, match="^u must"):
        m.update_actuators(bad)
    far = u.copy()
    # A rod longer than the mechanism reaches (as in tests/hybrid/test_kinematics.py).
    far[robot.actuated_joints.index("elbow_act" if which == "arm" else "left_act1")] = 0.4
    with pytest.raises(hybrid.UnreachableError, match="^u: "):
        m.update_actuators(far, q_guess=q0)


def test_tsid_internal_force_regularization_leaves_the_motion_unchanged(legs):
    robot, _ = legs
    out = {}
    for eps_f in (0.0, 1e-3):
        m = ActuationModel(robot)
        com = CoMTask("com")
        pelvis = CartesianTask("pelvis", "world", "pelvis", weights=[0, 0, 0, 1, 1, 1])
        scene = ActuationTSIDScene(m, [com, pelvis], contacts=FEET, force_regularization=eps_f)
        solver = QPSolver(eps_abs=1e-9)
        m.update(robot.q0)
        com.set_reference([0.2, 0.0, -1.0])
        x = solver.solve(scene.build_problem())
        assert solver.fallback_count == 0 and scene.eom_residual(x) < 1e-6
        out[eps_f] = scene.split(x)
    (udd0, _, f0), (udd1, _, f1) = out[0.0], out[1e-3]
    # The internal wrenches carry no base wrench: regularizing them biases no motion.
    assert np.max(np.abs(udd1 - udd0)) < 1e-9
    assert np.all(f1[:, 2] > 0) and np.max(np.abs(f1 - f0)) > 0
    with pytest.raises(ValueError, match="force_regularization"):
        ActuationTSIDScene(ActuationModel(robot), [CoMTask("c")], force_regularization=-1.0)


def test_tsid_with_internal_force_regularization_has_one_answer(legs):
    robot, _ = legs

    def solve_once():
        m = ActuationModel(robot)
        tasks = [
            CoMTask("com"),
            CartesianTask("pelvis", "world", "pelvis", weights=[0, 0, 0, 1, 1, 1]),
        ]
        scene = ActuationTSIDScene(m, tasks, contacts=FEET)
        solver = QPSolver(eps_abs=1e-9)
        q, u = robot.q0.copy(), robot.q0[robot.actuated_q].copy()
        ud = np.zeros(m.nv)
        rng = np.random.default_rng(0)
        for k in range(20):
            for t in tasks:
                t.set_reference(0.05 * np.sin(0.01 * k + np.arange(t.dim)))
            ud[6:] = 0.01 * rng.standard_normal(m.nv - 6)
            q = m.update_actuators(u, ud, q).q
            x = solver.solve(scene.build_problem())
        assert solver.fallback_count == 0
        return x

    # Two solvers on the same problems agree: the wrenches are unique (without ε_f the
    # internal wrenches came out 9 mN apart).
    assert np.max(np.abs(solve_once() - solve_once())) < 1e-9


def test_a_pose_binding_on_the_actuation_model_reads_the_closed_loop_pose(legs):
    # a spec's pose task on an actuation scene: the binding's twist is the controller's
    # on the spanning tree's pose at the same closed-loop state
    robot, kin = legs
    model = ActuationModel(robot)
    foot = CartesianTask("foot", "world", "left_foot")
    ActuationVelocityScene(model, [foot], dt=0.01)
    binding = CartesianBinding(foot, CartesianPositionController(kp=2.0), model)
    start = binding.target.copy()
    q, _ = _state(robot, kin, seed=5)
    model.update(q)
    assert binding.update(model, "velocity")
    tree = RobotModel(robot)
    tree.update(q)
    expected = CartesianPositionController(kp=2.0).compute(start, tree.frame_pose("left_foot"))
    assert np.abs(expected).max() > 1e-3  # the state moved the foot
    np.testing.assert_allclose(foot.reference, expected, rtol=0, atol=1e-12)
