"""Closed-loop models: sizes, G / G_u / J_u against finite differences, mappings, MuJoCo."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import robots
from robots import hybrid
from robots.hybrid import ankle_legs, elbow_arm
from robots.hybrid.kinematics import SingularConfigurationError, UnreachableError
from wbc.sim import Simulation

NAMES = ("hybrid_ankle_legs", "hybrid_elbow_arm")
EPS = 1e-6


@pytest.fixture(scope="module", params=NAMES)
def robot(request):
    return hybrid.load(request.param)


@pytest.fixture(scope="module")
def kin(robot):
    return hybrid.ClosedLoopKinematics(robot)


def _perturbed(robot, kin, seed, scale=0.15):
    rng = np.random.default_rng(seed)
    y = kin.independent_of(robot.q0) + scale * rng.uniform(-1, 1, len(robot.independent_joints))
    return kin.inverse(y, robot.q0).q


def test_catalog_loads_hybrid_robots_by_name():
    assert set(NAMES) <= set(robots.names())
    r = robots.load("hybrid_elbow_arm")
    assert isinstance(r, hybrid.HybridRobot)


@pytest.mark.parametrize(
    ("name", "sizes"),
    [("hybrid_ankle_legs", (30, 18, 12, 12)), ("hybrid_elbow_arm", (7, 5, 5, 2))],
)
def test_coordinate_set_sizes(name, sizes):
    r = hybrid.load(name)
    assert (r.n_tree, r.n_independent, r.n_actuators, r.n_constraints) == sizes
    # The mechanism's mobility equals the number of independent coordinates.
    assert r.n_tree - r.n_constraints == r.n_independent
    assert len(r.constraint_models) == len(r.loops)
    assert r.mj_model.neq == len(r.loops)
    # The serial abstraction's joints are the independent joints, in the same order.
    assert r.serial.actuated_joints == r.independent_joints
    assert r.serial.nv == r.n_independent


def test_default_posture_is_closed(robot, kin):
    assert np.max(np.abs(kin.residual(robot.q0))) < 1e-10


def test_G_and_G_u_match_finite_differences_of_the_position_mapping(robot, kin):
    for seed in range(3):
        q = _perturbed(robot, kin, seed)
        maps = kin.maps(q)
        y = kin.independent_of(q)
        nb = len(robot.base_v)
        G_fd = np.zeros((robot.nv, len(y)))
        Gu_fd = np.zeros((robot.n_actuators, len(y)))
        for i in range(len(y)):
            yp, ym = y.copy(), y.copy()
            yp[i] += EPS
            ym[i] -= EPS
            qp, qm = kin.inverse(yp, q).q, kin.inverse(ym, q).q
            G_fd[:, i] = pin.difference(robot.model, qm, qp) / (2 * EPS)
            Gu_fd[:, i] = (kin.actuators_of(qp) - kin.actuators_of(qm)) / (2 * EPS)
        assert np.max(np.abs(G_fd - maps.G[:, nb:])) < 1e-6
        assert np.max(np.abs(Gu_fd - maps.G_u[nb:, nb:])) < 1e-6
        # K G = 0: the loop-closure Jacobian moves along closed-loop motions only.
        assert np.max(np.abs(kin.constraint_jacobian(q) @ maps.G)) < 1e-10


def test_J_u_matches_finite_differences_of_the_forward_mapping(robot, kin):
    frame = robot.frame_id("hand" if "hand" in robot.frames else "left_foot")
    data = robot.model.createData()
    for seed in range(2):
        q = _perturbed(robot, kin, 10 + seed)
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        J = pin.getFrameJacobian(robot.model, data, frame, pin.ReferenceFrame.LOCAL)
        J_u = J @ kin.maps(q).G_hat  # (6.2): J G G_u^-1
        u = kin.actuators_of(q)
        nb = len(robot.base_v)
        oMf = data.oMf[frame].copy()
        for i in range(robot.n_actuators):
            up, um = u.copy(), u.copy()
            up[i] += EPS
            um[i] -= EPS
            poses = []
            for uu in (up, um):
                qq = kin.forward(uu, q).q
                pin.framesForwardKinematics(robot.model, data, qq)
                poses.append(data.oMf[frame].copy())
            fd = (pin.log6(oMf.actInv(poses[0])).vector - pin.log6(oMf.actInv(poses[1])).vector) / (
                2 * EPS
            )
            assert np.max(np.abs(fd - J_u[:, nb + i])) < 1e-6


def test_forward_and_inverse_mappings_round_trip_to_1e_10(robot, kin):
    for seed in range(4):
        q = _perturbed(robot, kin, 20 + seed, scale=0.2)
        u, y = kin.actuators_of(q), kin.independent_of(q)
        sol = kin.forward(u, robot.q0)
        assert sol.converged and sol.residual < 1e-10
        assert np.max(np.abs(kin.independent_of(sol.q) - y)) < 1e-9
        back = kin.inverse(kin.independent_of(sol.q), robot.q0)
        assert np.max(np.abs(kin.actuators_of(back.q) - u)) < 1e-9


def test_actuation_dynamics_match_pinocchio_constraint_dynamics(robot, kin):
    """H_u, h_u of (6.4) against pinocchio's loop-constrained forward dynamics."""
    m = robot.model
    data = m.createData()
    cms = pin.StdVec_RigidConstraintModel()
    cds = pin.StdVec_RigidConstraintData()
    for c in robot.constraint_models:
        cms.append(c)
        cds.append(c.createData())
    pin.initConstraintDynamics(m, data, cms, cds)
    rng = np.random.default_rng(3)
    q = _perturbed(robot, kin, 30)
    v = kin.maps(q).G_hat @ rng.normal(0, 0.3, len(robot.u_index))
    tau = np.zeros(m.nv)
    tau[robot.actuated_v] = rng.normal(0, 20, robot.n_actuators)
    a = pin.constraintDynamics(m, data, q, v, tau, cms, cds, pin.ProximalSettings(1e-14, 1e-12, 50))
    H_u, h_u, G_hat, c = kin.actuation_dynamics(q, v)
    ua = a[robot.u_index]
    assert np.max(np.abs(a - (G_hat @ ua + c))) < 1e-8
    assert np.max(np.abs(H_u @ ua + h_u - tau[robot.u_index])) < 1e-6
    assert np.allclose(H_u, H_u.T, atol=1e-10)


