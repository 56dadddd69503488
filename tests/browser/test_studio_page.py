"""The studio in Debian's chromium: scene, gizmo drag, recording, reproduction."""

import time

import numpy as np
import pytest
from browser_helpers import OUT, open_page, project, wait_for, wait_for_scene, write_metrics


def gui_input(frame, label):
    """The text input of a viser GUI row (slider rows: its number box)."""
    return frame.locator(
        f"xpath=//label[normalize-space()='{label}']/ancestor::div"
        "[contains(@class,'mantine-Flex-root')][1]//input[@type='text' or not(@type)]"
    ).last


@pytest.fixture(scope="module")
def page(served):
    with open_page(served.url, height=760) as page:
        wait_for_scene(page, served)
        yield page


def _drag(page, served, frame, pixels=40.0, moves=10):
    """Drag the gizmo of ``frame`` along its axis that looks longest on screen."""
    client = next(iter(served.studio.viser_server.get_clients().values()))
    box = page.locator("#scene").bounding_box()
    target = served.studio.loop.targets()[frame]
    origin = project(client.camera, target.translation, box)
    best = None
    for axis in range(3):
        tip = project(
            client.camera, target.translation + 0.8 * 0.18 * target.rotation[:, axis], box
        )
        if best is None or np.linalg.norm(tip - origin) > np.linalg.norm(best[1] - origin):
            best = (axis, tip)
    axis, tip = best
    direction = (tip - origin) / np.linalg.norm(tip - origin)
    grab = origin + 0.75 * (tip - origin)
    page.mouse.move(*grab)
    page.mouse.down()
    t_press = time.monotonic()
    for k in range(1, moves + 1):
        page.mouse.move(*(grab + direction * pixels * k / moves))
    page.mouse.up()
    return axis, target, t_press


def test_landing_page_shows_scene_and_demonstrations(page, served):
    rows = page.locator("#demos tr.demo")
    wait_for(lambda: rows.count() == 20, timeout=20)
    assert "Rotate Object" in page.locator("#session").inner_text()
    # the scene comes through the studio's own port: viser's port wants its token
    assert page.locator("#scene").get_attribute("src") == served.url + "viser/"
    frame = page.frame_locator("#scene")
    assert frame.get_by_text("20 demonstrations").count() == 1
    # the meshes follow the live loop: the scene has drawn the robot many times
    drawn = served.studio.scene.frames_drawn
    wait_for(lambda: served.studio.scene.frames_drawn > drawn + 10)
    page.screenshot(path=OUT / "landing.png")


def test_dragging_a_gizmo_moves_the_hand(page, served):
    studio = served.studio
    before = studio.loop.targets()["right_hand"]
    axis, _, t_press = _drag(page, served, "right_hand")
    after = studio.loop.targets()["right_hand"]
    moved = after.translation - before.translation
    # a drag along one gizmo axis moves the target along that axis of the hand
    assert np.linalg.norm(moved) > 0.02
    along = abs(moved @ before.rotation[:, axis])
    assert along > 0.99 * np.linalg.norm(moved)

    def hand_error():
        return np.linalg.norm(studio.loop.poses()["right_hand"].translation - after.translation)

    wait_for(lambda: hand_error() < 3e-3, timeout=5)
    assert hand_error() < 3e-3
    assert studio.controller_client is not None and studio.controller_client.startswith("client")
    page.screenshot(path=OUT / "drag.png")

    # latency, in the studio: gizmo update received -> redraw of a cycle that used it;
    # end to end: mouse down in the page -> that redraw (adds the browser's own work)
    loop, scene = studio.loop, studio.scene
    end_to_end = []
    n_server = len(scene.latencies)
    for i in range(6):
        before = loop.targets()["right_hand"].translation
        _, _, t_press = _drag(page, served, "right_hand", pixels=15.0 * (-1) ** i, moves=3)

        def received(before=before):
            return np.linalg.norm(loop.targets()["right_hand"].translation - before) > 0

        wait_for(received, timeout=60, step=0.001)
        version = loop.version
        wait_for(lambda v=version: scene.last_drawn_version > v + 1, timeout=10, step=0.001)
        end_to_end.append(scene.last_draw_time - t_press)
    wait_for(lambda: len(scene.latencies) > n_server)
    server = np.array(scene.latencies)
    assert np.all(server > 0)
    write_metrics(
        "gizmo_to_robot",
        {
            "studio_latency_ms_median": 1e3 * float(np.median(server)),
            "studio_latency_ms_p95": 1e3 * float(np.percentile(server, 95)),
            "studio_samples": int(server.size),
            "end_to_end_ms_median": 1e3 * float(np.median(end_to_end)),
            "end_to_end_samples": len(end_to_end),
            "definition": "studio: gizmo update received by the server -> first scene redraw "
            "after a control cycle that used it; end to end: Playwright mouse down "
            "-> that redraw, in headless chromium with software WebGL",
        },
    )


