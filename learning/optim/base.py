"""Abstract bases of the optimization package: problems, backends, optimizers."""

from __future__ import annotations

import pickle
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..files import write_atomic

__all__ = [
    "AskTellOptimizer",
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
    write_atomic(path, lambda fh: pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL))


def load_checkpoint(path: Path) -> dict | None:
    """Return the state saved at ``path``, or ``None`` when there is no checkpoint."""
    path = Path(path)
    if not path.exists():
        return None
    with open(path, "rb") as f:
        return pickle.load(f)


class AskTellOptimizer(ABC):
    """The generation loop shared by the optimizers: ask, evaluate, tell, record, checkpoint.

    A subclass keeps its own search state (a ``cma`` strategy, a GA population)
    in the checkpointed ``state`` dict and implements :meth:`_ask` and
    :meth:`_tell`. This base owns the budgets (generations, rollouts, seconds),
    the best candidate and the history, the atomic checkpoint after every
    generation and the progress callback, so a killed run resumes exactly where
    the last checkpoint left it (the search state pickles its random generator).

    Args:
        max_generations: generations to run (records in the history).
        max_rollouts: stop before a generation that would exceed this many
            rollouts (``None``: no limit).
        max_seconds: stop once this wall time is spent (``None``: no limit).
        seed: random seed.
        checkpoint: file written atomically after every generation; when it
            exists, the run resumes from it.
        callback: called with a :class:`GenerationRecord` after every generation.
    """

    def __init__(
        self,
        max_generations: int,
        max_rollouts: int | None = None,
        max_seconds: float | None = None,
        seed: int = 0,
        checkpoint: str | Path | None = None,
        callback: ProgressCallback | None = None,
    ) -> None:
        if max_generations < 1:
            raise ValueError(f"max_generations must be >= 1, got {max_generations!r}")
        if max_rollouts is not None and max_rollouts < 1:
            raise ValueError(f"max_rollouts must be >= 1, got {max_rollouts!r}")
        if max_seconds is not None and not max_seconds > 0:
            raise ValueError(f"max_seconds must be positive, got {max_seconds!r}")
        self.max_generations = max_generations
        self.max_rollouts = max_rollouts
        self.max_seconds = max_seconds
        self.seed = seed
        self.checkpoint = checkpoint
        self.callback = callback

    @abstractmethod
    def _initial_state(self, problem: Problem, x0: np.ndarray | None) -> dict:
        """Return the search state of a fresh run (pickled into the checkpoint).

        It may set ``best_x``, the answer when no candidate ever has a finite cost.
        """

    @abstractmethod
    def _next_size(self, state: dict) -> int:
        """Number of candidates the next generation will ask for."""

    @abstractmethod
    def _ask(self, state: dict) -> np.ndarray:
        """Return the candidates of the next generation, (N, dimension)."""

    @abstractmethod
    def _tell(self, state: dict, X: np.ndarray, costs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Update the search state with the costs of ``X``.

        Returns:
            ``(candidates, costs)`` the generation's record summarizes: ``X`` and
            the costs told to the strategy, or (for an elitist GA) the population
            kept and its costs. Non-finite costs count as +inf.
        """

    def _run(self, problem: Problem, x0: np.ndarray | None, backend: Backend) -> OptimizationResult:
        state = load_checkpoint(self.checkpoint) if self.checkpoint else None
        resumed_from = None
        if state is None:
            state = {"best_x": None, **self._initial_state(problem, x0)}
            state.update(history=[], best_cost=np.inf, rollouts=0, seconds=0.0)
        else:
            resumed_from = len(state["history"])
        history: list[GenerationRecord] = state["history"]
        start = time.perf_counter() - state["seconds"]
        stopped = "generations"
        while True:
            if len(history) >= self.max_generations:
                stopped = "generations"
                break
            # The first generation always runs: a result needs a candidate.
            if history and self.max_rollouts is not None:
                if state["rollouts"] + self._next_size(state) > self.max_rollouts:
                    stopped = "rollouts"
                    break
            # the time recorded with the last generation decides, so a run stopped on
            # its time budget always reports at least that budget spent
            if history and self.max_seconds is not None:
                if state["seconds"] >= self.max_seconds:
                    stopped = "seconds"
                    break
            X = self._ask(state)
            costs = np.asarray(backend.evaluate(problem, X), dtype=float)
            state["rollouts"] += len(X)
            candidates, told = self._tell(state, X, costs)
            told = np.where(np.isfinite(told), told, np.inf)
            k = int(np.argmin(told))
            if told[k] < state["best_cost"] or state["best_x"] is None:
                state["best_cost"], state["best_x"] = float(told[k]), candidates[k].copy()
            state["seconds"] = time.perf_counter() - start
            rec = GenerationRecord(
                len(history),
                state["rollouts"],
                state["best_cost"],
                float(told[k]),
                float(np.median(told)),
                state["seconds"],
            )
            history.append(rec)
            if self.checkpoint:
                save_checkpoint(self.checkpoint, state)
            if self.callback is not None:
                self.callback(rec)
        self._last_state = state
        return OptimizationResult(
            state["best_x"], state["best_cost"], history, state["rollouts"], stopped, resumed_from
        )
