"""An unlabelled demonstration is named by its take time, never by its id, in every picker."""

import time

from studio_helpers import FRAMES, SCHEMA, demo_json


def test_unlabelled_demonstrations_are_named_by_take_time(studio_and_client):
    studio, client = studio_and_client
    body = {"name": "titles", "robot": "dual_panda", "task_frames": FRAMES}
    sid = client.post("/api/sessions", json=body | {"context_schema": SCHEMA}).json()["id"]
    assert client.put("/api/studio/session", json={"session_id": sid}).status_code == 200
    url = f"/api/sessions/{sid}/demonstrations"
    ctx = {"width": 0.4, "direction": "clockwise"}
    for label, seed in (("", 0), ("named", 1)):
        r = client.post(url, json={"context": ctx, "label": label, "arrays": demo_json(seed=seed)})
        assert r.status_code == 201, r.text
    unnamed, named = client.get(url).json()
    when = time.strftime("%m-%d %H:%M:%S", time.localtime(unnamed["created"]))
    assert unnamed["label"] == "" and unnamed["title"] == f"demo · {when}"
    assert named["title"] == "named"
    # the same names in the 3D panel's pickers and list, no id anywhere
    scene = studio.scene
    options = scene._demo_pick.options[1:]
    assert options == (f"1. demo · {when} (0.4, clockwise)", "2. named (0.4, clockwise)")
    assert unnamed["id"] not in scene._demo_list.content
    assert f"| demo · {when} |" in scene._demo_list.content
    # and in the trash listing
    assert client.delete(f"{url}/{unnamed['id']}").status_code in (200, 204)
    [trashed] = client.get(f"{url}/trash").json()
    assert trashed["title"] == f"demo · {when}"
