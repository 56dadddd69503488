import pytest
from session_helpers import FRAMES, SCHEMA

from sessions import SessionStore


@pytest.fixture
def store(tmp_path):
    with SessionStore(tmp_path / "data") as s:
        yield s


@pytest.fixture
def session(store):
    return store.create_session("rotate", "dual_panda", FRAMES, SCHEMA)
