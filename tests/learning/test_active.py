"""Where to teach next: the uncertainty map and its suggestions."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF

from learning.active import (
    NUGGET,
    context_grid,
    coverage_variance,
    epistemic_variance,
    integrated_variance_reduction,
    predictive_variance,
    schema_metric,
    uncertainty_map,
)
from learning.models.gmr_policy import GMRPolicy
from learning.models.promp import ProMPPolicy, rbf_basis
from tests.learning.toy import SCHEMA


@pytest.fixture(scope="module")
def promp(toy_train):
    m = ProMPPolicy(n_basis=8, n_components=2, context_reg=0.3)
    m.schema_ = SCHEMA
    return m.fit_set(toy_train)


@pytest.fixture(scope="module")
def gmr(toy_train):
    m = GMRPolicy(n_components=5, reg_covar=0.2, context_reg=0.3, max_iter=100, phase_input=True)
    m.schema_ = SCHEMA
    return m.fit_set(toy_train)


def test_grid_covers_the_ranges_and_enumerates_the_categories():
    axes, combos = context_grid(SCHEMA, n_grid=5)
    assert axes == {"width": pytest.approx([0.2, 0.3, 0.4, 0.5, 0.6])}
    assert combos == [{"direction": "cw"}, {"direction": "ccw"}]
    with pytest.raises(ValueError, match="n_grid"):
        context_grid(SCHEMA, n_grid=1)


def test_promp_suggestions_carry_its_predictive_variance(promp):
    umap = uncertainty_map(promp, SCHEMA, criterion="predictive", n_grid=9)
    assert umap.variance.shape == (2, 9)
    sugg = umap.suggestions(4)
    assert [s.rank for s in sugg] == [1, 2, 3, 4]
    assert sugg[0].variance == pytest.approx(umap.variance.max())
    phi = rbf_basis(np.linspace(0, 1, promp.n_samples_), promp.n_basis)
    for s in sugg:
        # Independent: (4.12) from the weight distribution, Φ_t Σ_w Φ_tᵀ + noise per variable.
        _, cov = promp.weight_distribution(s.context)
        b, m = promp.n_basis, promp.n_dims_
        c4 = cov.reshape(b, m, b, m)
        var = np.stack([np.einsum("tb,tc,bc->t", phi, phi, c4[:, j, :, j]) for j in range(m)], 1)
        var = np.maximum(var, 0) + promp.noise_var_
        assert s.variance == pytest.approx(var[:, :3].mean(), rel=1e-9)


def test_gmr_suggestions_carry_its_predictive_variance(gmr):
    umap = uncertainty_map(gmr, SCHEMA, criterion="predictive", n_grid=5)
    for s in umap.suggestions(3):
        rep = gmr.rollout(gmr.predict_start(s.context), s.context)
        assert s.variance == pytest.approx(rep.variance[:, :3].mean(), rel=1e-9)


def test_epistemic_variance_is_a_gaussian_process_posterior_in_the_model_metric(promp, toy_train):
    umap = uncertainty_map(promp, SCHEMA, criterion="epistemic", data=toy_train, n_grid=9)
    sugg = umap.suggestions(3, exclude=[{"width": 0.3, "direction": "cw"}])
    assert all(not (s.context["width"] == 0.3 and s.context["direction"] == "cw") for s in sugg)
    # Independent: scikit-learn's GP with the same kernel and nugget, times the signal.
    groups = toy_train.context_groups()
    train = np.array([toy_train.kappa[g[0]] for g in groups])
    means = np.array([toy_train.x[g].mean(axis=0) for g in groups])
    signal = means[:, :, :3].var(axis=0).mean()
    c = promp.context_dim_
    z = (train - promp.mean_[:c]) / promp.scale_[:c]
    h2 = promp.context_reg + promp.reg_covar
    gp = GaussianProcessRegressor(RBF(np.sqrt(h2), "fixed"), alpha=NUGGET, optimizer=None)
    gp.fit(z, np.zeros(len(z)))
    for s in sugg:
        kq = SCHEMA.encode(s.context)
        _, std = gp.predict(((kq - promp.mean_[:c]) / promp.scale_[:c])[None], return_std=True)
        assert s.variance == pytest.approx(signal * std[0] ** 2, rel=1e-6)
    # Demonstrated contexts are the least uncertain, the range's ends the most.
    demo = epistemic_variance(promp, toy_train, train)
    assert demo.max() < 0.1 * umap.variance.max()
    assert sugg[0].context["width"] in (0.2, 0.6)


def test_bad_requests_name_the_field(promp):
    with pytest.raises(ValueError, match="criterion"):
        uncertainty_map(promp, SCHEMA, criterion="entropy")
    for criterion in ("epistemic", "coverage"):
        with pytest.raises(ValueError, match="data"):
            uncertainty_map(promp, SCHEMA, criterion=criterion)
    umap = uncertainty_map(promp, SCHEMA, criterion="predictive", n_grid=3)
    with pytest.raises(ValueError, match="n:"):
        umap.suggestions(0)
    heat, names = umap.slice_2d(1)
    assert heat.shape == (1, 3) and names == ["width"]


def test_a_category_never_demonstrated_counts_as_unknown(toy_train):
    # Only clockwise demonstrated: the direction's one-hot entries never varied, so the
    # model's metric has no evidence about them; the map must not call ccw known.
    cw = [i for i, c in enumerate(toy_train.contexts) if c["direction"] == "cw"]
    data = toy_train.subset(cw)
    model = GMRPolicy(
        n_components=3, reg_covar=0.2, context_reg=0.3, max_iter=50, context_metric="relevance"
    )
    model.schema_ = SCHEMA
    model.fit_set(data)
    kappa = SCHEMA.encode_many(
        [{"width": 0.3, "direction": "cw"}, {"width": 0.3, "direction": "ccw"}]
    )
    known, unknown = epistemic_variance(model, data, kappa)
    assert unknown > 5 * known, (known, unknown)


def test_coverage_is_the_predictive_variance_where_the_categories_were_taught(gmr, toy_train):
    umap = uncertainty_map(gmr, SCHEMA, data=toy_train, n_grid=5)
    assert umap.criterion == "coverage"
    # Both directions are demonstrated: the map is the predictive variance (4.9).
    assert umap.variance == pytest.approx(umap.predictive, rel=0, abs=0)
    for s in umap.suggestions(3):
        rep = gmr.rollout(gmr.predict_start(s.context), s.context)
        assert s.variance == s.predictive_variance
        assert s.variance == pytest.approx(rep.variance[:, :3].mean(), rel=1e-9)


def test_coverage_ranks_an_untaught_combination_first(toy_train):
    cw = [i for i, c in enumerate(toy_train.contexts) if c["direction"] == "cw"]
    data = toy_train.subset(cw)
    model = GMRPolicy(n_components=3, reg_covar=0.2, context_reg=0.3, max_iter=50)
    model.schema_ = SCHEMA
    model.fit_set(data)
    umap = uncertainty_map(model, SCHEMA, data=data, n_grid=5)
    ccw = [i for i, c in enumerate(umap.categories) if c["direction"] == "ccw"]
    assert [s.context["direction"] for s in umap.suggestions(5)] == ["ccw"] * 5
    # Independent: on the ccw row, the predictive variance plus the larger of the
    # largest predictive variance and the spread of the taught contexts' mean motions.
    groups = data.context_groups()
    means = np.array([data.x[g].mean(axis=0) for g in groups])
    signal = means[:, :, :3].var(axis=0).mean()
    pred = np.array(
        [
            [predictive_variance(model, SCHEMA.encode(umap.context((k, i)))) for i in range(5)]
            for k in range(2)
        ]
    )
    assert umap.predictive == pytest.approx(pred, rel=1e-12)
    prior = max(signal, pred.max())
    assert umap.variance[ccw[0]] == pytest.approx(pred[ccw[0]] + prior, rel=1e-12)
    assert umap.variance[1 - ccw[0]] == pytest.approx(pred[1 - ccw[0]], rel=1e-12)
    kappa = SCHEMA.encode_many([{"width": 0.3, "direction": "ccw"}])
    assert coverage_variance(model, data, kappa, SCHEMA) == pytest.approx(
        predictive_variance(model, kappa[0]) + max(signal, predictive_variance(model, kappa[0]))
    )


@pytest.mark.parametrize("in_schema_metric", [False, True])
def test_integrated_reduction_is_the_drop_of_the_summed_gp_variance(
    promp, toy_train, in_schema_metric
):
    # Independent: scikit-learn's GP refitted with the candidate added (observed up to
    # the same nugget); the drop of its variance summed over the references, times the
    # signal, is the look-ahead.
    groups = toy_train.context_groups()
    train = np.array([toy_train.kappa[g[0]] for g in groups])
    means = np.array([toy_train.x[g].mean(axis=0) for g in groups])
    signal = means[:, :, :3].var(axis=0).mean()
    c = promp.context_dim_
    if in_schema_metric:
        # width by its range (0.4 m), the one-hot direction as it is
        assert schema_metric(SCHEMA) == pytest.approx([0.4, 1.0, 1.0])
        scale, centre = np.array([0.4, 1.0, 1.0]), np.zeros(c)
    else:
        scale, centre = promp.scale_[:c], promp.mean_[:c]
    z = (train - centre) / scale
    h2 = promp.context_reg + promp.reg_covar
    cand = SCHEMA.encode_many(
        [{"width": w, "direction": d} for w in (0.2, 0.35, 0.6) for d in ("cw", "ccw")]
    )
    ref = SCHEMA.encode_many(
        [{"width": w, "direction": d} for w in np.linspace(0.2, 0.6, 9) for d in ("cw", "ccw")]
    )
    zc, zr = (cand - centre) / scale, (ref - centre) / scale

    def summed_variance(points):
        gp = GaussianProcessRegressor(RBF(np.sqrt(h2), "fixed"), alpha=NUGGET, optimizer=None)
        gp.fit(points, np.zeros(len(points)))
        return np.sum(gp.predict(zr, return_std=True)[1] ** 2)

    before = summed_variance(z)
    expected = [signal * (before - summed_variance(np.vstack([z, q[None]]))) for q in zc]
    got = integrated_variance_reduction(
        promp, toy_train, cand, ref, schema=SCHEMA if in_schema_metric else None
    )
    assert got == pytest.approx(expected, rel=1e-6)
    assert np.all(got > 0.0)
