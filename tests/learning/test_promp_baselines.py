import numpy as np
import pytest

from learning.models.baselines import (
    FixedPriorities,
    RegressorPolicy,
    StrictHierarchyFusion,
)
from learning.models.promp import ProMPPolicy, rbf_basis
from tests.learning.conftest import mae_per_context
from tests.learning.test_gmr_policy import POS, ROT, neighbour_copy_mae
from tests.learning.toy import SCHEMA


@pytest.fixture(scope="module")
def promp(toy_train):
    return ProMPPolicy(n_components=2).fit(toy_train, SCHEMA)


def test_rbf_basis_is_normalized_and_derivative_matches_finite_differences():
    """Σ_b φ_b(t) = 1 (1e-14); dφ/dt vs central differences with h = 1e-6 (error ~h² f''' +
    rounding 1e-16/h ≈ 1e-9)."""
    t = np.linspace(0, 1, 57)
    phi = rbf_basis(t, 9)
    assert np.abs(phi.sum(axis=1) - 1).max() < 1e-14
    h = 1e-6
    fd = (rbf_basis(t + h, 9) - rbf_basis(t - h, 9)) / (2 * h)
    assert np.abs(rbf_basis(t, 9, derivative=True) - fd).max() < 1e-7


def test_promp_interpolates_the_middle_context(promp, toy_train, toy_middle):
    """Same setting and bounds as the GMR test: position MAE < 1 cm and < 0.5 x the nearest
    training context's error; rotation < 0.06 rad and < 0.5 x (measured 3 mm / 0.01 rad:
    with K = 2, one component per direction, the weights are linear in the width)."""
    pos = mae_per_context(promp, toy_middle, POS)
    rot = mae_per_context(promp, toy_middle, ROT)
    assert np.all(pos < 0.01)
    assert np.all(pos < 0.5 * neighbour_copy_mae(toy_train, toy_middle, POS))
    assert np.all(rot < 0.06)
    assert np.all(rot < 0.5 * neighbour_copy_mae(toy_train, toy_middle, ROT))


def test_promp_start_conditioning_hits_the_start(promp, toy_middle):
    """Conditioning on x0 (4.12) puts x(0) at x0 up to the posterior shrinkage set by the
    observation noise (σ_y ≈ 1-3 mm): |x(0) − x0| < 5 mm / 0.02 rad for a start 2 cm off."""
    x0 = toy_middle.x[0, 0] + np.r_[0.02, -0.02, 0.02, 0.0, 0.0, 0.0]
    rep = promp.reproduce(toy_middle.contexts[0], x0=x0)
    assert np.all(np.abs(rep.x[0, :3] - x0[:3]) < 0.005)
    assert np.all(np.abs(rep.x[0, 3:] - x0[3:]) < 0.02)
    assert rep.priorities.shape == rep.x.shape
    assert np.all((rep.priorities >= 0) & (rep.priorities <= 1))


def test_fixed_priorities_are_one_and_keep_the_base_constraints(toy_train, promp):
    model = FixedPriorities(ProMPPolicy(n_components=2)).fit(toy_train, SCHEMA)
    ctx = toy_train.contexts[0]
    rep = model.reproduce(ctx)
    assert np.all(rep.priorities == 1.0)
    assert np.abs(rep.x - promp.reproduce(ctx).x).max() < 1e-12


def test_strict_hierarchy_fusion_prefers_low_variance_top_levels():
    """Three constraints with variances 1e-4 < 1e-2 < 1: the hierarchy ordered by
    increasing variance has the smallest cost J_h and the largest weight; weights sum to 1."""
    fusion = StrictHierarchyFusion()
    fusion.hierarchies_ = np.array(list(__import__("itertools").permutations(range(3))))
    var = np.repeat(np.array([[1e-4, 1e-2, 1.0]]), 6, axis=1)
    alpha = fusion.hierarchy_weights(var)
    assert alpha.shape == (1, 6)
    assert abs(alpha.sum() - 1) < 1e-12
    assert tuple(fusion.hierarchies_[np.argmax(alpha[0])]) == (0, 1, 2)
    assert tuple(fusion.hierarchies_[np.argmin(alpha[0])]) == (2, 1, 0)


def test_strict_hierarchy_fusion_on_demonstrations(toy_train):
    model = StrictHierarchyFusion(ProMPPolicy(n_components=2)).fit(toy_train, SCHEMA)
    out = model.reproduce_hierarchies(toy_train.contexts[0])
    assert out.hierarchies.shape == (1, 1)  # one frame pair: a single hierarchy
    assert np.allclose(out.weights, 1.0)


@pytest.mark.parametrize("name", ["dtr", "rfr", "mlp", "svr"])
def test_regressor_baselines_fit_and_reproduce(name, toy_train):
    """(t, κ) → x regressors reproduce a *training* context: MAE < 2 cm position (they see
    its samples; only the start variation across demonstrations, ~1.5 cm, is unexplained)."""
    model = RegressorPolicy(name, max_train=1500).fit(toy_train, SCHEMA)
    g = toy_train.context_groups()[0]
    rep = model.reproduce(toy_train.contexts[g[0]])
    ref = toy_train.x[g].mean(axis=0)
    assert rep.x.shape == ref.shape
    assert np.abs(rep.x[:, POS] - ref[:, POS]).mean() < 0.02
    assert np.all(rep.priorities == 1.0)


def test_unknown_regressor_names_the_field(toy_train):
    with pytest.raises(ValueError, match="estimator"):
        RegressorPolicy("xgb").fit(toy_train, SCHEMA)
