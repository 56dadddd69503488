"""Fixtures of the browser tests (helpers in :mod:`browser_helpers`)."""

import pytest
from browser_helpers import ServedStudio


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A studio with the example sessions, served on free ports for the module's tests.

    A module that needs other settings defines its own ``served`` (e.g.
    ``ServedStudio(tmp_path_factory.mktemp("data"), seed_examples=False)``).
    """
    with ServedStudio(tmp_path_factory.mktemp("data")) as s:
        yield s
