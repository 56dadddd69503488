"""MuJoCo simulation wrapper: servo and torque modes, contacts, divergence handling."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.sim import Simulation, SimulationDiverged


def test_g1_holds_posture_under_joint_pd(g1):
    """3 s of joint PD on the default posture: pelvis height stays within 5 cm, no NaN."""
    sim = Simulation(g1)
    z0 = sim.frame_pose("pelvis").translation[2]
    heights = []
    for _ in range(30):
        sim.step(100)
        assert np.all(np.isfinite(sim.q)) and np.all(np.isfinite(sim.v))
        heights.append(sim.frame_pose("pelvis").translation[2])
    assert sim.time == pytest.approx(3.0)
    assert np.max(np.abs(np.array(heights) - z0)) < 0.05
    # standing still on its feet: the contact forces carry the robot's weight
    weight = pin.computeTotalMass(g1.model) * 9.81
    fz = sum(c.force[2] for c in sim.contact_forces())
    assert fz == pytest.approx(weight, rel=0.05)
    feet = {"left_ankle_roll_link", "right_ankle_roll_link"}
    assert {c.body for c in sim.contact_forces()} <= feet


def test_servo_tracks_reference_and_frames_match_pinocchio(panda):
    sim = Simulation(panda)
    q_ref = panda.q0[panda.actuated_q] + 0.1
    q_ref[7:] = 0.03  # fingers: 0 … 0.04 m
    sim.set_position_reference(q_ref)
    sim.step(1500)
    np.testing.assert_allclose(sim.joint_positions, q_ref, atol=2e-3)
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, sim.q)
    np.testing.assert_allclose(
        sim.frame_pose("hand").translation, data.oMf[panda.frame_id("hand")].translation, atol=1e-9
    )


def test_torque_mode_with_gravity_feedforward_holds(panda):
    """τ = g(q) from pinocchio keeps the arm still (pure torque, no PD)."""
    sim = Simulation(panda)
    data = panda.model.createData()
    for _ in range(500):
        q, v = sim.q, sim.v
        tau = pin.rnea(panda.model, data, q, v, np.zeros(panda.nv)) + panda.model.damping * v
        sim.set_torque(tau[panda.actuated_v])
        sim.step()
    assert sim.mode == "torque"
    assert np.max(np.abs(sim.q - panda.q0)) < 1e-3


def test_divergence_raises_and_restores_state(panda):
    sim = Simulation(panda)
    sim.step(10)
    q_before, t_before = sim.q, sim.time
    sim.apply_external_force("panda_link7", [1e300, 0, 0])
    with pytest.raises(SimulationDiverged, match="state restored to before the call"):
        sim.step(5)
    np.testing.assert_allclose(sim.q, q_before)
    assert sim.time == pytest.approx(t_before)
    assert np.all(np.isfinite(sim.q))


def test_bad_input_is_rejected(panda):
    sim = Simulation(panda)
    n = len(panda.actuated_joints)
    with pytest.raises(ValueError, match="q_ref"):
        sim.set_position_reference(np.full(n, np.nan))
    with pytest.raises(ValueError, match="shape"):
        sim.set_position_reference(np.zeros(n + 1))
    with pytest.raises(ValueError, match="tau"):
        sim.set_torque(np.full(n, np.inf))
    with pytest.raises(ValueError, match="q_ref is required"):
        sim.set_torque(np.zeros(n), kp=10.0)
    with pytest.raises(KeyError, match="no body"):
        sim.apply_external_force("nose", [0, 0, 1])
    with pytest.raises(ValueError, match="physics_hz"):
        Simulation(panda, physics_hz=-1)


def test_simulations_do_not_share_model_state(panda):
    a, b = Simulation(panda), Simulation(panda)
    a.set_torque(np.zeros(len(panda.actuated_joints)))
    assert b.mode == "servo" and b.model.body_gravcomp[1] == 1.0 and a.model.body_gravcomp[1] == 0.0
