import io
import json
import time

import numpy as np
import pytest
from studio_helpers import (
    FRAMES,
    SCHEMA,
    TEST_KINDS,
    client_fixture,
    create_session,
    demo_json,
    sse_events,
)

from sessions import read_parquet

client = client_fixture(
    job_kinds=TEST_KINDS, viser=True, viser_port=0, seed_examples=False, max_upload_bytes=2 * 2**20
)


@pytest.fixture(scope="module")
def sid(client):
    r = client.post(
        "/api/sessions",
        json={
            "name": "rotate",
            "robot": "dual_panda",
            "task_frames": FRAMES,
            "context_schema": SCHEMA,
        },
    )
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert client.put("/api/studio/session", json={"session_id": sid}).status_code == 200
    return sid


def _stored(client, sid):
    """What is stored for a session, read back through the API."""
    demos = client.get(f"/api/sessions/{sid}/demonstrations").json()
    return client.get(f"/api/sessions/{sid}").json() | {"updated": 0}, demos


def test_health_and_robots(client):
    h = client.get("/api/health").json()
    assert h["status"] == "ok" and h["robot"] == "dual_panda" and h["viser"] is True
    assert h["loop_rate_hz"] == 250.0 and h["cycles"] > 0 and h["missed_deadlines"] >= 0
    assert set(client.get("/api/robots").json()) >= {"panda", "dual_panda", "g1"}
    r = client.get("/api/robots/dual_panda").json()
    assert r["frames"] == ["world", "base", "left_hand", "right_hand"] and r["nq"] == 18
    bad = client.get("/api/robots/r2d2")
    assert bad.status_code == 404 and "r2d2" in bad.json()["detail"]
    assert client.get("/openapi.json").json()["info"]["title"] == "wbc-studio"
    page = client.get("/")
    assert page.status_code == 200 and "/docs" in page.text and "scene" in page.text


def test_session_crud_and_rejections(client, sid):
    before = client.get("/api/sessions").json()
    bad = [
        ({"name": "x", "robot": "r2d2", "task_frames": FRAMES}, "robot"),
        ({"name": "x", "robot": "dual_panda", "task_frames": ["world", "nose"]}, "task_frames"),
        ({"name": "x", "robot": "dual_panda", "task_frames": ["world"]}, "task_frames"),
        ({"name": "", "robot": "dual_panda", "task_frames": FRAMES}, "name"),
        (
            {
                "name": "x",
                "robot": "dual_panda",
                "task_frames": FRAMES,
                "context_schema": [{"name": "w", "kind": "real", "low": 1, "high": 0}],
            },
            "context_schema.w.high",
        ),
        ({"name": "x", "robot": "dual_panda", "task_frames": FRAMES, "colour": 1}, "colour"),
        ({"robot": "dual_panda", "task_frames": FRAMES}, "name"),
    ]
    for body, field in bad:
        r = client.post("/api/sessions", json=body)
        assert r.status_code == 422, body
        assert r.json()["field"] == field and r.json()["detail"], r.json()
    assert client.get("/api/sessions").json() == before
    other = client.post(
        "/api/sessions", json={"name": "tmp", "robot": "panda", "task_frames": ["world", "hand"]}
    ).json()
    r = client.patch(f"/api/sessions/{other['id']}", json={"name": "renamed"})
    assert r.json()["name"] == "renamed" and r.json()["robot"] == "panda"
    assert client.patch(f"/api/sessions/{other['id']}", json={"name": ""}).status_code == 422
    assert client.delete(f"/api/sessions/{other['id']}").status_code == 204
    assert client.get(f"/api/sessions/{other['id']}").status_code == 404
    assert client.get("/api/sessions/0123456789ab").status_code == 404
    assert client.get("/api/sessions").json() == before


