from studio_helpers import guarded_fixture

from server.config import StudioConfig, is_loopback


def test_loopback_detection():
    assert all(is_loopback(h) for h in ("127.0.0.1", "localhost", "::1"))
    assert not any(
        is_loopback(h) for h in ("0.0.0.0", "192.168.1.5", "::", "example.org", "127.0.0.2")
    )
    assert StudioConfig(host="127.0.0.1").token is None
    generated = StudioConfig(host="0.0.0.0").token
    assert generated and len(generated) >= 24 and generated != StudioConfig(host="0.0.0.0").token


guarded = guarded_fixture()


def test_every_request_needs_the_token(guarded):
    client, token = guarded
    for path in ("/", "/api/health", "/api/sessions", "/docs", "/openapi.json"):
        r = client.get(path)
        assert r.status_code == 401 and "token" in r.json()["detail"], path
    r = client.post(
        "/api/sessions", json={"name": "x", "robot": "panda", "task_frames": ["world", "hand"]}
    )
    assert r.status_code == 401
    assert client.get("/api/health", headers={"Authorization": "Bearer wrong"}).status_code == 401
    ok = client.get("/api/health", headers={"Authorization": f"Bearer {token}"})
    assert ok.status_code == 200 and ok.json()["status"] == "ok"
    assert client.get("/api/sessions", headers={"Authorization": f"Bearer {token}"}).json() == []


def test_token_in_the_link_sets_a_cookie(guarded):
    client, token = guarded
    page = client.get("/", params={"token": token})
    assert page.status_code == 200 and "wbc_token" in page.headers["set-cookie"]
    assert "httponly" in page.headers["set-cookie"].lower()
    # the browser now sends the cookie with every request
    assert client.get("/api/health").status_code == 200
    client.cookies.clear()
    assert client.get("/api/health").status_code == 401
