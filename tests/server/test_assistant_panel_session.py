"""The assistant panel follows the shown session: no stale text after a delete."""

import time

from web.assistant import NO_DEMONSTRATIONS, NO_SESSION, NOT_RECORDING, AssistantPanel

SCHEMA = [{"name": "width", "kind": "real", "unit": "m", "low": 0.3, "high": 0.5}]


def test_the_panel_clears_when_the_shown_session_is_deleted(seeded_studio_and_client):
    studio, client = seeded_studio_and_client
    example = studio.active_session_id
    panel = AssistantPanel(studio.scene)  # refreshed by hand here, not by its thread
    panel.refresh()
    [model] = studio.store.list_models(example)
    assert panel._status.content.startswith(f"model {model.id}:")
    assert len(panel.suggestions) == len(panel._suggestion_buttons) > 0

    body = {"name": "Empty", "robot": "dual_panda", "task_frames": ["base", "left_hand"]}
    r = client.post("/api/sessions", json=body | {"context_schema": SCHEMA})
    assert r.status_code == 201, r.text
    empty = r.json()["id"]
    assert client.put("/api/studio/session", json={"session_id": empty}).status_code == 200
    panel.refresh()
    assert panel._status.content == "fit a model to see where to teach next"
    assert panel.suggestions == [] and panel._suggestion_buttons == []

    # its first recording: nothing to identify against, said once, not as an error
    r = client.post("/api/recording/start", json={"session_id": empty, "context": {"width": 0.4}})
    assert r.status_code == 200, r.text
    deadline = time.monotonic() + 60
    while studio.recording.n_samples < 10:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    panel.refresh()
    assert panel._ident.content == NO_DEMONSTRATIONS
    assert "⚠" not in panel._status.content
    studio.services.recording.cancel()
    panel.refresh()
    assert panel._ident.content == NOT_RECORDING

    # the shown session is deleted: none of it stays on the panel
    client.post("/api/recording/start", json={"session_id": empty, "context": {"width": 0.4}})
    panel.refresh()
    studio.services.recording.cancel()
    assert client.delete(f"/api/sessions/{empty}").status_code == 204
    panel.refresh()
    assert panel._status.content == NO_SESSION
    assert panel._ident.content == NOT_RECORDING and not panel._use.visible
    assert panel._compare.content == "" and panel._heat_caption.content == ""
    assert panel.suggestions == [] and panel._umap is None and panel.heat is None

    # a session shown again fills it again, for its active model
    assert client.put("/api/studio/session", json={"session_id": example}).status_code == 200
    panel.refresh()
    assert panel._status.content.startswith(f"model {model.id}:")
    assert len(panel._suggestion_buttons) > 0
