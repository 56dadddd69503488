"""A studio that requires a token: the rerun viewer and its stream go through the studio."""

import time
import urllib.parse

import httpx
import numpy as np
import pytest
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, wait_for
from playwright.sync_api import sync_playwright

from server.rerun_proxy import MANIFEST_PATH, MESSAGE_SERVICE

TOKEN = "rerun-token-for-the-test"


def _log_scalars(url: str, n: int) -> None:
    import rerun as rr

    rec = rr.RecordingStream("wbc-studio", recording_id="proxy-test")
    rec.set_sinks(rr.GrpcSink(url))
    for k in range(n):
        rec.set_time("step", sequence=k)
        rec.log("proxy/score", rr.Scalars(np.cos(0.1 * k)))
    rec.flush()


@pytest.mark.timeout(600)
def test_rerun_viewer_through_the_token_checked_proxy(tmp_path):
    with ServedStudio(tmp_path, token=TOKEN, seed_examples=False, rerun=True) as served:
        studio = served.studio
        hub = studio.hub
        assert hub.running and hub.host == "127.0.0.1"
        stats = served.app.state.rerun_proxy
        # without the token: the viewer's page, its wasm and the gRPC-web stream are refused
        for method, path in [
            ("GET", "rerun/"),
            ("GET", "rerun/re_viewer_bg.wasm"),
            ("POST", f"{MESSAGE_SERVICE}/ReadMessages"),
        ]:
            r = httpx.request(method, served.url + path)
            assert r.status_code == 401 and "token" in r.json()["detail"], (path, r.status_code)
        assert (stats.viewer_requests, stats.streams_opened) == (0, 0)
        # with it, the API names the proxied viewer on the studio's own origin
        api = httpx.get(served.url + "api/studio", headers={"authorization": f"Bearer {TOKEN}"})
        rerun_url = api.json()["rerun_url"]
        grpc = f"rerun+http://127.0.0.1:{served.port}/proxy"
        assert rerun_url == (
            "/rerun/?url=" + urllib.parse.quote(grpc) + "&hide_welcome_screen"
            "&manifest_url=" + urllib.parse.quote(MANIFEST_PATH)
        )
        OUT.mkdir(parents=True, exist_ok=True)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            stranger = browser.new_page()
            refused = stranger.goto(served.url + "rerun/?url=" + urllib.parse.quote(grpc))
            assert refused.status == 401
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            page.goto(served.url + f"?token={TOKEN}")
            src = wait_for(lambda: page.locator("#rerun").get_attribute("src"), timeout=60)
            assert src == rerun_url
            # the viewer's page, script and wasm came through the proxy, then its stream
            wait_for(lambda: stats.streams_opened >= 1, timeout=400, step=0.2)
            assert stats.viewer_requests >= 3
            before = stats.bytes_streamed
            _log_scalars(hub.grpc_url, 200)
            wait_for(lambda: stats.bytes_streamed > before, timeout=120, step=0.2)
            time.sleep(1.0)  # let the viewer draw what arrived before the screenshot
            page.screenshot(path=OUT / "rerun-proxy.png")
            browser.close()
        assert stats.bytes_streamed > before
