"""Time-varying soft priorities as normalized sums of Gaussian RBFs (thesis 5.10, 5.11)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

__all__ = ["PriorityEncoding", "RBFPriority", "rbf_features"]


def rbf_features(t: np.ndarray, mu: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Return the normalized RBF features ``Ψ_i / Σ_k Ψ_k`` (5.10, 5.11), shape (..., T, K).

    ``mu`` and ``sigma`` may carry leading batch dimensions (..., K).
    """
    t = np.asarray(t, dtype=float)
    mu = np.asarray(mu, dtype=float)[..., None, :]
    sigma = np.asarray(sigma, dtype=float)[..., None, :]
    z = (t[:, None] - mu) / sigma
    # Subtract the per-sample maximum exponent: far from every centre the raw
    # Gaussians underflow to 0 and the ratio would be 0/0.
    log_psi = -0.5 * z**2
    log_psi = log_psi - log_psi.max(axis=-1, keepdims=True)
    psi = np.exp(log_psi)
    return psi / psi.sum(axis=-1, keepdims=True)


@dataclass(frozen=True)
class RBFPriority:
    """``w(t, θ) = Σ α_i Ψ_i(t) / Σ Ψ_i(t)`` with Gaussians (5.10, 5.11).

    Attributes:
        alpha: weights α_i, (K,).
        mu: centres μ_i in normalized time, (K,).
        sigma: widths σ_i (> 0), (K,).
    """

    alpha: np.ndarray
    mu: np.ndarray
    sigma: np.ndarray

    def __post_init__(self) -> None:
        for name in ("alpha", "mu", "sigma"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 1 or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be a finite 1-D array")
            object.__setattr__(self, name, arr)
        if not self.alpha.shape == self.mu.shape == self.sigma.shape:
            raise ValueError("alpha, mu and sigma must have the same length")
        if np.any(self.sigma <= 0):
            raise ValueError("sigma must be positive")

    @classmethod
    def uniform(cls, n_basis: int = 10, value: float = 0.5) -> RBFPriority:
        """K RBFs spread evenly on [0, 1], widths equal to the spacing, all α = ``value``."""
        if n_basis < 1:
            raise ValueError(f"n_basis must be >= 1, got {n_basis}")
        mu = np.linspace(0.0, 1.0, n_basis)
        sigma = np.full(n_basis, 1.0 / max(n_basis - 1, 1))
        return cls(np.full(n_basis, float(value)), mu, sigma)

    @classmethod
    def fit(cls, t: np.ndarray, w: np.ndarray, n_basis: int = 10) -> RBFPriority:
        """Fit α to a sampled priority profile (e.g. learned from demonstrations).

        Centres and widths are the ``uniform`` ones; α solves the bounded least
        squares ``min ‖Φ α − w‖², 0 ≤ α ≤ 1``.
        """
        base = cls.uniform(n_basis)
        phi = rbf_features(np.asarray(t, dtype=float), base.mu, base.sigma)
        sol = lsq_linear(phi, np.asarray(w, dtype=float), bounds=(0.0, 1.0))
        return cls(sol.x, base.mu, base.sigma)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Return w(t), clipped to the soft-priority range [0, 1]."""
        phi = rbf_features(np.atleast_1d(t), self.mu, self.sigma)
        return np.clip(phi @ self.alpha, 0.0, 1.0)


@dataclass(frozen=True)
class PriorityEncoding:
    """Map between priority functions of several tasks and CMA-ES's normalized vector.

    The optimizer sees ``z`` with zero mean at the seed and unit scale (so
    σ0 = 1 as in 5.2.3): per task and RBF, ``α = α0 + s_α z_α``,
    ``μ = μ0 + s_μ z_μ``, ``σ = σ0 exp(s_σ z_σ)`` (the log keeps widths positive).

    Args:
        seeds: task name -> seed priority function.
        alpha_scale: s_α.
        mu_scale: s_μ (normalized time).
        log_sigma_scale: s_σ.
    """

    seeds: dict[str, RBFPriority]
    alpha_scale: float = 0.25
    mu_scale: float = 0.05
    log_sigma_scale: float = 0.3

    @property
    def dimension(self) -> int:
        """Length of z: 3 K per task."""
        return sum(3 * s.alpha.size for s in self.seeds.values())

    def decode(self, z: np.ndarray) -> dict[str, RBFPriority]:
        """Return the priority function of every task for the normalized vector ``z``."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self.dimension,):
            raise ValueError(f"z must have shape ({self.dimension},), got {z.shape}")
        out, i = {}, 0
        for name, s in self.seeds.items():
            k = s.alpha.size
            za, zm, zs = z[i : i + k], z[i + k : i + 2 * k], z[i + 2 * k : i + 3 * k]
            out[name] = RBFPriority(
                s.alpha + self.alpha_scale * za,
                s.mu + self.mu_scale * zm,
                s.sigma * np.exp(self.log_sigma_scale * zs),
            )
            i += 3 * k
        return out

    def profiles(self, Z: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Return priorities for a batch: (N, tasks, T) for ``Z`` of shape (N, dimension)."""
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        N = Z.shape[0]
        out = np.empty((N, len(self.seeds), len(t)))
        i = 0
        for j, s in enumerate(self.seeds.values()):
            k = s.alpha.size
            alpha = s.alpha + self.alpha_scale * Z[:, i : i + k]
            mu = s.mu + self.mu_scale * Z[:, i + k : i + 2 * k]
            sigma = s.sigma * np.exp(self.log_sigma_scale * Z[:, i + 2 * k : i + 3 * k])
            phi = rbf_features(t, mu, sigma)  # (N, T, K)
            out[:, j] = np.clip(np.einsum("ntk,nk->nt", phi, alpha), 0.0, 1.0)
            i += 3 * k
        return out
