"""The page's curation (delete → undo, trim), session export → import, the rerun
full-size link and a tooltip on every control, in Debian's chromium."""

import hashlib
from urllib.parse import urlparse

import numpy as np
import pytest
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, wait_for
from playwright.sync_api import sync_playwright

from sessions import read_parquet


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    with ServedStudio(tmp_path_factory.mktemp("data")) as s:
        yield s


@pytest.fixture(scope="module")
def browser_context(served):
    OUT.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        context = browser.new_context(viewport={"width": 1200, "height": 1000})
        yield context
        browser.close()


@pytest.fixture(scope="module")
def page(browser_context, served):
    """The page without its 3D scene: rendering it in software would starve these tests."""
    page = browser_context.new_page()
    page.set_default_timeout(90_000)

    def scene_request(url: str) -> bool:
        u = urlparse(url)
        return u.path.startswith("/viser") or u.port == served.config.viser_port

    page.route(scene_request, lambda route: route.abort())
    page.goto(served.url)
    wait_for(lambda: page.locator("#curate-pick option").count() > 0, timeout=90)
    return page


@pytest.fixture(scope="module")
def scene_page(browser_context, served):
    """The page with its 3D scene."""
    page = browser_context.new_page()
    page.set_default_timeout(120_000)
    page.goto(served.url)
    frame = page.frame_locator("#scene")
    frame.get_by_role("button", name="Take control").wait_for(timeout=120_000)
    yield page
    page.close()


def _api(page, path):
    r = page.request.get(page.url.rstrip("/") + path)
    assert r.ok, (path, r.status)
    return r


def _sid(served):
    return served.studio.active_session_id


def _demos(page, sid):
    return _api(page, f"/api/sessions/{sid}/demonstrations").json()


def _trash(page, sid):
    return _api(page, f"/api/sessions/{sid}/demonstrations/trash").json()


def _sha(page, sid, did):
    r = _api(page, f"/api/sessions/{sid}/demonstrations/{did}?format=parquet")
    return hashlib.sha256(r.body()).hexdigest()


def _shot(page, name):
    page.locator("#curation").scroll_into_view_if_needed()
    page.screenshot(path=OUT / name)


def test_delete_asks_then_undo_restores_identical_bytes(page, served):
    sid = _sid(served)
    before = _demos(page, sid)
    victim = before[1]
    digest = _sha(page, sid, victim["id"])
    page.select_option("#curate-pick", victim["id"])
    # dismissed: nothing changes
    page.once("dialog", lambda d: d.dismiss())
    page.click("#demo-delete")
    page.wait_for_timeout(300)
    assert [d["id"] for d in _demos(page, sid)] == [d["id"] for d in before]
    # confirmed: to the trash, listed there, Undo offered
    messages = []
    page.once("dialog", lambda d: (messages.append(d.message), d.accept()))
    page.click("#demo-delete")
    wait_for(lambda: victim["id"] not in [d["id"] for d in _demos(page, sid)], timeout=20)
    assert victim["label"] in messages[0] and "trash" in messages[0]
    assert [t["id"] for t in _trash(page, sid)] == [victim["id"]]
    wait_for(lambda: page.locator("#trash-count").inner_text() == "1", timeout=10)
    page.locator("#trash").evaluate("d => { d.open = true; }")
    wait_for(lambda: page.locator("#trash-list tr.trashed").count() == 1, timeout=10)
    assert page.locator("#demo-undo").is_visible()
    assert victim["id"] not in page.locator("#curate-pick option").evaluate_all(
        "os => os.map(o => o.value)"
    )
    _shot(page, "curation-deleted.png")
    page.click("#demo-undo")
    wait_for(lambda: victim["id"] in [d["id"] for d in _demos(page, sid)], timeout=20)
    assert [d["id"] for d in _demos(page, sid)] == [d["id"] for d in before]
    assert _sha(page, sid, victim["id"]) == digest == victim["sha256"]
    assert _trash(page, sid) == []
    wait_for(lambda: page.locator("#trash-count").inner_text() == "0", timeout=10)
    assert not page.locator("#demo-undo").is_visible()
    assert "restored" in page.locator("#curate-result").inner_text()


