"""g1 in the studio: its example session, standing in its default controller, drawn at its pose.

``serve --robot g1`` on a store without a g1 session imports the shipped g1 example
(scripted Rotate Panel demonstrations and a fitted model). The live loop starts in
torque-level TSID with the soles as contacts; over 30 s of loop time the CoM stays
inside the support polygon, and the scene draws the floating base where the
simulation has it. In a velocity scene g1 falls, and the scene says so.
"""

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull
from studio_helpers import built_scene, studio_fixture

STAND_S = 30.0  # s of loop time
CHECK_EVERY_S = 0.5


def support_polygon(robot, q: np.ndarray) -> ConvexHull:
    """Convex hull (x, y) of the sole rectangles at configuration ``q``."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    corners = []
    for frame, (hx, hy) in robot.contact_frames.items():
        M = data.oMf[robot.frame_id(frame)]
        for sx in (-1, 1):
            for sy in (-1, 1):
                corners.append((M.act(np.array([sx * hx, sy * hy, 0.0])))[:2])
    return ConvexHull(np.array(corners))


def com_margin(robot, q: np.ndarray) -> float:
    """Distance (m) of the CoM's ground projection inside the support polygon (< 0: outside)."""
    hull = support_polygon(robot, q)
    c = pin.centerOfMass(robot.model, robot.model.createData(), q)[:2]
    return float(-(hull.equations[:, :2] @ c + hull.equations[:, 2]).max())


studio = studio_fixture(robot="g1")


@pytest.fixture(scope="module")
def scene(studio):
    with built_scene(studio, attach=False) as sc:
        yield sc


def test_g1_opens_on_its_example_session(studio):
    session = studio.active_session()
    assert session is not None and session.robot == "g1" == studio.robot_name
    demos = studio.store.list_demonstrations(session.id)
    assert len(demos) >= 4 and len({d.label for d in demos}) >= 2
    models = studio.store.list_models(session.id)
    assert models, "the example ships a fitted model"
    rep = studio.services.reproduction.reproduce(
        session.id, models[0].id, session.schema.defaults(), store=False
    )
    x = np.asarray(rep["x"])
    assert x.shape[1] == 36 and np.isfinite(x).all()


def test_g1_stands_in_its_default_controller_drawn_at_its_pose(studio, scene):
    loop = studio.loop
    assert (loop.scene_name, loop.solver_name) == ("acceleration_tsid", "qp")
    loop.reset()
    # The live QP falls back when a solve outlasts its period, which a loaded machine
    # causes: this test is about standing, not timing (the bench measures that).
    loop.wbc.solver.time_limit = None
    robot = loop.robot
    margins, heights = [], []
    every = int(CHECK_EVERY_S * loop.rate_hz)
    for i in range(int(STAND_S * loop.rate_hz)):
        loop.cycle()
        if (i + 1) % every == 0:
            _, q, _ = loop.state()
            margins.append(com_margin(robot, q))
            heights.append(q[2])
    stats = loop.stats()
    assert not stats.fallen and stats.diverged == 0
    assert min(margins) > 0.01, min(margins)  # the CoM stays 1 cm or more inside
    assert min(heights) > 0.9 * robot.q0[2]
    assert scene.alert_text() == ""
    # the drawn base is the simulated one
    scene.redraw()
    _, q, _ = loop.state()
    np.testing.assert_allclose(scene._base.position, q[:3], atol=1e-9)
    np.testing.assert_allclose(scene._base.wxyz, [q[6], q[3], q[4], q[5]], atol=1e-9)
    assert abs(scene._base.position[2] - robot.q0[2]) < 0.05  # the pelvis, not the floor


def test_a_fall_is_shown_with_a_reset(studio, scene):
    loop = studio.loop
    studio.services.live.set_controller("velocity_qp", "qp")
    try:
        loop.reset()
        for _ in range(int(15 * loop.rate_hz)):
            loop.cycle()
            if loop.stats().fallen:
                break
        assert loop.stats().fallen
        scene._refresh_alert()
        assert "the robot fell" in scene.alert_text() and scene._alert_reset.visible
        scene._reset()
        assert not loop.stats().fallen and not scene._alert_reset.visible
    finally:
        studio.services.live.set_controller("acceleration_tsid", "qp")