def _mujoco_close(robot, qpos, free_dofs, iters=40):
    """Close the loops with MuJoCo's own equality residual and Jacobian (Gauss–Newton)."""
    m = robot.mj_spec.compile()
    m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    for _ in range(iters):
        mujoco.mj_forward(m, d)
        eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        r = d.efc_pos[eq]
        if np.max(np.abs(r)) < 1e-13:
            break
        J = d.efc_J.reshape(d.nefc, m.nv)[eq][:, free_dofs]
        dq = np.zeros(m.nv)
        dq[free_dofs] = -np.linalg.lstsq(J, r, rcond=None)[0]
        mujoco.mj_integratePos(m, d.qpos, dq, 1.0)
    mujoco.mj_forward(m, d)
    eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return m, d, float(np.max(np.abs(d.efc_pos[eq])))


def test_pinocchio_and_mujoco_agree_on_closed_loop_kinematics(robot, kin):
    frames = [f for f in robot.frames.values() if f != "universe"]
    free = np.setdiff1d(np.arange(robot.nv), robot.u_index)
    for seed in range(2):
        q_true = _perturbed(robot, kin, 40 + seed)
        u = kin.actuators_of(q_true)
        q_pin = kin.forward(u, robot.q0).q
        # MuJoCo starts from the default posture with the actuators moved to u.
        start = robot.q0.copy()
        start[robot.actuated_q] = u
        m, d, res = _mujoco_close(robot, robot.q_to_mj(start), free)
        assert res < 1e-10
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q_pin)
        for f in frames:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f)
            oMf = data.oMf[robot.model.getFrameId(f)]
            assert np.max(np.abs(d.site_xpos[sid] - oMf.translation)) < 1e-6
            assert np.max(np.abs(d.site_xmat[sid].reshape(3, 3) - oMf.rotation)) < 1e-6