def test_demonstrations_upload_get_relabel_delete(client, sid):
    body = {
        "context": {"width": 0.35, "direction": "clockwise"},
        "label": "R12",
        "arrays": demo_json(seed=1),
    }
    r = client.post(f"/api/sessions/{sid}/demonstrations", json=body)
    assert r.status_code == 201, r.text
    demo = r.json()
    assert (demo["n_samples"], demo["source"], demo["label"]) == (30, "uploaded", "R12")
    url = f"/api/sessions/{sid}/demonstrations/{demo['id']}"
    got = client.get(url).json()
    np.testing.assert_array_equal(got["arrays"]["q"], body["arrays"]["q"])
    arrays = read_parquet(client.get(url, params={"format": "parquet"}).content)
    np.testing.assert_array_equal(arrays.poses, np.array(body["arrays"]["poses"]))
    csv = client.get(url, params={"format": "csv"}).text.splitlines()
    assert len(csv) == 31 and csv[0].startswith("t,q.0,")
    assert float(csv[3].split(",")[1]) == body["arrays"]["q"][2][0]
    assert client.get(url, params={"format": "xml"}).status_code == 422
    # the same file uploaded as Parquet
    files = {"file": ("d.parquet", client.get(url, params={"format": "parquet"}).content)}
    r = client.post(
        f"/api/sessions/{sid}/demonstrations/parquet",
        files=files,
        data={"context": '{"width": 0.5, "direction": "anticlockwise"}'},
    )
    assert r.status_code == 201, r.text
    second = r.json()
    r = client.patch(
        f"/api/sessions/{sid}/demonstrations/{second['id']}",
        json={"label": "R25", "context": {"width": 0.5, "direction": "clockwise"}},
    )
    assert r.json()["label"] == "R25" and r.json()["context"]["direction"] == "clockwise"
    assert client.delete(f"/api/sessions/{sid}/demonstrations/{second['id']}").status_code == 204
    assert [d["id"] for d in client.get(f"/api/sessions/{sid}/demonstrations").json()] == [
        demo["id"]
    ]


def test_bad_demonstrations_change_nothing(client, sid):
    before = _stored(client, sid)
    ctx = {"width": 0.4, "direction": "clockwise"}
    nan = demo_json()
    nan["q"][4][2] = float("nan")
    backwards = demo_json()
    backwards["t"] = backwards["t"][::-1]
    short = demo_json()
    short["poses"] = short["poses"][:-1]
    cases = [
        ({"context": ctx, "arrays": nan}, "q"),
        ({"context": ctx, "arrays": backwards}, "t"),
        ({"context": ctx, "arrays": short}, "poses"),
        ({"context": ctx, "arrays": demo_json(pairs=2)}, "pairs"),
        (
            {"context": {"width": 0.9, "direction": "clockwise"}, "arrays": demo_json()},
            "context.width",
        ),
        ({"context": {"width": 0.4}, "arrays": demo_json()}, "context.direction"),
        # an integer of 400 digits does not fit a float: a 422, not an OverflowError
        (
            {"context": {"width": 10**400, "direction": "clockwise"}, "arrays": demo_json()},
            "context.width",
        ),
        ({"context": ctx, "arrays": demo_json(), "extra": 1}, "extra"),
    ]
    for body, field in cases:
        # json.dumps writes NaN as the JSON extension the server's parser reads
        r = client.post(
            f"/api/sessions/{sid}/demonstrations",
            content=json.dumps(body),
            headers={"content-type": "application/json"},
        )
        assert r.status_code == 422, (field, r.text)
        assert r.json()["field"] == field, r.json()
    r = client.post(
        f"/api/sessions/{sid}/demonstrations/parquet",
        files={"file": ("d.parquet", b"not parquet")},
        data={"context": '{"width": 0.4, "direction": "clockwise"}'},
    )
    assert r.status_code == 422 and r.json()["field"] == "file"
    big = io.BytesIO(b"\0" * (3 * 2**20))
    r = client.post(
        f"/api/sessions/{sid}/demonstrations/parquet",
        files={"file": ("d.parquet", big)},
        data={"context": "{}"},
    )
    assert r.status_code == 413
    assert (
        client.post(
            "/api/sessions/0123456789ab/demonstrations",
            json={"context": ctx, "arrays": demo_json()},
        ).status_code
        == 404
    )
    assert _stored(client, sid) == before


