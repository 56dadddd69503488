"""One active model per session: the page's pick (API) and the 3D panel's picker agree."""

from studio_helpers import store_later_copy

from server.settings import StudioSettings


def _scene_pick(studio) -> str | None:
    """The model id the 3D panel's picker shows."""
    scene = studio.scene
    return scene._model_options.get(scene._model_pick.value)


def test_the_page_pick_and_the_scene_picker_are_one_server_side_choice(
    seeded_studio_and_client, tmp_path
):
    studio, client = seeded_studio_and_client
    sid = client.get("/api/studio").json()["active_session"]["id"]
    [first] = studio.store.list_models(sid)
    # a second model of the session: the same fitted file, stored later
    second = store_later_copy(studio, sid, first)
    url = f"/api/sessions/{sid}/models/active"
    # no pick yet: the newest, in the API and in the panel
    assert client.get(url).json() | {"model": None} == {
        "model_id": second.id,
        "chosen": False,
        "model": None,
    }
    assert _scene_pick(studio) == second.id
    assert studio.scene._latest_model()[1].id == second.id  # what Reproduce and Optimize use

    # the page picks the older model: the panel's picker follows
    r = client.put(url, json={"model_id": first.id})
    assert r.status_code == 200, r.text
    assert (r.json()["model_id"], r.json()["chosen"], r.json()["model"]["id"]) == (
        first.id,
        True,
        first.id,
    )
    assert _scene_pick(studio) == first.id
    assert studio.scene._latest_model()[1].id == first.id
    assert StudioSettings.load(tmp_path).active_models == {sid: first.id}  # survives a restart

    # the panel picks the newer one: the API (so the page's radio) follows
    labels = {v: k for k, v in studio.scene._model_options.items()}
    studio.scene._model_pick.value = labels[second.id]
    assert client.get(url).json()["model_id"] == second.id
    assert client.get(url).json()["chosen"] is True
    assert studio.scene._latest_model()[1].id == second.id
    assert StudioSettings.load(tmp_path).active_models == {sid: second.id}

    # refusals change nothing
    r = client.put(url, json={"model_id": "0" * 12})
    assert r.status_code == 404, r.text
    r = client.put(url, json={"model_id": "not-an-id"})
    assert r.status_code == 422 and r.json()["field"] == "model_id", r.text
    other = "/api/sessions/" + "0" * 12 + "/models/active"
    assert client.put(other, json={"model_id": first.id}).status_code == 404
    assert client.get(url).json()["model_id"] == second.id == _scene_pick(studio)

    # the picked model is deleted: the newest remaining one is active again
    studio.store.delete_model(sid, second.id)
    studio.notify()
    assert client.get(url).json() | {"model": None} == {
        "model_id": first.id,
        "chosen": False,
        "model": None,
    }
    assert _scene_pick(studio) == first.id
