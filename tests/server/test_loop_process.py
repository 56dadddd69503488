"""The live loop in its own process: the API on snapshots, gap-free recordings, crash and
stall detected, shown and recovered from."""

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from studio_helpers import FRAMES, SCHEMA, client_fixture

from server.app import create_app
from server.config import StudioConfig

RATE = 50.0  # Hz, the recorder's sampling rate


def wait_for(predicate, timeout=120.0, step=0.05):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(step)


client = client_fixture(seed_examples=False, loop="process")


@pytest.fixture(scope="module")
def sid(client):
    body = {"name": "p", "robot": "dual_panda", "task_frames": FRAMES, "context_schema": SCHEMA}
    sid = client.post("/api/sessions", json=body).json()["id"]
    assert client.put("/api/studio/session", json={"session_id": sid}).status_code == 200
    return sid


def _sample_times(client, sid, demo_id):
    r = client.get(f"/api/sessions/{sid}/demonstrations/{demo_id}")
    return np.array(r.json()["arrays"]["t"])


def _assert_gap_free(demo, t):
    assert demo["n_samples"] == t.size
    # every sample one recorder period after the last: count = duration x rate (+ the first)
    assert t.size - 1 == round(demo["duration"] * RATE), (t.size, demo["duration"])
    assert np.allclose(np.diff(t), 1.0 / RATE, atol=1e-9), np.diff(t)


def test_the_api_reads_snapshots_of_the_loop_process(client, sid):
    studio = client.app.state.studio
    assert studio.loop.impl == "process" and studio.loop.alive
    # the first cycles (solver set-up) may be slow on a loaded machine: a stall is shown
    wait_for(lambda: client.get("/api/health").json()["status"] == "ok", timeout=30)
    h = client.get("/api/health").json()
    assert h["loop_impl"] == "process" and h["loop_alive"] and h["status"] == "ok", h
    ctrl = client.get("/api/controller").json()
    assert ctrl["stats"]["impl"] == "process" and len(ctrl["q"]) == 18
    start = np.array(ctrl["poses"]["left_hand"]["position"])
    goal = start + [0.0, 0.04, 0.04]
    r = client.put("/api/controller/targets/left_hand", json={"position": goal.tolist()})
    assert r.status_code == 200 and np.allclose(r.json()["position"], goal, atol=1e-12)
    t0 = studio.loop.state()[0]
    wait_for(lambda: studio.loop.state()[0] > t0 + 2.0)
    hand = np.array(client.get("/api/controller").json()["poses"]["left_hand"]["position"])
    assert np.linalg.norm(hand - goal) < 3e-3, hand - goal
    # errors raised in the child keep their field
    r = client.patch("/api/controller/tasks/posture", json={"weights": [1.0]})
    assert r.status_code == 422 and r.json()["field"] == "weights", r.json()
    r = client.put("/api/controller/scene", json={"scene": "velocity_qp", "solver": "hls"})
    assert r.status_code == 422 and r.json()["field"] == "solver", r.json()


def test_a_recording_spans_loop_messages_without_a_gap(client, sid):
    studio = client.app.state.studio
    ctx = {"width": 0.4, "direction": "clockwise"}
    assert client.post("/api/recording/start", json={"session_id": sid, "context": ctx}).is_success
    home = np.array(client.get("/api/controller").json()["targets"]["right_hand"]["position"])
    t0 = studio.loop.state()[0]
    k = 0
    while studio.loop.state()[0] < t0 + 1.5:  # messages to the loop all along
        offset = 0.03 * np.array([np.cos(k / 5), np.sin(k / 5), 0.0])
        r = client.put(
            "/api/controller/targets/right_hand", json={"position": (home + offset).tolist()}
        )
        assert r.status_code == 200
        client.patch("/api/controller/tasks/posture", json={"activation": 1.0 - 0.01 * (k % 2)})
        k += 1
    demo = client.post("/api/recording/stop", json={"label": "spans"}).json()
    assert k > 5 and demo["n_samples"] > 50, (k, demo)
    _assert_gap_free(demo, _sample_times(client, sid, demo["id"]))


