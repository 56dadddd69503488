"""Problems an optimizer can minimize: plain functions and WBC rollouts."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .base import Problem

__all__ = ["FunctionProblem"]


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
