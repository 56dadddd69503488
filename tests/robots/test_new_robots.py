"""Robots added by spec files only: they hold their posture, and Talos stands on TSID."""

from __future__ import annotations

import numpy as np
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
