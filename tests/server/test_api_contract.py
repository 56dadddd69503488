"""The API's contract: typed responses, errors with the field as data, 404 for unknown ids,
job events pushed to every subscriber."""

import threading

import pytest
from studio_helpers import TEST_KINDS, client_fixture, create_session, sse_events

TAGS = {"studio", "robots", "sessions", "demonstrations", "recording", "models", "jobs"}
TAGS |= {"controller"}


client = client_fixture(job_kinds=TEST_KINDS, seed_examples=False)


@pytest.fixture(scope="module")
def sid(client):
    return create_session(client, "s")


def _schema_is_typed(schema: dict) -> bool:
    """Whether a response schema names a model (or a list of models or of strings)."""
    if "$ref" in schema:
        return True
    if schema.get("type") == "array":
        return _schema_is_typed(schema["items"]) or schema["items"].get("type") == "string"
    return False


def test_every_json_response_is_a_named_model_and_every_route_one_tag(client):
    spec = client.get("/openapi.json").json()
    checked = 0
    tags = set()
    for path, ops in spec["paths"].items():
        if not path.startswith("/api/"):
            continue
        for method, op in ops.items():
            assert len(op["tags"]) == 1, (method, path, op["tags"])
            tags.add(op["tags"][0])
            for status, resp in op["responses"].items():
                content = resp.get("content", {}).get("application/json")
                if content is None or not content.get("schema"):
                    continue  # files, event streams, 204
                assert _schema_is_typed(content["schema"]), (method, path, status, content)
                checked += 1
    assert checked > 80 and tags >= TAGS, tags
    # the error body is documented with the field as data
    error = spec["components"]["schemas"]["ErrorBody"]["properties"]
    assert {"detail", "field", "errors"} <= set(error)


@pytest.mark.parametrize(
    "path",
    [
        "/api/sessions/{bad}",
        "/api/sessions/{bad}/demonstrations",
        "/api/sessions/{sid}/demonstrations/{bad}",
        "/api/sessions/{sid}/models/{bad}",
        "/api/sessions/{sid}/models/{bad}/file",
        "/api/sessions/{sid}/optimizations/{bad}",
        "/api/jobs/{bad}",
        "/api/jobs/{bad}/events",
    ],
)
@pytest.mark.parametrize("bad", ["0123456789ab", "not-an-id", "x" * 40])
def test_unknown_ids_are_404_whatever_their_form(client, sid, path, bad):
    r = client.get(path.format(sid=sid, bad=bad))
    assert r.status_code == 404, (path, bad, r.json())
    body = r.json()
    assert bad in body["detail"] and body["errors"][0]["msg"] == body["detail"]


def test_malformed_json_is_named_as_such(client, sid):
    before = client.get("/api/sessions").json()
    r = client.post(
        "/api/sessions",
        content=b'{"name": "x", "robot": ',
        headers={"content-type": "application/json"},
    )
    body = r.json()
    assert r.status_code == 422 and body["field"] == "body", body
    assert body["detail"].startswith("malformed JSON at character 23"), body
    assert client.get("/api/sessions").json() == before


def test_every_invalid_field_is_listed_as_data(client, sid):
    r = client.post(
        f"/api/sessions/{sid}/optimize",
        json={"model_id": "0123456789ab", "cost": "f9", "popsize": "many", "wings": 2},
    )
    body = r.json()
    assert r.status_code == 422, body
    fields = {e["field"] for e in body["errors"]}
    assert fields == {"cost", "popsize", "wings"}, body
    assert body["field"] in fields and body["detail"].startswith(body["field"] + ": ")
    for e in body["errors"]:
        assert e["loc"][0] == "body" and ".".join(e["loc"][1:]) == e["field"] and e["msg"]
    # a store error names its field the same way
    r = client.patch("/api/controller/tasks/posture", json={"weights": [1.0]})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "weights", r.json()


def test_a_failed_job_says_why_in_one_line(client):
    jid = client.post("/api/jobs", json={"kind": "boom", "params": {}}).json()["id"]
    last = sse_events(client, f"/api/jobs/{jid}/events")[-1]
    assert last["state"] == "failed"
    assert last["error"] == "ValueError: bad things" and last["message"] == last["error"]


def test_job_events_reach_every_subscriber_in_order(client):
    n = 15
    jid = client.post("/api/jobs", json={"kind": "count", "params": {"n": n}}).json()["id"]
    results = [None] * 3

    def listen(k):
        results[k] = sse_events(client, f"/api/jobs/{jid}/events")

    threads = [threading.Thread(target=listen, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    for events in results:
        assert events and events[-1]["state"] == "succeeded", events
        assert events[-1]["result"] == {"total": sum(range(n))}
        progress = [e["progress"] for e in events]
        assert progress == sorted(progress) and progress[-1] == 1.0
        states = [e["state"] for e in events]
        assert states == sorted(states, key=["queued", "running", "succeeded"].index)
    # a finished job's stream gives its final state at once, then ends
    again = sse_events(client, f"/api/jobs/{jid}/events")
    assert [e["state"] for e in again] == ["succeeded"]


def test_loop_timing_counts_the_cycles_asked_for(client):
    first = client.get("/api/controller/timing").json()
    assert first["n"] == min(first["cycles"], 1 << 15) > 0 and first["period_s"] == 1 / 250
    assert 0.0 <= first["deadlines_kept"] <= 1.0
    assert first["compute_p99_us"] >= first["compute_median_us"] > 0.0
    assert first["lateness_p99_us"] >= first["lateness_p50_us"]
    later = client.get("/api/controller/timing", params={"since": first["cycles"]}).json()
    assert later["n"] == later["cycles"] - first["cycles"], (first, later)
    r = client.get("/api/controller/timing", params={"since": -1})
    assert r.status_code == 422 and r.json()["field"] == "since"
    h = client.get("/api/health").json()
    assert h["loop_impl"] == "thread" and h["loop_alive"] and not h["loop_stalled"], h
    assert h["status"] == "ok" and h["loop_restarts"] == 0
