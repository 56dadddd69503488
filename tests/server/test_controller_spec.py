"""The live controller as a spec through the API: edited weights act on the next cycles, an
invalid spec is refused with the field named and changes nothing, the spec is saved with
the session and travels in its archive."""

from __future__ import annotations

import copy
import io
import time
import zipfile

import numpy as np
import pytest
import yaml
from fastapi.testclient import TestClient

from server.app import create_app
from server.config import StudioConfig
from tests.wbc.test_spec import edited

PAIR = "left_hand~right_hand"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    config = StudioConfig(
        data_dir=tmp_path_factory.mktemp("data"),
        viser_port=0,
        rerun=False,
        seed_examples=False,
        robot="dual_panda",
    )
    with TestClient(create_app(config)) as c:
        body = {
            "name": "spec",
            "robot": "dual_panda",
            "task_frames": ["world", "left_hand", "right_hand"],
            "context_schema": [{"name": "w", "kind": "real", "unit": "m", "low": 0.0, "high": 1.0}],
        }
        sid = c.post("/api/sessions", json=body).json()["id"]
        assert c.put("/api/studio/session", json={"session_id": sid}).status_code == 200
        yield c


def wait_cycles(client, n=5, limit=60.0):
    loop = client.app.state.studio.loop
    start = loop.stats().cycles
    deadline = time.monotonic() + limit
    while loop.stats().cycles < start + n:
        assert time.monotonic() < deadline, "the live loop stopped cycling"
        time.sleep(0.02)


def live_row_weights(loop, name):
    """The row weights of task ``name`` in the live problem (what the solver weighs)."""
    for level in loop.control.scene.problem.levels:
        for task, rows in level.tasks:
            if task == name:
                return level.w[rows].copy()
    raise AssertionError(f"no task {name}")


def test_get_gives_the_live_controller(client):
    r = client.get("/api/controller/spec")
    assert r.status_code == 200
    out = r.json()
    assert out["spec"]["robot"] == "dual_panda"
    assert yaml.safe_load(out["yaml"]) == out["spec"]
    names = [t["name"] for t in out["spec"]["tasks"]]
    assert names == [
        "world~left_hand",
        "world~right_hand",
        PAIR,
        "avoid~left_hand",
        "avoid~right_hand",
        "posture",
    ]
    assert (out["spec"]["scene"]["type"], out["spec"]["solver"]["type"]) == ("velocity_qp", "qp")


def test_an_edited_spec_changes_the_live_weights_on_the_next_cycles(client):
    studio = client.app.state.studio
    spec = client.get("/api/controller/spec").json()["spec"]
    np.testing.assert_array_equal(live_row_weights(studio.loop, PAIR), np.zeros(6))
    new = [1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    spec["tasks"][2]["weights"] = new
    spec["tasks"][2]["activation"] = 0.8
    spec["tasks"][5]["weights"] = 0.002
    r = client.put("/api/controller/spec", json={"yaml": yaml.safe_dump(spec)})
    assert r.status_code == 200, r.text
    assert r.json()["spec"]["tasks"][2]["weights"] == new
    wait_cycles(client)
    ctrl = client.get("/api/controller").json()
    assert ctrl["task_weights"][PAIR] == new
    np.testing.assert_allclose(live_row_weights(studio.loop, PAIR), 0.8 * np.array(new), rtol=0)
    np.testing.assert_allclose(live_row_weights(studio.loop, "posture"), 0.002, rtol=0)
    assert ctrl["stats"]["diverged"] == 0
    # saved with the active session, and in its archive
    sid = studio.active_session_id
    saved = yaml.safe_load(studio.store.controller_spec(sid))
    assert saved["tasks"][2]["weights"] == new and saved["tasks"][2]["activation"] == 0.8
    data = client.get(f"/api/sessions/{sid}/export").content
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        assert yaml.safe_load(zf.read("controller.yaml")) == saved
    files = {"file": ("s.wbcs", data, "application/zip")}
    r = client.post("/api/sessions/import", files=files, data={"session_id": "0123456789ab"})
    assert r.status_code == 201, r.text
    assert yaml.safe_load(studio.store.controller_spec("0123456789ab")) == saved
    # a task patched through the API shows in the spec
    r = client.patch(f"/api/controller/tasks/{PAIR}", json={"weights": [0.0] * 6})
    assert r.status_code == 200
    assert client.get("/api/controller/spec").json()["spec"]["tasks"][2]["weights"] == [0.0] * 6


@pytest.mark.parametrize(
    "path,value,field,reason",
    [
        (["tasks", 2, "weights"], [1.0, 1.0, 1.0], "spec.tasks[2].weights", "expected 6 values"),
        (["tasks", 2, "tip"], "nose", "spec.tasks[2].tip", "nose"),
        (["tasks", 0, "tip"], "right_hand", "spec.tasks[0]", "chain"),
        (["solver", "type"], "hls", "spec.solver.type", "ignores the inequalities"),
        (["scene", "type"], "actuation_tsid", "spec.scene.type", "series-parallel"),
        (["robot"], "panda", "spec.robot", "live robot is 'dual_panda'"),
        (["rate_hz"], 100.0, "spec.rate_hz", "250 Hz"),
        (["tasks", 1, "activation"], 2.0, "spec.tasks[1].activation", "less than or equal"),
    ],
)
def test_an_invalid_spec_is_refused_with_the_field_and_changes_nothing(
    client, path, value, field, reason
):
    studio = client.app.state.studio
    before = client.get("/api/controller/spec").json()
    saved = studio.store.controller_spec(studio.active_session_id)
    control = studio.loop.control
    spec = edited(copy.deepcopy(before["spec"]), path, value)
    r = client.put("/api/controller/spec", json={"spec": spec})
    assert r.status_code == 422, r.text
    assert r.json()["field"] == field and reason in r.json()["detail"], r.json()
    assert client.get("/api/controller/spec").json() == before
    assert studio.loop.control is control
    assert studio.store.controller_spec(studio.active_session_id) == saved
    wait_cycles(client, 2)


def test_text_that_is_no_spec_is_refused(client):
    before = client.get("/api/controller/spec").json()
    for body, field in [
        ({"yaml": "tasks: [unclosed"}, "spec"),
        ({"yaml": "- a list"}, "spec"),
        ({"spec": {"robot": "dual_panda"}, "yaml": "x: 1"}, None),
    ]:
        r = client.put("/api/controller/spec", json=body)
        assert r.status_code == 422, r.text
        if field is not None:
            assert r.json()["field"] == field, r.json()
    assert client.get("/api/controller/spec").json() == before
