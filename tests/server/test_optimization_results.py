"""Optimization results through the API: view, side-by-side metrics, Apply; Fit checks."""

import time

import numpy as np
import pytest
from metrics_out import write_metrics
from studio_helpers import client_fixture, demo_ids, small_optimize_body, sse_events

client = client_fixture(viser=True, viser_port=0)


@pytest.fixture(scope="module")
def session(client):
    return client.get("/api/studio").json()["active_session"]


def _listing(client, sid):
    return (
        client.get("/api/jobs").json(),
        client.get(f"/api/sessions/{sid}/models").json(),
    )


def test_fit_refuses_bad_hyperparameters_before_any_job(client, session):
    sid = session["id"]
    before = _listing(client, sid)
    bad = [
        ({"hyperparameters": {"n_components": -3}}, "params.hyperparameters.n_components"),
        ({"hyperparameters": {"n_components": 0}}, "params.hyperparameters.n_components"),
        ({"hyperparameters": {"n_components": 2.5}}, "params.hyperparameters.n_components"),
        ({"hyperparameters": {"n_components": "three"}}, "params.hyperparameters.n_components"),
        ({"hyperparameters": {"n_components": True}}, "params.hyperparameters.n_components"),
        ({"hyperparameters": {"n_components": 10**6}}, "params.hyperparameters.n_components"),
        ({"hyperparameters": {"reg_covar": -1.0}}, "params.hyperparameters.reg_covar"),
        ({"hyperparameters": {"attractor_onset": 1.5}}, "params.hyperparameters.attractor_onset"),
        ({"hyperparameters": {"factorize": "arm"}}, "params.hyperparameters.factorize"),
        ({"hyperparameters": {"phase_input": "yes"}}, "params.hyperparameters.phase_input"),
        ({"hyperparameters": {"mode": "time"}}, "params.hyperparameters.factorize"),
        ({"hyperparameters": {"wings": 1}}, "params.hyperparameters.wings"),
        ({"model": "promp", "hyperparameters": {"n_basis": 0}}, "params.hyperparameters.n_basis"),
        (
            {"model": "promp", "hyperparameters": {"factorize": "pair"}},
            "params.hyperparameters.factorize",
        ),
        ({"grid": {"n_components": [3, -1]}}, "params.grid.n_components.1"),
        ({"grid": {"reg_covar": [0.1, "x"]}}, "params.grid.reg_covar.1"),
        ({"grid": {"mode": ["autonomous", "time"]}}, "params.grid.mode.1"),
    ]
    for body, field in bad:
        r = client.post(f"/api/sessions/{sid}/models/fit", json=body)
        assert r.status_code == 422, (body, r.text)
        out = r.json()
        assert out["field"] == field, out
        assert "Traceback" not in out["detail"] and "/" not in out["detail"].split(":")[0]
    # NaN is not JSON, but Python's and JavaScript's encoders can write it
    raw = '{"hyperparameters": {"reg_covar": NaN}}'
    r = client.post(
        f"/api/sessions/{sid}/models/fit",
        content=raw,
        headers={"Content-Type": "application/json"},
    )
    assert r.status_code == 422, r.text
    assert r.json()["field"] == "params.hyperparameters.reg_covar"
    assert "finite" in r.json()["detail"]
    r = client.post(f"/api/sessions/{sid}/models/fit", json={"hyperparameters": {}, "extra": 1})
    assert r.status_code == 422 and r.json()["field"] == "extra"
    assert _listing(client, sid) == before  # no job queued, no model stored


def test_model_kinds_describe_the_fit_dialog(client, session):
    kinds = client.get(f"/api/sessions/{session['id']}/models/kinds").json()
    assert [k["kind"] for k in kinds] == ["gmr", "promp"]
    gmr = {h["name"]: h for h in kinds[0]["hyperparameters"]}
    from learning.models.presets import GMR_DEFAULTS

    for name, value in GMR_DEFAULTS.items():  # the presets are the shown defaults
        assert gmr[name]["default"] == value and gmr[name]["preset"], name
    n = gmr["n_components"]
    assert (n["type"], n["low"], n["high"]) == ("integer", 1, 200)
    assert gmr["factorize"]["options"] == ["joint", "pair"]
    assert gmr["phase_input"]["type"] == "boolean" and gmr["n_components"]["description"]


def test_model_list_carries_the_loco_score(client, session):
    sid = session["id"]
    picked = demo_ids(client, sid, "cw", widths=(0.3, 0.5))
    body = {"hyperparameters": {"n_components": 3}, "n_samples": 30, "demonstrations": picked}
    r = client.post(f"/api/sessions/{sid}/models/fit", json=body)
    assert r.status_code == 202, r.text
    events = sse_events(client, f"/api/jobs/{r.json()['id']}/events", timeout=300)
    assert events[-1]["state"] == "succeeded", events[-1]["error"]
    mid = events[-1]["result"]["model_id"]
    listed = {m["id"]: m for m in client.get(f"/api/sessions/{sid}/models").json()}
    m = listed[mid]
    card = m["metrics"]["card"]
    assert m["kind"] == "gmr" and m["hyperparameters"]["n_components"] == 3
    assert len(card["per_context"]) == 2  # one fold per demonstrated context
    assert (
        m["loco_mae"]
        == card["score"]
        == pytest.approx(np.mean([c["position_mae"] for c in card["per_context"]]), rel=1e-12)
    )
    assert 0 < m["loco_mae"] < 0.5 and m["loco_rotation_mae"] == card["rotation_score"]
    assert m["flags"] == card["flags"] and m["created"] > 0
    assert client.get(f"/api/sessions/{sid}/models/{mid}").json() == m


