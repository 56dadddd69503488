"""The active-teaching and context-identification experiments on their quick budgets."""

from __future__ import annotations

import json

import experiments
from experiments import active_teaching


def test_registered():
    assert experiments.EXPERIMENTS["active-teaching"] == "experiments.active_teaching:run"
    assert (
        experiments.EXPERIMENTS["context-identification"]
        == "experiments.active_teaching:run_identification"
    )


def test_demonstrations_to_reach():
    assert active_teaching.demonstrations_to_reach([0.03, 0.02, 0.014]) == 8.0
    assert active_teaching.demonstrations_to_reach([0.03, 0.02]) == float("inf")


def test_taught_set_scores_the_same_in_any_order():
    # The fits are cached by the set of taught contexts, so the order in which a
    # strategy taught them must not change the model (the mixture's initialization
    # depends on the order of the samples).
    teacher = active_teaching._Teacher("hrc_carry")
    _, forward = teacher.fit(["H11", "H22", "H32"])
    teacher._cache.clear()
    _, backward = teacher.fit(["H32", "H22", "H11"])
    assert forward == backward


def test_active_teaching_quick(tmp_path):
    rep = active_teaching.run(tmp_path, quick=True)
    json.dumps(rep, allow_nan=False)
    m = rep["metrics"]
    assert (tmp_path / "active_teaching_hrc_carry.png").stat().st_size > 5000
    # HRC: 6 contexts, 2 to start, 4 added; every curve has its 5 points.
    keys = (
        "suggested_coverage",
        "suggested_epistemic",
        "suggested_integrated",
        "suggested_predictive",
        "grid_table_order",
        "oracle_greedy",
    )
    for key in keys:
        curve = [m[f"hrc_carry/{key}/mae_at_{n}"]["value"] for n in (4, 6, 8, 10, 12)]
        assert all(0.0 < e < 0.1 for e in curve), (key, curve)
    # From the same starts, the oracle's first pick is the best one any strategy made.
    first = {k: m[f"hrc_carry/{k}/mae_at_6"]["value"] for k in keys}
    assert first["oracle_greedy"] == min(first.values()), first
    # With every context taught the strategies fit the same model.
    finals = {
        m[f"hrc_carry/{k}/final_mae"]["value"] for k in ("suggested_epistemic", "grid_table_order")
    }
    assert len(finals) == 1
    # The look-ahead teaches the two contexts whose fit brings the rest under 1.5 cm:
    # from the two starts, two added contexts (the largest variance needs three).
    assert 0 < m["hrc_carry/suggested_integrated/demos_to_1.5cm"]["value"] <= 8
    assert set(rep["checks"]) == {
        "hrc_carry: suggestions reach 1.5 cm with >= 30 % fewer demonstrations"
    }


def test_context_identification_quick(tmp_path):
    rep = active_teaching.run_identification(tmp_path, quick=True)
    json.dumps(rep, allow_nan=False)
    m = rep["metrics"]
    for f in (25, 50, 100):
        assert 0.0 <= m[f"categorical_accuracy@{f}%"]["value"] <= 1.0
    # Rotate Object's width is visible from the start (the hands hold the object's ends).
    assert m["rotate_object/width/rmse@50%"]["value"] < 0.025
    assert m["novelty_auroc/min"]["value"] >= 0.9
    # Half-way, with the shrunk Student-t likelihood, Rotate Object's and Assembly's
    # categories are told (the plain standardized distance missed most of Assembly's
    # arms); HRC's tilt stays hard (a tilted demonstration may roll by almost nothing).
    assert m["rotate_object/categorical_accuracy@50%"]["value"] == 1.0
    assert m["assembly/categorical_accuracy@50%"]["value"] >= 0.85
    assert m["categorical_accuracy@50%"]["value"] >= 0.88
    # Scored by its own number of demonstrations, the held-out demonstration's context
    # (one fewer) lost the tilt to its neighbour even on the whole motion.
    assert m["hrc_carry/categorical_accuracy@100%"]["value"] >= 0.8