def test_pinocchio_and_mujoco_agree_on_closed_loop_forward_dynamics(robot, kin):
    """Same state and joint forces: pinocchio's constraintDynamics vs MuJoCo's mj_forward."""
    rng = np.random.default_rng(5)
    q = _perturbed(robot, kin, 50)
    v = kin.maps(q).G_hat @ rng.normal(0, 0.3, len(robot.u_index))
    tau = np.zeros(robot.nv)
    tau[robot.actuated_v] = rng.normal(0, 20, robot.n_actuators)
    m = robot.mj_spec.compile()
    m.body_gravcomp[:] = 0.0
    m.opt.disableflags |= (
        mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_ACTUATION
    )
    d = mujoco.MjData(m)
    d.qpos[:] = robot.q_to_mj(q)
    d.qvel[:] = robot.v_to_mj(q, v)
    d.qfrc_applied[:] = tau
    mujoco.mj_forward(m, d)
    a_mj = d.qacc.copy()
    if robot.floating_base:
        # MuJoCo's free joint: world-frame linear acceleration of the base origin.
        R = pin.XYZQUATToSE3(q[:7]).rotation
        a_mj[:3] = R.T @ a_mj[:3] - np.cross(v[3:6], v[:3])
    model, data = robot.model, robot.model.createData()
    cms, cds = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for c in robot.constraint_models:
        cms.append(c)
        cds.append(c.createData())
    pin.initConstraintDynamics(model, data, cms, cds)
    settings = pin.ProximalSettings(1e-14, 1e-12, 50)
    a = pin.constraintDynamics(model, data, q, v, tau, cms, cds, settings)
    # MuJoCo's loop equalities are soft (impedance 0.9999): agreement to 1e-3 relative.
    assert np.max(np.abs(a_mj - a)) < 1e-3 * np.max(np.abs(a))


def test_loop_residual_along_a_simulated_mujoco_motion():
    r = hybrid.load("hybrid_elbow_arm")
    kin = hybrid.ClosedLoopKinematics(r)
    sim = Simulation(r)
    sim.reset(r.q0)
    u0 = kin.actuators_of(r.q0)
    lo, hi = r.actuator_limits
    amp = np.array([0.4, 0.3, 0.4, 0.3, 0.04])
    mj_worst, map_worst = 0.0, 0.0
    for i in range(800):
        t = i * sim.dt
        sim.set_position_reference(np.clip(u0 + amp * np.sin(2 * np.pi * 1.5 * t), lo, hi))
        sim.step()
        eq = sim.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        mj_worst = max(mj_worst, float(np.max(np.abs(sim.data.efc_pos[eq]))))
        if i % 40 == 0:
            q = sim.q
            sol = kin.forward(kin.actuators_of(q), q)
            map_worst = max(map_worst, sol.residual)
            # The mapping reconstructs MuJoCo's configuration up to its soft-loop violation.
            assert np.max(np.abs(sol.q - q)) < 1e-3
    assert map_worst < 1e-9
    # MuJoCo's loop equalities are soft; with RK4 at 1 kHz this fast motion violates
    # them by 1.7e-7 m at the peak (4.2e-5 m with implicitfast).
    assert mj_worst < 1e-6
    assert np.ptp(kin.actuators_of(sim.q)) > 0