def _wait_run(client, sid, job_id):
    events = sse_events(client, f"/api/jobs/{job_id}/events", timeout=600)
    assert events[-1]["state"] == "succeeded", events[-1]["error"]
    rid = events[-1]["result"]["optimization_run_id"]
    r = client.get(f"/api/sessions/{sid}/optimizations/{rid}")
    assert r.status_code == 200, r.text
    return r.json()


def test_optimize_view_side_by_side_and_apply(client, session):
    sid = session["id"]
    model = client.get(f"/api/sessions/{sid}/models").json()[0]
    r = client.post(
        f"/api/sessions/{sid}/optimize",
        json=small_optimize_body(model["id"]),
    )
    assert r.status_code == 202, r.text
    run = _wait_run(client, sid, r.json()["id"])
    init, opt = np.array(run["initial"]), np.array(run["optimized"])
    assert init.shape == opt.shape == (3, 40) and len(run["phase"]) == 40
    assert 0 <= opt.min() and opt.max() <= 1 and run["cost"] == "f2"
    assert run["best_cost"] <= run["seed_cost"]
    if run["seed_kept"]:
        assert np.array_equal(init, opt)
    # side by side: the same rollouts, the objective of each profile as the run measured it
    kin = run["comparison"]["kinematic"]
    assert kin["initial"]["costs"]["f2"] == pytest.approx(run["seed_cost"], rel=1e-9)
    assert kin["optimized"]["costs"]["f2"] <= kin["initial"]["costs"]["f2"]
    terms = kin["optimized"]["terms"]
    assert kin["optimized"]["costs"]["f2"] == pytest.approx(
        (terms["tracking"] + terms["goal"]) / 2, rel=1e-9
    )
    phys = run["comparison"]["physics"]
    assert set(phys) == {"initial", "optimized"}
    for m in phys.values():
        assert set(m["tasks"]) == set(run["tasks"]) and m["duration_s"] > 0
    # unknown runs are 404, a bad profile 422, and neither touches the robot
    assert client.get(f"/api/sessions/{sid}/optimizations/0123456789ab").status_code == 404
    bad = client.post(f"/api/sessions/{sid}/optimizations/{run['id']}/apply", json={"profile": "x"})
    assert bad.status_code == 422 and bad.json()["field"] == "profile"
    assert client.get("/api/controller").json()["playing"] is False

    # Apply: the live task weights follow the optimized profile
    r = client.post(f"/api/sessions/{sid}/optimizations/{run['id']}/apply", json={})
    assert r.status_code == 200, r.text
    applied = r.json()
    assert applied["profile"] == "optimized" and applied["tasks"] == run["tasks"]
    assert np.allclose(applied["weights"], opt)
    times = np.array(applied["times"])
    assert times[0] == pytest.approx(applied["approach_s"])
    assert times[-1] == pytest.approx(applied["approach_s"] + applied["duration_s"])
    t0 = applied["started_at"]
    samples = []
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        ctrl = client.get("/api/controller").json()
        tau = ctrl["time"] - t0
        if tau > times[-1]:
            break
        if times[0] + 0.05 < tau < times[-1] - 0.05:
            samples.append((tau, ctrl["task_weights"]))
        time.sleep(0.05)
    assert len(samples) >= 5, len(samples)
    # the loop's clock, its weights and the hand-over are read at most a few cycles apart:
    # each live weight equals the profile at a time within 50 ms of the sampled one
    shifts = np.linspace(-0.05, 0.05, 201)
    worst, offsets = 0.0, []
    for tau, weights in samples:
        for j, name in enumerate(applied["tasks"]):
            w = np.array(weights[name])
            assert np.ptp(w) < 1e-12  # one priority for all six variables
            gap = np.abs(np.interp(tau - shifts, times, opt[j]) - w[0])
            assert gap.min() < 1e-9, (name, tau, w[0])
            worst = max(worst, float(gap.min()))
            offsets.append(float(shifts[np.argmin(gap)]))
    write_metrics(
        "optimization_apply",
        {
            "samples": len(samples),
            "max_weight_error": worst,
            "median_time_offset_s": float(np.median(offsets)),
            "seed_cost": run["seed_cost"],
            "best_cost": run["best_cost"],
            "seed_kept": run["seed_kept"],
            "physics_cost": {k: v["costs"]["f2"] for k, v in phys.items()},
        },
    )
    client.post("/api/controller/reset", headers={"X-WBC-Studio": "1"})


def test_a_stored_run_of_another_shape_is_a_409_and_plays_nothing(client, session):
    sid = session["id"]
    store = client.app.state.studio.store
    model = client.get(f"/api/sessions/{sid}/models").json()[0]
    junk = store.add_optimization_run(sid, {"cost": "f1"}, {"best": 1}, model_id=model["id"])
    r = client.get(f"/api/sessions/{sid}/optimizations/{junk.id}")
    assert r.status_code == 409 and junk.id in r.json()["detail"], r.text
    r = client.post(f"/api/sessions/{sid}/optimizations/{junk.id}/apply", json={})
    assert r.status_code == 409 and junk.id in r.json()["detail"], r.text
    assert client.get("/api/controller").json()["playing"] is False
