"""Model cards: leave-one-context-out scores, baselines, flags and the recommendation."""

import numpy as np
import pytest

from learning.evaluation import (
    ModelCard,
    NearestDemonstration,
    compare,
    evaluate,
    loco_errors,
)
from learning.models.gmr_policy import GMRPolicy
from learning.models.promp import ProMPPolicy
from learning.preprocessing import prepare
from learning.selection import grid_search, reproduction_mae
from tests.learning.toy import SCHEMA, make_set

S = 60


@pytest.fixture(scope="module")
def data():
    # Four widths x two directions, 4 demonstrations each: 8 contexts to hold out.
    demos = make_set([0.25, 0.35, 0.45, 0.55], per_context=4, seed=3)
    return prepare(demos, SCHEMA, n_samples=S, speed_threshold=None)


def _gmr(**kw):
    base = dict(
        n_components=6,
        reg_covar=0.2,
        context_reg=0.3,
        phase_input=True,
        context_metric="relevance",
        max_iter=100,
        random_state=0,
    )
    base.update(kw)
    return GMRPolicy(**base)


def test_scores_equal_a_direct_leave_one_context_out_computation(data):
    model = ProMPPolicy(n_basis=8, n_components=2)
    model.schema_ = SCHEMA
    folds = loco_errors(model, data)
    groups = data.context_groups()
    assert len(folds) == len(groups) == 8
    pos = [j for j, n in enumerate(data.names) if n.split("/")[1] in ("x", "y", "z")]
    # Independent path: the grid search's own folds over the position columns.
    search = grid_search(model, {}, data, columns=pos, refit=False)
    np.testing.assert_allclose(
        [f.position_mae for f in folds], search.candidates[0]["scores"], rtol=1e-12
    )
    # And by hand for one fold, with the selection module's MAE on all position columns.
    g = groups[2]
    m = model.clone()
    m.fit_set(data.subset(np.setdiff1d(np.arange(data.n_demos), g)))
    assert folds[2].position_mae == pytest.approx(reproduction_mae(m, data.subset(g), pos))
    # One frame pair: its per-pair score is the position score.
    assert folds[2].pairs == {"base-tool": pytest.approx(folds[2].position_mae)}
    card = evaluate(model, data, demonstrations=[f"d{i}" for i in range(data.n_demos)])
    assert card.score == pytest.approx(np.mean(search.candidates[0]["scores"]))
    assert card.n_contexts == 8 and card.n_demonstrations == 32 and card.fit_time_s > 0
    assert ModelCard.from_dict(card.to_dict()) == card


def test_nearest_demonstration_reproduces_its_context_exactly(data):
    base = NearestDemonstration().fit_set(data)
    g = data.context_groups()[5]
    rep = base.reproduce(data.kappa[g[0]])
    np.testing.assert_allclose(rep.x, data.x[g].mean(axis=0), atol=1e-12)
    x0 = data.x[g[0], 0]
    rep = base.reproduce(data.kappa[g[0]], x0=x0)
    np.testing.assert_allclose(rep.x[0], x0, atol=1e-12)
    np.testing.assert_allclose(rep.x[-1], data.x[g].mean(axis=0)[-1], atol=1e-12)


def test_a_single_component_model_is_flagged_and_not_recommended(data):
    good = _gmr()
    bad = _gmr(n_components=1, context_metric="zscore", phase_input=False)
    for m in (good, bad):
        m.schema_ = SCHEMA
    cards = {"good": evaluate(good, data), "bad": evaluate(bad, data)}
    assert cards["bad"].flags, cards["bad"].baselines
    assert not cards["good"].flags, (cards["good"].score, cards["good"].baselines)
    assert cards["bad"].score > cards["bad"].baselines["nearest_demonstration"]
    assert cards["good"].score < cards["good"].baselines["nearest_demonstration"]
    result = compare(cards)
    assert result.recommended == "good"
    assert result.ranking == ["good", "bad"]
    # The recommendation is the best by held-out score.
    assert min(cards, key=lambda k: cards[k].score) == result.recommended


def test_one_context_has_no_score_and_is_ranked_last(data):
    g = data.context_groups()[0]
    model = ProMPPolicy(n_basis=8, n_components=1)
    card = evaluate(model, data.subset(g))
    assert card.score is None and "one demonstrated context" in card.note
    other = evaluate(ProMPPolicy(n_basis=8, n_components=2), data)
    result = compare({"single": card, "full": other})
    assert result.ranking == ["full", "single"] and result.recommended == "full"
    with pytest.raises(ValueError, match="needs >= 2 contexts"):
        loco_errors(model, data.subset(g))
