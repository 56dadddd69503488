"""The freeze of issue 16: no task weight, target or gain can hold the control loop."""

from concurrent.futures import ThreadPoolExecutor

import pytest
from studio_helpers import client_fixture

from wbc.limits import MAX_WEIGHT

CARTESIAN = ["world~left_hand", "world~right_hand", "left_hand~right_hand"]


client = client_fixture(viser=True, viser_port=0, seed_examples=False)


def _health_within(client, seconds: float) -> dict:
    """``GET /api/health`` from another thread, answered within ``seconds``."""
    with ThreadPoolExecutor(1) as pool:
        r = pool.submit(client.get, "/api/health").result(timeout=seconds)
    assert r.status_code == 200
    return r.json()


def _wait_cycles(client, after: int) -> int:
    for _ in range(200):
        cycles = _health_within(client, 1.0)["cycles"]
        if cycles > after + 10:
            return cycles
    raise AssertionError("the control loop stopped")


def test_huge_weights_are_refused_and_the_loop_keeps_running(client):
    before = client.get("/api/controller/tasks").json()
    cycles = _health_within(client, 1.0)["cycles"]
    for name in CARTESIAN:
        r = client.patch(f"/api/controller/tasks/{name}", json={"weights": [1e12] * 6})
        assert r.status_code == 422 and r.json()["field"].startswith("weights"), r.json()
        assert "10000" in r.json()["detail"]  # the bound, wbc.limits.MAX_WEIGHT
        _wait_cycles(client, _health_within(client, 1.0)["cycles"])
    assert client.get("/api/controller/tasks").json() == before
    assert _wait_cycles(client, cycles) > cycles


def test_the_largest_accepted_weights_keep_the_loop_running(client):
    for name in CARTESIAN:
        r = client.patch(f"/api/controller/tasks/{name}", json={"weights": [MAX_WEIGHT] * 6})
        assert r.status_code == 200 and r.json()["weights"] == [MAX_WEIGHT] * 6
    r = client.put("/api/controller/targets/left_hand", json={"position": [0.5, 0.3, 0.4]})
    assert r.status_code == 200
    cycles = _health_within(client, 1.0)["cycles"]
    assert _wait_cycles(client, cycles) > cycles
    for name in CARTESIAN:
        r = client.patch(f"/api/controller/tasks/{name}", json={"weights": [0.0] * 6})
        assert r.status_code == 200


@pytest.mark.parametrize(
    "body, field",
    [
        ({"position": [1e308, 0.0, 0.5]}, "position"),
        ({"position": [0.5, 0.0, 0.5], "wxyz": [1e308, 1e308, 1e308, 1e308]}, "wxyz"),
        ({"position": [0.5, 0.0, 0.5], "wxyz": [0.0, 0.0, 0.0, 0.0]}, "wxyz"),
        ({"position": [0.5, 0.0, 0.5], "wxyz": [3.0, 0.0, 0.0, 0.0]}, "wxyz"),
    ],
)
def test_absurd_targets_are_refused_naming_the_field(client, body, field):
    before = client.get("/api/controller").json()["targets"]
    r = client.put("/api/controller/targets/left_hand", json=body)
    assert r.status_code == 422 and r.json()["field"].startswith(field), r.json()
    assert client.get("/api/controller").json()["targets"] == before


def test_far_obstacle_is_refused(client):
    r = client.put("/api/controller/obstacle", json={"position": [0.0, 1e300, 0.0]})
    assert r.status_code == 422 and r.json()["field"].startswith("position"), r.json()
