"""The 3D panel's title names the active session: after a rename, and no longer after a delete."""

SCHEMA = [{"name": "width", "kind": "real", "unit": "m", "low": 0.3, "high": 0.5}]


def _session(client, name: str) -> str:
    body = {
        "name": name,
        "robot": "dual_panda",
        "task_frames": ["base", "left_hand", "right_hand"],
        "context_schema": SCHEMA,
    }
    r = client.post("/api/sessions", json=body)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_the_panel_title_follows_rename_and_delete_of_the_active_session(studio_and_client):
    studio, client = studio_and_client
    keep, doomed = _session(client, "Kept"), _session(client, "Doomed")
    assert client.put("/api/studio/session", json={"session_id": doomed}).status_code == 200
    assert studio.scene._title.content == "**Doomed** · dual_panda"

    r = client.patch(f"/api/sessions/{doomed}", json={"name": "Doomed twice"})
    assert r.status_code == 200, r.text
    assert studio.scene._title.content == "**Doomed twice** · dual_panda"
    # renaming another session leaves the title alone
    assert client.patch(f"/api/sessions/{keep}", json={"name": "Kept too"}).status_code == 200
    assert studio.scene._title.content == "**Doomed twice** · dual_panda"

    assert client.delete(f"/api/sessions/{doomed}").status_code == 204
    assert studio.scene._title.content == "no session"
    assert client.get("/api/studio").json()["active_session"] is None
    assert studio.settings.active_session_id is None
    # deleting a session that is not shown changes nothing on the panel
    assert client.put("/api/studio/session", json={"session_id": keep}).status_code == 200
    other = _session(client, "Other")
    assert client.delete(f"/api/sessions/{other}").status_code == 204
    assert studio.scene._title.content == "**Kept too** · dual_panda"
    assert studio.active_session_id == keep
