"""Web security of issue 16: Host, Origin, cross-site state changes, token, body limits."""

import io
import logging

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from studio_helpers import client_fixture, guarded_fixture

from server.config import StudioConfig
from server.security import CLIENT_HEADER, RedactTokenFilter

EVIL = "http://evil.example"


client = client_fixture(seed_examples=True, max_upload_bytes=2**20)


def _stored(client):
    sessions = client.get("/api/sessions").json()
    return sessions, [
        client.get(f"/api/sessions/{s['id']}/demonstrations").json() for s in sessions
    ]


def _no_header(client):
    client.headers.pop(CLIENT_HEADER, None)


def test_cross_origin_state_changes_are_refused(client):
    before = _stored(client)
    sid = before[0][0]["id"]
    archive = client.get(f"/api/sessions/{sid}/export").content
    r = client.post("/api/controller/reset", headers={"Origin": EVIL})
    assert r.status_code == 403 and r.json()["field"] == "origin", r.json()
    r = client.post(
        "/api/sessions/import",
        files={"file": ("s.wbcs", io.BytesIO(archive), "application/zip")},
        headers={"Origin": EVIL},
    )
    assert r.status_code == 403 and "evil.example" in r.json()["detail"]
    r = client.post("/api/controller/reset", headers={"Origin": "null"})
    assert r.status_code == 403
    # the same origin passes
    r = client.post("/api/controller/reset", headers={"Origin": "http://127.0.0.1"})
    assert r.status_code == 200, r.text
    assert _stored(client) == before


def test_state_changes_need_the_client_header(client):
    # A cross-site form post may come without Origin; it cannot add a custom header.
    before = _stored(client)
    plain = TestClient(client.app, base_url="http://127.0.0.1")
    _no_header(plain)
    for method, path in [
        ("POST", "/api/controller/reset"),
        ("POST", "/api/sessions"),
        ("DELETE", f"/api/sessions/{before[0][0]['id']}"),
        ("PUT", "/api/controller/obstacle"),
    ]:
        r = plain.request(method, path, json={})
        assert r.status_code == 403 and r.json()["field"] == CLIENT_HEADER, (path, r.text)
    assert plain.get("/api/health").status_code == 200  # reading needs no header
    assert _stored(client) == before


@pytest.mark.parametrize("host", ["rebind.attacker.example", "evil.example:8000", "10.0.0.1"])
def test_a_foreign_host_is_refused(client, host):
    sid = client.get("/api/sessions").json()[0]["id"]
    for path in ("/api/health", f"/api/sessions/{sid}/export", "/"):
        r = client.get(path, headers={"Host": host})
        assert r.status_code == 421 and r.json()["field"] == "host", (path, r.text)
    for ok in ("localhost:8000", "127.0.0.1", "[::1]:8000"):
        assert client.get("/api/health", headers={"Host": ok}).status_code == 200


def test_another_loopback_address_is_no_free_pass():
    assert StudioConfig(host="127.0.0.1").token is None
    assert StudioConfig(host="localhost").token is None
    for host in ("127.0.0.2", "127.1.2.3", "0.0.0.0", "192.168.1.5"):
        assert StudioConfig(host=host).needs_token, host


def test_chunked_bodies_are_held_to_the_limit(client):
    before = _stored(client)

    def chunks():
        for _ in range(64):
            yield b"x" * 65536  # 4 MiB in all, over the 1 MiB limit, no Content-Length

    r = client.post(
        "/api/sessions/import",
        content=chunks(),
        headers={"Content-Type": "multipart/form-data; boundary=b"},
    )
    assert r.status_code == 413 and r.json()["field"] == "body", r.text
    r = client.post("/api/sessions", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and r.json()["field"] == "body", r.text
    assert _stored(client) == before


def test_query_tokens_are_redacted_in_access_logs():
    record = logging.LogRecord(
        "uvicorn.access",
        logging.INFO,
        __file__,
        1,
        '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5", "GET", "/?token=s3cr3t-Value_x&a=1", "1.1", 200),
        None,
    )
    assert RedactTokenFilter().filter(record)
    line = record.getMessage()
    assert "s3cr3t" not in line and "token=***&a=1" in line


guarded = guarded_fixture(viser=True, viser_port=0)


def test_bearer_token_opens_the_scene_websocket(guarded):
    client, token = guarded
    import viser

    protocol = f"viser-v{viser.__version__}"
    with pytest.raises(WebSocketDisconnect) as refused:
        with client.websocket_connect("/viser", subprotocols=[protocol]) as ws:
            ws.receive_bytes()
    assert refused.value.code == 1008
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect(
            "/viser", subprotocols=[protocol], headers={"Authorization": "Bearer wrong"}
        ) as ws:
            ws.receive_bytes()
    with client.websocket_connect(
        "/viser", subprotocols=[protocol], headers={"Authorization": f"Bearer {token}"}
    ) as ws:
        assert len(ws.receive_bytes()) > 0  # viser's first scene message
    # cross-site websocket hijacking: the right cookie from a foreign page is refused
    client.cookies.set("wbc_token", token)
    with pytest.raises(WebSocketDisconnect) as foreign:
        with client.websocket_connect(
            "/viser", subprotocols=[protocol], headers={"Origin": EVIL}
        ) as ws:
            ws.receive_bytes()
    assert foreign.value.code == 1008
    client.cookies.clear()


def test_bearer_token_allows_state_changes_without_the_header(guarded):
    client, token = guarded
    plain = TestClient(client.app, base_url="http://127.0.0.1")
    _no_header(plain)
    r = plain.post("/api/controller/reset", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 200, r.text
    assert plain.post("/api/controller/reset").status_code == 403


@pytest.mark.parametrize(
    "body",
    [
        {"kind": "experiment", "params": {"name": "avoidance", "ray_address": "ray://evil:10001"}},
        {"kind": "fit", "params": {"ray_address": "ray://evil:10001"}},
        {"kind": "optimize", "params": {"model_id": "0123456789ab", "ray_address": "auto"}},
    ],
)
def test_no_request_decides_where_jobs_connect(client, body):
    sid = client.get("/api/sessions").json()[0]["id"]
    before = client.get("/api/jobs").json()
    r = client.post("/api/jobs", json={**body, "session_id": sid})
    assert r.status_code == 422 and r.json()["field"] == "params.ray_address", r.text
    assert "serve --ray-address" in r.json()["detail"]
    assert client.get("/api/jobs").json() == before


def test_the_ray_address_is_the_servers_setting(client):
    runner = client.app.state.studio.jobs
    assert runner.ray_address is None and runner._process_params({"a": 1}) == {"a": 1}
    runner.ray_address = "ray://cluster.local:10001"
    try:
        assert runner._process_params({"a": 1}) == {"a": 1, "ray_address": runner.ray_address}
    finally:
        runner.ray_address = None
