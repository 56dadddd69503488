"""A studio that requires a token: the page and the proxied scene socket need it."""

import httpx
import pytest
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, wait_for
from playwright.sync_api import sync_playwright
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

TOKEN = "s3cret-token-for-the-test"


@pytest.mark.timeout(300)
def test_scene_through_the_token_checked_proxy(tmp_path):
    with ServedStudio(tmp_path, token=TOKEN, seed_examples=False) as served:
        studio = served.studio
        assert httpx.get(served.url).status_code == 401
        assert httpx.get(served.url + "viser/").status_code == 401
        assert studio.viser_server.get_host() == "127.0.0.1"
        with pytest.raises((InvalidStatus, OSError)):
            with connect(f"ws://127.0.0.1:{served.port}/viser") as ws:
                ws.recv(timeout=5)
        assert studio.viser_server.get_clients() == {}
        OUT.mkdir(parents=True, exist_ok=True)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            page.goto(served.url + f"?token={TOKEN}")
            src = wait_for(lambda: page.locator("#scene").get_attribute("src"), timeout=30)
            assert src.endswith("/viser/")
            wait_for(lambda: studio.viser_server.get_clients(), timeout=90)
            page.frame_locator("#scene").get_by_text("Take control").wait_for()
            page.screenshot(path=OUT / "token-proxy.png")
            browser.close()
