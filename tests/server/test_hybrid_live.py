"""A closed-loop hybrid robot in the live loop, on its spec's actuation scene (ch. 6)."""

import time

import numpy as np
import pinocchio as pin
import pytest
from studio_helpers import client_fixture, wait_sim

import robots
from server.live import LiveLoop, LoopSettings, check_controller
from sessions import InvalidInput
from wbc.actuation import ActuationModel, ClosedLoopSimulation
from wbc.actuation.loop import ActuationLoop
from wbc.robot_model import RobotModel

client = client_fixture(seed_examples=False, robot="hybrid_elbow_arm")


def test_the_studio_runs_the_elbow_arm_on_actuation_velocity(client):
    ctrl = client.get("/api/controller").json()
    assert (ctrl["scene"], ctrl["solver"]) == ("actuation_velocity", "qp")
    assert not ctrl["torque_mode"]
    loop = client.app.state.studio.loop
    assert isinstance(loop.control, ActuationLoop)
    assert isinstance(loop.sim, ClosedLoopSimulation)
    assert isinstance(loop.model, ActuationModel)


def test_the_hand_follows_a_dragged_target_through_the_api(client):
    """A drag (targets every 50 ms along 6 cm) ends within 1 mm; loops closed, no fallback."""
    before = client.get("/api/controller").json()
    start = np.array(before["targets"]["hand"]["position"])
    quat = before["targets"]["hand"]["wxyz"]
    goal = start + np.array([0.04, 0.0, -0.045])
    for s in np.linspace(0.0, 1.0, 21)[1:]:
        p = start + s * (goal - start)
        r = client.put("/api/controller/targets/hand", json={"position": p.tolist(), "wxyz": quat})
        assert r.status_code == 200, r.text
        time.sleep(0.05)
    ctrl = wait_sim(client, 2.0)
    reached = np.array(ctrl["poses"]["hand"]["position"])
    print(f"elbow arm drag: end error {np.linalg.norm(reached - goal) * 1e3:.3f} mm")
    assert np.linalg.norm(reached - goal) < 1e-3, reached - goal
    stats = ctrl["stats"]
    assert stats["diverged"] == 0
    # every fallback reported is a solve over the loop's wall-clock budget (the machine's
    # load), none an infeasible problem
    solver = client.app.state.studio.loop.wbc.solver
    print(f"fallbacks {stats['fallbacks']}, over budget {solver.overrun_count}")
    assert stats["fallbacks"] == solver.fallback_count == solver.overrun_count
    # the configuration the controller read is closed; MuJoCo's step leaves little open
    assert stats["mapping_residual"] is not None and stats["mapping_residual"] < 1e-9
    assert stats["loop_residual"] is not None and stats["loop_residual"] < 1e-5


def _drag(loop: LiveLoop, delta, cycles: int) -> float:
    """Move the hand's target by ``delta`` (m) over 1 s of loop time, run ``cycles``."""
    start = loop.targets()["hand"]
    n = int(loop.rate_hz)
    for k in range(cycles):
        s = min(1.0, (k + 1) / n)
        p = start.translation + s * np.asarray(delta)
        loop.set_target("hand", pin.SE3(start.rotation, p))
        loop.cycle()
    goal = start.translation + np.asarray(delta)
    return float(np.linalg.norm(loop.poses()["hand"].translation - goal))


def test_switches_follow_the_refusal_rules_and_the_hand_keeps_tracking():
    robot = robots.load("hybrid_elbow_arm")
    loop = LiveLoop(robot, ["hand"], LoopSettings(root="world"))
    assert loop.scene_name == "actuation_velocity"
    assert _drag(loop, [0.05, 0.0, 0.0], 2 * int(loop.rate_hz)) < 1e-3
    # hls ignores the actuator boxes: refused, nothing changes
    target = loop.targets()["hand"]
    with pytest.raises(InvalidInput) as err:
        loop.set_controller("actuation_velocity", "hls")
    assert err.value.field == "solver" and "actuator position and velocity" in err.value.reason
    assert loop.scene_name == "actuation_velocity" and isinstance(loop.control, ActuationLoop)
    assert isinstance(loop.model, ActuationModel)
    # the serial scene and back: the model follows the scene, the target carries over
    loop.set_controller("velocity_qp", "qp")
    assert type(loop.model) is RobotModel and not isinstance(loop.control, ActuationLoop)
    np.testing.assert_allclose(loop.targets()["hand"].translation, target.translation, atol=1e-12)
    loop.set_controller("actuation_velocity", "qp")
    assert isinstance(loop.model, ActuationModel) and isinstance(loop.control, ActuationLoop)
    np.testing.assert_allclose(loop.targets()["hand"].translation, target.translation, atol=1e-12)
    assert _drag(loop, [0.0, 0.0, -0.05], 2 * int(loop.rate_hz)) < 1e-3
    assert loop.stats().diverged == 0
    solver = loop.wbc.solver
    assert solver.fallback_count == solver.overrun_count  # over budget only, see above
    assert loop.control.unclosed_cycles == 0
    # the actuation-space commands stayed inside the strokes
    lo, hi = robot.position_limits
    u = loop.sim.q[robot.actuated_q]
    assert np.all(u >= lo - 1e-3) and np.all(u <= hi + 1e-3), u


@pytest.mark.parametrize(
    "name,scene,field,reason",
    [
        ("dual_panda", "actuation_velocity", "scene", "has no closed loops"),
        ("hybrid_ankle_legs", "actuation_velocity", "scene", "fixed bases only"),
        ("dual_panda", "actuation_tsid", "scene", "has no closed loops"),
        ("hybrid_elbow_arm", "actuation_tsid", "scene", "floating bases only"),
        ("hybrid_ankle_legs", "acceleration_tsid", "scene", "'actuation_tsid'"),
    ],
)
def test_actuation_scenes_that_do_not_fit_are_refused(name, scene, field, reason):
    with pytest.raises(InvalidInput) as err:
        check_controller(robots.load(name), scene, "qp")
    assert err.value.field == field and reason in err.value.reason, err.value.reason


def test_a_session_rooted_at_the_base_tracks_and_avoids_the_obstacle():
    """Tasks rooted at ``base`` (the example session's root), the obstacle field acting."""
    robot = robots.load("hybrid_elbow_arm")
    loop = LiveLoop(robot, ["hand"], LoopSettings(root="base"))
    assert isinstance(loop.control, ActuationLoop)
    assert _drag(loop, [0.04, 0.0, -0.04], 2 * int(loop.rate_hz)) < 1e-3
    hand = loop.poses()["hand"].translation
    obstacle = hand + np.array([0.0, 0.0, -0.08])  # inside the field's 0.15 m
    loop.set_obstacle(obstacle)
    for _ in range(int(loop.rate_hz)):
        loop.cycle()
    moved = np.linalg.norm(loop.poses()["hand"].translation - obstacle)
    print(f"obstacle at 8 cm: the hand moved to {moved * 100:.1f} cm")
    assert moved > 0.08 + 5e-3
    assert loop.stats().diverged == 0 and loop.control.unclosed_cycles == 0
