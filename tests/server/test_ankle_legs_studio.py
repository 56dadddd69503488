"""hybrid_ankle_legs in the studio: its example session, standing on actuation-space TSID.

``serve --robot hybrid_ankle_legs`` on an empty store imports the shipped Squat example
(scripted demonstrations and a fitted model). The live loop starts on the robot's own
controller, ``actuation_tsid`` (6.3): actuator forces through the closed-loop ankles
on MuJoCo in torque mode, the soles as contacts. Over 30 s of loop time the CoM stays
inside the support polygon and the pelvis at its height, the loops stay closed, and
the scene draws the floating base where the simulation has it. A push that tips it
over is shown (a fall, or a step the torn mechanism cannot close) with a Reset, which
stands it up again.
"""

import numpy as np
import pinocchio as pin
from studio_helpers import studio_fixture
from test_g1_studio import com_margin, scene  # noqa: F401 (scene: the g1 test's fixture)

from wbc.actuation import ActuationModel
from wbc.actuation.torque_loop import ActuationTorqueLoop

STAND_S = 30.0  # s of loop time
CHECK_EVERY_S = 0.5
COM_MARGIN = 0.05  # m inside the support polygon, throughout
HEIGHT_BAND = 0.005  # m around the standing pelvis height


studio = studio_fixture(robot="hybrid_ankle_legs")


def test_the_legs_open_on_their_example_session(studio):
    session = studio.active_session()
    assert session is not None and session.robot == "hybrid_ankle_legs" == studio.robot_name
    assert session.task_frames == ["world", "pelvis"]
    demos = studio.store.list_demonstrations(session.id)
    assert len(demos) >= 6 and {d.label for d in demos} == {"S1", "S3", "S5"}
    (model, *_) = studio.store.list_models(session.id)  # the example ships a fitted model
    context = session.schema.defaults()
    rep = studio.services.reproduction.reproduce(session.id, model.id, context, store=False)
    x = np.asarray(rep["x"])
    # one pair, world → pelvis: the pelvis goes down by about the depth asked
    assert x.shape[1] == 6 and np.isfinite(x).all()
    assert abs(x[0, 2] - x[-1, 2] - context["depth"]) < 0.01
    loop = studio.loop
    assert (loop.scene_name, loop.solver_name) == ("actuation_tsid", "qp")
    assert isinstance(loop.control, ActuationTorqueLoop) and loop.torque_mode
    assert isinstance(loop.model, ActuationModel)
    assert set(loop.spec.contacts) == {"left_sole", "right_sole"}


def _stand(loop, seconds: float) -> np.ndarray:
    """Run ``seconds`` of loop time; the CoM margin (m) and pelvis height (m) every half second.

    The live QP falls back when a solve outlasts its period, which a loaded machine
    causes: standing is measured here, not timing (the bench measures that).
    """
    loop.wbc.solver.time_limit = None
    every = int(CHECK_EVERY_S * loop.rate_hz)
    out = []
    for i in range(1, int(seconds * loop.rate_hz) + 1):
        loop.cycle()
        if i % every == 0:
            q = loop.state()[1]
            out.append((com_margin(loop.robot, q), q[2]))
    return np.array(out)


def test_the_legs_stand_in_their_default_controller_drawn_at_their_pose(studio, scene):  # noqa: F811
    loop, robot = studio.loop, studio.loop.robot
    loop.reset()
    margin, height = _stand(loop, STAND_S).T
    stats, sim, control = loop.stats(), loop.sim, loop.control
    print(
        f"legs stand {STAND_S:.0f} s: CoM margin min {margin.min() * 100:.2f} cm, pelvis "
        f"height {height.min():.4f}–{height.max():.4f} m (start {robot.q0[2]:.4f}), loop "
        f"residual {sim.step_violation:.2e} m, mapping {control.max_mapping_residual:.2e} m"
    )
    assert not stats.fallen and stats.diverged == 0 and stats.fallbacks == 0
    assert margin.min() > COM_MARGIN
    assert np.abs(height - robot.q0[2]).max() < HEIGHT_BAND
    # the closed loops: what MuJoCo left open within a step, what the controller closed
    assert sim.step_violation < 1e-5
    assert control.max_mapping_residual < 1e-9 and control.unclosed_cycles == 0
    assert stats.mapping_residual is not None and stats.loop_residual is not None
    # the actuators stayed inside their strokes
    lo, hi = robot.position_limits
    u = sim.q[robot.actuated_q]
    assert np.all(u >= lo - 1e-4) and np.all(u <= hi + 1e-4), u
    assert scene.alert_text() == ""
    # the drawn base (position, then w x y z) is the simulated one, the pelvis in the air
    scene.redraw()
    q = loop.state()[1]
    drawn = np.r_[scene._base.position, scene._base.wxyz]
    np.testing.assert_allclose(drawn, np.r_[q[:3], q[6], q[3:6]], atol=1e-9)
    assert abs(drawn[2] - robot.q0[2]) < 0.01


def test_a_push_that_tips_the_legs_over_is_shown_with_a_reset(studio, scene):  # noqa: F811
    loop = studio.loop
    loop.reset()
    loop.wbc.solver.time_limit = None  # as in _stand
    # 400 N sideways on the pelvis for 0.5 s: far beyond what the feet's friction holds
    loop.sim.apply_external_force("pelvis", [0.0, 400.0, 0.0])
    try:
        for k in range(int(6 * loop.rate_hz)):
            if k == int(0.5 * loop.rate_hz):
                loop.sim.apply_external_force("pelvis", [0.0, 0.0, 0.0])
            loop.cycle()
            if loop.stats().fallen or loop.stats().diverged:
                break
    finally:
        loop.sim.apply_external_force("pelvis", [0.0, 0.0, 0.0])
    # it falls, or its ankles are torn where no closed configuration exists (the
    # simulation refuses the step and keeps the state before it)
    stats = loop.stats()
    assert stats.fallen or stats.diverged
    scene._refresh_alert()
    shown = scene.alert_text()
    assert ("the robot fell" in shown or "diverged" in shown) and scene._alert_reset.visible
    print(f"pushed: {shown!r}")
    scene._reset()
    assert not loop.stats().fallen and not scene._alert_reset.visible
    height = _stand(loop, 2.0)[:, 1]
    assert np.abs(height - loop.robot.q0[2]).max() < HEIGHT_BAND and not loop.stats().fallen


def test_the_pelvis_gizmo_squats_the_legs(studio):
    """The driven frame is the pelvis: a target 4 cm lower squats the legs, feet planted.

    The height is the pelvis's to reach; across, the CoM over the feet places it (the
    robot spec leaves the pelvis task's horizontal axes free).
    """
    loop = studio.loop
    loop.reset()
    start = loop.poses()["pelvis"]
    target = pin.SE3(start.rotation, start.translation - [0.0, 0.0, 0.04])
    loop.set_target("pelvis", target)
    margin = _stand(loop, 3.0)[:, 0]
    error = loop.poses()["pelvis"].translation - target.translation
    print(f"pelvis gizmo 4 cm down: off by {np.round(error * 1e3, 2)} mm")
    assert abs(error[2]) < 2e-3 and np.linalg.norm(error[:2]) < 0.02
    assert margin.min() > COM_MARGIN and not loop.stats().fallen
