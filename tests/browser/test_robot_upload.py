"""A user's robot from the page: upload its package, make a session on it, record a take.

Every step goes through the page's own forms: Add robot, New session (robot, task
frames, context schema), Record and Stop in the 3D panel, and Delete at the end.
"""

import pytest
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, add_real_variable, wait_for
from playwright.sync_api import sync_playwright

from tests.server.test_robot_packages import SPEC, make_zip, ur5_files


def submit(page):
    # the panel redraws every second: on a loaded machine the button is rarely "stable"
    page.get_by_role("button", name="Add robot").click(force=True)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with ServedStudio(tmp_path_factory.mktemp("data"), seed_examples=False) as s:
        yield s


def test_upload_a_robot_and_record_a_demonstration_on_it(served, tmp_path):
    OUT.mkdir(parents=True, exist_ok=True)
    good, bad = tmp_path / "arm.zip", tmp_path / "broken.zip"
    files = ur5_files()
    good.write_bytes(make_zip(files))
    bad.write_bytes(make_zip(files, {**SPEC, "frames": {**SPEC["frames"], "hand": "flange"}}))
    studio = served.studio
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1100, "height": 760})
        page.goto(served.url)
        result = page.locator("#robot-upload-result")

        page.set_input_files("#robot-package", str(bad))
        submit(page)
        wait_for(lambda: "refused" in result.inner_text(), timeout=60)
        assert "frames.hand" in result.inner_text()

        page.set_input_files("#robot-package", str(good))
        submit(page)
        wait_for(lambda: "added" in result.inner_text(), timeout=60)
        assert "added my_arm (frames world, base, hand)" == result.inner_text()
        page.screenshot(path=OUT / "robot_uploaded.png", timeout=120_000)

        # a session on the new robot from the page's form: robot, task frames, context schema
        before = {x.id for x in studio.store.list_sessions()}
        page.locator("#new-session").evaluate("d => { d.open = true; }")
        # the upload put the new robot into the form (no reload) and listed its frames
        assert page.locator("#new-robot").input_value() == "my_arm"
        wait_for(lambda: page.locator("#new-frames input[value='hand']").count() == 1)
        assert page.locator("#new-frames input").evaluate_all("l => l.map(i => i.value)") == [
            "world",
            "base",
            "hand",
        ]
        page.fill("#new-name", "my arm session")
        page.check("#new-frames input[value='base']")
        page.check("#new-frames input[value='hand']")
        add_real_variable(page, "height", "m", low="0.1", high="0.5")
        page.click("#add-variable")
        row = page.locator("#schema-rows .var-row").last
        row.locator(".var-name").fill("side")
        row.locator(".var-kind").select_option("categorical")
        row.locator(".var-categories").fill("left, right")
        page.click("#create-session")
        wait_for(lambda: page.locator("#session").inner_text() == "my arm session · my_arm", 60)
        (made,) = [x for x in studio.store.list_sessions() if x.id not in before]
        assert (made.name, made.robot, made.task_frames) == (
            "my arm session",
            "my_arm",
            ["base", "hand"],
        )
        assert [(v.name, v.kind) for v in made.schema.variables] == [
            ("height", "real"),
            ("side", "categorical"),
        ]
        assert made.schema.variables[0].low == 0.1 and made.schema.variables[0].high == 0.5
        assert made.schema.variables[1].categories == ("left", "right")
        assert studio.active_session_id == made.id and studio.robot_name == "my_arm"
        assert page.locator("#session-form-error").inner_text() == ""
        # the form is cleared for the next session: the frames listed are its robot's
        robot = page.locator("#new-robot").input_value()
        frames = list(studio.robot(robot).frames)
        wait_for(
            lambda: (
                page.locator("#new-frames input").evaluate_all("l => l.map(i => i.value)") == frames
            ),
            timeout=30,
        )
        assert page.locator("#schema-rows .var-row").count() == 0
        # the scene follows the switch without a reload: its panel names the session
        wait_for(lambda: served.studio.viser_server.get_clients(), timeout=60)
        frame = page.frame_locator("#scene")
        try:
            frame.get_by_text("my arm session").wait_for(timeout=60000)
            frame.get_by_role("button", name="Record", exact=True).wait_for(timeout=60000)
        finally:
            page.screenshot(path=OUT / "robot_session.png", timeout=120_000)
        frame.get_by_role("button", name="Record", exact=True).click()
        wait_for(lambda: studio.recording is not None)
        wait_for(lambda: studio.recording.duration > 1.0, timeout=10)
        frame.get_by_role("button", name="Stop", exact=True).click()
        wait_for(lambda: len(studio.store.list_demonstrations(made.id)) == 1, timeout=20)
        demo = studio.store.list_demonstrations(made.id)[0]
        assert demo.source == "recorded" and demo.n_samples > 40
        assert demo.context == made.schema.defaults()
        arrays = studio.store.load_demonstration(made.id, demo.id)
        assert arrays.pairs == (("base", "hand"),) and arrays.q.shape[1] == 6
        wait_for(lambda: page.locator("#demos tr.demo").count() == 1, timeout=10)
        page.screenshot(path=OUT / "robot_recorded.png", timeout=120_000)

        # deleting the active session (confirmed) clears its name from the 3D panel too
        assert page.locator("#session-pick").input_value() == made.id
        page.once("dialog", lambda d: d.accept())
        page.click("#delete-session")
        wait_for(lambda: "deleted" in page.locator("#session-result").inner_text(), timeout=30)
        wait_for(lambda: page.locator("#session").inner_text() == "no session", timeout=30)
        wait_for(lambda: page.locator("#demos").inner_text() == "no session", timeout=10)
        try:
            frame.get_by_text("no session", exact=True).wait_for(timeout=60000)
        finally:
            page.screenshot(path=OUT / "robot_session_deleted.png", timeout=120_000)
        assert frame.get_by_text("my arm session").count() == 0
        assert studio.active_session_id is None
        browser.close()
