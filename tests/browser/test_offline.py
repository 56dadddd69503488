"""Offline: a whole browser journey asks nothing of any host but the studio's.

The journey opens the landing page (3D scene, rerun pane, job list), waits for the
scene and the rerun viewer (page, script, wasm), presses Reproduce, and opens the API docs
(Swagger UI). Every request of every frame, and every websocket, is recorded; all
go to the studio's host (127.0.0.1: its HTTP port and viser's).
"""

import urllib.parse

import httpx
import pytest
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, wait_for
from playwright.sync_api import sync_playwright

#: schemes that never leave the browser
LOCAL_SCHEMES = {"data", "blob", "about", "chrome-extension"}


@pytest.mark.timeout(600)
def test_a_whole_journey_requests_only_the_studio(tmp_path):
    with ServedStudio(tmp_path, rerun=True) as served:
        studio = served.studio
        # the docs' assets are the studio's own files
        for path, kind in [
            ("docs-assets/swagger-ui-bundle.js", "javascript"),
            ("docs-assets/swagger-ui.css", "css"),
        ]:
            r = httpx.get(served.url + path)
            assert r.status_code == 200 and kind in r.headers["content-type"], path
            assert len(r.content) > 10_000, path
        assert httpx.get(served.url + "docs-assets/..%2Fcore.py").status_code == 404
        html = httpx.get(served.url + "docs").text
        assert "cdn.jsdelivr.net" not in html and "/docs-assets/swagger-ui-bundle.js" in html
        assert httpx.get(served.url + "redoc").status_code == 404  # its bundle calls a CDN
        OUT.mkdir(parents=True, exist_ok=True)
        urls: list[str] = []
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            context = browser.new_context(viewport={"width": 1200, "height": 800})
            context.on("request", lambda req: urls.append(req.url))
            page = context.new_page()
            page.on("websocket", lambda ws: urls.append(ws.url))
            page.goto(served.url)
            wait_for(lambda: studio.viser_server.get_clients(), timeout=90)
            scene = page.frame_locator("#scene")
            scene.get_by_role("button", name="Record", exact=True).wait_for(timeout=60_000)
            assert studio.hub is not None and studio.hub.running, studio.hub.error
            wait_for(lambda: page.locator("#rerun").get_attribute("src"), timeout=60)
            stats = served.app.state.rerun_proxy
            wait_for(lambda: stats.viewer_requests >= 3, timeout=300, step=0.2)
            scene.get_by_role("button", name="Reproduce", exact=True).click()
            wait_for(lambda: studio.last_reproduction is not None, timeout=60)
            page.wait_for_timeout(1000)
            page.screenshot(path=OUT / "offline-journey.png")
            docs = context.new_page()
            docs.goto(served.url + "docs")
            docs.locator(".swagger-ui .info").wait_for(timeout=60_000)
            docs.screenshot(path=OUT / "offline-docs.png")
            browser.close()
        assert len(urls) > 20
        foreign = []
        for url in urls:
            parts = urllib.parse.urlsplit(url)
            if parts.scheme in LOCAL_SCHEMES:
                continue
            if parts.hostname != "127.0.0.1":
                foreign.append(url)
        assert not foreign, foreign
