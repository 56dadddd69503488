"""The learned context metric (learning.models.context_metric) and GMR with it."""

import itertools

import numpy as np
import pytest

from learning.models.context_metric import (
    IRRELEVANT_SCALE,
    fit_context_scales,
    kernel_regression,
)
from learning.models.gmr_policy import GMRPolicy
from tests.learning.conftest import mae_per_context
from tests.learning.toy import SCHEMA

T = np.linspace(0.0, 1.0, 40)


def _samples(contexts, trajectory):
    """Stack (x, κ, t) of one noise-free trajectory per context."""
    x = np.concatenate([trajectory(k) for k in contexts])
    kappa = np.repeat(np.asarray(contexts, float), len(T), axis=0)
    return x, kappa, np.tile(T, len(contexts))


def test_scales_recover_the_effect_of_each_entry_and_zero_for_an_irrelevant_one():
    """x(t) = t·[2w, ±1 by category a]: the metric's distances are exact, so NNLS recovers
    s_w = 2·rms(t), s_a0² = s_a1² = 2·mean(t²) (minimum norm) and s = 0 for the flag b
    that does nothing."""
    contexts = [
        [w, *a, *b]
        for w, a, b in itertools.product((0.3, 0.4, 0.5), ((1, 0), (0, 1)), ((1, 0), (0, 1)))
    ]

    def trajectory(k):
        return np.stack([T * 2.0 * k[0], T * (1.0 if k[1] else -1.0)], axis=1)

    res = fit_context_scales(*_samples(contexts, trajectory))
    mt2 = float(np.mean(T**2))
    assert res.n_contexts == 12 and res.residual < 1e-6 and res.spread == 1.0
    assert res.weights[0] == pytest.approx(2.0 * np.sqrt(mt2), rel=1e-6)
    assert res.weights[1] ** 2 + res.weights[2] ** 2 == pytest.approx(4.0 * mt2, rel=1e-6)
    # The two one-hot columns of a always change together: they share the weight.
    assert res.weights[1] == pytest.approx(res.weights[2], rel=1e-6)
    assert np.all(res.weights[3:] == 0.0) and np.all(res.scale[3:] == IRRELEVANT_SCALE)


def test_distances_are_in_units_of_the_spread_within_a_context():
    """Two demonstrations per context, offset by ±δ in one variable: spread δ², and the
    weight of a width whose 0.2 change moves the pose by 0.2·2·rms(t) is that over δ."""
    delta = 0.05
    contexts = [[0.3], [0.5]]
    x, kappa, t = _samples(contexts, lambda k: np.stack([T * 2.0 * k[0], 0 * T], axis=1))
    offset = np.array([delta, 0.0])
    res = fit_context_scales(
        np.concatenate([x + offset, x - offset]), np.concatenate([kappa, kappa]), np.r_[t, t]
    )
    assert res.spread == pytest.approx(delta**2, rel=1e-6)
    assert res.weights[0] == pytest.approx(2.0 * np.sqrt(np.mean(T**2)) / delta, rel=1e-6)


def test_single_context_makes_every_entry_irrelevant():
    res = fit_context_scales(*_samples([[0.4, 1.0]], lambda k: T[:, None] * np.ones((1, 2))))
    assert res.n_contexts == 1 and np.all(res.weights == 0.0)


def test_kernel_regression_blends_equidistant_contexts_and_picks_a_near_one():
    contexts = np.array([[0.0], [2.0], [50.0]])
    targets = np.array([[1.0, 0.0], [3.0, 2.0], [-7.0, 9.0]])
    mid = kernel_regression(np.array([1.0]), contexts, targets, bandwidth2=0.5)
    assert np.allclose(mid, [2.0, 1.0], atol=1e-12)
    near = kernel_regression(np.array([49.0]), contexts, targets, bandwidth2=0.5)
    assert np.allclose(near, targets[2], atol=1e-12)


def test_relevance_metric_reproduces_an_unseen_width_nearly_as_well_as_zscore(
    toy_train, toy_middle
):
    """On the toy family (width 0.3/0.5 trained, 0.4 held out, both directions) the learned
    metric keeps interpolating: measured 1.36 cm against 1.16 cm z-scored (context_reg
    0.3); bound 1.3x and 2 cm."""
    cols = np.arange(3)
    errs = {}
    for metric in ("zscore", "relevance"):
        model = GMRPolicy(n_components=5, max_iter=100, context_reg=0.3, context_metric=metric).fit(
            toy_train, SCHEMA
        )
        errs[metric] = float(mae_per_context(model, toy_middle, cols).mean())
    assert errs["relevance"] < 0.02
    assert errs["relevance"] < 1.3 * errs["zscore"]


def test_unknown_context_metric_is_rejected(toy_train):
    with pytest.raises(ValueError, match="context_metric"):
        GMRPolicy(context_metric="cosine").fit_set(toy_train)
