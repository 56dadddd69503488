"""Abstract bases of the optimization package: problems, backends, optimizers."""

from __future__ import annotations

import os
import pickle
import tempfile
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "Backend",
    "GenerationRecord",
    "OptimizationResult",
    "Problem",
    "load_checkpoint",
    "save_checkpoint",
]


class Problem(ABC):
    """A black-box objective evaluated on batches of candidates.

    Subclasses must be picklable *before* first use: heavy state (robots,
    simulators) is built lazily by ``setup`` inside the process that evaluates,
    so a backend ships the problem once per worker and keeps it there.
    """

    #: number of parameters of a candidate.
    dimension: int

    def setup(self) -> None:
        """Build heavy state (robot models, simulators); called once per process."""
        return None

    @abstractmethod
    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Return the cost (to be minimized) of every row of ``X`` (N, dimension), shape (N,)."""

    def __getstate__(self) -> dict:
        # Heavy state is rebuilt by setup() in the receiving process.
        return {k: v for k, v in self.__dict__.items() if not k.endswith("_runtime")}


class Backend(ABC):
    """Evaluates batches of candidates of one problem, possibly in other processes."""

    @abstractmethod
    def evaluate(self, problem: Problem, X: np.ndarray) -> np.ndarray:
        """Return ``problem.evaluate(X)`` (row order kept), however it is distributed."""

    def close(self) -> None:
        """Release workers."""
        return None

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class GenerationRecord:
    """What one generation did.

    Attributes:
        generation: index, from 0.
        rollouts: rollouts spent so far (all generations).
        best: best cost found so far.
        generation_best: best cost of this generation.
        generation_median: median cost of this generation.
        seconds: wall time spent so far (s), summed over resumed runs.
    """

    generation: int
    rollouts: int
    best: float
    generation_best: float
    generation_median: float
    seconds: float


@dataclass
class OptimizationResult:
    """Best parameters and the history of a run.

    Attributes:
        best_x: best candidate found.
        best_cost: its cost (minimized; a GA reports −fitness here).
        history: one record per generation.
        rollouts: rollouts spent.
        stopped: why the run stopped (``generations``, ``rollouts``, ``seconds``,
            or the optimizer's own criterion).
        resumed_from: generation the run resumed from (``None`` for a fresh run).
    """

    best_x: np.ndarray
    best_cost: float
    history: list[GenerationRecord] = field(default_factory=list)
    rollouts: int = 0
    stopped: str = ""
    resumed_from: int | None = None


ProgressCallback = Callable[[GenerationRecord], None]


def save_checkpoint(path: Path, state: dict) -> None:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            pickle.dump(state, f, protocol=pickle.HIGHEST_PROTOCOL)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load_checkpoint(path: Path) -> dict | None:
    """Return the state saved at ``path``, or ``None`` when there is no checkpoint."""
    path = Path(path)
    if not path.exists():
        return None
    with open(path, "rb") as f:
        return pickle.load(f)
