import time

import numpy as np
import pytest
from studio_helpers import client_fixture, demo_ids, small_optimize_body, sse_events

client = client_fixture(viser=True, viser_port=0)


@pytest.fixture(scope="module")
def example(client):
    return client.get("/api/studio").json()["active_session"]


def test_fresh_store_opens_on_the_example_session(client, example):
    assert example["name"] == "Rotate Object (example)" and example["robot"] == "dual_panda"
    assert example["task_frames"] == ["base", "left_hand", "right_hand"]
    demos = client.get(f"/api/sessions/{example['id']}/demonstrations").json()
    assert len(demos) == 20 and all(d["source"] == "scripted" for d in demos)
    contexts = {(d["context"]["width"], d["context"]["direction"]) for d in demos}
    widths = (0.3, 0.35, 0.4, 0.45, 0.5)
    assert contexts == {(w, d) for w in widths for d in ("cw", "acw")}
    # held box: the hands' distance equals its width at the end of every demonstration
    for d in demos[::4]:
        arrays = client.get(f"/api/sessions/{example['id']}/demonstrations/{d['id']}").json()
        rel = np.array(arrays["arrays"]["poses"])[:, 2, :3]
        assert abs(np.linalg.norm(rel[-1]) - d["context"]["width"]) < 5e-3
    models = client.get(f"/api/sessions/{example['id']}/models").json()
    assert len(models) == 1 and models[0]["kind"] == "gmr"
    assert models[0]["metrics"]["n_demonstrations"] == 20
    # the live end-effector tasks are rooted at the session's first frame
    tasks = [t["name"] for t in client.get("/api/controller/tasks").json()]
    assert tasks == [
        "base~left_hand",
        "base~right_hand",
        "left_hand~right_hand",
        "avoid~left_hand",
        "avoid~right_hand",
        "posture",
    ]


def test_reproduce_an_unseen_context_on_the_live_robot(client, example):
    sid = example["id"]
    model = client.get(f"/api/sessions/{sid}/models").json()[0]
    start = np.array(client.get("/api/controller").json()["poses"]["left_hand"]["position"])
    r = client.post(
        f"/api/sessions/{sid}/reproduce",
        json={
            "model_id": model["id"],
            "context": {"width": 0.375, "direction": "acw", "arms": "both"},
            "execute": True,
        },
    )
    assert r.status_code == 200, r.text
    rep = r.json()
    x, prio = np.array(rep["x"]), np.array(rep["priorities"])
    assert x.shape == prio.shape == (len(rep["t"]), 18) and rep["executed"]
    assert np.all(prio >= 0) and np.all(prio <= 1) and prio.max() > prio.min()
    assert rep["names"][12] == "left_hand-right_hand/x"
    assert client.get("/api/controller").json()["playing"] is True
    # the robot first moves from the default posture to the demonstrated start
    assert rep["start"] == "predicted" and rep["approach_s"] > 1.0
    deadline = time.monotonic() + 20.0
    moved = 0.0
    while moved <= 0.05 and time.monotonic() < deadline:
        time.sleep(0.25)
        ctrl = client.get("/api/controller").json()
        moved = np.linalg.norm(np.array(ctrl["poses"]["left_hand"]["position"]) - start)
    assert moved > 0.05
    # the live task weights are the predicted priorities of the current sample
    w = np.array(ctrl["task_weights"]["left_hand~right_hand"])
    assert np.all(w >= 0) and np.all(w <= 1) and np.any(w > 0)
    stored = client.get(f"/api/sessions/{sid}").json()
    assert stored["n_models"] == 1
    bad = [
        (
            {"model_id": model["id"], "context": {"width": 0.9, "direction": "cw", "arms": "both"}},
            "context.width",
        ),
        ({"model_id": model["id"], "context": {"width": 0.4, "arms": "both"}}, "context.direction"),
        (
            {
                "model_id": "0123456789ab",
                "context": {"width": 0.4, "direction": "cw", "arms": "both"},
            },
            None,
        ),
    ]
    for body, field in bad:
        r = client.post(f"/api/sessions/{sid}/reproduce", json=body)
        assert r.status_code in (404, 422) and r.json()["field"] == field, r.json()


