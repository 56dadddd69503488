"""A restart restores the active session, the live controller and the task weights."""

import json

from fastapi.testclient import TestClient
from studio_helpers import create_session

from server.app import create_app
from server.config import StudioConfig


def _config(data_dir):
    return StudioConfig(data_dir=data_dir, viser=False, rerun=False, seed_examples=False)


def test_a_restart_restores_the_settings(tmp_path):
    with TestClient(create_app(_config(tmp_path))) as c:
        first, second = create_session(c, "first"), create_session(c, "second")
        assert c.put("/api/studio/session", json={"session_id": second}).status_code == 200
        default = c.get("/api/controller").json()
        other = next(
            ch
            for ch in c.get("/api/controller/scenes").json()
            if (ch["scene"], ch["solver"]) != (default["scene"], default["solver"])
            and ch["available"]
        )
        r = c.put(
            "/api/controller/scene", json={"scene": other["scene"], "solver": other["solver"]}
        )
        assert r.status_code == 200, r.text
        weights = [0.5, 0.25, 2.0, 0.0, 1.0, 3.0]
        r = c.patch(
            "/api/controller/tasks/left_hand~right_hand",
            json={"weights": weights, "activation": 0.75},
        )
        assert r.status_code == 200, r.text
    saved = json.loads((tmp_path / "settings.json").read_text())
    assert saved["active_session_id"] == second

    with TestClient(create_app(_config(tmp_path))) as c:
        assert c.get("/api/studio").json()["active_session"]["id"] == second
        ctrl = c.get("/api/controller").json()
        assert (ctrl["scene"], ctrl["solver"]) == (other["scene"], other["solver"])
        tasks = {t["name"]: t for t in c.get("/api/controller/tasks").json()}
        assert tasks["left_hand~right_hand"]["weights"] == weights
        assert tasks["left_hand~right_hand"]["activation"] == 0.75
        assert c.put("/api/studio/session", json={"session_id": first}).status_code == 200
        c.delete(f"/api/sessions/{second}")

    # a deleted session and a damaged file fall back to the defaults, never an error
    with TestClient(create_app(_config(tmp_path))) as c:
        assert c.get("/api/studio").json()["active_session"]["id"] == first
    (tmp_path / "settings.json").write_text("{not json")
    with TestClient(create_app(_config(tmp_path))) as c:
        assert c.get("/api/health").json()["status"] == "ok"
