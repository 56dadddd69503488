"""Demonstration curation through the API: trash and undo, purge, idle trim and handles."""

import hashlib

import numpy as np
import pytest
from studio_helpers import FRAMES, SCHEMA, client_fixture, create_session, demo_json

from server.learn import check_fit
from sessions import read_parquet

N, IDLE_HEAD, IDLE_TAIL = 40, 6, 5  # samples; still samples at the start and the end
DT = 0.025  # s between samples


client = client_fixture(viser=True, viser_port=0, seed_examples=False)


@pytest.fixture(scope="module")
def sid(client):
    body = {"name": "curate", "robot": "dual_panda", "task_frames": FRAMES}
    r = client.post("/api/sessions", json=body | {"context_schema": SCHEMA})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _upload(client, sid, width, seed):
    arrays = demo_json(n=N, seed=seed)
    arrays["t"] = (np.arange(N) * DT + 3.0).tolist()  # times as recorded, not from 0
    qd = np.array(arrays["qd"])
    qd[:IDLE_HEAD] = 1e-3  # still: below the idle speed
    qd[N - IDLE_TAIL :] = -1e-3
    arrays["qd"] = qd.tolist()
    body = {"context": {"width": width, "direction": "clockwise"}, "label": f"w{width}"}
    r = client.post(f"/api/sessions/{sid}/demonstrations", json=body | {"arrays": arrays})
    assert r.status_code == 201, r.text
    return r.json()


def _digest(client, sid, did):
    r = client.get(f"/api/sessions/{sid}/demonstrations/{did}", params={"format": "parquet"})
    assert r.status_code == 200, r.text
    return hashlib.sha256(r.content).hexdigest()


def _disk_digest(client, sid, demo):
    store = client.app.state.studio.store
    return hashlib.sha256((store.session_dir(sid) / demo["file"]).read_bytes()).hexdigest()


def _listing(client, sid):
    demos = client.get(f"/api/sessions/{sid}/demonstrations").json()
    trash = client.get(f"/api/sessions/{sid}/demonstrations/trash").json()
    return [d["id"] for d in demos], [t["id"] for t in trash]


def test_delete_goes_to_the_trash_and_undo_restores_identical_bytes(client, sid):
    demo = _upload(client, sid, 0.35, seed=1)
    before = _digest(client, sid, demo["id"])
    assert before == demo["sha256"]
    url = f"/api/sessions/{sid}/demonstrations/{demo['id']}"
    assert client.delete(url).status_code == 204
    live, trash = _listing(client, sid)
    assert demo["id"] not in live and trash[0] == demo["id"]
    item = client.get(f"/api/sessions/{sid}/demonstrations/trash").json()[0]
    assert item["reason"] == "deleted" and item["replaced_by"] is None
    assert client.get(url).status_code == 404
    assert client.delete(url).status_code == 404  # already in the trash
    # the data stays on disk while trashed
    assert _disk_digest(client, sid, demo) == before
    r = client.post(f"/api/sessions/{sid}/demonstrations/trash/{demo['id']}/restore")
    assert r.status_code == 200, r.text
    assert r.json() == demo  # the same row: id, label, context, sha256, created
    assert _digest(client, sid, demo["id"]) == before
    assert _listing(client, sid) == ([*live, demo["id"]], [])


def test_purge_only_from_the_trash_and_only_on_request(client, sid):
    demo = _upload(client, sid, 0.4, seed=2)
    trash_url = f"/api/sessions/{sid}/demonstrations/trash/{demo['id']}"
    assert client.delete(trash_url).status_code == 404  # a live demonstration is not purged
    assert _digest(client, sid, demo["id"]) == demo["sha256"]
    assert client.delete(f"/api/sessions/{sid}/demonstrations/{demo['id']}").status_code == 204
    assert client.delete(trash_url).status_code == 204
    live, trash = _listing(client, sid)
    assert demo["id"] not in live and demo["id"] not in trash
    store = client.app.state.studio.store
    assert not (store.session_dir(sid) / demo["file"]).exists()
    assert client.post(trash_url + "/restore").status_code == 404
    assert client.delete(trash_url).status_code == 404
    assert client.delete(f"/api/sessions/{sid}/demonstrations/trash/nothex").status_code == 422


