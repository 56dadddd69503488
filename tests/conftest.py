"""Suite-wide fixtures: catalog robots are loaded once per session (loading takes seconds)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# One mesh cache for the whole run, fresh per run, so no test reads a stale user cache.
os.environ.setdefault("WBC_STUDIO_CACHE", tempfile.mkdtemp(prefix="wbc-studio-cache-"))

import robots  # noqa: E402


@pytest.fixture(scope="session")
def robot_cache():
    """Return a loader that loads each catalog robot once per test session."""
    cache: dict[str, robots.Robot] = {}

    def get(name: str) -> robots.Robot:
        if name not in cache:
            cache[name] = robots.load(name)
        return cache[name]

    return get


@pytest.fixture(scope="session")
def panda(robot_cache):
    return robot_cache("panda")


@pytest.fixture(scope="session")
def dual_panda(robot_cache):
    return robot_cache("dual_panda")


@pytest.fixture(scope="session")
def g1(robot_cache):
    return robot_cache("g1")


def _as_the_studio_page(init):
    """Make ``TestClient`` talk like the studio's own page on a loopback bind.

    The security middleware (server/security.py) answers only Host names of the bound
    address or loopback and needs the client header on state changes; the page sends
    both. Tests that check the refusals drop the header or set other values per
    request.
    """

    def wrapped(self, app, base_url="http://127.0.0.1", *args, headers=None, **kwargs):
        from server.security import CLIENT_HEADER

        init(self, app, base_url, *args, headers={CLIENT_HEADER: "1", **(headers or {})}, **kwargs)

    return wrapped


from starlette.testclient import TestClient  # noqa: E402

if not getattr(TestClient.__init__, "_studio_page", False):
    TestClient.__init__ = _as_the_studio_page(TestClient.__init__)
    TestClient.__init__._studio_page = True


_BROWSER = Path(__file__).parent / "browser"


def pytest_collection_modifyitems(config, items):
    """Mark every test under tests/browser ``browser`` (they need /usr/bin/chromium)."""
    for item in items:
        if _BROWSER in Path(str(item.path)).parents:
            item.add_marker(pytest.mark.browser)
