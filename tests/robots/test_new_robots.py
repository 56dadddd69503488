"""Robots added by spec files only: they hold their posture, and Talos stands on TSID."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from server.live import LiveLoop
from wbc.hold import hold_posture

from .test_catalog import NEW


@pytest.mark.parametrize("name", NEW)
def test_holds_posture_for_3_s(name):
    result = hold_posture(name, 3.0)
    assert result.seconds == pytest.approx(3.0)
    if name == "talos":  # under the joint servos alone, on its feet
        assert result.joint_drift < 0.05
        assert result.base_drift < 0.03 and abs(result.base_height_change) < 0.01
    else:  # fixed bases hold under gravity-compensated servos
        assert result.joint_drift < 1e-3


def _support_polygon(loop: LiveLoop) -> ConvexHull:
    corners = []
    for frame, (hx, hy) in loop.robot.contact_frames.items():
        M = loop.sim.frame_pose(frame)
        for sx in (-1, 1):
            for sy in (-1, 1):
                corners.append((M.act(np.array([sx * hx, sy * hy, 0.0])))[:2])
    return ConvexHull(np.array(corners))


def _inside(hull: ConvexHull, point: np.ndarray) -> float:
    """Distance of ``point`` inside the hull (m; negative outside)."""
    return float(-np.max(hull.equations[:, :2] @ point + hull.equations[:, 2]))


def test_talos_stands_10_s_under_its_default_controller(robot_cache):
    talos = robot_cache("talos")
    loop = LiveLoop(talos, talos.driven_frames)  # what the studio opens it with
    assert (loop.scene_name, loop.solver_name) == ("acceleration_tsid", "qp")
    assert loop.torque_mode
    z0 = loop.sim.q[2]
    soles = {f: loop.sim.frame_pose(f).translation[:2].copy() for f in talos.contact_frames}
    margins, heights, slip = [], [], 0.0
    for k in range(int(round(10.0 / loop.period))):
        loop.cycle()
        if k % 25 == 0:
            loop.model.update(loop.sim.q, loop.sim.v)
            margins.append(_inside(_support_polygon(loop), loop.model.com()[:2]))
            heights.append(loop.sim.q[2] - z0)
            for f, xy in soles.items():
                slip = max(slip, float(np.linalg.norm(loop.sim.frame_pose(f).translation[:2] - xy)))
    assert loop.sim.time == pytest.approx(10.0, abs=1e-6)
    assert min(margins) > 0.02  # the CoM stays 2 cm inside the support polygon
    assert max(abs(h) for h in heights) < 0.02  # the pelvis neither sinks nor jumps
    assert slip < 0.01, slip  # the soles stay where they stood (CoM and pelvis held)
    assert loop.stats().diverged == 0


@pytest.mark.parametrize("name", ["ur5", "so_arm", "dual_ur5"])
def test_arm_opens_in_the_live_loop_with_its_default_controller(robot_cache, name):
    robot = robot_cache(name)
    loop = LiveLoop(robot, robot.driven_frames)
    assert (loop.scene_name, loop.solver_name) == robot.default_controller == ("velocity_qp", "qp")
    start = {f: loop.model.frame_pose(f).translation.copy() for f in robot.driven_frames}
    for _ in range(250):  # 1 s holding the hands where they are
        loop.cycle()
    for f in robot.driven_frames:
        assert np.linalg.norm(loop.model.frame_pose(f).translation - start[f]) < 1e-3
    assert loop.stats().diverged == 0


@pytest.mark.parametrize("six_axes", [False, True])
def test_so_arm_reaches_a_position_its_five_joints_cannot_reach_in_6d(robot_cache, six_axes):
    """The SO-100's hand task leaves the rotation its joints lack free (its spec's
    ``driven_tasks``), so a drag across the arm's plane, the default orientation kept,
    ends at the dragged position; with all six axes weighted equally it does not."""
    robot = robot_cache("so_arm")
    loop = LiveLoop(robot, robot.driven_frames)
    name = loop.world_tasks["hand"]
    task = loop.spec.task(name)
    assert task.ref_frame == "hand" and list(task.weights) == [1.0, 1.0, 1.0, 0.0, 1.0, 1.0]
    if six_axes:
        loop.set_spec(loop.spec.with_task(name, weights=1.0, ref_frame=None))
    start = loop.model.frame_pose("hand")
    goal = pin.SE3(start.rotation, start.translation + np.array([0.08, 0.03, -0.03]))
    loop.set_target("hand", goal)
    for _ in range(750):  # 3 s
        loop.cycle()
    reached = loop.model.frame_pose("hand")
    miss = float(np.linalg.norm(reached.translation - goal.translation))
    print(f"so_arm {'6-D' if six_axes else 'spec'} task: {100 * miss:.2f} cm from the goal")
    assert loop.stats().diverged == 0
    if six_axes:
        assert miss > 0.01
        return
    assert miss < 2e-3
    # the free rotation is about the hand's own x axis: the other two are held
    turn = pin.log3(goal.rotation.T @ reached.rotation)
    assert np.linalg.norm(turn[1:]) < 0.05 * np.linalg.norm(turn) + 1e-3
