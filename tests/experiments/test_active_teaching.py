"""The active-teaching and context-identification experiments on their quick budgets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import experiments
from experiments import active_teaching
from learning.active import coverage_variance
from learning.demonstrator import family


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


def test_pool_contexts_are_the_grid_within_the_bodies():
    cells = active_teaching.pool_contexts("rotate_object")
    # widths 0.30, 0.40, 0.50 (within the object bodies) x direction x arms
    assert len(cells) == 3 * 2 * 3
    assert {c["width"] for c in cells.values()} == {0.30, 0.40, 0.50}
    fam = family("rotate_object")
    on_grid = {c for c, v in fam.contexts.items() if v["width"] in (0.30, 0.40, 0.50)}
    assert on_grid == {"R11", "R13", "R15", "R21", "R23", "R25", "R31", "R32", "R41", "R42"}
    for cid in on_grid:
        assert cells[cid] == fam.schema.validate(fam.contexts[cid])
    # HRC Carry is purely categorical: its pool is its table
    assert set(active_teaching.pool_contexts("hrc_carry")) == set(family("hrc_carry").contexts)
    # the held-out demonstration is never among the teaching ones
    assert active_teaching._teaching_indices() == [0, 1, 3, 4]


def test_active_teaching_quick(tmp_path):
    rep = active_teaching.run(tmp_path, quick=True)
    json.dumps(rep, allow_nan=False)
    m = rep["metrics"]
    for design in ("table", "pool"):
        assert Path(rep["plots"][f"hrc_carry/{design}"]).stat().st_size > 5000
    # Table design: 6 contexts, 2 to start, 4 added; every curve has its 5 points.
    keys = (
        "suggested_coverage",
        "suggested_epistemic",
        "suggested_integrated",
        "suggested_predictive",
        "grid_table_order",
        "oracle_greedy",
    )
    for key in keys:
        curve = [m[f"hrc_carry/table/{key}/mae_at_{n}"]["value"] for n in (4, 6, 8, 10, 12)]
        assert all(0.0 < e < 0.1 for e in curve), (key, curve)
    # From the same starts, the oracle's first pick is the best one any strategy made.
    first = {k: m[f"hrc_carry/table/{k}/mae_at_6"]["value"] for k in keys}
    assert first["oracle_greedy"] == min(first.values()), first
    # With every context taught the strategies fit the same model.
    finals = {
        m[f"hrc_carry/table/{k}/final_mae"]["value"]
        for k in ("suggested_epistemic", "grid_table_order")
    }
    assert len(finals) == 1
    # The look-ahead teaches the two contexts whose fit brings the rest under 1.5 cm:
    # from the two starts, two added contexts (the largest variance needs three).
    assert 0 < m["hrc_carry/table/suggested_integrated/demos_to_1.5cm"]["value"] <= 8
    # Pool design: one demonstration per step, from 2 to the budget.
    budget = active_teaching.POOL_BUDGET["hrc_carry"]
    for key in ("suggested_coverage", "suggested_epistemic", "grid_sweep"):
        curve = [m[f"hrc_carry/pool/{key}/mae_at_{n}"]["value"] for n in range(2, budget + 1)]
        assert all(0.0 < e < 0.1 for e in curve), (key, curve)
        # HRC's pool is its table: the error over the pool is the held-out error
        assert m[f"hrc_carry/pool/{key}/final_mae_pool"] == m[f"hrc_carry/pool/{key}/final_mae"]
    # every strategy starts from the same two demonstrations
    starts = {
        m[f"hrc_carry/pool/{k}/mae_at_2"]["value"] for k in ("suggested_coverage", "grid_sweep")
    }
    assert starts == {m["hrc_carry/pool/random/mae_at_2_median"]["value"]}
    assert set(rep["checks"]) == {
        f"hrc_carry ({d} design): suggestions reach 1.5 cm with >= 30 % fewer demonstrations"
        " than random"
        for d in ("table", "pool")
    }


def test_pool_suggestion_is_the_criterion_maximum():
    # The suggested context is where the shipped criterion, computed independently
    # from the model and the taught demonstrations, is largest among the free ones.
    teacher = active_teaching._PoolTeacher("hrc_carry")
    counts = np.zeros(len(teacher.ids), dtype=int)
    counts[[teacher.ids.index(c) for c in active_teaching.STARTS["hrc_carry"]]] = 1
    model = teacher.fit(counts)[0]
    free = np.arange(len(teacher.ids))
    pick = active_teaching._pool_suggested(teacher, "coverage")(model, counts, free)
    var = coverage_variance(model, teacher.train_set(counts), teacher.kappa, teacher.schema)
    assert var[pick] == var.max()
    # a context never taught is first (its combination of categories was never shown)
    assert counts[pick] == 0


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