def test_trim_with_auto_and_a_handle_then_undo(page, served):
    sid = _sid(served)
    listed = _demos(page, sid)
    demo = listed[3]
    page.select_option("#curate-pick", demo["id"])
    suggested = _api(page, f"/api/sessions/{sid}/demonstrations/{demo['id']}/trim").json()
    wait_for(lambda: "idle trim" in page.locator("#trim-info").inner_text(), timeout=10)
    page.click("#trim-auto")
    assert float(page.input_value("#trim-start-s")) == pytest.approx(suggested["start"], abs=1e-3)
    assert float(page.input_value("#trim-end-s")) == pytest.approx(suggested["end"], abs=1e-3)
    # move the start handle later than the idle trim, by typing it
    start = round(suggested["start"] + 0.25 * (suggested["end"] - suggested["start"]), 3)
    page.fill("#trim-start-s", str(start))
    end = float(page.input_value("#trim-end-s"))
    assert float(page.input_value("#trim-start")) == pytest.approx(start, abs=1e-3)
    arrays = read_parquet(
        _api(page, f"/api/sessions/{sid}/demonstrations/{demo['id']}?format=parquet").body()
    )
    rel = arrays.t - arrays.t[0]
    expected = int(np.sum((rel >= start - 1e-6) & (rel <= end + 1e-6)))
    page.click("#trim-apply")
    wait_for(lambda: "trimmed" in page.locator("#curate-result").inner_text(), timeout=20)
    demos = _demos(page, sid)
    assert demo["id"] not in [d["id"] for d in demos]
    (new,) = [d for d in demos if d["id"] not in {x["id"] for x in listed}]
    assert (new["label"], new["context"]) == (demo["label"], demo["context"])
    assert new["n_samples"] == expected < demo["n_samples"]
    assert f"{expected} of {demo['n_samples']}" in page.locator("#curate-result").inner_text()
    (item,) = _trash(page, sid)
    assert (item["id"], item["reason"], item["replaced_by"]) == (demo["id"], "trimmed", new["id"])
    _shot(page, "curation-trimmed.png")
    page.click("#demo-undo")
    wait_for(lambda: demo["id"] in [d["id"] for d in _demos(page, sid)], timeout=20)
    assert new["id"] not in [d["id"] for d in _demos(page, sid)]
    assert _sha(page, sid, demo["id"]) == demo["sha256"]
    assert [t["id"] for t in _trash(page, sid)] == [new["id"]]


def test_export_then_import_round_trip_in_the_page(page, served, tmp_path):
    sid = _sid(served)
    page.select_option("#session-pick", sid)
    with page.expect_download() as dl:
        page.click("#session-export")
    path = tmp_path / "exported.wbcs"
    dl.value.save_as(path)
    assert path.stat().st_size > 1000
    before = {s["id"] for s in _api(page, "/api/sessions").json()}
    page.set_input_files("#session-file", str(path))
    page.click("#session-import-go")
    result = page.locator("#session-io-result")
    wait_for(lambda: "imported" in result.inner_text() or "refused" in result.inner_text(), 90)
    assert "as a copy" in result.inner_text(), result.inner_text()  # the id was taken
    new_id = result.get_attribute("data-id")
    assert new_id not in before and new_id in {s["id"] for s in _api(page, "/api/sessions").json()}
    wait_for(lambda: new_id in page.locator("#session-pick").input_value(), timeout=10)
    # the same demonstrations: labels, contexts and file bytes (SHA-256)
    original = _demos(page, sid)
    copy = _demos(page, new_id)
    assert [(d["label"], d["context"], d["sha256"]) for d in copy] == [
        (d["label"], d["context"], d["sha256"]) for d in original
    ]
    page.locator("#session-io").scroll_into_view_if_needed()
    page.screenshot(path=OUT / "session-import-export.png")
    # a file that is not an archive is refused with a reason
    bad = tmp_path / "bad.wbcs"
    bad.write_bytes(b"not a zip")
    page.set_input_files("#session-file", str(bad))
    page.click("#session-import-go")
    wait_for(lambda: "refused" in result.inner_text(), timeout=30)
    assert {s["id"] for s in _api(page, "/api/sessions").json()} == before | {new_id}


def test_scene_delete_asks_in_a_modal_and_undo_restores(scene_page, page, served):
    sid = _sid(served)
    scene = served.studio.scene
    before, trash_before = _demos(page, sid), _trash(page, sid)
    victim = before[4]
    label = next(k for k, v in scene._demo_options.items() if v == victim["id"])
    scene._demo_pick.value = label  # the panel's picker, set from here
    frame = scene_page.frame_locator("#scene")
    frame.get_by_role("button", name="Delete", exact=True).click()
    frame.get_by_text("Delete demonstration?").wait_for()
    frame.get_by_role("button", name="Cancel").click()
    scene_page.wait_for_timeout(500)
    assert [d["id"] for d in _demos(page, sid)] == [d["id"] for d in before]
    frame.get_by_role("button", name="Delete", exact=True).click()
    frame.get_by_role("button", name="Move to the trash").click()
    wait_for(lambda: victim["id"] not in [d["id"] for d in _demos(page, sid)], timeout=30)
    assert _trash(page, sid)[0]["id"] == victim["id"]  # the most recently trashed first
    scene_page.locator("#scene").screenshot(path=OUT / "scene-deleted.png", timeout=120_000)
    frame.get_by_role("button", name="Undo delete").click()
    wait_for(lambda: victim["id"] in [d["id"] for d in _demos(page, sid)], timeout=30)
    assert _sha(page, sid, victim["id"]) == victim["sha256"]
    assert _trash(page, sid) == trash_before


