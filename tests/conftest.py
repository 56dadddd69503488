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


_BROWSER = Path(__file__).parent / "browser"


def pytest_collection_modifyitems(config, items):
    """Mark every test under tests/browser ``browser`` (they need /usr/bin/chromium)."""
    for item in items:
        if _BROWSER in Path(str(item.path)).parents:
            item.add_marker(pytest.mark.browser)