def test_a_demonstration_replays_on_the_loop_process(client, sid):
    """Replay: the loop process plays a stored demonstration; the hands end on its last poses."""
    st = client.app.state.studio
    demo = client.get(f"/api/sessions/{sid}/demonstrations").json()[0]
    arrays = st.store.load_demonstration(sid, demo["id"])
    k = st.store.get_session(sid).pairs.index(("world", "right_hand"))
    end = arrays.poses[-1, k, :3]
    # the hand away from where the demonstration ends
    away = (end + np.array([0.0, 0.05, 0.0])).tolist()
    assert client.put("/api/controller/targets/right_hand", json={"position": away}).is_success
    t0 = st.loop.state()[0]
    wait_for(lambda: st.loop.state()[0] > t0 + 1.5)
    start = np.linalg.norm(st.loop.poses()["right_hand"].translation - end)
    assert st.services.reproduction.replay(sid, demo["id"])
    assert st.loop.playing
    wait_for(lambda: not st.loop.playing)
    error = np.linalg.norm(st.loop.poses()["right_hand"].translation - end)
    assert start > 0.04 and error < 5e-3, (start, error)


def test_a_crashed_loop_is_restarted_and_the_recording_kept(client, sid):
    studio = client.app.state.studio
    loop = studio.loop
    client.put("/api/controller/scene", json={"scene": "velocity", "solver": "hls"})
    before = client.get(f"/api/sessions/{sid}/demonstrations").json()
    ctx = {"width": 0.35, "direction": "anticlockwise"}
    assert client.post("/api/recording/start", json={"session_id": sid, "context": ctx}).is_success
    t0 = loop.state()[0]
    wait_for(lambda: loop.state()[0] > t0 + 0.6)
    crashed_at = loop.state()[0]
    loop.crash()
    wait_for(lambda: loop.restarts == 1 and loop.alive and loop.state()[0] > crashed_at + 0.6)
    h = client.get("/api/health").json()
    assert h["loop_restarts"] == 1 and h["loop_alive"] and h["status"] == "ok", h
    ctrl = client.get("/api/controller").json()
    # the restarted loop keeps the chosen controller
    assert (ctrl["scene"], ctrl["solver"]) == ("velocity", "hls") and ctrl["stats"]["restarts"] == 1
    # as taken: the samples on both sides of the crash, idle or not
    body = {"label": "crash", "trim_idle": False}
    demo = client.post("/api/recording/stop", json=body).json()
    t = _sample_times(client, sid, demo["id"])
    # samples from before and after the crash, on one clock, none lost in between
    assert t[-1] > crashed_at - t0 + 0.5 and demo["duration"] > 1.0, (t[-1], crashed_at - t0)
    _assert_gap_free(demo, t)
    after = client.get(f"/api/sessions/{sid}/demonstrations").json()
    assert [d["id"] for d in after] == [d["id"] for d in before] + [demo["id"]]
    client.put("/api/controller/scene", json={"scene": "velocity_qp", "solver": "qp"})


def test_a_stalled_loop_is_shown(client):
    loop = client.app.state.studio.loop
    loop.stall(2.5)
    wait_for(lambda: client.get("/api/health").json()["loop_stalled"], timeout=10)
    h = client.get("/api/health").json()
    assert h["status"] == "degraded" and h["loop_heartbeat_age_s"] > 1.0, h
    assert client.get("/api/studio").json()["loop"]["stalled"]
    wait_for(lambda: not client.get("/api/health").json()["loop_stalled"], timeout=30)
    assert client.get("/api/health").json()["status"] == "ok"
    assert loop.restarts == 1  # a short stall is shown, not killed


def test_stopping_the_studio_ends_the_loop_process(tmp_path):
    config = StudioConfig(
        data_dir=tmp_path, viser=False, rerun=False, seed_examples=False, loop="process"
    )
    with TestClient(create_app(config)) as c:
        process = c.app.state.studio.loop._process
        assert process.is_alive()
    process.join(5.0)
    assert not process.is_alive()
