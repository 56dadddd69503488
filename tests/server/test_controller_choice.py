"""Scene and solver of the live loop, chosen from the API: every fitting pair tracks."""

import numpy as np
import pytest
from studio_helpers import client_fixture, wait_sim

import robots
from server.live import LIVE_SCENES, check_controller

FITTING = {
    ("velocity", "hls"),
    ("velocity", "qp"),
    ("velocity_qp", "qp"),
    ("acceleration", "hls"),
    ("acceleration", "qp"),
    ("acceleration_tsid", "qp"),
}


client = client_fixture(viser=True, viser_port=0, seed_examples=False, robot="dual_panda")


def test_choices_list_every_pair_with_the_reason_when_it_does_not_fit(client):
    choices = client.get("/api/controller/scenes").json()
    assert {(c["scene"], c["solver"]) for c in choices} == {
        (s, v) for s in LIVE_SCENES for v in ("hls", "qp")
    }
    assert {(c["scene"], c["solver"]) for c in choices if c["available"]} == FITTING
    reasons = {(c["scene"], c["solver"]): c["reason"] for c in choices if not c["available"]}
    assert "joint position and velocity limits" in reasons[("velocity_qp", "hls")]
    assert "friction cones and torque limits" in reasons[("acceleration_tsid", "hls")]


def test_combinations_that_do_not_fit_are_refused_and_change_nothing(client):
    before = client.get("/api/controller").json()
    cases = [
        ({"scene": "velocity_qp", "solver": "hls"}, "solver", "ignores the inequalities"),
        ({"scene": "actuation_tsid"}, "scene", "series-parallel hybrid"),
        ({"scene": "levitation"}, "scene", "not a live scene"),
        ({"solver": "simplex"}, "solver", "unknown solver"),
        ({"scene": "velocity", "speed": 3}, "speed", "Extra inputs"),
    ]
    for body, field, reason in cases:
        r = client.put("/api/controller/scene", json=body)
        assert r.status_code == 422, r.text
        assert r.json()["field"] == field and reason in r.json()["detail"], r.json()
    after = client.get("/api/controller").json()
    assert (after["scene"], after["solver"], after["controller"]) == (
        before["scene"],
        before["solver"],
        before["controller"],
    )
    assert (after["scene"], after["solver"]) == ("velocity_qp", "qp")


def test_acceleration_without_tsid_is_refused_on_a_floating_base():
    g1 = robots.load("g1")
    with pytest.raises(ValueError, match="scene: 'acceleration' gives no torques"):
        check_controller(g1, "acceleration", "qp")
    check_controller(g1, "acceleration_tsid", "qp")


@pytest.mark.parametrize("scene,solver", sorted(FITTING) + [("velocity_qp", "qp")])
def test_the_hand_tracks_after_a_switch(client, scene, solver):
    before = client.get("/api/controller").json()
    r = client.put("/api/controller/scene", json={"scene": scene, "solver": solver})
    assert r.status_code == 200, r.text
    ctrl = r.json()
    assert (ctrl["scene"], ctrl["solver"]) == (scene, solver)
    assert ctrl["torque_mode"] == scene.startswith("acceleration")
    # the targets carried over: the switch itself moves nothing
    for frame in ("left_hand", "right_hand"):
        np.testing.assert_allclose(
            ctrl["targets"][frame]["position"], before["targets"][frame]["position"], atol=1e-12
        )
    hand = np.array(before["targets"]["left_hand"]["position"])
    right = np.array(before["targets"]["right_hand"]["position"])
    # alternate the direction so that repeated moves stay in the workspace
    sign = 1.0 if hand[2] < 1.1 else -1.0
    goal = hand + sign * np.array([0.0, 0.04, 0.05])
    assert (
        client.put(
            "/api/controller/targets/left_hand", json={"position": goal.tolist()}
        ).status_code
        == 200
    )
    ctrl = wait_sim(client, 2.5)
    reached = np.array(ctrl["poses"]["left_hand"]["position"])
    held = np.array(ctrl["poses"]["right_hand"]["position"])
    assert np.linalg.norm(reached - goal) < 3e-3, (scene, solver, reached - goal)
    assert np.linalg.norm(held - right) < 3e-3, (scene, solver, held - right)
    assert ctrl["stats"]["diverged"] == 0


def test_trajectories_stay_on_velocity_scenes(client):
    studio = client.app.state.studio
    loop = studio.loop
    r = client.post(
        "/api/sessions",
        json={
            "name": "torque",
            "robot": "dual_panda",
            "task_frames": ["world", "left_hand"],
            "context_schema": [{"name": "w", "kind": "real", "unit": "m", "low": 0.0, "high": 1.0}],
        },
    )
    sid = r.json()["id"]
    # a trajectory playing when a torque-level scene comes in ends; the hand holds there
    name = loop.world_tasks["left_hand"]
    start = loop.targets()["left_hand"]
    path = [loop._world_M_root.actInv(start)] * 2
    loop.play(np.array([0.0, 5.0]), {name: path})
    assert loop.playing
    assert client.put("/api/controller/scene", json={"scene": "acceleration"}).status_code == 200
    assert not loop.playing
    held = np.array(client.get("/api/controller").json()["targets"]["left_hand"]["position"])
    assert np.linalg.norm(held - start.translation) < 2e-3
    # executing a reproduction in torque mode is refused before anything is computed or stored
    body = {"model_id": "abcdefabcdef", "context": {"w": 0.5}, "execute": True}
    r = client.post(f"/api/sessions/{sid}/reproduce", json=body)
    assert r.status_code == 422 and r.json()["field"] == "execute", r.json()
    assert "velocity-level scenes" in r.json()["detail"]
    assert studio.store.list_reproductions(sid) == []
    with pytest.raises(ValueError, match="execute: trajectories run on velocity-level scenes"):
        loop.play(np.array([0.0, 1.0]), {name: path})
    assert client.put("/api/controller/scene", json={"scene": "velocity_qp"}).status_code == 200
    assert not loop.torque_mode