def test_scene_draws_demo_paths_and_the_reproduction_against_its_nearest(scene_page, page, served):
    sid = _sid(served)
    scene = served.studio.scene
    demos = _demos(page, sid)
    wait_for(lambda: list(scene._path_boxes) == [d["id"] for d in demos], timeout=20)
    for d in demos[:2]:
        assert scene.show_demo_path(d["id"]) == 2
    model = _api(page, f"/api/sessions/{sid}/models").json()[-1]
    context = {"width": 0.42, "direction": "cw", "arms": "both"}
    r = page.request.post(
        page.url.rstrip("/") + f"/api/sessions/{sid}/reproduce",
        data={"model_id": model["id"], "context": context, "execute": False},
        headers={"X-WBC-Studio": "1"},
    )
    assert r.ok, r.text()
    near = page.request.post(
        page.url.rstrip("/") + f"/api/sessions/{sid}/demonstrations/nearest",
        data={"context": context, "k": 2},
        headers={"X-WBC-Studio": "1"},
    ).json()
    assert scene.nearest_drawn == [n["demonstration"]["id"] for n in near]
    # named as the picker names them (two takes of a context often share a label)
    names = {v: k for k, v in scene._demo_options.items()}
    status = scene._curation_status.content
    shown = [names[n["demonstration"]["id"]] for n in near]
    assert len(set(shown)) == 2 and all(f"{s}, distance" in status for s in shown), status
    assert sorted(scene.shown_demo_paths()) == sorted(d["id"] for d in demos[:2])
    scene_page.wait_for_timeout(1500)  # the browser draws the new lines
    scene_page.locator("#scene").screenshot(
        path=OUT / "scene-demo-paths-nearest.png", timeout=120_000
    )
    for d in demos[:2]:
        scene.show_demo_path(d["id"], False)


def test_rerun_full_size_link_opens_the_proxied_viewer(browser_context, tmp_path):
    # a studio of its own with the rerun hub (the module's page runs without its viewer)
    with ServedStudio(tmp_path, rerun=True, seed_examples=False) as served:
        page = browser_context.new_page()
        page.goto(served.url)
        link = page.locator("#rerun-full")
        wait_for(lambda: (link.get_attribute("href") or "").startswith("/rerun/"), timeout=60)
        assert link.get_attribute("target") == "_blank" and link.is_visible()
        assert link.get_attribute("href") == page.locator("#rerun").get_attribute("src")
        # the viewer renders in software here and keeps the page busy: the tab is opened
        # at the link's address rather than by a click that waits for the page to idle
        full = link.evaluate("a => a.href")
        page.close()
        tab = browser_context.new_page()
        response = tab.goto(full, wait_until="commit")
        url = urlparse(tab.url)
        assert response.ok and (url.hostname, url.port, url.path) == (
            "127.0.0.1",
            served.port,
            "/rerun/",
        )
        assert "url=" in url.query and "text/html" in response.headers["content-type"]
        tab.close()


def test_every_control_has_a_tooltip(page):
    # open every collapsible part and add the dynamic rows, so every control exists
    page.evaluate("document.querySelectorAll('details').forEach(d => d.open = true)")
    # (script clicks: this test reads attributes, it does not need pointer actionability)
    page.evaluate("document.getElementById('add-variable').click()")
    page.wait_for_timeout(300)
    # the tooltip a browser shows on hover: the element's title, else its nearest
    # ancestor's (a field inside a titled <label>)
    controls = page.evaluate(
        """() => [...document.querySelectorAll('button, input, select, textarea, a[href]')]
        .map(e => ({tag: e.tagName, id: e.id, cls: e.className, text: (e.textContent ||
            e.placeholder || e.name || '').trim().slice(0, 30),
            title: ((e.closest('[title]') || {}).title || '').trim()}))"""
    )
    assert len(controls) >= 40
    missing = [c for c in controls if not c["title"]]
    assert missing == [], missing
    page.screenshot(path=OUT / "tooltips-page.png", timeout=120_000)
