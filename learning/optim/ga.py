"""Genetic algorithm over WBC parameters (thesis 5.1.5): real-coded, elitist, bounded.

The thesis uses DEAP; this is the same kind of GA written with numpy:
tournament selection, blend crossover (BLX-α), Gaussian mutation scaled to the
parameter ranges, elitism, all inside box bounds. It maximizes a fitness; the
:class:`OptimizationResult` reports ``best_cost = −fitness``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .backends import SerialBackend
from .base import AskTellOptimizer, Backend, OptimizationResult, Problem, ProgressCallback

__all__ = ["GeneticAlgorithm"]


class GeneticAlgorithm(AskTellOptimizer):
    """Real-coded GA in a box.

    Args:
        lower: lower bounds of the parameters.
        upper: upper bounds of the parameters.
        population: individuals per generation (5.1.6 uses 100).
        generations: number of generations after the initial population (which is
            record 0 of the history).
        crossover_prob: probability that a pair is recombined.
        mutation_prob: per-gene mutation probability.
        mutation_scale: mutation standard deviation as a fraction of the range.
        tournament: tournament size of the selection.
        elite: individuals copied unchanged into the next generation.
        blend: α of the BLX-α crossover.
        max_rollouts: stop after this many rollouts (``None``: no limit).
        max_seconds: stop after this wall time (``None``: no limit).
        seed: random seed.
        checkpoint: file written atomically after every generation; resumed from.
        callback: called with a :class:`GenerationRecord` after every generation
            (costs there are −fitness).

    Attributes:
        result_: the last :class:`OptimizationResult`.
        population_: the final population, (population, dimension).
    """

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        population: int = 100,
        generations: int = 30,
        crossover_prob: float = 0.7,
        mutation_prob: float = 0.2,
        mutation_scale: float = 0.1,
        tournament: int = 3,
        elite: int = 2,
        blend: float = 0.3,
        max_rollouts: int | None = None,
        max_seconds: float | None = None,
        seed: int = 0,
        checkpoint: str | Path | None = None,
        callback: ProgressCallback | None = None,
    ) -> None:
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        if lower.shape != upper.shape or lower.ndim != 1 or np.any(lower >= upper):
            raise ValueError("lower and upper must be 1-D of equal length with lower < upper")
        if population < 4:
            raise ValueError(f"population must be >= 4, got {population!r}")
        for name, p in (("crossover_prob", crossover_prob), ("mutation_prob", mutation_prob)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {p!r}")
        if not 0 <= elite < population:
            raise ValueError(f"elite must be in [0, population), got {elite!r}")
        if tournament < 1:
            raise ValueError(f"tournament must be >= 1, got {tournament!r}")
        if generations < 1:
            raise ValueError(f"generations must be >= 1, got {generations!r}")
        # The initial population is record 0 of the history.
        super().__init__(generations + 1, max_rollouts, max_seconds, seed, checkpoint, callback)
        self.lower, self.upper = lower, upper
        self.population = population
        self.generations = generations
        self.crossover_prob = crossover_prob
        self.mutation_prob = mutation_prob
        self.mutation_scale = mutation_scale
        self.tournament = tournament
        self.elite = elite
        self.blend = blend

    def maximize(
        self,
        problem: Problem,
        initial: np.ndarray | None = None,
        backend: Backend | None = None,
    ) -> OptimizationResult:
        """Maximize the fitness; ``problem.evaluate`` returns −fitness (a cost).

        Args:
            problem: cost = −fitness of each candidate.
            initial: optional individuals placed in the first population (e.g. the
                manually tuned set); the rest is drawn uniformly in the bounds.
            backend: where rollouts run (default: this process).
        """
        d = self.lower.size
        if problem.dimension != d:
            raise ValueError(f"problem has {problem.dimension} parameters, bounds have {d}")
        if initial is not None:
            initial = np.atleast_2d(np.asarray(initial, dtype=float))
            if initial.shape[1] != d or len(initial) > self.population:
                raise ValueError(
                    f"initial must have at most {self.population} rows of {d}, got {initial.shape}"
                )
        self.result_ = self._run(problem, initial, backend or SerialBackend())
        self.population_ = self._last_state["pop"]
        return self.result_

    def _initial_state(self, problem: Problem, initial: np.ndarray | None) -> dict:
        return {
            "rng": np.random.default_rng(self.seed),
            "initial": initial,
            "pop": None,
            "cost": None,
        }

    def _next_size(self, state: dict) -> int:
        return self.population

    def _ask(self, state: dict) -> np.ndarray:
        rng, d = state["rng"], self.lower.size
        if state["pop"] is None:
            pop = self.lower + rng.random((self.population, d)) * (self.upper - self.lower)
            if state["initial"] is not None:
                pop[: len(state["initial"])] = np.clip(state["initial"], self.lower, self.upper)
            return pop
        return self._offspring(state["pop"], state["cost"], rng)

    def _tell(self, state: dict, X: np.ndarray, costs: np.ndarray):
        if state["pop"] is None:
            state["pop"], state["cost"] = X, costs
        else:
            pop, cost = state["pop"], state["cost"]
            order = np.argsort(np.where(np.isfinite(cost), cost, np.inf), kind="stable")
            elite = order[: self.elite]
            keep = self.population - self.elite
            state["pop"] = np.vstack([pop[elite], X[:keep]])
            state["cost"] = np.concatenate([cost[elite], costs[:keep]])
        return state["pop"], state["cost"]

    def _offspring(self, pop: np.ndarray, cost: np.ndarray, rng: np.random.Generator):
        n, d = pop.shape
        fit = np.where(np.isfinite(cost), cost, np.inf)
        # tournament selection (lower cost wins)
        idx = rng.integers(0, n, size=(n, self.tournament))
        parents = pop[idx[np.arange(n), np.argmin(fit[idx], axis=1)]]
        children = parents.copy()
        span = self.upper - self.lower
        for i in range(0, n - 1, 2):
            if rng.random() < self.crossover_prob:
                a, b = parents[i], parents[i + 1]
                lo, hi = np.minimum(a, b), np.maximum(a, b)
                ext = self.blend * (hi - lo)
                children[i] = rng.uniform(lo - ext, hi + ext)
                children[i + 1] = rng.uniform(lo - ext, hi + ext)
        mask = rng.random((n, d)) < self.mutation_prob
        children = children + mask * rng.normal(0.0, self.mutation_scale, (n, d)) * span
        return np.clip(children, self.lower, self.upper)