def test_floating_legs_hold_closed_loops_in_mujoco():
    r = hybrid.load("hybrid_ankle_legs")
    kin = hybrid.ClosedLoopKinematics(r)
    sim = Simulation(r)
    sim.reset(r.q0)
    sim.set_position_reference(kin.actuators_of(r.q0))
    for _ in range(300):
        sim.step()
    q = sim.q
    assert np.max(np.abs(kin.residual(q))) < 5e-5
    assert kin.forward(kin.actuators_of(q), q).residual < 1e-9


def test_serial_ankle_box_is_conservative_and_hybrid_reaches_further():
    r = hybrid.load("hybrid_ankle_legs")
    kin = hybrid.ClosedLoopKinematics(r)
    lo, hi = ankle_legs.STROKE
    ip = r.independent_joints.index("left_ankle_pitch")
    acts = [r.actuated_joints.index(f"left_act{i}") for i in (1, 2)]
    y0 = kin.independent_of(r.q0)

    def strokes(pitch, roll):
        y = y0.copy()
        y[ip], y[ip + 1] = pitch, roll
        return kin.inverse(y, r.q0).q[r.actuated_q][acts]

    p_lo, p_hi = ankle_legs.PITCH_SERIAL
    roll = ankle_legs.ROLL_SERIAL
    for p in np.linspace(p_lo, p_hi, 7):
        for ro in np.linspace(-roll, roll, 5):
            s = strokes(p, ro)
            assert np.all(s >= lo - 1e-12) and np.all(s <= hi + 1e-12)
    # Pure pitch at the serial limit leaves stroke unused; the hybrid box allows more.
    assert np.max(strokes(p_lo, 0.0)) < hi - 1e-3
    assert np.max(strokes(p_lo - 0.08, 0.0)) < hi
    assert (
        r.serial.model.lowerPositionLimit[
            r.serial.model.joints[r.serial.model.getJointId("left_ankle_pitch")].idx_q
        ]
        == p_lo
    )


def test_serial_elbow_velocity_is_conservative():
    r = hybrid.load("hybrid_elbow_arm")
    kin = hybrid.ClosedLoopKinematics(r)
    ie = r.independent_joints.index("elbow")
    ia = r.actuated_joints.index("elbow_act")
    y = kin.independent_of(r.q0)
    q = r.q0
    rates = []
    for th in np.linspace(*elbow_arm.ELBOW_RANGE, 60):
        y[ie] = th
        q = kin.inverse(y, q).q
        rates.append(abs(kin.maps(q).G_u[ia, ie]))
    rates = np.array(rates)
    assert elbow_arm.ELBOW_VELOCITY_SERIAL * rates.max() <= elbow_arm.ACT_VELOCITY
    assert elbow_arm.ELBOW_VELOCITY_SERIAL * rates.max() > 0.99 * elbow_arm.ACT_VELOCITY
    # Near the stretched arm the actuator allows about twice the conservative speed.
    assert elbow_arm.ACT_VELOCITY / rates[-1] > 2.0 * elbow_arm.ELBOW_VELOCITY_SERIAL


# -- bad input ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arm():
    r = hybrid.load("hybrid_elbow_arm")
    return r, hybrid.ClosedLoopKinematics(r)


def test_unreachable_actuator_target_raises_or_returns_finite(arm):
    r, kin = arm
    u = kin.actuators_of(r.q0)
    u[r.actuated_joints.index("elbow_act")] = 0.2  # rod longer than hinge-to-crank reach
    with pytest.raises(UnreachableError, match="^u: "):
        kin.forward(u)
    sol = kin.forward(u, strict=False)
    assert not sol.converged
    assert np.all(np.isfinite(sol.q)) and np.isfinite(sol.residual) and sol.residual > 1e-3