def test_context_schema(client, sid):
    assert client.get(f"/api/sessions/{sid}/context-schema").json()[0]["name"] == "width"
    wider = [dict(SCHEMA[0], high=0.6), SCHEMA[1]]
    r = client.put(f"/api/sessions/{sid}/context-schema", json=wider)
    assert r.status_code == 200 and r.json()[0]["high"] == 0.6
    # dropping "direction" would orphan the stored demonstration's context
    r = client.put(f"/api/sessions/{sid}/context-schema", json=[SCHEMA[0]])
    assert r.status_code == 422 and "rejects demonstration" in r.json()["detail"]
    assert client.get(f"/api/sessions/{sid}/context-schema").json()[0]["high"] == 0.6
    client.put(f"/api/sessions/{sid}/context-schema", json=SCHEMA)


def test_record_a_demonstration_while_the_hand_follows(client, sid):
    n_before = len(client.get(f"/api/sessions/{sid}/demonstrations").json())
    r = client.post(
        "/api/recording/start",
        json={
            "session_id": sid,
            "context": {"width": 0.45, "direction": "anticlockwise"},
            "label": "live",
        },
    )
    assert r.status_code == 200 and r.json()["recording"] is True
    assert (
        client.post(
            "/api/recording/start",
            json={"session_id": sid, "context": {"width": 0.45, "direction": "clockwise"}},
        ).status_code
        == 409
    )
    ctrl = client.get("/api/controller").json()
    start = np.array(ctrl["poses"]["left_hand"]["position"])
    goal = start + [0.05, -0.05, 0.08]
    r = client.put("/api/controller/targets/left_hand", json={"position": goal.tolist()})
    assert r.status_code == 200
    time.sleep(2.0)
    demo = client.post("/api/recording/stop", json={"label": "live-1"}).json()
    assert demo["label"] == "live-1" and demo["source"] == "recorded"
    # stored idle-trimmed: the whole take is the trim's duration, the motion is kept
    assert demo["trim"] is not None and demo["trim"]["duration"] >= 1.0  # loop time, loaded
    assert demo["n_samples"] == demo["trim"]["n_kept"] >= 30
    assert demo["context"] == {"width": 0.45, "direction": "anticlockwise"}
    hand = np.array(client.get("/api/controller").json()["poses"]["left_hand"]["position"])
    assert np.linalg.norm(hand - goal) < 5e-3
    got = client.get(f"/api/sessions/{sid}/demonstrations/{demo['id']}").json()["arrays"]
    poses = np.array(got["poses"])  # world~left_hand is pair 0: position of the hand in world
    assert np.linalg.norm(poses[0, 0, :3] - start) < 5e-3
    assert np.linalg.norm(poses[-1, 0, :3] - goal) < 5e-3
    assert len(client.get(f"/api/sessions/{sid}/demonstrations").json()) == n_before + 1
    assert client.post("/api/recording/stop").status_code == 409
    assert client.get("/api/recording").json() == {
        "recording": False,
        "session_id": None,
        "context": None,
        "label": None,
        "n_samples": 0,
        "duration": 0.0,
    }


def test_controller_rejections(client, sid):
    before = client.get("/api/controller").json()["targets"]
    cases = [
        ("left_hand", {"position": [0.1, float("nan"), 0.2]}, "position"),
        ("left_hand", {"position": [0.1, 0.2]}, "position"),
        ("left_hand", {"position": [0.1, 0.2, 0.3], "wxyz": [0, 0, 0, 0]}, "wxyz"),
        ("nose", {"position": [0.1, 0.2, 0.3]}, "frame"),
    ]
    for frame, body, field in cases:
        r = client.put(
            f"/api/controller/targets/{frame}",
            content=json.dumps(body),
            headers={"content-type": "application/json"},
        )
        named = r.json()["field"].split(".")[0]  # a bad element is named with its index
        assert r.status_code == 422 and named == field, r.json()
    assert client.get("/api/controller").json()["targets"] == before


