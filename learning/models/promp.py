"""Probabilistic movement primitives with a context GMM over their weights (4.6, 2.28, 4.11, 4.12).

One ProMP per demonstration: every constraint variable ``x_j(t)`` is a linear
combination of ``B`` normalized Gaussian RBFs ``φ_b(t) = exp(−(t − c_b)²/(2h²)) /
Σ_c exp(−(t − c_c)²/(2h²))`` with centers equally spaced in [0, 1]; the weights
come from ridge regression. A Gaussian mixture over (κ, w) (4.11) gives by GMR the
weight distribution of a new context; the trajectory distribution follows from
``x_t = Ψ_t w`` (4.12) and is conditioned on the start pose ``x_0``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from numbers import Integral, Real
from typing import Any

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import GaussianMixture
from sklearn.utils._param_validation import Interval
from threadpoolctl import threadpool_limits

from ..preprocessing import TrajectorySet
from .base import ConstraintModel, Reproduction, pose_quantities, priorities_from_variance
from .gmm import Conditioner, Mixture


def rbf_basis(t: np.ndarray, n_basis: int, width: float | None = None, derivative: bool = False):
    """Return normalized Gaussian RBFs (or their time derivative) at ``t``, shape (len(t), B).

    Args:
        t: normalized times.
        n_basis: number of basis functions B (centers ``linspace(0, 1, B)``).
        width: standard deviation h of each Gaussian (default: center spacing, which
            makes neighbours overlap at about 60 % of their peak).
        derivative: return ``dφ/dt`` instead of ``φ``.
    """
    t = np.asarray(t, dtype=float)[:, None]
    centers = np.linspace(0.0, 1.0, n_basis)[None, :]
    h = width if width is not None else (1.0 / max(n_basis - 1, 1))
    g = np.exp(-((t - centers) ** 2) / (2.0 * h * h))
    s = g.sum(axis=1, keepdims=True)
    phi = g / s
    if not derivative:
        return phi
    dg = -g * (t - centers) / (h * h)
    return dg / s - g * dg.sum(axis=1, keepdims=True) / (s * s)


class ProMP:
    """A ProMP for M variables over normalized time (2.28).

    Args:
        n_basis: number of RBFs B.
        width: RBF standard deviation (default: center spacing).
        ridge: ridge penalty of the weight regression.
    """

    def __init__(self, n_basis: int = 10, width: float | None = None, ridge: float = 1e-8):
        self.n_basis = n_basis
        self.width = width
        self.ridge = ridge

    def weights(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Return ridge weights ``W`` (B, M) with ``x(t) ≈ Φ(t) W`` for one trajectory."""
        phi = rbf_basis(t, self.n_basis, self.width)
        return np.linalg.solve(phi.T @ phi + self.ridge * np.eye(self.n_basis), phi.T @ x)

    def basis(self, t: np.ndarray, derivative: bool = False) -> np.ndarray:
        """Return Φ(t), shape (len(t), B)."""
        return rbf_basis(t, self.n_basis, self.width, derivative)


