"""Problems an optimizer can minimize: plain functions and WBC rollouts."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .base import Problem

__all__ = ["FunctionProblem", "ParameterProblem", "PriorityProblem"]


class FunctionProblem(Problem):
    """Minimize ``func(x)`` evaluated row by row.

    Args:
        func: a picklable (module-level) function of one parameter vector.
        dimension: number of parameters.
    """

    def __init__(self, func: Callable[[np.ndarray], float], dimension: int) -> None:
        if dimension < 1:
            raise ValueError(f"dimension must be >= 1, got {dimension!r}")
        self.func = func
        self.dimension = dimension

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Return ``func`` of every row of ``X``."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.dimension:
            raise ValueError(f"X must have {self.dimension} columns, got {X.shape[1]}")
        return np.array([float(self.func(x)) for x in X])


class PriorityProblem(Problem):
    """CMA-ES problem of 5.2: priority functions (5.10) of every task, one cost (5.13–5.16).

    Args:
        config: the rollout configuration (its tasks are the ones with priorities).
        encoding: normalized RBF parameters -> priority functions; its task
            names must be the config's task names, in order.
        cost: cost of a trace (e.g. :func:`~learning.optim.costs.f1`).
        params: gains, weights and saturations of the tasks.
        batched: advance all candidates of a batch together
            (:class:`~learning.optim.batched.BatchedKinematicRollout`) when the
            configuration allows it (kinematic, no obstacles, fixed base);
            otherwise each candidate runs :class:`~learning.optim.rollouts.Rollout`.
    """

    def __init__(self, config, encoding, cost, params, batched: bool = True) -> None:
        names = [t.name for t in config.tasks]
        if list(encoding.seeds) != names:
            raise ValueError(f"encoding tasks {list(encoding.seeds)} must be the config's {names}")
        self.config = config
        self.encoding = encoding
        self.cost = cost
        self.params = params
        self.batched = batched
        self.dimension = encoding.dimension

    @property
    def uses_batch(self) -> bool:
        """Whether candidates are rolled out together."""
        return self.batched and self.config.integrator == "kinematic" and not self.config.obstacles

    def setup(self) -> None:
        """Build the rollout (robot, WBC, simulator) in this process."""
        from .batched import BatchedKinematicRollout
        from .rollouts import Rollout

        self.rollout_runtime = Rollout(self.config)
        if self.uses_batch:
            self.batch_runtime = BatchedKinematicRollout(self.config)

    def priorities(self, X: np.ndarray) -> np.ndarray:
        """Priority profiles of candidates ``X``, (N, tasks, S), vectorized."""
        S = self.config.steps
        return self.encoding.profiles(X, np.arange(S) / (S - 1))

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Roll out every candidate and return its cost."""
        if not hasattr(self, "rollout_runtime"):
            self.setup()
        W = self.priorities(X)
        if self.uses_batch:
            return np.array([self.cost(tr) for tr in self.batch_runtime.run(self.params, W)])
        return np.array([self.cost(self.rollout_runtime.run(self.params, w)) for w in W])

    def trace(self, x: np.ndarray):
        """The rollout trace of one candidate."""
        if not hasattr(self, "rollout_runtime"):
            self.setup()
        return self.rollout_runtime.run(self.params, self.priorities(x[None])[0])


class ParameterProblem(Problem):
    """GA problem of 5.1.5: the 9 parameters of (5.7); cost = −fitness (5.8).

    Args:
        config: the rollout configuration (tasks ``left`` and ``keep``).
        fitness: a :class:`~learning.optim.fitness.GAFitness`.
        tasks: names of the position task and the keep task, in (5.7)'s order.
    """

    dimension = 9

    def __init__(self, config, fitness, tasks: tuple[str, str] = ("left", "keep")) -> None:
        self.config = config
        self.fitness = fitness
        self.tasks = tasks

    def setup(self) -> None:
        """Build the rollout in this process."""
        from .rollouts import Rollout

        self.rollout_runtime = Rollout(self.config)

    def trace(self, x: np.ndarray):
        """The rollout trace of one parameter vector."""
        from .rollouts import WBCParameters

        if not hasattr(self, "rollout_runtime"):
            self.setup()
        return self.rollout_runtime.run(WBCParameters.from_vector(x, self.tasks))

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Return −fitness of every row of ``X``."""
        return np.array([-self.fitness(self.trace(x)) for x in np.atleast_2d(X)])
