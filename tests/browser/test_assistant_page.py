"""The assistant panel in chromium: heat map, suggestions, Record this, live identification."""

import pytest
from browser_helpers import OUT, open_page, wait_for, wait_for_scene


@pytest.fixture(scope="module")
def page(served):
    with open_page(served.url) as page:
        wait_for_scene(page, served)
        yield page


def test_heat_map_and_suggestions_after_a_fit(page, served):
    studio = served.studio
    sid = studio.active_session_id
    demos = studio.store.list_demonstrations(sid)
    two = [
        d.id for d in demos if d.context["width"] in (0.3, 0.5) and d.context["direction"] == "cw"
    ]
    job = studio.services.fit.submit(sid, {"demonstrations": two, "n_samples": 30})
    done = ("succeeded", "failed", "cancelled")
    wait_for(lambda: studio.store.get_job(job.id).state in done, timeout=600, step=0.5)
    assert studio.store.get_job(job.id).state == "succeeded", studio.store.get_job(job.id).error
    model = studio.store.list_models(sid)[-1]
    panel = studio.scene.assistant
    wait_for(lambda: panel._state is not None and panel._state[1] == model.id, timeout=60)
    frame = page.frame_locator("#scene")
    frame.get_by_text(f"model {model.id}").wait_for(timeout=30000)
    buttons = frame.get_by_role("button", name="Record this")
    wait_for(lambda: buttons.count() == 5, timeout=30)
    # The heat map: one row per (direction, arms), one column per width, σ in cm.
    assert panel.heat.shape == (6, 11)
    imgs = frame.locator("img")
    boxes = [imgs.nth(i).bounding_box() for i in range(imgs.count())]
    widest = max((b for b in boxes if b), key=lambda b: b["width"])
    # the heat map fills the panel's width; its aspect is the grid's (6 rows, 11 columns)
    assert widest["width"] > 150
    assert widest["height"] / widest["width"] == pytest.approx(6 / 11, rel=0.1)
    # The most uncertain context is listed first, and it is not one the model has seen.
    first = panel.suggestions[0]
    assert first.variance == pytest.approx(panel._umap.variance.max())
    assert first.context not in [
        {"width": 0.3, "direction": "cw", "arms": "both"},
        {"width": 0.5, "direction": "cw", "arms": "both"},
    ]
    # The comparison lists the new model with its held-out score.
    frame.get_by_text(f"{model.id} gmr:").wait_for(timeout=10000)
    page.screenshot(path=OUT / "assistant_suggestions.png")


def test_record_this_fills_the_record_form(page, served):
    studio = served.studio
    panel = studio.scene.assistant
    frame = page.frame_locator("#scene")
    target = panel.suggestions[1].context
    frame.get_by_role("button", name="Record this").nth(1).click()
    wait_for(lambda: studio.scene.context() == {**target, "width": round(target["width"], 2)})
    page.screenshot(path=OUT / "assistant_record_this.png")


def test_live_identification_updates_while_recording(page, served):
    studio = served.studio
    panel = studio.scene.assistant
    frame = page.frame_locator("#scene")
    frame.get_by_role("button", name="Record", exact=True).click()
    try:
        wait_for(lambda: studio.recording is not None)
        text = frame.get_by_text("identified (")
        text.wait_for(timeout=30000)
        count = panel.n_identified
        # The identification follows the recording: it is recomputed as samples come in.
        wait_for(lambda: panel.n_identified >= count + 3, timeout=30)
        ident = panel.identification
        assert ident is not None and abs(sum(ident.posterior.values()) - 1.0) < 1e-9
        # The form holds the identified context.
        ctx = studio.scene.context()
        assert ctx["direction"] == ident.context["direction"]
        assert ctx["arms"] == ident.context["arms"]
        page.screenshot(path=OUT / "assistant_identification.png")
    finally:
        studio.services.recording.cancel()
    frame.get_by_text("identification: not recording").wait_for(timeout=10000)
