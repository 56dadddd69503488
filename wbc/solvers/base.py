"""Solver interface: a solver turns a :class:`~wbc.problem.Problem` into the decision vector."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..problem import Problem

__all__ = ["SolveInfo", "Solver"]


@dataclass
class SolveInfo:
    """What happened in the last :meth:`Solver.solve`.

    Attributes:
        status: ``"solved"``, or why the fallback was used.
        iterations: solver iterations summed over levels (0 for closed form).
        fallback: whether the damped least-squares fallback produced the solution.
        levels: number of priority levels solved.
        overrun: whether the solve ran out of its iteration or time budget (the
            fallback then produced the solution).
        solve_time: wall-clock time of the solve (s).
    """

    status: str = "not run"
    iterations: int = 0
    fallback: bool = False
    levels: int = 0
    overrun: bool = False
    solve_time: float = 0.0


class Solver(ABC):
    """Base of all solvers.

    A solver never raises for numerical reasons inside the control loop: a failed
    solve falls back to a damped least-squares answer and increments
    :attr:`fallback_count`.
    """

    def __init__(self) -> None:
        self.fallback_count = 0
        self.info = SolveInfo()

    @abstractmethod
    def solve(self, problem: Problem) -> np.ndarray:
        """Return the solution ``x`` (size ``problem.n``) of ``problem``."""
