"""CMA-ES over priority-function parameters (thesis 5.2), ask/tell with checkpoints."""

from __future__ import annotations

from pathlib import Path

import cma
import numpy as np

from .backends import SerialBackend
from .base import AskTellOptimizer, Backend, OptimizationResult, Problem, ProgressCallback

__all__ = ["CMAES"]


class CMAES(AskTellOptimizer):
    """Covariance Matrix Adaptation Evolution Strategy (``cma``) with budgets and resume.

    Args:
        sigma0: initial step size in the normalized parameters (5.2.3 uses 1).
        popsize: candidates per generation N_i (5.2.3 uses 100).
        max_generations: N_g (5.2.3 uses 300).
        max_rollouts: stop after this many rollouts (``None``: no limit).
        max_seconds: stop after this wall time (``None``: no limit).
        seed: random seed; the same seed gives the same run on every backend.
        checkpoint: file written atomically after every generation; when it
            exists, ``minimize`` resumes from it.
        callback: called with a :class:`GenerationRecord` after every generation.

    Attributes:
        result_: the :class:`OptimizationResult` of the last ``minimize``.
    """

    def __init__(
        self,
        sigma0: float = 1.0,
        popsize: int = 100,
        max_generations: int = 300,
        max_rollouts: int | None = None,
        max_seconds: float | None = None,
        seed: int = 0,
        checkpoint: str | Path | None = None,
        callback: ProgressCallback | None = None,
    ) -> None:
        if not sigma0 > 0:
            raise ValueError(f"sigma0 must be positive, got {sigma0!r}")
        if popsize < 2:
            raise ValueError(f"popsize must be >= 2, got {popsize!r}")
        super().__init__(max_generations, max_rollouts, max_seconds, seed, checkpoint, callback)
        self.sigma0 = sigma0
        self.popsize = popsize

    def minimize(
        self, problem: Problem, x0: np.ndarray | None = None, backend: Backend | None = None
    ) -> OptimizationResult:
        """Minimize ``problem`` from ``x0`` (default the origin of the normalized space)."""
        x0 = np.zeros(problem.dimension) if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != (problem.dimension,):
            raise ValueError(f"x0 must have shape ({problem.dimension},), got {x0.shape}")
        self.result_ = self._run(problem, x0, backend or SerialBackend())
        return self.result_

    def _initial_state(self, problem: Problem, x0: np.ndarray) -> dict:
        opts = {
            "popsize": self.popsize,
            "seed": self.seed + 1,  # cma treats seed 0 as "random"
            "verbose": -9,
            "maxiter": self.max_generations,
            "tolfun": 0.0,
            "tolx": 0.0,
            "tolflatfitness": 10**9,
            # Sampling draws from our own generator, pickled with the strategy, so
            # a resumed run draws exactly what the uninterrupted one would have.
            "randn": _Randn(self.seed),
        }
        return {"es": cma.CMAEvolutionStrategy(x0, self.sigma0, opts), "best_x": x0.copy()}

    def _next_size(self, state: dict) -> int:
        return self.popsize

    def _ask(self, state: dict) -> np.ndarray:
        return np.asarray(state["es"].ask())

    def _tell(self, state: dict, X: np.ndarray, costs: np.ndarray):
        # cma needs finite values; a diverged rollout is simply the worst.
        finite = np.isfinite(costs)
        worst = np.max(costs[finite]) if finite.any() else 0.0
        tell = np.where(finite, costs, worst + 1e6)
        state["es"].tell(list(X), tell.tolist())
        return X, tell


class _Randn:
    """``randn(λ, N)`` for cma from a seeded generator that pickles with its state."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)