def test_record_a_demonstration_with_a_chosen_context(page, served):
    studio = served.studio
    sid = studio.active_session_id
    before = len(studio.store.list_demonstrations(sid))
    frame = page.frame_locator("#scene")
    frame.get_by_label("direction").click()
    frame.get_by_role("option", name="acw", exact=True).click()
    width = gui_input(frame, "width (m)")
    width.fill("0.45")
    width.press("Enter")
    gui_input(frame, "label").fill("from-browser")
    gui_input(frame, "label").press("Enter")
    chosen = {"width": 0.45, "direction": "acw", "arms": "both"}
    wait_for(lambda: studio.scene.context() == chosen)
    frame.get_by_role("button", name="Record", exact=True).click()
    wait_for(lambda: studio.recording is not None)
    _drag(page, served, "right_hand", pixels=-30.0)
    wait_for(lambda: studio.recording.duration > 1.0, timeout=10)
    frame.get_by_role("button", name="Stop", exact=True).click()
    wait_for(lambda: len(studio.store.list_demonstrations(sid)) == before + 1, timeout=20)
    assert studio.recording is None
    demos = studio.store.list_demonstrations(sid)
    new = demos[-1]
    assert new.context == chosen
    assert new.label == "from-browser" and new.source == "recorded" and new.n_samples > 40
    arrays = studio.store.load_demonstration(sid, new.id)
    travel = np.linalg.norm(arrays.poses[-1, 1, :3] - arrays.poses[0, 1, :3])
    assert travel > 0.01  # the dragged right hand (pair world~right_hand) moved meanwhile
    wait_for(lambda: page.locator("#demos tr.demo").count() == before + 1, timeout=10)
    assert "from-browser" in page.locator("#demos").inner_text()
    page.screenshot(path=OUT / "recorded.png")


def test_reproduce_an_unseen_context(page, served):
    studio = served.studio
    frame = page.frame_locator("#scene")
    width = gui_input(frame, "width (m)")
    width.fill("0.375")
    width.press("Enter")
    wait_for(lambda: studio.scene.context()["width"] == 0.375)
    start = studio.loop.poses()["left_hand"].translation
    frame.get_by_role("button", name="Reproduce", exact=True).click()
    wait_for(lambda: studio.loop.playing, timeout=10)
    assert studio.last_reproduction is not None
    filled = []
    for _ in range(4):
        time.sleep(0.7)
        filled.append(studio.scene.priority_samples)
    # the priority plot fills while the robot executes the reproduction
    assert filled == sorted(filled) and filled[-1] > filled[0] > 0
    moved = np.linalg.norm(studio.loop.poses()["left_hand"].translation - start)
    assert moved > 0.03
    page.screenshot(path=OUT / "reproduce.png")


def test_switch_scene_and_solver_from_the_page(page, served):
    studio = served.studio
    assert (studio.loop.scene_name, studio.loop.solver_name) == ("velocity_qp", "qp")
    status = page.locator("#controller")
    wait_for(lambda: "velocity_qp + qp" in status.inner_text(), timeout=30)
    # a pair that does not fit is refused with the reason, and nothing changes
    page.select_option("#scene-pick", "velocity_qp")
    page.select_option("#solver-pick", "hls")
    page.click("#switch-controller")
    wait_for(lambda: "refused" in status.inner_text(), timeout=30)
    assert "ignores the inequalities" in status.inner_text()
    assert (studio.loop.scene_name, studio.loop.solver_name) == ("velocity_qp", "qp")
    # TSID in torque mode: the hand still tracks a moved target
    page.select_option("#scene-pick", "acceleration_tsid")
    page.select_option("#solver-pick", "qp")
    page.click("#switch-controller")
    wait_for(lambda: studio.loop.scene_name == "acceleration_tsid", timeout=30)
    wait_for(lambda: "torque mode" in status.inner_text(), timeout=30)
    assert studio.loop.torque_mode
    # from the default posture (the reproduction before may have left the hands close),
    # up and away from the other hand, so that no contact between the hands takes part
    studio.loop.reset()
    frame, other = studio.loop.frames[:2]
    hand, far = (studio.loop.targets()[f].translation for f in (frame, other))
    away = (hand - far) / np.linalg.norm(hand - far)
    goal = hand + 0.03 * away + np.array([0.0, 0.0, 0.04])
    studio.services.live.set_target(frame, goal)
    t0 = studio.loop.state()[0]
    wait_for(lambda: studio.loop.state()[0] > t0 + 2.5, timeout=300, step=0.1)
    error = np.linalg.norm(studio.loop.poses()[frame].translation - goal)
    page.screenshot(path=OUT / "controller-switch.png")
    write_metrics(
        "controller_switch",
        {"scene": "acceleration_tsid", "solver": "qp", "hand_error_m_after_2.5s": float(error)},
    )
    assert error < 3e-3, error
    page.select_option("#scene-pick", "velocity_qp")
    page.click("#switch-controller")
    wait_for(lambda: studio.loop.scene_name == "velocity_qp", timeout=30)
    assert not studio.loop.torque_mode
    # the scene's Controller panel: the same choice, the same refusal
    panel = studio.scene
    wait_for(lambda: "`velocity_qp` + `qp`" in panel._controller_info.content, timeout=30)
    panel._scene_pick.value, panel._solver_pick.value = "acceleration_tsid", "hls"
    panel._switch_controller()
    assert "refused" in panel._controller_info.content
    assert studio.loop.scene_name == "velocity_qp"
    panel._scene_pick.value = "velocity"
    panel._switch_controller()
    assert (studio.loop.scene_name, studio.loop.solver_name) == ("velocity", "hls")
    assert panel._controller_info.content == "live: `velocity` + `hls` (joint servos)"
    wait_for(lambda: "velocity + hls" in status.inner_text(), timeout=30)
    studio.services.live.set_controller("velocity_qp", "qp")
    assert (panel._scene_pick.value, panel._solver_pick.value) == ("velocity_qp", "qp")
