"""Fixtures of the server tests: a studio's API client, and a studio with its 3D scene."""

import pytest
from studio_helpers import client_fixture, studio_with_scene

#: a studio without viser, rerun or example sessions (a module overrides it with its own)
client = client_fixture(seed_examples=False)


@pytest.fixture
def studio_and_client(tmp_path):
    """``(studio, client)`` of an empty studio whose scene is built."""
    with studio_with_scene(tmp_path, seed_examples=False) as both:
        yield both


@pytest.fixture
def seeded_studio_and_client(tmp_path):
    """``(studio, client)`` of a studio seeded with the example sessions, its scene built."""
    with studio_with_scene(tmp_path, seed_examples=True) as both:
        yield both
