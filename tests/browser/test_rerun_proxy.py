"""A studio that requires a token: the rerun viewer and the recordings it opens go
through the studio; the hub's own port serves only the viewer's files."""

import threading
import time
import urllib.parse

import httpx
import numpy as np
import pytest
import rerun as rr
from browser_helpers import ARGS, CHROMIUM, OUT, ServedStudio, wait_for
from playwright.sync_api import sync_playwright

from server.rerun_proxy import MANIFEST_PATH, recording_path

TOKEN = "rerun-token-for-the-test"


class _RunningJob:
    """A job row in the running state whose recording grows while the test looks."""

    def __init__(self, store):
        self.store = store
        self.job = store.create_job("fit", {})
        store.update_job(self.job.id, state="running")
        path = store.job_recording_path(self.job)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream("wbc-studio", recording_id=self.job.id)
        self.rec.set_sinks(rr.FileSink(str(path)))
        self.rec.send_recording_name(f"fit · browser test · {self.job.id}")
        self.steps = 0

    def log(self, n: int) -> None:
        for k in range(self.steps, self.steps + n):
            self.rec.set_time("step", sequence=k)
            self.rec.log("proxy/score", rr.Scalars(np.cos(0.05 * k)))
        self.steps += n
        self.rec.flush()

    def finish(self) -> None:
        self.rec.disconnect()
        self.store.update_job(self.job.id, state="succeeded")


@pytest.mark.timeout(600)
def test_rerun_viewer_and_recordings_through_the_token_checked_proxy(tmp_path):
    with ServedStudio(tmp_path, token=TOKEN, seed_examples=False, rerun=True) as served:
        studio = served.studio
        hub = studio.hub
        assert hub.running and hub.host == "127.0.0.1"
        stats = served.app.state.rerun_proxy
        job = _RunningJob(studio.store)
        job.log(100)
        # without the token: the viewer's page, its wasm and the recording are refused
        for path in ["rerun/", "rerun/re_viewer_bg.wasm", recording_path(job.job.id)[1:]]:
            r = httpx.get(served.url + path)
            assert r.status_code == 401 and "token" in r.json()["detail"], (path, r.status_code)
        assert (stats.viewer_requests, stats.streams_opened) == (0, 0)
        # with it, the API names the proxied viewer opening the job's recording
        api = httpx.get(served.url + "api/studio", headers={"authorization": f"Bearer {TOKEN}"})
        rerun_url = api.json()["rerun_url"]
        rrd = f"http://127.0.0.1:{served.port}{recording_path(job.job.id)}"
        assert rerun_url == (
            "/rerun/?url=" + urllib.parse.quote(rrd, safe="") + "&hide_welcome_screen"
            "&manifest_url=" + urllib.parse.quote(MANIFEST_PATH)
        )
        OUT.mkdir(parents=True, exist_ok=True)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
            stranger = browser.new_page()
            refused = stranger.goto(served.url + "rerun/?url=" + urllib.parse.quote(rrd))
            assert refused.status == 401
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            page.goto(served.url + f"?token={TOKEN}")
            src = wait_for(lambda: page.locator("#rerun").get_attribute("src"), timeout=60)
            assert src == rerun_url
            # the viewer's page, script and wasm came through the proxy, then the recording
            wait_for(lambda: stats.streams_opened >= 1, timeout=400, step=0.2)
            assert stats.viewer_requests >= 3
            wait_for(lambda: stats.bytes_streamed > 0, timeout=120, step=0.2)
            before = stats.bytes_streamed
            # the running job logs more: the open stream follows the file
            stop = threading.Event()

            def keep_logging():
                while not stop.is_set():
                    job.log(20)
                    time.sleep(0.5)

            writer = threading.Thread(target=keep_logging)
            writer.start()
            try:
                wait_for(lambda: stats.bytes_streamed > before, timeout=120, step=0.2)
                time.sleep(3.0)  # let the viewer draw what arrived before the screenshot
                page.screenshot(path=OUT / "rerun-proxy.png")
            finally:
                stop.set()
                writer.join()
            opened = stats.streams_opened
            job.finish()
            size = studio.store.job_recording_path(job.job).stat().st_size
            # the stream sends the file to its end, then stops
            wait_for(lambda: stats.bytes_streamed == size * opened, timeout=60, step=0.2)
            browser.close()
        assert stats.bytes_streamed > before
