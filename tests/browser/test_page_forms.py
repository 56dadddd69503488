"""The landing page's Sessions block and Controller spec editor, in Debian's chromium."""

import numpy as np
import pytest
import yaml
from browser_helpers import OUT, add_real_variable, open_page, wait_for


@pytest.fixture(scope="module")
def page(served):
    with open_page(served.url) as page:
        wait_for(lambda: page.locator("#session-pick option").count() > 0, timeout=60)
        wait_for(lambda: page.locator("#new-frames input").count() > 0, timeout=30)
        yield page


def _api(page, path):
    r = page.request.get(page.url.rstrip("/") + path)
    assert r.ok, (path, r.status)
    return r.json()


def _options(page):
    return page.locator("#session-pick option").all_inner_texts()


def test_create_rename_and_delete_a_session(page, served):
    before = {s["id"] for s in _api(page, "/api/sessions")}
    page.locator("#new-session").evaluate("d => { d.open = true; }")
    # an invalid range is refused with the field named, and nothing is created
    page.fill("#new-name", "from the form")
    page.select_option("#new-robot", "panda")
    wait_for(lambda: page.locator("#new-frames input[value='hand']").count() == 1)
    page.check("#new-frames input[value='world']")
    page.check("#new-frames input[value='hand']")
    row = add_real_variable(page, "height", "m", low="0.5", high="0.1")
    page.click("#create-session")
    error = page.locator("#session-form-error")
    wait_for(lambda: "refused" in error.inner_text(), timeout=10)
    assert "context_schema" in error.inner_text()
    assert {s["id"] for s in _api(page, "/api/sessions")} == before
    page.screenshot(path=OUT / "session-form-refused.png")

    # a second row, added then removed, is not sent
    page.click("#add-variable")
    assert page.locator("#schema-rows .var-row").count() == 2
    page.locator("#schema-rows .var-row").last.locator(".var-remove").click()
    assert page.locator("#schema-rows .var-row").count() == 1
    row.locator(".var-high").fill("0.9")
    page.click("#create-session")
    wait_for(lambda: any("from the form (panda)" == t for t in _options(page)), timeout=60)
    created = [s for s in _api(page, "/api/sessions") if s["id"] not in before]
    assert len(created) == 1
    new = created[0]
    assert (new["name"], new["robot"], new["task_frames"]) == (
        "from the form",
        "panda",
        ["world", "hand"],
    )
    (var,) = new["context_schema"]
    assert (var["name"], var["kind"], var["unit"], var["low"], var["high"]) == (
        "height",
        "real",
        "m",
        0.5,
        0.9,
    )
    studio = _api(page, "/api/studio")
    assert studio["active_session"]["id"] == new["id"]
    assert studio["robot"] == "panda"
    assert page.locator("#session-pick").input_value() == new["id"]
    assert page.locator("#session").inner_text() == "from the form · panda"
    page.screenshot(path=OUT / "session-created.png")

    page.fill("#rename-name", "renamed in the page")
    page.click("#rename-session")
    wait_for(lambda: "renamed in the page (panda)" in _options(page), timeout=10)
    assert _api(page, f"/api/sessions/{new['id']}")["name"] == "renamed in the page"
    assert page.locator("#session").inner_text() == "renamed in the page · panda"

    dialogs = []

    def accept(dialog):
        dialogs.append(dialog.message)
        dialog.accept()

    page.once("dialog", accept)
    page.click("#delete-session")
    wait_for(lambda: "deleted" in page.locator("#session-result").inner_text(), timeout=30)
    assert len(dialogs) == 1 and "renamed in the page" in dialogs[0]
    assert {s["id"] for s in _api(page, "/api/sessions")} == before
    # the picker is reloaded after the message is shown
    wait_for(lambda: not any("renamed in the page" in t for t in _options(page)), timeout=10)
    page.screenshot(path=OUT / "session-deleted.png")


def test_controller_spec_editor_applies_a_weight_and_names_a_bad_field(page, served):
    page.locator("#spec-editor").evaluate("d => { d.open = true; }")
    box = page.locator("#spec-text")
    wait_for(lambda: "tasks" in box.input_value(), timeout=30)
    spec = yaml.safe_load(box.input_value())
    old = spec["tasks"][0]["weights"]
    new_weight = 0.37
    spec["tasks"][0]["weights"] = new_weight
    box.fill(yaml.safe_dump(spec, sort_keys=False))
    page.click("#spec-apply")
    result = page.locator("#spec-result")
    wait_for(lambda: result.inner_text() in ("applied",) or "refused" in result.inner_text(), 60)
    assert result.inner_text() == "applied", result.inner_text()
    live = _api(page, "/api/controller/spec")["spec"]
    assert np.allclose(live["tasks"][0]["weights"], new_weight)
    assert not np.allclose(old, new_weight)
    page.screenshot(path=OUT / "spec-applied.png")

    # a weight list of the wrong length is refused with the field named; nothing changes
    spec["tasks"][0]["weights"] = [1.0, 2.0]
    box.fill(yaml.safe_dump(spec, sort_keys=False))
    page.click("#spec-apply")
    wait_for(lambda: "refused" in result.inner_text(), timeout=30)
    assert "tasks[0].weights" in result.inner_text()
    assert _api(page, "/api/controller/spec")["spec"] == live
    page.screenshot(path=OUT / "spec-refused.png")
