"""The assistant API: model cards and comparison, suggestions, identification."""

import time

import numpy as np
import pytest
from studio_helpers import client_fixture

from learning.active import predictive_variance
from learning.evaluation import ModelCard, evaluate
from learning.models.gmr_policy import GMRPolicy
from server.learn import default_hyperparameters, model_to_bytes

client = client_fixture(viser=True, viser_port=0)


@pytest.fixture(scope="module")
def fitted(client):
    """The example session with a good and a deliberately bad (K = 1) model, both carded."""
    st = client.app.state.studio
    session = client.get("/api/studio").json()["active_session"]
    sid = session["id"]
    info = st.store.get_session(sid)
    schema = info.schema
    data = st.services.assistant.training_set(sid)
    ids = [d.id for d in st.store.list_demonstrations(sid)]
    hyper = default_hyperparameters("gmr")
    out = {"sid": sid, "example_model": st.store.list_models(sid)[0].id}
    for name, params in (
        ("good", hyper),
        ("bad", {**hyper, "n_components": 1, "factorize": "joint", "phase_input": False}),
    ):
        model = GMRPolicy(**params)
        model.schema_, model.names_ = schema, list(data.names)
        model.fit_set(data)
        card = evaluate(model, data, ids)
        m = st.store.add_model(
            sid,
            "gmr",
            model_to_bytes(model),
            hyperparameters=params,
            metrics={"card": card.to_dict(), "loco_mae": card.score},
            demonstrations=ids,
        )
        out[name], out[name + "_card"], out[name + "_model"] = m.id, card, model
    # A model stored without a card (as one fitted before cards existed).
    blob = model_to_bytes(out["good_model"])
    out["uncarded"] = st.store.add_model(sid, "gmr", blob, hyperparameters=hyper).id
    out["schema"] = schema
    return out


def test_comparison_recommends_the_best_and_flags_the_single_component(client, fitted):
    sid = fitted["sid"]
    r = client.get(f"/api/sessions/{sid}/models-comparison")
    assert r.status_code == 200, r.text
    body = r.json()
    good, bad = fitted["good_card"], fitted["bad_card"]
    # The shipped example model carries its card: the best held-out score of the three.
    example = ModelCard.from_dict(
        client.app.state.studio.store.get_model(sid, fitted["example_model"]).metrics["card"]
    )
    cards = {fitted["example_model"]: example, fitted["good"]: good, fitted["bad"]: bad}
    best = min(cards, key=lambda k: cards[k].score)
    assert body["recommended"] == best, ({k: c.score for k, c in cards.items()}, body)
    assert body["ranking"] == sorted(cards, key=lambda k: cards[k].score)
    assert body["ranking"][-1] == fitted["bad"]
    assert body["flags"][fitted["bad"]] and not body["flags"][fitted["good"]]
    assert not body["flags"][fitted["example_model"]]
    assert body["without_card"] == [fitted["uncarded"]]
    assert body["scores"][fitted["good"]] == pytest.approx(good.score)
    card = client.get(f"/api/sessions/{sid}/models/{fitted['good']}/card").json()
    assert card["n_contexts"] == 10 and len(card["per_context"]) == 10
    assert set(card["per_pair"]) == {"base-left_hand", "base-right_hand", "left_hand-right_hand"}
    assert card["score"] == pytest.approx(np.mean([c["position_mae"] for c in card["per_context"]]))
    r = client.get(f"/api/sessions/{sid}/models/{fitted['uncarded']}/card")
    assert r.status_code == 404 and "refit" in r.json()["detail"]


