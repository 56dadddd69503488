"""Where rollouts run: in this process, in local worker processes, or on Ray.

Every backend splits a batch into contiguous chunks, evaluates each chunk with
``problem.evaluate`` (which may vectorize across the chunk) and concatenates the
results in order, so for a deterministic problem the result does not depend on
the backend or the number of workers.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..lifetime import one_thread_environment, worker_pool
from .base import Backend, Problem

__all__ = ["LocalBackend", "RayBackend", "SerialBackend", "make_backend"]


def _chunks(X: np.ndarray, n: int) -> list[np.ndarray]:
    return [c for c in np.array_split(X, min(n, len(X))) if len(c)]


class SerialBackend(Backend):
    """Evaluate in the calling process (tests, debugging, one-core machines)."""

    def __init__(self) -> None:
        self._ready: set[int] = set()

    def evaluate(self, problem: Problem, X: np.ndarray) -> np.ndarray:
        """Return ``problem.evaluate(X)``."""
        if id(problem) not in self._ready:
            problem.setup()
            self._ready.add(id(problem))
        return np.asarray(problem.evaluate(np.atleast_2d(X)), dtype=float)


_WORKER_PROBLEM: Problem | None = None


def _init_worker(problem: Problem) -> None:
    global _WORKER_PROBLEM
    _WORKER_PROBLEM = problem
    problem.setup()


def _evaluate_chunk(X: np.ndarray) -> np.ndarray:
    return np.asarray(_WORKER_PROBLEM.evaluate(X), dtype=float)


class LocalBackend(Backend):
    """A pool of spawned worker processes, one simulator (problem instance) per worker.

    Workers run with ``OMP_NUM_THREADS=1`` so that n workers use n cores. The
    pool is created on the first batch of a problem and kept for the next ones.

    Args:
        n_workers: number of processes (default: the number of CPUs).
    """

    def __init__(self, n_workers: int | None = None) -> None:
        if n_workers is not None and n_workers < 1:
            raise ValueError(f"n_workers must be >= 1, got {n_workers!r}")
        self.n_workers = n_workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None
        self._problem_id: int | None = None

    def _start(self, problem: Problem) -> None:
        self.close()
        # Spawned children copy the environment at start: set it only around the spawn.
        with one_thread_environment():
            # Workers die with this process, even by kill -9 (learning.lifetime).
            self._pool = worker_pool(self.n_workers, _init_worker, (problem,))
            # Start every worker now so the environment above is what they inherit.
            for f in [self._pool.submit(os.getpid) for _ in range(self.n_workers)]:
                f.result()
        self._problem_id = id(problem)

    def evaluate(self, problem: Problem, X: np.ndarray) -> np.ndarray:
        """Return ``problem.evaluate(X)`` computed by the workers, row order kept."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if self._pool is None or self._problem_id != id(problem):
            self._start(problem)
        parts = list(self._pool.map(_evaluate_chunk, _chunks(X, self.n_workers)))
        return np.concatenate(parts)

    def close(self) -> None:
        """Shut the workers down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            self._problem_id = None


class RayBackend(Backend):
    """Ray actors, each holding one problem instance (its simulator) for the whole run.

    Args:
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``) or
            ``None`` to start a local Ray instance.
        n_actors: number of actors (default: the CPUs Ray reports).
        init_kwargs: extra arguments for ``ray.init`` (e.g. ``num_cpus`` for a
            local instance).
    """

    def __init__(
        self, address: str | None = None, n_actors: int | None = None, **init_kwargs: object
    ) -> None:
        from learning.optional import require

        ray = require("ray")
        self._ray = ray
        if not ray.is_initialized():
            ray.init(address=address, include_dashboard=False, log_to_driver=False, **init_kwargs)
        self.n_actors = n_actors or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._actors: list = []
        self._problem_id: int | None = None

    def _start(self, problem: Problem) -> None:
        ray = self._ray

        @ray.remote(num_cpus=1)
        class _Worker:
            def __init__(self, p: Problem) -> None:
                os.environ["OMP_NUM_THREADS"] = "1"
                self.p = p
                p.setup()

            def evaluate(self, X: np.ndarray) -> np.ndarray:
                return np.asarray(self.p.evaluate(X), dtype=float)

        ref = ray.put(problem)
        self._actors = [_Worker.remote(ref) for _ in range(self.n_actors)]
        self._problem_id = id(problem)

    def evaluate(self, problem: Problem, X: np.ndarray) -> np.ndarray:
        """Return ``problem.evaluate(X)`` computed by the actors, row order kept."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if self._problem_id != id(problem):
            self._start(problem)
        chunks = _chunks(X, len(self._actors))
        futures = [a.evaluate.remote(c) for a, c in zip(self._actors, chunks, strict=False)]
        return np.concatenate(self._ray.get(futures))

    def close(self) -> None:
        """Kill the actors (the Ray instance stays up for the caller to shut down)."""
        for a in self._actors:
            self._ray.kill(a)
        self._actors = []
        self._problem_id = None


def make_backend(ray_address: str | None = None, n_workers: int | None = None) -> Backend:
    """Return Ray when ``ray_address`` is given, else local worker processes."""
    if ray_address:
        return RayBackend(ray_address, n_workers)
    if n_workers == 1:
        return SerialBackend()
    return LocalBackend(n_workers)
