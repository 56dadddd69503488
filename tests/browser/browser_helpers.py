"""A studio served on real ports in a thread, and Debian's chromium driven by Playwright."""

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import uvicorn
from playwright.sync_api import Page, sync_playwright

from server.app import create_app
from server.config import StudioConfig
from server.rerun_hub import free_port

CHROMIUM = "/usr/bin/chromium"
OUT = Path(__file__).resolve().parents[2] / "test-output" / "browser"
ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


class ServedStudio:
    """uvicorn running the studio app on a free port, in this process."""

    def __init__(self, data_dir, **config):
        self.port = free_port()
        config.setdefault("rerun", False)
        self.config = StudioConfig(
            data_dir=data_dir, port=self.port, viser_port=free_port(), **config
        )
        self.app = create_app(self.config)
        self.server = uvicorn.Server(
            uvicorn.Config(self.app, host="127.0.0.1", port=self.port, log_level="warning")
        )
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    @property
    def studio(self):
        return self.app.state.studio

    def __enter__(self):
        self.thread.start()
        deadline = time.monotonic() + 120
        while not self.server.started:
            assert time.monotonic() < deadline, "server did not start"
            time.sleep(0.05)
        return self

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(30)


@contextmanager
def open_page(url: str, width: int = 1100, height: int = 900) -> Iterator[Page]:
    """A page of Debian's headless chromium at ``url``; the browser closes on exit.

    ``OUT`` (the screenshots' folder) exists once the page is open.
    """
    OUT.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url)
            yield page
        finally:
            browser.close()


def wait_for_scene(page: Page, served: ServedStudio, timeout: float = 120.0) -> None:
    """Wait until the page's 3D scene is connected to viser and shows its Record button."""
    wait_for(lambda: served.studio.viser_server.get_clients(), timeout=timeout)
    record = page.frame_locator("#scene").get_by_role("button", name="Record", exact=True)
    record.wait_for(timeout=timeout * 1000)


def add_real_variable(page: Page, name: str, unit: str, low: str, high: str):
    """Add a real context variable to the page's new-session form; returns its row."""
    page.click("#add-variable")
    row = page.locator("#schema-rows .var-row").last
    row.locator(".var-name").fill(name)
    row.locator(".var-unit").fill(unit)
    row.locator(".var-low").fill(low)
    row.locator(".var-high").fill(high)
    return row


def wait_for(predicate, timeout=30.0, step=0.05):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(step)


def project(camera, point, box):
    """Pixel of a world point in the viser canvas (three.js perspective camera, +z up)."""
    c, look = np.asarray(camera.position), np.asarray(camera.look_at)
    f = (look - c) / np.linalg.norm(look - c)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    up = np.cross(r, f)
    d = np.asarray(point) - c
    z, t = d @ f, np.tan(camera.fov / 2)
    nx, ny = (d @ r) / (z * t * camera.aspect), (d @ up) / (z * t)
    return np.array(
        [box["x"] + (nx + 1) / 2 * box["width"], box["y"] + (1 - ny) / 2 * box["height"]]
    )


def write_metrics(name: str, values: dict) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "metrics.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[name] = values
    path.write_text(json.dumps(data, indent=2))
