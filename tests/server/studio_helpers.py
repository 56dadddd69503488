"""Shared helpers of the server tests."""

import hashlib
import json
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import viser
from fastapi.testclient import TestClient

from server.app import create_app
from server.config import StudioConfig
from server.jobs import JobKind
from server.rerun_hub import free_port
from server.studio import Studio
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


def create_session(client, name: str) -> str:
    """Create a dual_panda session of ``FRAMES`` and ``SCHEMA`` through the API; its id."""
    body = {"name": name, "robot": "dual_panda", "task_frames": FRAMES, "context_schema": SCHEMA}
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 201, r.text
    return r.json()["id"]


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


def stored_files(client) -> dict[str, str]:
    """SHA-256 of every file in the studio's data folder but its SQLite files, by path."""
    data_dir = client.app.state.studio.store.data_dir
    return {
        str(p.relative_to(data_dir)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(data_dir.rglob("*"))
        if p.is_file() and ".sqlite" not in p.name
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


def demo_ids(client, sid: str, direction: str, widths) -> list[str]:
    """Ids of session ``sid``'s demonstrations turning ``direction`` at one of ``widths`` (m)."""
    demos = client.get(f"/api/sessions/{sid}/demonstrations").json()
    return [
        d["id"]
        for d in demos
        if d["context"]["direction"] == direction and d["context"]["width"] in widths
    ]


def import_archive(client, archive: Path) -> dict:
    """Import a session archive (``.wbcs``) through the API; the new session."""
    r = client.post(
        "/api/sessions/import",
        files={"file": (archive.name, archive.read_bytes(), "application/octet-stream")},
    )
    assert r.status_code == 201, r.text
    return r.json()


def fit_model(client, sid: str, body: dict, timeout: float = 300.0) -> str:
    """Fit a model of session ``sid`` (``POST …/models/fit``), wait for the job; its model id."""
    r = client.post(f"/api/sessions/{sid}/models/fit", json=body)
    assert r.status_code == 202, r.text
    events = sse_events(client, f"/api/jobs/{r.json()['id']}/events", timeout=timeout)
    assert events[-1]["state"] == "succeeded", events[-1]["error"]
    return events[-1]["result"]["model_id"]


def reproduce_from_prediction(client, sid: str, model_id: str, context: dict) -> dict:
    """``POST …/reproduce`` from the model's predicted start (not the robot's); the answer."""
    r = client.post(
        f"/api/sessions/{sid}/reproduce",
        json={"model_id": model_id, "context": context, "from_robot": False},
    )
    assert r.status_code == 200, r.text
    return r.json()


def wait_sim(client, seconds, limit=120.0):
    """Wait until the live loop has simulated ``seconds`` more (wall time only bounds it)."""
    t0 = client.get("/api/controller").json()["time"]
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        ctrl = client.get("/api/controller").json()
        if ctrl["time"] >= t0 + seconds:
            return ctrl
        time.sleep(0.05)
    raise AssertionError(f"the loop did not simulate {seconds} s within {limit} s")


def small_optimize_body(model_id: str) -> dict:
    """A ``POST …/optimize`` body for the Rotate Object example: f2, 6×3 CMA-ES, 40 steps."""
    return {
        "model_id": model_id,
        "context": {"width": 0.375, "direction": "cw", "arms": "both"},
        "cost": "f2",
        "popsize": 6,
        "generations": 3,
        "steps": 40,
        "n_basis": 4,
    }


def store_later_copy(studio, sid: str, model):
    """Store ``model``'s fitted file again in session ``sid``, a minute newer, and notify.

    Returns:
        The new model's record (same kind, hyper-parameters, metrics and demonstrations).
    """
    later = studio.store.add_model(
        sid,
        model.kind,
        studio.store.model_bytes(sid, model.id),
        hyperparameters=model.hyperparameters,
        metrics=model.metrics,
        demonstrations=model.demonstrations,
        created=model.created + 60.0,
    )
    studio.notify()
    return later


def client_fixture(job_kinds=None, **config):
    """A module-scoped ``client`` fixture: a TestClient of a studio in its own data folder.

    Args:
        job_kinds: the job kinds of :func:`server.app.create_app` (None: the studio's own).
        **config: :class:`server.config.StudioConfig` fields; viser and rerun are off
            unless given.
    """

    @pytest.fixture(scope="module")
    def client(tmp_path_factory):
        with studio_client(tmp_path_factory.mktemp("data"), job_kinds, **config) as c:
            yield c

    return client


def guarded_fixture(**config):
    """A module-scoped ``guarded`` fixture: ``(client, token)`` of a studio that needs its token.

    The studio is bound to every interface (``0.0.0.0``), so it generates a token and
    refuses requests without it.

    Args:
        **config: :class:`server.config.StudioConfig` fields; viser, rerun and the
            example sessions are off unless given.
    """

    @pytest.fixture(scope="module")
    def guarded(tmp_path_factory):
        fields = {"host": "0.0.0.0", "seed_examples": False} | config
        with studio_client(tmp_path_factory.mktemp("guarded"), **fields) as c:
            yield c, c.app.state.studio.config.token

    return guarded


@contextmanager
def studio_client(data_dir, job_kinds=None, **config):
    """A started TestClient of a studio in ``data_dir`` (viser and rerun off unless given).

    The client talks like the studio's page on loopback (``tests/conftest.py``).
    """
    fields = {"viser": False, "rerun": False} | config
    studio_config = StudioConfig(data_dir=data_dir, **fields)
    with TestClient(create_app(studio_config, job_kinds=job_kinds)) as c:
        yield c


def studio_fixture(**config):
    """A module-scoped ``studio`` fixture: a :class:`server.studio.Studio` in its own folder.

    Args:
        **config: :class:`server.config.StudioConfig` fields; viser and rerun are off
            unless given.
    """

    @pytest.fixture(scope="module")
    def studio(tmp_path_factory):
        fields = {"viser": False, "rerun": False} | config
        st = Studio(StudioConfig(data_dir=tmp_path_factory.mktemp("store"), **fields))
        yield st
        st.stop()

    return studio


@contextmanager
def built_scene(studio, attach: bool = True):
    """The studio's :class:`web.scene.TeachingScene`, its robot and GUI built, not served.

    Args:
        studio: the studio whose services the scene uses.
        attach: whether the scene becomes ``studio.scene`` (so the studio's changes reach
            it) while the context lasts.
    """
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    scene = TeachingScene(server, studio.services)
    if attach:
        studio.scene = scene
    scene._build_robot()
    scene._build_gui()
    try:
        yield scene
    finally:
        if attach:
            studio.scene = None
        server.stop()


@contextmanager
def studio_with_scene(data_dir, seed_examples: bool):
    """``(studio, client)``: a studio (no rerun) whose viser scene is built, not served."""
    with studio_client(data_dir, seed_examples=seed_examples) as client:
        with built_scene(client.app.state.studio):
            yield client.app.state.studio, client
