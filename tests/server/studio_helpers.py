"""Shared helpers of the server tests."""

import json
from contextlib import contextmanager

import numpy as np
import pytest
import viser
from fastapi.testclient import TestClient

from server.app import create_app
from server.config import StudioConfig
from server.jobs import JobKind
from server.rerun_hub import free_port
from web.scene import TeachingScene

FRAMES = ["world", "left_hand", "right_hand"]
SCHEMA = [
    {"name": "width", "kind": "real", "unit": "m", "low": 0.3, "high": 0.5},
    {"name": "direction", "kind": "categorical", "categories": ["clockwise", "anticlockwise"]},
]
TEST_KINDS = {
    "count": JobKind("job_bodies:count"),
    "forever": JobKind("job_bodies:forever"),
    "deaf": JobKind("job_bodies:deaf"),
    "boom": JobKind("job_bodies:boom"),
    "logs": JobKind("job_bodies:logs"),
}


def demo_json(n=30, nq=18, seed=0, pairs=3, root="world"):
    rng = np.random.default_rng(seed)
    names = [f"{root}~left_hand", f"{root}~right_hand", "left_hand~right_hand"][:pairs]
    return {
        "t": np.linspace(0, 1, n).tolist(),
        "q": rng.normal(size=(n, nq)).tolist(),
        "qd": rng.normal(size=(n, nq)).tolist(),
        "pairs": names,
        "poses": rng.normal(size=(n, len(names), 6)).tolist(),
        "twists": rng.normal(size=(n, len(names), 6)).tolist(),
    }


def sse_events(client, path, timeout=60.0):
    """Read server-sent events until the stream ends; return the job objects."""
    jobs = []
    with client.stream("GET", path, timeout=timeout) as r:
        assert r.status_code == 200
        assert r.headers["content-type"].startswith("text/event-stream")
        event = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "job":
                jobs.append(json.loads(line[6:]))
    return jobs


def client_fixture(job_kinds=None, **config):
    """A module-scoped ``client`` fixture: a TestClient of a studio in its own data folder.

    Args:
        job_kinds: the job kinds of :func:`server.app.create_app` (None: the studio's own).
        **config: :class:`server.config.StudioConfig` fields; viser and rerun are off
            unless given.
    """

    @pytest.fixture(scope="module")
    def client(tmp_path_factory):
        fields = {"viser": False, "rerun": False} | config
        studio_config = StudioConfig(data_dir=tmp_path_factory.mktemp("data"), **fields)
        with TestClient(create_app(studio_config, job_kinds=job_kinds)) as c:
            yield c

    return client


@contextmanager
def studio_with_scene(data_dir, seed_examples: bool):
    """``(studio, client)``: a studio (no rerun) whose viser scene is built, not served."""
    config = StudioConfig(data_dir=data_dir, viser=False, rerun=False, seed_examples=seed_examples)
    app = create_app(config)
    with TestClient(app) as client:
        studio = app.state.studio
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
        studio.scene = TeachingScene(server, studio.services)
        studio.scene._build_robot()
        studio.scene._build_gui()
        try:
            yield studio, client
        finally:
            studio.scene = None
            server.stop()
