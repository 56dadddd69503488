"""Gaussian mixtures and fast, cached Gaussian mixture regression (2.24, 4.7-4.9).

``gmr.GMM.condition`` rebuilds a pseudo-inverse and a Cholesky factor of every
component on every query. :class:`Conditioner` computes, once per choice of input
and output indices, for every component ``k``

- the whitening matrix ``L_k⁻¹`` of the input block (``Σ_k,II = L_k L_kᵀ``),
- the regression matrix ``A_k = Σ_k,OI Σ_k,II⁻¹`` and the conditional covariance
  ``Σ_k,OO − A_k Σ_k,IO`` (independent of the query),
- the log normalizer ``log π_k − Σ log diag L_k − d_I/2 log 2π``,

and stacks ``[L_k⁻¹; A_k]`` of all components into one matrix, so that one query
is one matrix-vector product plus a soft-max over components. Inputs that stay
fixed during a rollout (the context κ) are folded into the offsets by
:meth:`Conditioner.fix`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla

_LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass
class Mixture:
    """Parameters of a Gaussian mixture (2.24).

    Attributes:
        weights: mixing weights π_k, shape (K,), summing to one.
        means: component means μ_k, shape (K, D).
        covariances: component covariances Σ_k, shape (K, D, D).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    def __post_init__(self) -> None:
        self.weights = np.asarray(self.weights, dtype=float)
        self.means = np.asarray(self.means, dtype=float)
        self.covariances = np.asarray(self.covariances, dtype=float)
        k = len(self.weights)
        if self.means.ndim != 2 or self.means.shape[0] != k:
            raise ValueError(f"means: expected shape ({k}, D), got {self.means.shape}")
        d = self.means.shape[1]
        if self.covariances.shape != (k, d, d):
            raise ValueError(
                f"covariances: expected shape ({k}, {d}, {d}), got {self.covariances.shape}"
            )
        if k == 0 or np.any(self.weights < 0) or not np.isfinite(self.weights).all():
            raise ValueError("weights: need at least one non-negative, finite weight")

    @property
    def n_components(self) -> int:
        """Number of components K."""
        return len(self.weights)

    @property
    def dim(self) -> int:
        """Dimension D."""
        return self.means.shape[1]

    def pruned(self, threshold: float) -> Mixture:
        """Return the mixture without components whose weight is below ``threshold``."""
        keep = self.weights >= threshold
        if not np.any(keep):
            keep = self.weights == self.weights.max()
        w = self.weights[keep]
        return Mixture(w / w.sum(), self.means[keep], self.covariances[keep])

    @classmethod
    def from_sklearn(cls, estimator) -> Mixture:
        """Copy the parameters of a fitted scikit-learn (Bayesian) Gaussian mixture."""
        if estimator.covariance_type != "full":
            raise ValueError("only covariance_type='full' mixtures can be converted")
        w = np.asarray(estimator.weights_, dtype=float)
        return cls(w / w.sum(), estimator.means_, estimator.covariances_)


def collapse(weights: np.ndarray, means: np.ndarray, covariances: np.ndarray):
    """Collapse a mixture into one Gaussian with the same mean and covariance (4.9).

    ``μ = Σ π_k μ_k`` and ``Σ = Σ π_k (Σ_k + μ_k μ_kᵀ) − μ μᵀ``. The thesis prints
    ``+ μμᵀ`` in (4.9); the moment-matching identity [Tou21] has ``− μμᵀ``, which
    is what this implements (the other sign is not a covariance of the mixture).

    Returns:
        ``(mean (n,), covariance (n, n))``.
    """
    mean = weights @ means
    second = np.einsum("k,kij->ij", weights, covariances) + np.einsum(
        "k,ki,kj->ij", weights, means, means
    )
    return mean, second - np.outer(mean, mean)


class Conditional(NamedTuple):
    """A conditional mixture ``p(y_O | y_I = x)`` (the output of GMR).

    Attributes:
        weights: responsibilities, shape (K,).
        means: conditional component means, shape (K, d_O).
        covariances: conditional component covariances, shape (K, d_O, d_O).
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    @property
    def mean(self) -> np.ndarray:
        """GMR estimate ``Σ_k h_k μ_k(x)``."""
        return self.weights @ self.means

    def collapsed(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance of the single Gaussian of (4.9)."""
        return collapse(self.weights, self.means, self.covariances)


