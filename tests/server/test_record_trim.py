"""A recording is stored with its idle start and end trimmed; the original can be restored."""

import time

import numpy as np
import pytest
from studio_helpers import FRAMES, SCHEMA, create_session

IDLE_SPEED = 1e-2  # rad/s: the idle rule's joint speed (server.services.demonstrations)
CONTEXT = {"width": 0.4, "direction": "clockwise"}


@pytest.fixture(scope="module")
def sid(client):
    return create_session(client, "trim")


def _loop_time(client) -> float:
    return client.app.state.studio.loop.state()[0]


def _wait_loop(client, seconds: float) -> None:
    """Let ``seconds`` of loop time pass (the loop may run slower than the wall clock)."""
    t0 = _loop_time(client)
    deadline = time.monotonic() + 60 + 20 * seconds
    while _loop_time(client) < t0 + seconds:
        assert time.monotonic() < deadline, "the loop does not advance"
        time.sleep(0.05)


def _record(client, sid, move: bool, **stop) -> dict:
    """Record: still, a hand move (when ``move``), still again; return the stop response."""
    r = client.post("/api/recording/start", json={"session_id": sid, "context": CONTEXT})
    assert r.status_code == 200, r.text
    _wait_loop(client, 0.6)  # idle start
    if move:
        ctrl = client.get("/api/controller").json()
        goal = np.array(ctrl["targets"]["left_hand"]["position"]) + [0.0, 0.06, 0.04]
        r = client.put("/api/controller/targets/left_hand", json={"position": goal.tolist()})
        assert r.status_code == 200, r.text
    _wait_loop(client, 3.0)  # the move settles, then idle end
    r = client.post("/api/recording/stop", json={"label": "take", **stop})
    assert r.status_code == 200, r.text
    return r.json()


def _arrays(client, sid, did) -> dict:
    r = client.get(f"/api/sessions/{sid}/demonstrations/{did}")
    assert r.status_code == 200, r.text
    return r.json()["arrays"]


def test_a_recording_is_stored_idle_trimmed_and_the_original_restores(client, sid):
    demo = _record(client, sid, move=True)
    trim, original_id = demo["trim"], demo["untrimmed_id"]
    assert trim is not None and original_id is not None, demo
    listed = client.get(f"/api/sessions/{sid}/demonstrations").json()
    assert [d["id"] for d in listed] == [demo["id"]]
    trash = client.get(f"/api/sessions/{sid}/demonstrations/trash").json()
    assert [(t["id"], t["reason"], t["replaced_by"]) for t in trash] == [
        (original_id, "trimmed", demo["id"])
    ]
    kept = _arrays(client, sid, demo["id"])
    assert demo["n_samples"] == len(kept["t"]) == trim["n_kept"] == trim["last"] - trim["first"] + 1

    # undo: the original comes back with every sample, the trimmed version goes to the trash
    r = client.post(f"/api/sessions/{sid}/demonstrations/trash/{original_id}/restore")
    assert r.status_code == 200, r.text
    assert r.json()["n_samples"] == trim["n_samples"] > trim["n_kept"]
    full = _arrays(client, sid, original_id)
    # the idle rule, computed here from the original's joint speeds
    speed = np.abs(np.array(full["qd"])).max(axis=1)
    moving = np.flatnonzero(speed > IDLE_SPEED)
    first, last = max(moving[0] - 1, 0), min(moving[-1] + 1, speed.size - 1)
    assert (trim["first"], trim["last"]) == (first, last)
    assert first >= 10 and speed.size - 1 - last >= 10, (first, last, speed.size)  # idle ends
    np.testing.assert_array_equal(np.array(full["q"])[first : last + 1], np.array(kept["q"]))
    t = np.array(full["t"])
    assert trim["start"] == pytest.approx(t[first] - t[0], abs=1e-9)
    assert trim["end"] == pytest.approx(t[last] - t[0], abs=1e-9)
    assert trim["duration"] == pytest.approx(t[-1] - t[0], abs=1e-9)
    listed = client.get(f"/api/sessions/{sid}/demonstrations").json()
    assert [d["id"] for d in listed] == [original_id]
    client.delete(f"/api/sessions/{sid}/demonstrations/{original_id}")


def test_trim_idle_false_and_a_still_recording_store_every_sample(client, sid):
    as_taken = _record(client, sid, move=True, trim_idle=False)
    assert as_taken["trim"] is None and as_taken["untrimmed_id"] is None
    assert len(_arrays(client, sid, as_taken["id"])["t"]) == as_taken["n_samples"]
    _wait_loop(client, 1.0)  # the hand is at rest again
    still = _record(client, sid, move=False)
    speed = np.abs(np.array(_arrays(client, sid, still["id"])["qd"])).max(axis=1)
    assert speed.max() <= IDLE_SPEED  # nothing moved: nothing to trim
    assert still["trim"] is None and still["untrimmed_id"] is None
    ids = {t["id"] for t in client.get(f"/api/sessions/{sid}/demonstrations/trash").json()}
    assert as_taken["id"] not in ids and still["id"] not in ids


def test_the_scene_says_what_its_recording_kept_and_undo_restores_the_take(studio_and_client):
    studio, client = studio_and_client
    body = {"name": "scene", "robot": "dual_panda", "task_frames": FRAMES, "context_schema": SCHEMA}
    sid = client.post("/api/sessions", json=body).json()["id"]
    assert client.put("/api/studio/session", json={"session_id": sid}).status_code == 200
    scene = studio.scene
    scene._toggle_record(None)  # Record
    assert studio.recording is not None
    _wait_loop(client, 0.6)
    ctrl = client.get("/api/controller").json()
    goal = np.array(ctrl["targets"]["right_hand"]["position"]) + [0.0, -0.06, 0.04]
    assert client.put(
        "/api/controller/targets/right_hand", json={"position": goal.tolist()}
    ).is_success
    _wait_loop(client, 3.0)
    scene._toggle_record(None)  # Stop
    [demo] = studio.store.list_demonstrations(sid)
    [trashed] = studio.store.list_trash(sid)
    assert (trashed.reason, trashed.replaced_by) == ("trimmed", demo.id)
    whole = trashed.demo.n_samples
    assert scene._curation_status.content.startswith(
        f"stored {demo.title}: idle start and end trimmed, {demo.n_samples} of {whole} samples"
    )
    assert demo.n_samples < whole
    scene._undo_delete()  # the whole take comes back in place of the trimmed one
    [back] = studio.store.list_demonstrations(sid)
    assert (back.id, back.n_samples) == (trashed.demo.id, whole)