def test_export_delete_import_identical(client, sid):
    other = create_session(client, "copy-me")
    for i in range(2):
        client.post(
            f"/api/sessions/{other}/demonstrations",
            json={
                "context": {"width": 0.3 + 0.1 * i, "direction": "clockwise"},
                "arrays": demo_json(seed=i),
            },
        )
    job = client.post(
        "/api/jobs", json={"kind": "logs", "session_id": other, "params": {"n": 30}}
    ).json()
    assert sse_events(client, f"/api/jobs/{job['id']}/events")[-1]["state"] == "succeeded"
    rrd = client.get(f"/api/jobs/{job['id']}/recording")
    assert rrd.status_code == 200 and rrd.content.startswith(b"RRF") and len(rrd.content) > 100
    jobs_before = client.get("/api/jobs", params={"session_id": other}).json()
    assert [j["id"] for j in jobs_before] == [job["id"]]
    before = _stored(client, other)
    arrays_before = [
        client.get(f"/api/sessions/{other}/demonstrations/{d['id']}").json() for d in before[1]
    ]
    archive = client.get(f"/api/sessions/{other}/export")
    assert archive.headers["content-type"] == "application/zip"
    assert client.delete(f"/api/sessions/{other}").status_code == 204
    assert client.get(f"/api/jobs/{job['id']}").status_code == 404
    r = client.post("/api/sessions/import", files={"file": ("s.wbcs", archive.content)})
    assert r.status_code == 201, r.text
    assert _stored(client, other) == before
    assert [
        client.get(f"/api/sessions/{other}/demonstrations/{d['id']}").json() for d in before[1]
    ] == arrays_before
    assert client.get("/api/jobs", params={"session_id": other}).json() == jobs_before
    assert client.get(f"/api/jobs/{job['id']}/recording").content == rrd.content
    again = client.post("/api/sessions/import", files={"file": ("s.wbcs", archive.content)})
    assert again.status_code == 409
    broken = client.post("/api/sessions/import", files={"file": ("s.wbcs", b"PK\x03\x04junk")})
    assert broken.status_code == 422 and broken.json()["field"] == "archive"
    client.delete(f"/api/sessions/{other}")


def test_job_streams_to_succeeded(client, sid):
    r = client.post("/api/jobs", json={"kind": "count", "session_id": sid, "params": {"n": 20}})
    assert r.status_code == 202 and r.json()["state"] == "queued"
    jid = r.json()["id"]
    events = sse_events(client, f"/api/jobs/{jid}/events")
    states = [e["state"] for e in events]
    assert states[-1] == "succeeded" and "running" in states
    progress = [e["progress"] for e in events]
    assert progress == sorted(progress) and progress[-1] == 1.0
    job = client.get(f"/api/jobs/{jid}").json()
    assert job["result"] == {"total": 190} and job["finished"] >= job["started"]
    assert any(j["id"] == jid for j in client.get("/api/jobs", params={"session_id": sid}).json())


def test_jobs_cancel_fail_and_reject(client, sid):
    jid = client.post("/api/jobs", json={"kind": "forever", "params": {}}).json()["id"]
    deadline = time.monotonic() + 30
    while client.get(f"/api/jobs/{jid}").json()["progress"] < 0.5:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert client.post(f"/api/jobs/{jid}/cancel").status_code == 200
    assert sse_events(client, f"/api/jobs/{jid}/events")[-1]["state"] == "cancelled"
    assert client.post(f"/api/jobs/{jid}/cancel").status_code == 422

    deaf = client.post("/api/jobs", json={"kind": "deaf", "params": {}}).json()["id"]
    while client.get(f"/api/jobs/{deaf}").json()["state"] != "running":
        time.sleep(0.05)
    client.post(f"/api/jobs/{deaf}/cancel")
    assert sse_events(client, f"/api/jobs/{deaf}/events")[-1]["state"] == "cancelled"

    bad = client.post("/api/jobs", json={"kind": "boom", "params": {}}).json()["id"]
    last = sse_events(client, f"/api/jobs/{bad}/events")[-1]
    assert last["state"] == "failed" and "ValueError: bad things" in last["error"]

    before = client.get("/api/jobs").json()
    r = client.post("/api/jobs", json={"kind": "dance", "params": {}})
    assert r.status_code == 422 and r.json()["field"] == "kind"
    assert (
        client.post(
            "/api/jobs", json={"kind": "count", "session_id": "0123456789ab", "params": {"n": 1}}
        ).status_code
        == 404
    )
    assert client.get("/api/jobs").json() == before
    assert client.get("/api/jobs/0123456789ab").status_code == 404
    assert client.get("/api/health").json()["jobs_running"] == 0