def test_suggestions_rank_the_uncertain_contexts(client, fitted):
    sid, mid = fitted["sid"], fitted["good"]
    r = client.get(f"/api/sessions/{sid}/models/{mid}/suggestions", params={"n": 4, "n_grid": 7})
    assert r.status_code == 200, r.text
    body = r.json()
    var = np.array(body["map"]["variance"])
    assert var.shape == (6, 7) and len(body["map"]["categories"]) == 6
    sugg = body["suggestions"]
    assert [s["rank"] for s in sugg] == [1, 2, 3, 4]
    assert sugg[0]["variance"] == pytest.approx(var.max())
    variances = [s["variance"] for s in sugg]
    assert variances == sorted(variances, reverse=True)
    # The never demonstrated arms (left, right) are where the model knows least.
    assert sugg[0]["context"]["arms"] != "both"
    assert body["criterion"] == "coverage"
    model, schema = fitted["good_model"], fitted["schema"]
    for s in sugg:  # the default criterion keeps the model's predictive variance next to it
        assert s["predictive_variance"] == pytest.approx(
            predictive_variance(model, schema.encode(s["context"]))
        )
        assert s["variance"] >= s["predictive_variance"]
    r = client.get(
        f"/api/sessions/{sid}/models/{mid}/suggestions",
        params={"n": 2, "n_grid": 5, "criterion": "predictive"},
    )
    assert r.status_code == 200, r.text
    for s in r.json()["suggestions"]:
        assert s["variance"] == s["predictive_variance"]
        assert s["variance"] == pytest.approx(
            predictive_variance(model, schema.encode(s["context"]))
        )


def test_unknown_ids_and_bad_queries(client, fitted):
    sid, mid = fitted["sid"], fitted["good"]
    for path in (
        f"/api/sessions/0123456789ab/models/{mid}/suggestions",
        f"/api/sessions/{sid}/models/0123456789ab/suggestions",
        f"/api/sessions/{sid}/models/0123456789ab/card",
        "/api/sessions/nope/models-comparison",
        f"/api/sessions/{sid}/demonstrations/0123456789ab/identification",
    ):
        assert client.get(path).status_code == 404, path
    for params, field in (({"criterion": "entropy"}, "criterion"), ({"n": 0}, "n")):
        r = client.get(f"/api/sessions/{sid}/models/{mid}/suggestions", params=params)
        assert r.status_code == 422 and r.json()["field"] == field, r.json()
    assert client.get("/api/recording/identification").status_code == 404


def test_identification_of_stored_and_uploaded_demonstrations(client, fitted):
    sid = fitted["sid"]
    demos = client.get(f"/api/sessions/{sid}/demonstrations").json()
    for d in demos[1::4]:
        r = client.get(
            f"/api/sessions/{sid}/demonstrations/{d['id']}/identification",
            params={"fraction": 0.5},
        )
        assert r.status_code == 200, r.text
        res = r.json()
        assert res["context"]["direction"] == d["context"]["direction"]
        assert abs(res["real"]["width"]["mean"] - d["context"]["width"]) < 0.02
        assert not res["novel"]
    arrays = client.get(f"/api/sessions/{sid}/demonstrations/{demos[3]['id']}").json()["arrays"]
    r = client.post(f"/api/sessions/{sid}/identification", json={"arrays": arrays, "fraction": 0.5})
    assert r.status_code == 200, r.text
    assert r.json()["context"]["direction"] == demos[3]["context"]["direction"]
    bad = {**arrays, "pairs": list(reversed(arrays["pairs"]))}
    r = client.post(f"/api/sessions/{sid}/identification", json={"arrays": bad})
    assert r.status_code == 422 and r.json()["field"] == "arrays.pairs"
    r = client.post(f"/api/sessions/{sid}/identification", json={"arrays": arrays, "fraction": 0})
    assert r.status_code == 422 and r.json()["field"] == "fraction"


def test_live_identification_while_recording(client, fitted):
    sid = fitted["sid"]
    ctx = {"width": 0.4, "direction": "cw", "arms": "both"}
    r = client.post("/api/recording/start", json={"session_id": sid, "context": ctx})
    assert r.status_code == 200, r.text
    try:
        time.sleep(1.0)
        r = client.get("/api/recording/identification")
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["session_id"] == sid
        res = body["identification"]
        assert res is not None
        assert sum(res["posterior"].values()) == pytest.approx(1.0)
        assert set(res["categorical"]) == {"direction", "arms"}
    finally:
        client.app.state.studio.services.recording.cancel()
    assert client.get("/api/recording/identification").status_code == 404