class ProMPPolicy(ConstraintModel):
    """Context-adaptive task constraints from ProMP weights and a context GMM (section 4.6).

    Args:
        n_basis: RBFs per variable.
        width: RBF standard deviation (normalized time; default: center spacing).
        ridge: ridge penalty of the per-demonstration weight fit.
        n_components: components of the mixture over (κ, w) (4.11).
        reg_covar: covariance regularization of that mixture (z-score units²).
        context_reg: variance (z-score units²) added to the context diagonal of
            each component so that contexts between the demonstrated ones share
            the components of their neighbours (see ``GMRPolicy``).
        condition_start: condition the weight distribution on ``x0`` (4.12).
        random_state: seed of the mixture fit.
    """

    kind = "promp"

    #: what each hyper-parameter may be (scikit-learn's form; checked by
    #: :func:`learning.models.hyperparameters.check_hyperparameters`)
    _parameter_constraints: dict = {
        "n_basis": [Interval(Integral, 1, None, closed="left")],
        "width": [Interval(Real, 0, None, closed="neither"), None],
        "ridge": [Interval(Real, 0, None, closed="left")],
        "n_components": [Interval(Integral, 1, None, closed="left")],
        "reg_covar": [Interval(Real, 0, None, closed="left")],
        "context_reg": [Interval(Real, 0, None, closed="left")],
        "condition_start": ["boolean"],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        n_basis: int = 10,
        width: float | None = None,
        ridge: float = 1e-8,
        n_components: int = 2,
        reg_covar: float = 1e-3,
        context_reg: float = 0.25,
        condition_start: bool = True,
        random_state: int | None = 0,
    ):
        self.n_basis = n_basis
        self.width = width
        self.ridge = ridge
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.context_reg = context_reg
        self.condition_start = condition_start
        self.random_state = random_state

    def _promp(self) -> ProMP:
        return ProMP(self.n_basis, self.width, self.ridge)

    def fit_set(self, data: TrajectorySet) -> ProMPPolicy:
        """Fit one ProMP per demonstration and the context mixture; return self."""
        d, s, m = data.x.shape
        promp = self._promp()
        w = np.array([promp.weights(data.t, data.x[i]).reshape(-1) for i in range(d)])
        phi = promp.basis(data.t)
        resid = data.x - np.einsum("sb,dbm->dsm", phi, w.reshape(d, self.n_basis, m))
        self.noise_var_ = resid.reshape(-1, m).var(axis=0)
        c = data.kappa.shape[1]
        joint = np.hstack([data.kappa, w])
        self.mean_ = joint.mean(axis=0)
        scale = joint.std(axis=0)
        self.scale_ = np.where(scale > 1e-12, scale, 1.0)
        z = (joint - self.mean_) / self.scale_
        k = int(min(self.n_components, d))
        gm = GaussianMixture(
            k,
            covariance_type="full",
            reg_covar=self.reg_covar,
            random_state=self.random_state,
            n_init=1,
        )
        # One BLAS thread, as in GMRPolicy: small dense problems, and idle-spinning pool
        # threads on a loaded machine cost more than they compute (0.74 s -> 0.17 s here).
        with warnings.catch_warnings(), threadpool_limits(limits=1):
            warnings.simplefilter("ignore", ConvergenceWarning)
            gm.fit(z)
        mixture = Mixture.from_sklearn(gm)
        if c and self.context_reg > 0:
            mixture.covariances[:, np.arange(c), np.arange(c)] += self.context_reg
        self.mixture_ = mixture
        self.context_dim_, self.n_dims_, self.horizon_ = c, m, 1.0
        self.n_samples_ = s
        self._build_cache()
        return self

    def _build_cache(self) -> None:
        c = self.context_dim_
        dim = self.mixture_.dim
        self._cond = Conditioner(self.mixture_, np.arange(c), np.arange(c, dim)) if c else None

    def get_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Return the fitted state as arrays and JSON-compatible values (for persistence)."""
        self._check_fitted()
        m = self.mixture_
        arrays = {
            "mixture.weights": m.weights,
            "mixture.means": m.means,
            "mixture.covariances": m.covariances,
            "mean_": self.mean_,
            "scale_": self.scale_,
            "noise_var_": self.noise_var_,
        }
        meta = {
            "context_dim": self.context_dim_,
            "n_dims": self.n_dims_,
            "n_samples": self.n_samples_,
        }
        return arrays, meta

    def set_state(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> ProMPPolicy:
        """Restore the state of :meth:`get_state`; return self."""
        self.mixture_ = Mixture(
            arrays["mixture.weights"], arrays["mixture.means"], arrays["mixture.covariances"]
        )
        for name in ("mean_", "scale_", "noise_var_"):
            setattr(self, name, np.asarray(arrays[name], dtype=float))
        self.context_dim_, self.n_dims_ = int(meta["context_dim"]), int(meta["n_dims"])
        self.n_samples_, self.horizon_ = int(meta["n_samples"]), 1.0
        self._build_cache()
        return self

    def weight_distribution(self, context: Mapping[str, Any] | np.ndarray | None = None):
        """Return mean (B·M,) and covariance of the ProMP weights for a context (GMR on 4.11)."""
        self._check_fitted()
        kappa = self.encode_context(context)
        c = self.context_dim_
        ws = self.scale_[c:]
        if self._cond is None:
            mu_z, cov_z = _collapse_all(self.mixture_)
        else:
            mu_z, cov_z = self._cond.condition(
                (kappa - self.mean_[:c]) / self.scale_[:c]
            ).collapsed()
        return mu_z * ws + self.mean_[c:], cov_z * np.outer(ws, ws)

    def reproduce(
        self,
        context: Mapping[str, Any] | np.ndarray | None = None,
        x0: np.ndarray | None = None,
        n_samples: int | None = None,
    ) -> Reproduction:
        """Return mean, velocity, variance and priorities of the trajectory (4.12, 4.10).

        Args:
            context: context values or encoded κ.
            x0: start pose (M,); with ``condition_start`` the weights are conditioned
                on ``x(0) = x0`` with the fitted observation noise. This moves the
                mean; the variance and priorities stay those given the context.
            n_samples: samples on normalized time [0, 1] (default: training S).
        """
        mu, cov = self.weight_distribution(context)
        prior_cov = cov
        b, m = self.n_basis, self.n_dims_
        promp = self._promp()
        if x0 is not None and self.condition_start:
            x0 = np.asarray(x0, dtype=float).reshape(-1)
            if x0.shape != (m,) or not np.all(np.isfinite(x0)):
                raise ValueError(f"x0: expected {m} finite values, got shape {x0.shape}")
            psi = np.kron(promp.basis(np.zeros(1))[0], np.eye(m))  # (M, B·M), w row-major (B, M)
            gain = np.linalg.solve(psi @ cov @ psi.T + np.diag(self.noise_var_), psi @ cov).T
            mu = mu + gain @ (x0 - psi @ mu)
            cov = cov - gain @ psi @ cov
            cov = 0.5 * (cov + cov.T)
        n = self.n_samples_ if n_samples is None else int(n_samples)
        t = np.linspace(0.0, 1.0, n)
        phi, dphi = promp.basis(t), promp.basis(t, derivative=True)
        wm = mu.reshape(b, m)
        x = phi @ wm
        v = dphi @ wm
        # Priorities come from the variance given the context only: conditioning on the
        # measured start removes the very spread between demonstrations they express.
        c4 = prior_cov.reshape(b, m, b, m)
        diag = np.einsum("bjcj->bcj", c4)
        var = np.maximum(np.einsum("tb,tc,bcj->tj", phi, phi, diag), 0.0) + self.noise_var_
        return Reproduction(
            t=t,
            x=x,
            v=v,
            priorities=priorities_from_variance(var, pose_quantities(var.shape[-1])),
            variance=var,
            goal=x[-1].copy(),
            reached=n - 1,
        )


def _collapse_all(mixture: Mixture):
    from .gmm import collapse

    return collapse(mixture.weights, mixture.means, mixture.covariances)
