"""A user's robot from the page: upload its package, then record a demonstration on it."""

import pytest
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, wait_for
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
        page.screenshot(path=OUT / "robot_uploaded.png")

        # a session on the new robot, made from the page (its fetch), shown in the scene
        made = page.evaluate(
            """async () => {
              const h = {"Content-Type": "application/json", "X-WBC-Studio": "1"};
              const s = await (await fetch("/api/sessions", {method: "POST", headers: h,
                body: JSON.stringify({name: "mine", robot: "my_arm",
                                      task_frames: ["base", "hand"]})})).json();
              const r = await fetch("/api/studio/session", {method: "PUT", headers: h,
                body: JSON.stringify({session_id: s.id})});
              return {id: s.id, status: r.status};
            }"""
        )
        assert made["status"] == 200
        assert studio.robot_name == "my_arm"
        page.reload()
        wait_for(lambda: served.studio.viser_server.get_clients(), timeout=60)
        frame = page.frame_locator("#scene")
        try:
            frame.get_by_role("button", name="Record", exact=True).wait_for(timeout=60000)
        finally:
            page.screenshot(path=OUT / "robot_session.png")
        frame.get_by_role("button", name="Record", exact=True).click()
        wait_for(lambda: studio.recording is not None)
        wait_for(lambda: studio.recording.duration > 1.0, timeout=10)
        frame.get_by_role("button", name="Stop", exact=True).click()
        wait_for(lambda: len(studio.store.list_demonstrations(made["id"])) == 1, timeout=20)
        demo = studio.store.list_demonstrations(made["id"])[0]
        assert demo.source == "recorded" and demo.n_samples > 40
        arrays = studio.store.load_demonstration(made["id"], demo.id)
        assert arrays.pairs == (("base", "hand"),) and arrays.q.shape[1] == 6
        wait_for(lambda: page.locator("#demos tr.demo").count() == 1, timeout=10)
        page.screenshot(path=OUT / "robot_recorded.png")
        browser.close()