def test_unreachable_ankle_strokes_raise_and_the_damped_answer_stays_finite():
    r = hybrid.load("hybrid_ankle_legs")
    kin = hybrid.ClosedLoopKinematics(r)
    u = kin.actuators_of(r.q0)
    u[r.actuated_joints.index("left_act1")] = 0.4  # longer than cardan-to-foot reach
    with pytest.raises(UnreachableError, match="^u: "):
        kin.forward(u)
    sol = kin.forward(u, strict=False)
    assert np.all(np.isfinite(sol.q)) and sol.residual > 1e-3
    # The damped solve still closes every loop it can: the right leg's two loops.
    names = [lp.name for lp in r.loops]
    assert names[2:] == ["right_act1_loop", "right_act2_loop"]
    assert np.max(np.abs(kin.residual(sol.q)[6:])) < 1e-9


@pytest.mark.parametrize("field", ["u", "q_guess"])
def test_nan_and_wrong_shapes_name_the_field(arm, field):
    r, kin = arm
    u = kin.actuators_of(r.q0)
    bad_u = u.copy()
    bad_q = r.q0.copy()
    if field == "u":
        bad_u[0] = np.nan
    else:
        bad_q[2] = np.inf
    with pytest.raises(ValueError, match=f"^{field}: "):
        kin.forward(bad_u, bad_q)
    with pytest.raises(ValueError, match="^u: expected shape"):
        kin.forward(u[:-1])
    with pytest.raises(ValueError, match="^y: "):
        kin.inverse(np.full(len(r.independent_joints), np.nan))


def test_singular_slider_crank_raises_clearly_and_never_nans(arm):
    r, kin = arm
    ie = r.independent_joints.index("elbow")
    y = kin.independent_of(r.q0)
    # Dead centre: crank and actuator aligned, dl/dθ = 0.
    y[ie] = np.pi - elbow_arm.CRANK_ANGLE
    q = kin.inverse(y).q
    assert np.all(np.isfinite(q))
    with pytest.raises(SingularConfigurationError, match="G_u singular"):
        kin.maps(q)
    # Asking the actuators for the dead-centre stroke: the damped Newton slows down at
    # the singular pivot but returns a finite, (nearly) closed configuration.
    sol = kin.forward(kin.actuators_of(q), r.q0, strict=False)
    assert np.all(np.isfinite(sol.q)) and sol.residual < 1e-6


def test_mujoco_integrator_per_mechanism_and_bad_name():
    import dataclasses
    import importlib

    arm = hybrid.load("hybrid_elbow_arm")
    legs = hybrid.load("hybrid_ankle_legs")
    assert arm.mj_model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert legs.mj_model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    loop_solref = importlib.import_module("robots.hybrid.build").LOOP_SOLREF
    np.testing.assert_allclose(arm.mj_model.eq_solref[:, 0], loop_solref[0])
    bad = dataclasses.replace(hybrid.elbow_arm.mechanism(), mj_integrator="euler")
    with pytest.raises(ValueError, match="mj_integrator"):
        hybrid.build(bad)


def test_projection_keeps_actuators_and_stays_finite_at_the_dead_centre(arm):
    r, kin = arm
    rng = np.random.default_rng(5)
    q = r.q0.copy()
    passive = np.setdiff1d(np.arange(r.nv), r.u_index)
    q[r.q_index(passive)] += 1e-5 * rng.standard_normal(len(passive))  # open the loop
    v = rng.normal(0, 0.3, r.nv)
    q_p, v_p, before = kin.project(q, v)
    assert before > 1e-7 and np.max(np.abs(kin.residual(q_p))) < 1e-12
    assert np.allclose(kin.actuators_of(q_p), kin.actuators_of(q), atol=0)
    assert np.allclose(v_p[r.u_index], v[r.u_index], atol=0)
    assert np.max(np.abs(kin.constraint_jacobian(q_p) @ v_p)) < 1e-10
    # Dead centre: the passive block is singular; the damped velocity stays finite.
    y = kin.independent_of(r.q0)
    y[r.independent_joints.index("elbow")] = np.pi - elbow_arm.CRANK_ANGLE
    q_s = kin.inverse(y).q
    q_s2, v_s, _ = kin.project(q_s, v)
    assert np.all(np.isfinite(q_s2)) and np.all(np.isfinite(v_s))
