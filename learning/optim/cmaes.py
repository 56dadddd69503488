"""CMA-ES over priority-function parameters (thesis 5.2), ask/tell with checkpoints."""

from __future__ import annotations

import time
from pathlib import Path

import cma
import numpy as np

from .backends import SerialBackend
from .base import (
    Backend,
    GenerationRecord,
    OptimizationResult,
    Problem,
    ProgressCallback,
    load_checkpoint,
    save_checkpoint,
)

__all__ = ["CMAES"]


class CMAES:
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
        if max_generations < 1:
            raise ValueError(f"max_generations must be >= 1, got {max_generations!r}")
        if max_rollouts is not None and max_rollouts < 1:
            raise ValueError(f"max_rollouts must be >= 1, got {max_rollouts!r}")
        if max_seconds is not None and not max_seconds > 0:
            raise ValueError(f"max_seconds must be positive, got {max_seconds!r}")
        self.sigma0 = sigma0
        self.popsize = popsize
        self.max_generations = max_generations
        self.max_rollouts = max_rollouts
        self.max_seconds = max_seconds
        self.seed = seed
        self.checkpoint = checkpoint
        self.callback = callback

    def minimize(
        self, problem: Problem, x0: np.ndarray | None = None, backend: Backend | None = None
    ) -> OptimizationResult:
        """Minimize ``problem`` from ``x0`` (default the origin of the normalized space)."""
        backend = backend or SerialBackend()
        x0 = np.zeros(problem.dimension) if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != (problem.dimension,):
            raise ValueError(f"x0 must have shape ({problem.dimension},), got {x0.shape}")
        state = load_checkpoint(self.checkpoint) if self.checkpoint else None
        if state is None:
            opts = {
                "popsize": self.popsize,
                "seed": self.seed + 1,  # cma treats seed 0 as "random"
                "verbose": -9,
                "maxiter": self.max_generations,
                "tolfun": 0.0,
                "tolx": 0.0,
                "tolflatfitness": 10**9,
            }
            # Sampling draws from our own generator, pickled with the strategy, so
            # a resumed run draws exactly what the uninterrupted one would have.
            opts["randn"] = _Randn(self.seed)
            es = cma.CMAEvolutionStrategy(x0, self.sigma0, opts)
            history: list[GenerationRecord] = []
            best_x, best_cost, rollouts, spent = x0.copy(), np.inf, 0, 0.0
            resumed_from = None
        else:
            es, history = state["es"], state["history"]
            best_x, best_cost = state["best_x"], state["best_cost"]
            rollouts, spent = state["rollouts"], state["seconds"]
            resumed_from = len(history)
        start = time.perf_counter() - spent
        stopped = "generations"
        while True:
            if len(history) >= self.max_generations:
                stopped = "generations"
                break
            if self.max_rollouts is not None and rollouts + self.popsize > self.max_rollouts:
                stopped = "rollouts"
                break
            if self.max_seconds is not None and time.perf_counter() - start >= self.max_seconds:
                stopped = "seconds"
                break
            X = np.asarray(es.ask())
            costs = np.asarray(backend.evaluate(problem, X), dtype=float)
            # cma needs finite values; a diverged rollout is simply the worst.
            finite = np.where(np.isfinite(costs), costs, np.nan)
            worst = np.nanmax(finite) if np.any(np.isfinite(finite)) else 0.0
            tell = np.where(np.isfinite(costs), costs, worst + 1e6)
            es.tell(list(X), tell.tolist())
            rollouts += len(X)
            k = int(np.argmin(tell))
            if tell[k] < best_cost:
                best_cost, best_x = float(tell[k]), X[k].copy()
            rec = GenerationRecord(
                len(history),
                rollouts,
                best_cost,
                float(tell[k]),
                float(np.median(tell)),
                time.perf_counter() - start,
            )
            history.append(rec)
            if self.checkpoint:
                save_checkpoint(
                    self.checkpoint,
                    {
                        "es": es,
                        "history": history,
                        "best_x": best_x,
                        "best_cost": best_cost,
                        "rollouts": rollouts,
                        "seconds": rec.seconds,
                    },
                )
            if self.callback is not None:
                self.callback(rec)
        self.result_ = OptimizationResult(
            best_x, best_cost, history, rollouts, stopped, resumed_from
        )
        return self.result_


class _Randn:
    """``randn(λ, N)`` for cma from a seeded generator that pickles with its state."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)
