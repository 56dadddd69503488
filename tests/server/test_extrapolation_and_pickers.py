"""Extrapolation warnings (API and page), the model picker and labelled demo pickers."""

import pytest
from studio_helpers import built_scene, client_fixture

from server.services.reproduce import extrapolation_warnings

client = client_fixture()


@pytest.fixture(scope="module")
def scene(client):
    with built_scene(client.app.state.studio) as sc:
        yield sc


def _reproduce(client, context):
    sid = client.get("/api/studio").json()["active_session"]["id"]
    model = client.get(f"/api/sessions/{sid}/models").json()[0]
    body = {"model_id": model["id"], "context": context}
    r = client.post(f"/api/sessions/{sid}/reproduce", json=body)
    assert r.status_code == 200, r.text
    return r.json()


def test_api_warns_outside_the_demonstrations(client):
    # demonstrated: widths 0.30-0.50, both directions, both arms only
    inside = _reproduce(client, {"width": 0.42, "direction": "cw", "arms": "both"})
    assert inside["warnings"] == []
    wide = _reproduce(client, {"width": 0.55, "direction": "cw", "arms": "both"})
    assert len(wide["warnings"]) == 1 and "width: 0.55 m is outside" in wide["warnings"][0]
    assert "[0.3, 0.5]" in wide["warnings"][0]
    left = _reproduce(client, {"width": 0.4, "direction": "acw", "arms": "left"})
    assert (
        len(left["warnings"]) == 1 and "arms: 'left' was never demonstrated" in left["warnings"][0]
    )


def test_extrapolation_warnings_per_variable():
    class Var:
        def __init__(self, name, kind, unit=""):
            self.name, self.kind, self.unit = name, kind, unit

    class Schema:
        variables = [Var("w", "real", "m"), Var("c", "categorical")]

    demos = [{"w": 0.3, "c": "a"}, {"w": 0.5, "c": "b"}]
    assert extrapolation_warnings(Schema, {"w": 0.3, "c": "b"}, demos) == []
    assert len(extrapolation_warnings(Schema, {"w": 0.29, "c": "z"}, demos)) == 2
    assert extrapolation_warnings(Schema, {"w": 0.4, "c": "a"}, []) == [
        "w: never demonstrated",
        "c: never demonstrated",
    ]


def test_page_pickers_and_warning(client, scene):
    studio = client.app.state.studio
    sid = studio.active_session_id
    demos = studio.store.list_demonstrations(sid)
    # labels, not ids, in the demonstration picker; each maps back to its demonstration
    options = scene._demo_pick.options[1:]
    assert len(options) == len(demos)
    assert all(d.id not in o and d.title in o for o, d in zip(options, demos, strict=True))
    scene._demo_pick.value = options[2]
    assert scene._picked_demo() == demos[2].id
    # the model picker lists the session's models; Reproduce uses the picked one
    models = studio.store.list_models(sid)
    assert len(scene._model_pick.options) == len(models) >= 1
    assert scene._model_options[scene._model_pick.value] == models[-1].id
    scene._context_inputs["width"].value = 0.55
    scene._context_inputs["arms"].value = "left"
    scene._start_reproduce()
    assert studio.last_reproduction["session_id"] == sid
    text = scene._warnings.content
    assert "width: 0.55 m is outside" in text and "arms: 'left' was never demonstrated" in text
    studio.services.live.reset()