def test_idle_trim_then_handles_change_the_fitted_length_exactly(client, sid):
    demo = _upload(client, sid, 0.45, seed=3)
    url = f"/api/sessions/{sid}/demonstrations/{demo['id']}"
    auto = client.get(url + "/trim").json()
    # one still sample is kept at each end (the fit's rule)
    first, last = IDLE_HEAD - 1, N - IDLE_TAIL
    assert (auto["first"], auto["last"], auto["n_kept"]) == (first, last, last - first + 1)
    assert auto["start"] == pytest.approx(first * DT, abs=1e-12)
    assert auto["end"] == pytest.approx(last * DT, abs=1e-12)
    assert (auto["n_samples"], auto["duration"]) == (N, pytest.approx((N - 1) * DT))
    # handles: a narrower range than the automatic one, typed rounded to 1 ms
    start, end = round(auto["start"] + 2 * DT, 3), round(auto["end"] - 3 * DT, 3)
    r = client.post(url + "/trim", json={"start": start, "end": end})
    assert r.status_code == 201, r.text
    out = r.json()
    kept = (last - 3) - (first + 2) + 1
    assert out["replaces"] == demo["id"] and out["range"]["n_kept"] == kept
    new = out["demonstration"]
    assert new["n_samples"] == kept and new["id"] != demo["id"]
    assert (new["label"], new["context"], new["created"]) == (
        demo["label"],
        demo["context"],
        demo["created"],
    )
    assert new["duration"] == pytest.approx((kept - 1) * DT)
    assert client.get(url).status_code == 404  # the original is in the trash
    trimmed = read_parquet(
        client.get(
            f"/api/sessions/{sid}/demonstrations/{new['id']}", params={"format": "parquet"}
        ).content
    )
    full = demo_json(n=N, seed=3)
    np.testing.assert_array_equal(trimmed.q, np.array(full["q"])[first + 2 : last - 2])
    np.testing.assert_allclose(trimmed.t, 3.0 + np.arange(first + 2, last - 2) * DT)
    # the fit reads the trimmed version: the same number of samples, from its file
    store = client.app.state.studio.store
    params = check_fit(store, sid, {"model": "gmr"})
    k = params["demonstrations"].index(new["id"])
    assert demo["id"] not in params["demonstrations"]
    with open(params["files"][k], "rb") as f:
        assert read_parquet(f.read()).n_samples == kept
    # undo the trim: the original comes back byte-identical, the trimmed version is trashed
    r = client.post(f"/api/sessions/{sid}/demonstrations/trash/{demo['id']}/restore")
    assert r.status_code == 200, r.text
    assert _digest(client, sid, demo["id"]) == demo["sha256"]
    live, trash = _listing(client, sid)
    assert demo["id"] in live and new["id"] not in live and new["id"] in trash
    item = client.get(f"/api/sessions/{sid}/demonstrations/trash").json()[0]
    assert (item["id"], item["reason"]) == (new["id"], "untrimmed")


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"start": -0.5, "end": 0.5}, "start"),
        ({"start": 0.1, "end": 5.0}, "end"),  # after the last sample
        ({"start": 0.5, "end": 0.4}, "end"),  # before start
        ({"start": 0.5, "end": 0.5}, "end"),
        ({"start": 0.5, "end": 0.51}, "end"),  # one sample
        ({"start": 0.0, "end": (N - 1) * DT}, "start"),  # every sample: nothing to trim
        ({"start": "soon", "end": 0.5}, "start"),
        ({"start": 0.1}, "end"),
        ({"start": 0.1, "end": 0.5, "speed": 1}, "speed"),
    ],
)
def test_bad_trim_ranges_get_422_naming_the_field_and_change_nothing(client, sid, body, field):
    demo = _upload(client, sid, 0.3, seed=4)
    before = _listing(client, sid), _disk_digest(client, sid, demo)
    r = client.post(f"/api/sessions/{sid}/demonstrations/{demo['id']}/trim", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field, r.json()
    assert field in r.json()["detail"]
    assert (_listing(client, sid), _disk_digest(client, sid, demo)) == before
    client.delete(f"/api/sessions/{sid}/demonstrations/{demo['id']}")  # keep the session small


def test_bad_speed_threshold_and_unknown_ids(client, sid):
    demo = _upload(client, sid, 0.32, seed=5)
    url = f"/api/sessions/{sid}/demonstrations/{demo['id']}/trim"
    r = client.get(url, params={"speed_threshold": -1})
    assert r.status_code == 422 and r.json()["field"] == "speed_threshold"
    r = client.post(
        f"/api/sessions/{sid}/demonstrations/0123456789ab/trim", json={"start": 0, "end": 0.2}
    )
    assert r.status_code == 404
    r = client.post(f"/api/sessions/{sid}/demonstrations/trash/0123456789ab/restore")
    assert r.status_code == 404 and "trash" in r.json()["detail"]


def test_nearest_demonstrations_by_z_scored_context_distance(client, sid):
    other = create_session(client, "near")
    widths = [0.35, 0.40, 0.45, 0.41]
    demos = [_upload(client, other, w, seed=10 + i) for i, w in enumerate(widths)]
    client.delete(f"/api/sessions/{other}/demonstrations/{demos[3]['id']}")  # trashed: left out
    url = f"/api/sessions/{other}/demonstrations/nearest"
    r = client.post(url, json={"context": {"width": 0.41, "direction": "clockwise"}, "k": 2})
    assert r.status_code == 200, r.text
    got = r.json()
    std = np.std(widths[:3])  # the direction is the same everywhere: its scale is 1
    assert [g["demonstration"]["id"] for g in got] == [demos[1]["id"], demos[2]["id"]]
    np.testing.assert_allclose([g["distance"] for g in got], [0.01 / std, 0.04 / std], rtol=1e-9)
    r = client.post(url, json={"context": {"width": 0.41, "direction": "anticlockwise"}})
    # the other category adds sqrt(2) (two one-hot entries differ by 1)
    np.testing.assert_allclose(r.json()[0]["distance"], np.hypot(0.01 / std, np.sqrt(2)), rtol=1e-9)
    bad = client.post(url, json={"context": {"width": 9, "direction": "clockwise"}})
    assert bad.status_code == 422 and bad.json()["field"] == "context.width"
    bad = client.post(url, json={"context": {"width": 0.4, "direction": "clockwise"}, "k": 0})
    assert bad.status_code == 422 and bad.json()["field"] == "k"


def test_restore_refused_when_the_schema_now_rejects_the_context(client):
    body = {"name": "schema", "robot": "dual_panda", "task_frames": FRAMES}
    sid = client.post("/api/sessions", json=body | {"context_schema": SCHEMA}).json()["id"]
    keep, gone = _upload(client, sid, 0.35, seed=20), _upload(client, sid, 0.48, seed=21)
    assert client.delete(f"/api/sessions/{sid}/demonstrations/{gone['id']}").status_code == 204
    narrower = [dict(SCHEMA[0], high=0.4), SCHEMA[1]]  # the trashed 0.48 m falls outside
    r = client.put(f"/api/sessions/{sid}/context-schema", json=narrower)
    assert r.status_code == 200, r.text
    before = _listing(client, sid), _disk_digest(client, sid, gone)
    r = client.post(f"/api/sessions/{sid}/demonstrations/trash/{gone['id']}/restore")
    assert r.status_code == 409 and gone["id"] in r.json()["detail"]
    assert (_listing(client, sid), _disk_digest(client, sid, gone)) == before
    assert before[0] == ([keep["id"]], [gone["id"]])
