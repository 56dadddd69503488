"""What a new user sees first: loop alerts with a Reset, gizmos at the live targets."""

import numpy as np
import pytest
from browser_helpers import OUT, ServedStudio, open_page, wait_for, wait_for_scene


@pytest.mark.timeout(600)
def test_a_solver_fallback_is_shown_with_a_reset_that_clears_it(tmp_path):
    # the thread loop: the test reaches into its solver and targets in this process
    with ServedStudio(tmp_path, loop="thread") as served:
        studio = served.studio
        solver = studio.loop.control.solver
        limit = solver.time_limit
        with open_page(served.url) as page:
            wait_for_scene(page, served)
            alert, reset = page.locator("#alert"), page.locator("#reset-robot")
            # no budget outside the forced part: a busy machine's overruns stay out of it
            solver.time_limit = None
            studio.services.live.reset()
            wait_for(lambda: alert.inner_text() == "" and not reset.is_visible(), timeout=120)
            # no solve fits a nanosecond: every cycle falls back to damped least squares
            solver.time_limit = 1e-9
            try:
                wait_for(lambda: studio.loop.stats().fallbacks >= 5, timeout=60)
            finally:
                solver.time_limit = None
            wait_for(lambda: "QP fallbacks" in alert.inner_text(), timeout=120)
            shown = int(alert.inner_text().split("QP fallbacks ")[1].split()[0])
            total = studio.loop.stats().fallbacks
            assert 5 <= shown <= total
            assert reset.is_visible() and alert.get_attribute("title")
            # the header stays one line with the alert and its button (it wrapped to two)
            assert page.locator("header").bounding_box()["height"] < 45
            docs = page.get_by_role("link", name="API docs").bounding_box()
            assert docs["x"] + docs["width"] <= page.viewport_size["width"], docs
            assert "QP failed" in studio.scene.alert_text()  # the scene's panel says the same
            page.screenshot(path=OUT / "alert-fallback.png", timeout=120_000)
            # the header's Reset acknowledges them, in the page and in the scene's panel
            reset.click()
            wait_for(lambda: alert.inner_text() == "" and not reset.is_visible(), timeout=120)
            health = page.request.get(served.url + "api/health").json()
            assert health["fallbacks"] >= total and health["fallbacks_since_reset"] == 0
            assert studio.scene.alert_text() == ""
            solver.time_limit = limit


@pytest.mark.timeout(600)
def test_gizmos_sit_at_the_targets_on_the_first_frames_after_they_move(tmp_path):
    # a replay's end, a torque scene's hold or a controller switch moves the targets
    # without telling the scene; the gizmos used to follow every tenth frame only, seconds
    # on a busy machine (11.5 cm off on g1 1.5 s after a replay ended)
    # the thread loop: the test reaches into its solver and targets in this process
    with ServedStudio(tmp_path, loop="thread") as served:
        studio = served.studio
        scene, loop = studio.scene, studio.loop
        sid = studio.active_session_id
        demo = studio.store.list_demonstrations(sid)[0]
        with open_page(served.url) as page:
            wait_for_scene(page, served)

            def check_after_two_frames():
                drawn = scene.frames_drawn
                wait_for(lambda: scene.frames_drawn >= drawn + 2, timeout=60, step=0.01)
                targets = loop.targets()
                for frame, handle in scene._gizmos.items():
                    off = np.linalg.norm(np.asarray(handle.position) - targets[frame].translation)
                    assert off < 1e-4, (frame, off)

            assert studio.services.reproduction.replay(sid, demo.id)
            wait_for(lambda: loop.playing, timeout=60)
            wait_for(lambda: not loop.playing, timeout=300, step=0.01)
            check_after_two_frames()
            for k in range(3):  # straight on the loop, as its own holds and switches do
                frame = loop.frames[k % len(loop.frames)]
                pose = loop.targets()[frame].copy()
                pose.translation = pose.translation + np.array([0.0, 0.0, 0.02 * (-1) ** k])
                loop.set_target(frame, pose)
                check_after_two_frames()
            page.screenshot(path=OUT / "gizmos-follow-targets.png", timeout=120_000)

            # a refused switch is shown beside the live controller, not instead of it, and
            # the next switch replaces it (it used to stay, "refused", after any change)
            status = page.locator("#controller")
            page.select_option("#scene-pick", "velocity_qp")
            page.select_option("#solver-pick", "hls")
            page.click("#switch-controller")
            wait_for(lambda: "refused velocity_qp + hls" in status.inner_text(), timeout=30)
            text = status.inner_text()
            assert text.startswith("velocity_qp + qp (joint servos) · refused"), text
            assert "ignores the inequalities" in text and loop.solver_name == "qp"
            page.select_option("#scene-pick", "velocity")
            page.click("#switch-controller")
            wait_for(lambda: status.inner_text() == "velocity + hls (joint servos)", timeout=30)
            studio.services.live.set_controller("velocity_qp", "qp")
            wait_for(lambda: status.inner_text() == "velocity_qp + qp (joint servos)", timeout=30)