def test_fit_job_over_sse_stores_a_model(client, example):
    sid = example["id"]
    two_contexts = demo_ids(client, sid, "cw", widths=(0.3, 0.5))
    assert len(two_contexts) == 4
    before_models = client.get(f"/api/sessions/{sid}/models").json()
    before_jobs = client.get("/api/jobs").json()
    bad = [
        ({"grid": {"wings": [1, 2]}}, "params.grid.wings"),
        ({"hyperparameters": {"wings": 1}}, "params.hyperparameters.wings"),
        ({"n_samples": 5}, "params.n_samples"),
        ({"grid": {"n_components": list(range(1, 100))}}, "params.grid"),
        ({"demonstrations": ["0123456789ab", two_contexts[0]]}, "params.demonstrations"),
        ({"demonstrations": two_contexts[:1]}, "params.demonstrations"),
        ({"model": "svm"}, "model"),
    ]
    for body, field in bad:
        r = client.post(f"/api/sessions/{sid}/models/fit", json=body)
        assert r.status_code == 422 and r.json()["field"] == field, r.json()
    assert client.get("/api/jobs").json() == before_jobs
    body = {"grid": {"n_components": [3, 5]}, "n_samples": 30, "demonstrations": two_contexts}
    r = client.post(f"/api/sessions/{sid}/models/fit", json=body)
    assert r.status_code == 202, r.text
    events = sse_events(client, f"/api/jobs/{r.json()['id']}/events", timeout=120)
    assert events[-1]["state"] == "succeeded", events[-1]["error"]
    progress = [e["progress"] for e in events]
    assert progress == sorted(progress)
    result = events[-1]["result"]
    assert len(result["candidates"]) == 2 and result["metrics"]["n_contexts"] == 2
    assert result["hyperparameters"]["n_components"] in (3, 5)
    models = client.get(f"/api/sessions/{sid}/models").json()
    assert len(models) == len(before_models) + 1
    new = models[-1]
    assert new["id"] == result["model_id"] and new["demonstrations"] == two_contexts
    assert new["metrics"]["cv_mae"] == min(c["mean"] for c in result["candidates"])
    card = new["metrics"]["card"]  # the fit job scores the model by leave-one-context-out
    assert card["n_contexts"] == 2 and len(card["per_context"]) == 2
    assert new["metrics"]["loco_mae"] == card["score"] and card["fit_time_s"] > 0
    # the job's rerun recording is kept with the session
    from pathlib import Path

    studio = client.app.state.studio
    rrd = Path(studio.store.job_recording_path(studio.store.get_job(events[-1]["id"])))
    assert rrd.exists() and rrd.stat().st_size > 1000
    blob = client.get(f"/api/sessions/{sid}/models/{new['id']}/file").content
    from server.learn import model_from_bytes

    assert (
        model_from_bytes(blob).get_params()["n_components"]
        == new["hyperparameters"]["n_components"]
    )


def test_optimize_priorities_job(client, example):
    sid = example["id"]
    model = client.get(f"/api/sessions/{sid}/models").json()[0]
    before = client.get(f"/api/sessions/{sid}/optimizations").json()
    for body, field in [
        ({"model_id": model["id"], "cost": "f9"}, "cost"),
        ({"model_id": model["id"], "popsize": 1}, "params.popsize"),
        ({"model_id": "0123456789ab"}, None),
        (
            {"model_id": model["id"], "context": {"width": 2.0, "direction": "cw", "arms": "both"}},
            "context.width",
        ),
    ]:
        r = client.post(f"/api/sessions/{sid}/optimize", json=body)
        assert r.status_code in (404, 422) and r.json()["field"] == field, r.json()
    r = client.post(
        f"/api/sessions/{sid}/optimize",
        json=small_optimize_body(model["id"]),
    )
    assert r.status_code == 202, r.text
    events = sse_events(client, f"/api/jobs/{r.json()['id']}/events", timeout=300)
    last = events[-1]
    assert last["state"] == "succeeded", last["error"]
    assert last["result"]["rollouts"] == 18
    runs = client.get(f"/api/sessions/{sid}/optimizations").json()
    assert len(runs) == len(before) + 1
    run = runs[-1]["result"]
    assert [g["generation"] for g in run["history"]] == [0, 1, 2]
    best = [g["best"] for g in run["history"]]
    assert best == sorted(best, reverse=True)
    # the answer is CMA-ES's best, or the seed when no candidate beat it
    assert run["best_cost"] == (run["seed_cost"] if run["seed_kept"] else best[-1])
    assert run["best_cost"] <= run["seed_cost"]
    prio = np.array(run["priorities"])
    assert prio.shape == (3, 40) and prio.min() >= 0 and prio.max() <= 1
    assert run["tasks"] == ["base~left_hand", "base~right_hand", "left_hand~right_hand"]
