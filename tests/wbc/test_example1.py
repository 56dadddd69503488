"""Example 1 of the thesis (section 1.1, fig. 1.1) on panda, in closed loop on MuJoCo.

A sinusoidal end-effector trajectory along z drives the elbow (panda_joint4) towards
its lower limit; a joint-limit avoidance task (2.20, weights from the activation
5.3) protects it. Three strict hierarchies (table 1.1):

1. limits > trajectory: the limit task takes the elbow over as soon as it activates
   and lets it go again, so the commanded velocity jumps (chattering);
2. limits == trajectory: the weights blend the two, smooth, the limit is kept;
3. limits < trajectory: smooth, but the elbow comes closest to its limit.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.bindings import CartesianBinding, JointLimitBinding
from wbc.controllers import CartesianPositionController, JointLimitAvoidance
from wbc.loop import ControlLoop
from wbc.robot_model import RobotModel
from wbc.scenes import VelocityScene
from wbc.sim import Simulation
from wbc.solvers import HLSSolver
from wbc.tasks import CartesianTask, JointTask

AMPLITUDE, PERIOD, DURATION = 0.3, 4.0, 4.0  # m, s, s: the sine's trough at t = 3 s
ELBOW = 3  # panda_joint4
D0 = 0.3  # influence distance (rad)


def _run(robot, hierarchy: int) -> dict:
    limits_priority, trajectory_priority = {1: (0, 1), 2: (0, 0), 3: (1, 0)}[hierarchy]
    model = RobotModel(robot)
    sim = Simulation(robot)
    model.update(sim.q)
    trajectory = CartesianTask("trajectory", "world", "hand", priority=trajectory_priority)
    limits = JointTask("limits", [robot.actuated_joints[ELBOW]], priority=limits_priority)
    lo, hi = robot.position_limits
    ctrl = CartesianPositionController(kp=5.0, max_output=1.0)
    avoid = JointLimitAvoidance(
        lo[ELBOW : ELBOW + 1], hi[ELBOW : ELBOW + 1], kp=1.0, influence_distance=D0
    )
    traj_b = CartesianBinding(trajectory, ctrl, model)
    loop = ControlLoop(
        sim,
        VelocityScene(model, [trajectory, limits]),
        HLSSolver(),
        [traj_b, JointLimitBinding(limits, avoid, model)],
    )
    start = traj_b.target.copy()
    qd, dist, err = [], [], []
    w = 2 * np.pi / PERIOD
    for k in range(int(DURATION * loop.rate)):
        t = k * loop.dt
        target = start.copy()
        target.translation = start.translation + [0.0, 0.0, AMPLITUDE * np.sin(w * t)]
        twist = np.array([0.0, 0.0, AMPLITUDE * w * np.cos(w * t), 0.0, 0.0, 0.0])
        assert loop.set_target("trajectory", pose=target, twist=twist)
        qd.append(loop.step()[ELBOW])
        q = sim.q[ELBOW]
        dist.append(min(q - lo[ELBOW], hi[ELBOW] - q))
        err.append(np.linalg.norm(ctrl.error[:3]))
    jumps = np.abs(np.diff(qd))
    return {
        "max_jump": jumps.max(),
        "variation": jumps.sum(),
        "min_distance": min(dist),
        "max_error": max(err),
        "events": len(loop.events),
    }


@pytest.fixture(scope="module")
def runs(panda):
    return {h: _run(panda, h) for h in (1, 2, 3)}


def test_hierarchy_1_chatters_at_the_activation_point(runs):
    h1, h2, h3 = runs[1], runs[2], runs[3]
    # the commanded elbow velocity jumps by > 0.5 rad/s within one 2 ms cycle
    assert h1["max_jump"] > 0.5
    assert h1["max_jump"] > 20 * max(h2["max_jump"], h3["max_jump"])
    assert h1["variation"] > 1.5 * max(h2["variation"], h3["variation"])
    # the limit task, on top, holds the elbow at the edge of its influence zone
    assert h1["min_distance"] > 0.8 * D0


def test_hierarchy_2_is_smooth_and_keeps_the_limit(runs):
    h2 = runs[2]
    assert h2["max_jump"] < 0.05
    assert h2["min_distance"] > 0.1
    assert h2["min_distance"] < runs[1]["min_distance"]  # the trajectory still has its say


def test_hierarchy_3_comes_closest_to_the_limit(runs):
    h3 = runs[3]
    assert h3["min_distance"] < runs[2]["min_distance"] - 0.05
    assert h3["min_distance"] < runs[1]["min_distance"] - 0.1
    assert h3["max_jump"] < 0.05
    # with the trajectory on top it is followed best
    assert h3["max_error"] < runs[2]["max_error"] < runs[1]["max_error"]
    assert all(r["events"] == 0 for r in runs.values())