class Conditioner:
    """Cached Gaussian mixture regression ``p(y_O | y_I)`` for fixed index sets.

    Args:
        mixture: the joint mixture.
        inputs: indices I of the conditioning variables.
        outputs: indices O of the predicted variables (default: all others).

    Raises:
        np.linalg.LinAlgError: an input block ``Σ_k,II`` is not positive definite;
            the message names the component. Regularize the mixture instead of
            relying on a silent jitter.
    """

    def __init__(self, mixture: Mixture, inputs, outputs=None):
        inputs = np.asarray(inputs, dtype=int)
        if outputs is None:
            outputs = np.setdiff1d(np.arange(mixture.dim), inputs)
        outputs = np.asarray(outputs, dtype=int)
        self.inputs, self.outputs = inputs, outputs
        k, di, do = mixture.n_components, len(inputs), len(outputs)
        self.n_components, self.n_in, self.n_out = k, di, do
        self._nz = di  # length of the whitened block of each stacked row group
        gain = np.empty((k, di + do, di))
        offset = np.empty((k, di + do))
        cond_cov = np.empty((k, do, do))
        log_norm = np.empty(k)
        eye = np.eye(di)
        for c in range(k):
            cov = mixture.covariances[c]
            mu = mixture.means[c]
            s_ii = cov[np.ix_(inputs, inputs)]
            s_oi = cov[np.ix_(outputs, inputs)]
            try:
                chol = np.linalg.cholesky(s_ii)
            except np.linalg.LinAlgError as err:
                raise np.linalg.LinAlgError(
                    f"component {c}: input covariance block is not positive definite "
                    f"(min eigenvalue {np.linalg.eigvalsh(s_ii).min():.3e}); increase the "
                    f"covariance regularization"
                ) from err
            l_inv = sla.solve_triangular(chol, eye, lower=True)
            a = sla.cho_solve((chol, True), s_oi.T).T
            gain[c, :di] = l_inv
            gain[c, di:] = a
            offset[c, :di] = -l_inv @ mu[inputs]
            offset[c, di:] = mu[outputs] - a @ mu[inputs]
            cond_cov[c] = cov[np.ix_(outputs, outputs)] - a @ s_oi.T
            cond_cov[c] = 0.5 * (cond_cov[c] + cond_cov[c].T)
            with np.errstate(divide="ignore"):
                log_norm[c] = (
                    np.log(mixture.weights[c]) - np.log(np.diag(chol)).sum() - 0.5 * di * _LOG_2PI
                )
        self.gain = gain  # (K, dI+dO, dI)
        self.offset = offset  # (K, dI+dO)
        self.cond_cov = cond_cov
        self.cond_var = np.diagonal(cond_cov, axis1=1, axis2=2).copy()
        self.log_norm = log_norm
        self._flat_gain = gain.reshape(k * (di + do), di)
        self._flat_offset = offset.reshape(-1)

    def responsibilities_and_means(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(h (K,), μ_k(x) (K, d_O))`` for one input vector ``x`` (d_I,)."""
        y = (self._flat_gain @ x + self._flat_offset).reshape(self.n_components, -1)
        z = y[:, : self._nz]
        e = self.log_norm - 0.5 * np.einsum("ij,ij->i", z, z)
        # Clamped at e^-700: smaller weights are irrelevant, and subnormal results
        # would slow every later operation down by an order of magnitude.
        e = np.exp(np.maximum(e - e.max(), -700.0))
        return e / e.sum(), y[:, self._nz :]

    def component_means(self, x: np.ndarray) -> np.ndarray:
        """Return the conditional means ``μ_k(x)`` of all components, shape (K, d_O)."""
        y = (self._flat_gain @ x + self._flat_offset).reshape(self.n_components, -1)
        return y[:, self._nz :]

    def condition(self, x: np.ndarray) -> Conditional:
        """Return the conditional mixture ``p(y_O | y_I = x)``, the same as ``gmr``'s."""
        h, means = self.responsibilities_and_means(np.asarray(x, dtype=float))
        return Conditional(h, means.copy(), self.cond_cov)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Return GMR means for inputs ``x`` of shape (d_I,) or (N, d_I)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            h, m = self.responsibilities_and_means(x)
            return h @ m
        y = np.einsum("kji,ni->nkj", self.gain, x) + self.offset
        z = y[:, :, : self._nz]
        e = self.log_norm - 0.5 * np.einsum("nkj,nkj->nk", z, z)
        e = np.exp(e - e.max(axis=1, keepdims=True))
        h = e / e.sum(axis=1, keepdims=True)
        return np.einsum("nk,nkj->nj", h, y[:, :, self._nz :])

    def predict_with_variance(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the GMR mean and the diagonal of the collapsed covariance (4.9) at ``x``."""
        h, m = self.responsibilities_and_means(np.asarray(x, dtype=float))
        mean = h @ m
        return mean, h @ (self.cond_var + m * m) - mean * mean

    def fix(self, positions, values) -> Conditioner:
        """Return a conditioner with the inputs at ``positions`` (of ``inputs``) held fixed.

        The fixed inputs (e.g. the context κ) are folded into the offsets, so the
        returned object takes only the remaining inputs; its results equal those of
        this conditioner with the full input vector.
        """
        positions = np.asarray(positions, dtype=int)
        values = np.asarray(values, dtype=float)
        free = np.setdiff1d(np.arange(self.n_in), positions)
        if len(free) + len(positions) != self.n_in:
            raise ValueError(f"positions: must be distinct indices below {self.n_in}")
        out = object.__new__(Conditioner)
        out.inputs = self.inputs[free]
        out.outputs = self.outputs
        out.n_components, out.n_in, out.n_out = self.n_components, len(free), self.n_out
        out._nz = self._nz
        out.gain = np.ascontiguousarray(self.gain[:, :, free])
        out.offset = self.offset + self.gain[:, :, positions] @ values
        out.cond_cov, out.cond_var, out.log_norm = self.cond_cov, self.cond_var, self.log_norm
        out._flat_gain = out.gain.reshape(-1, len(free))
        out._flat_offset = out.offset.reshape(-1)
        return out