def test_controller_tasks_can_be_reweighted(client, sid):
    tasks = {t["name"]: t for t in client.get("/api/controller/tasks").json()}
    assert set(tasks) == {
        "world~left_hand",
        "world~right_hand",
        "left_hand~right_hand",
        "avoid~left_hand",
        "avoid~right_hand",
        "posture",
    }
    assert tasks["left_hand~right_hand"]["weights"] == [0.0] * 6
    assert tasks["world~left_hand"]["root"] == "world" and tasks["posture"]["type"] == "joint"
    r = client.patch(
        "/api/controller/tasks/left_hand~right_hand",
        json={"weights": [1, 1, 1, 0.5, 0.5, 0.5], "activation": 0.8},
    )
    assert r.status_code == 200 and r.json()["activation"] == 0.8
    weights = client.get("/api/controller").json()["task_weights"]["left_hand~right_hand"]
    assert weights == [1, 1, 1, 0.5, 0.5, 0.5]
    before = client.get("/api/controller/tasks").json()
    for name, body, status, field in [
        ("nose", {"activation": 0.5}, 404, None),
        ("posture", {"weights": [1.0, 2.0]}, 422, "weights"),
        ("world~left_hand", {"weights": [1, 1, 1, 1, 1, -1]}, 422, "weights"),
        ("world~left_hand", {"activation": 1.5}, 422, "activation"),
    ]:
        r = client.patch(f"/api/controller/tasks/{name}", json=body)
        # a bad element is named with its index (weights.5)
        named = (r.json()["field"] or "").split(".")[0] or None
        assert r.status_code == status and named == field, r.json()
    assert client.get("/api/controller/tasks").json() == before
    client.patch(
        "/api/controller/tasks/left_hand~right_hand", json={"weights": [0.0] * 6, "activation": 1.0}
    )


def test_experiment_jobs_are_checked_before_queueing(client):
    from experiments import EXPERIMENTS

    name = sorted(EXPERIMENTS)[0]
    before = client.get("/api/jobs").json()
    for params, field in [
        ({"name": "nope"}, "params.name"),
        ({"name": name, "quick": "yes"}, "params.quick"),
        ({"name": name, "colour": 1}, "params.colour"),
    ]:
        r = client.post("/api/jobs", json={"kind": "experiment", "params": params})
        assert r.status_code == 422 and r.json()["field"] == field, r.json()
    assert client.get("/api/jobs").json() == before


def test_the_hand_keeps_away_from_an_obstacle(client, sid):
    assert client.get("/api/controller").json()["obstacle"] is None
    hand = np.array(client.get("/api/controller").json()["poses"]["right_hand"]["position"])
    goal = hand + [0.12, 0.0, 0.0]
    obstacle = hand + [0.06, 0.0, 0.0]
    bad = client.put("/api/controller/obstacle", json={"position": [0.1, 0.2]})
    assert bad.status_code == 422 and bad.json()["field"].split(".")[0] == "position"
    r = client.put("/api/controller/obstacle", json={"position": obstacle.tolist()})
    assert r.status_code == 200 and r.json()["obstacle"] == obstacle.tolist()
    client.put("/api/controller/targets/right_hand", json={"position": goal.tolist()})
    time.sleep(3.0)
    ctrl = client.get("/api/controller").json()
    reached = np.array(ctrl["poses"]["right_hand"]["position"])
    # the field (d0 = 0.15 m) holds the hand off the obstacle and so off the goal behind it
    assert np.linalg.norm(reached - obstacle) > 0.06 and np.linalg.norm(reached - goal) > 0.05
    assert max(ctrl["task_weights"]["avoid~right_hand"][:3]) > 0
    r = client.delete("/api/controller/obstacle")
    assert r.json()["obstacle"] is None
    time.sleep(3.0)
    reached = np.array(client.get("/api/controller").json()["poses"]["right_hand"]["position"])
    assert np.linalg.norm(reached - goal) < 3e-3
    client.put("/api/controller/targets/right_hand", json={"position": hand.tolist()})
