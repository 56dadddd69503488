import numpy as np
import pytest
from gmr import GMM
from scipy.stats import multivariate_normal

from learning.models.gmm import Conditioner, Mixture, collapse


def random_mixture(rng, k, d, scale=1.0):
    a = rng.normal(size=(k, d, d))
    cov = scale * (np.einsum("kij,klj->kil", a, a) / d + 0.2 * np.eye(d))
    return Mixture(rng.dirichlet(np.ones(k)), rng.normal(size=(k, d)), cov)


@pytest.mark.parametrize("k, d, n_in", [(1, 3, 1), (5, 8, 3), (10, 40, 22), (50, 40, 22)])
def test_fast_conditioning_equals_gmr(k, d, n_in):
    """Responsibilities, conditional means and covariances equal gmr's GMM.condition to
    1e-10. Both evaluate the same formulas; the differences are rounding of pinvh vs
    Cholesky solves on covariances with condition numbers < 1e3, i.e. ~1e-13."""
    rng = np.random.default_rng(k * 100 + d)
    mix = random_mixture(rng, k, d)
    inputs = rng.permutation(d)[:n_in]
    cond = Conditioner(mix, inputs)
    ref = GMM(k, priors=mix.weights, means=mix.means, covariances=mix.covariances)
    for _ in range(5):
        x = rng.normal(size=n_in) * 0.5
        ours = cond.condition(x)
        theirs = ref.condition(inputs, x)
        assert np.abs(ours.weights - theirs.priors).max() < 1e-10
        assert np.abs(ours.means - theirs.means).max() < 1e-10
        assert np.abs(ours.covariances - theirs.covariances).max() < 1e-10
        assert np.abs(cond.predict(x) - theirs.priors @ theirs.means).max() < 1e-10


def test_fixed_inputs_and_batch_prediction_agree():
    """Folding the context into the offsets changes only the order of additions (1e-12)."""
    rng = np.random.default_rng(3)
    mix = random_mixture(rng, 8, 12)
    inputs = np.arange(4, 12)
    cond = Conditioner(mix, inputs)
    xs = rng.normal(size=(20, 8))
    fixed = cond.fix([5, 6, 7], xs[0, 5:])
    batch = cond.predict(xs)
    for i, x in enumerate(xs):
        assert np.abs(batch[i] - cond.predict(x)).max() < 1e-12
    xs[:, 5:] = xs[0, 5:]
    for x in xs:
        assert np.abs(fixed.predict(x[:5]) - cond.predict(x)).max() < 1e-12


def test_small_determinants_use_exact_densities():
    """With 22 inputs of variance 1e-2 the Cholesky determinant is 1e-22 < machine eps, which
    gmr clamps to eps (a silent change of the responsibilities); the cached conditioner
    works with log densities and matches scipy's multivariate normal to 1e-10."""
    rng = np.random.default_rng(5)
    mix = random_mixture(rng, 6, 30, scale=1e-2)
    inputs = np.arange(8, 30)
    cond = Conditioner(mix, inputs)
    x = mix.means[2, inputs] + 0.05 * rng.normal(size=22)
    logp = np.array(
        [
            np.log(mix.weights[c])
            + multivariate_normal(
                mix.means[c, inputs], mix.covariances[c][np.ix_(inputs, inputs)]
            ).logpdf(x)
            for c in range(6)
        ]
    )
    h = np.exp(logp - logp.max())
    h /= h.sum()
    assert np.abs(cond.condition(x).weights - h).max() < 1e-10


def test_collapse_matches_moments_of_samples():
    """(4.9) with −μμᵀ is the mixture covariance: check against the exact law of total
    covariance computed independently (1e-12)."""
    rng = np.random.default_rng(7)
    mix = random_mixture(rng, 4, 3)
    mean, cov = collapse(mix.weights, mix.means, mix.covariances)
    within = sum(w * c for w, c in zip(mix.weights, mix.covariances, strict=True))
    between = sum(
        w * np.outer(m - mean, m - mean) for w, m in zip(mix.weights, mix.means, strict=True)
    )
    assert np.abs(cov - (within + between)).max() < 1e-12


def test_not_positive_definite_is_an_error_naming_the_component():
    mix = Mixture(np.array([0.5, 0.5]), np.zeros((2, 3)), np.array([np.eye(3), np.diag([1, 0, 1])]))
    with pytest.raises(np.linalg.LinAlgError, match="component 1"):
        Conditioner(mix, [0, 1])
