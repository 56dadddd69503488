"""g1 balancing in MuJoCo torque mode with the TSID scene (section 6.2.2, fig. 6.9).

The robot starts from its default posture resting 0.5 mm above the floor and
settles for 0.3 s under the joint servos; then the torque loop takes over at
1 kHz. Slip is measured from the settled foot poses.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import robots
from wbc.sim import Simulation
from wbc.solvers import QPSolver
from wbc.torque_loop import TorqueLoop

from .common import FEET, balance_controller, cosine_path

SETTLE_STEPS = 300
STAND, SQUAT, SWAY = 10.0, 4.0, 4.0
#: CoM offsets (m) of the squat (fig. 6.9: down 10 cm and back) and the ±4 cm sway
WAYPOINTS = [
    (STAND, [0, 0, 0]),
    (STAND + SQUAT / 2, [0, 0, -0.10]),
    (STAND + SQUAT, [0, 0, 0]),
    (STAND + SQUAT + SWAY / 4, [0, 0.04, 0]),
    (STAND + SQUAT + 3 * SWAY / 4, [0, -0.04, 0]),
    (STAND + SQUAT + SWAY, [0, 0, 0]),
]


@pytest.fixture(scope="module")
def g1():
    return robots.load("g1")


def _settled(robot) -> Simulation:
    sim = Simulation(robot)
    sim.step(SETTLE_STEPS)
    return sim


def _tsid_loop(robot, sim, reduced=False):
    model, scene, bindings = balance_controller(robot, reduced=reduced)
    loop = TorqueLoop(sim, scene, QPSolver(eps_abs=1e-6), bindings, rate=1000.0)
    model.update(sim.q, sim.v)
    bindings[0].set_target(position=model.com())
    return model, scene, loop


@pytest.fixture(scope="module")
def scenario(g1):
    """Stand 10 s, squat 10 cm down and up, sway ±4 cm; per-cycle records."""
    sim = _settled(g1)
    model, scene, loop = _tsid_loop(g1, sim)
    c0 = model.com().copy()
    hands0 = {h: model.frame_pose(h) for h in ("left_hand", "right_hand")}
    feet0 = np.array([sim.frame_pose(f).translation for f in FEET])
    limit = g1.effort_limit
    n = int(round((STAND + SQUAT + SWAY) * loop.rate))
    rec = {k: np.zeros(n) for k in ("t", "err", "slip", "tau_ff", "tau_cmd", "z", "tilt")}
    rec["com_z"] = np.zeros(n)
    rec["com_y"] = np.zeros(n)
    for k in range(n):
        t = sim.time - SETTLE_STEPS * sim.dt
        p, v, a = cosine_path(t, WAYPOINTS)
        loop.set_target("com", position=c0 + p, velocity=v, acceleration=a)
        for name, M in hands0.items():  # the hands travel with the CoM
            target = pin.SE3(M.rotation, M.translation + p)
            loop.set_target(
                name, pose=target, twist=np.r_[v, 0, 0, 0], acceleration=np.r_[a, 0, 0, 0]
            )
        loop.step()
        t = sim.time - SETTLE_STEPS * sim.dt
        p, _, _ = cosine_path(t, WAYPOINTS)
        com = model.com()  # of the state the loop just read (one physics step old)
        feet = np.array([sim.frame_pose(f).translation for f in FEET])
        rec["t"][k] = t
        rec["err"][k] = np.linalg.norm(com - (c0 + p))
        rec["com_z"][k] = com[2] - c0[2]
        rec["com_y"][k] = com[1] - c0[1]
        rec["slip"][k] = np.max(np.linalg.norm(feet[:, :2] - feet0[:, :2], axis=1))
        rec["tau_ff"][k] = np.max(np.abs(loop.torque) / limit)
        rec["tau_cmd"][k] = np.max(np.abs(loop.command) / limit)
        rec["z"][k] = sim.q[2]
        rec["tilt"][k] = max(
            np.arccos(np.clip(sim.frame_pose(f).rotation[2, 2], -1, 1)) for f in FEET
        )
    rec["fallbacks"] = loop.fallback_count
    rec["events"] = list(loop.events)
    return rec


def _phase(rec, t0, t1):
    sel = (rec["t"] >= t0) & (rec["t"] < t1)
    err = rec["err"][sel]
    print(
        f"CoM error {t0:.0f}-{t1:.0f} s: RMS {np.sqrt(np.mean(err**2)) * 1e3:.3f} mm, "
        f"max {err.max() * 1e3:.3f} mm"
    )
    return err


def test_stands_ten_seconds(scenario):
    err = _phase(scenario, 0.0, STAND)
    assert np.sqrt(np.mean(err**2)) < 0.01
    assert scenario["z"][: int(STAND * 1000)].min() > 0.75  # pelvis stays up (0.78 m)
    assert scenario["fallbacks"] == 0 and not scenario["events"]


def test_squat_tracks_com_down_ten_cm_and_back(scenario):
    err = _phase(scenario, STAND, STAND + SQUAT)
    assert np.sqrt(np.mean(err**2)) < 0.01
    sel = (scenario["t"] >= STAND) & (scenario["t"] < STAND + SQUAT)
    # the squat really happened: the CoM went 10 cm down (within the tracking error)
    assert scenario["com_z"][sel].min() < -0.095
    assert abs(scenario["com_z"][sel][-1]) < 0.005


def test_sway_tracks_com_four_cm_sideways(scenario):
    t0 = STAND + SQUAT
    err = _phase(scenario, t0, t0 + SWAY)
    assert np.sqrt(np.mean(err**2)) < 0.01
    sel = scenario["t"] >= t0
    assert scenario["com_y"][sel].max() > 0.038
    assert scenario["com_y"][sel].min() < -0.038


def test_feet_do_not_slip_or_tilt(scenario):
    print(f"slip {scenario['slip'].max() * 1e3:.3f} mm, tilt {scenario['tilt'].max():.4f} rad")
    assert scenario["slip"].max() < 0.002
    assert scenario["tilt"].max() < 0.02  # rad: the soles stay flat


def test_torques_within_limits_every_cycle(scenario):
    # feed-forward from the QP and the total command (feed-forward + joint PD)
    assert scenario["tau_ff"].max() <= 1.0 + 1e-6
    assert scenario["tau_cmd"].max() <= 1.0


def _push(sim, step, force, cycles=1500):
    """Push the pelvis sideways for 0.1 s after 0.2 s; return the lowest pelvis height."""
    lowest = sim.q[2]
    for k in range(cycles):
        if k == 200:
            sim.apply_external_force("pelvis", [0.0, force, 0.0])
        if k == 300:
            sim.apply_external_force("pelvis", [0.0, 0.0, 0.0])
        step()
        lowest = min(lowest, sim.q[2])
        if lowest < 0.6:
            break
    return lowest


PUSH = 190.0  # N for 0.1 s: the stiff servos fall from 170 N, the TSID holds up to 205 N


def test_push_rejected_by_tsid_but_not_by_joint_pd(g1):
    # joint PD only: the stiff servos hold the default posture (servo mode)
    sim = _settled(g1)
    sim.set_position_reference(g1.q0[g1.actuated_q])
    assert _push(sim, lambda: sim.step(1), PUSH) < 0.6  # fell

    sim = _settled(g1)
    _, _, loop = _tsid_loop(g1, sim, reduced=True)
    feet0 = np.array([sim.frame_pose(f).translation for f in FEET])
    assert _push(sim, loop.step, PUSH) > 0.75  # pelvis stays up
    feet = np.array([sim.frame_pose(f).translation for f in FEET])
    # the push asks for more friction than the pyramid gives: the feet shift ~2 cm
    print(f"push {PUSH} N: feet moved {np.abs(feet - feet0).max() * 1e3:.1f} mm")
    assert np.abs(feet - feet0).max() < 0.03
    assert np.all(np.abs(loop.torque) <= g1.effort_limit)
    assert loop.fallback_count == 0


def test_infeasible_instant_falls_back_and_keeps_standing(g1):
    sim = _settled(g1)
    model, scene, loop = _tsid_loop(g1, sim, reduced=True)
    c0 = model.com().copy()
    feet0 = np.array([sim.frame_pose(f).translation for f in FEET])
    loop.run(0.2)
    # A CoM target 1 m outside the support polygon for 50 ms: the CoM PD asks for
    # 100 m/s²; proxsuite gives up on some of these badly scaled QPs (fallbacks).
    loop.set_target("com", position=c0 + [0.0, 1.0, 0.0])
    loop.run(0.05)
    loop.set_target("com", position=c0)
    # Five cycles whose solves certainly fail: a solver allowed one iteration.
    solver = loop.solver
    loop.solver = QPSolver(eps_abs=1e-6, max_iter=1)
    loop.run(0.005)
    assert loop.solver.fallback_count == 5
    loop.solver = solver
    # every failed solve is counted and recorded; the loop kept running
    assert (
        loop.fallbacks
        == solver.fallback_count + 5
        == sum(e.kind == "solver_fallback" for e in loop.events)
    )
    assert np.all(np.abs(loop.torque) <= g1.effort_limit)
    loop.run(1.5)
    assert sim.q[2] > 0.75
    assert np.linalg.norm(model.com() - c0) < 0.01
    feet = np.array([sim.frame_pose(f).translation for f in FEET])
    print(f"infeasible instant: feet moved {np.abs(feet[:, :2] - feet0[:, :2]).max() * 1e3:.1f} mm")
    assert np.abs(feet[:, :2] - feet0[:, :2]).max() < 0.03
    assert solver.info.status == "solved"
