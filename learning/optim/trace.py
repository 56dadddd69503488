"""What a rollout returns: the traces the costs of chapter 5 are computed from."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["RolloutTrace"]


@dataclass
class RolloutTrace:
    """Time series of one rollout, sampled every ``dt`` seconds (T samples).

    Attributes:
        dt: sample time (s).
        q: joint positions of the controlled dofs, (T, n) (rad).
        qd: joint velocities, (T, n) (rad/s).
        errors: task name -> pose error ``[p_r − p, θ ω̂]`` (reference minus actual),
            (T, 6) (m, rad).
        positions: task name -> position of the controlled frame, (T, 3) (m).
        velocities: task name -> spatial velocity of the controlled frame ``[v, ω]``,
            (T, 6) (m/s, rad/s).
        distance: minimum robot–obstacle distance per sample, (T,) (m); ``inf``
            without obstacles.
        weights: task name -> soft priority used per sample, (T,).
        diverged: the simulation or the solver failed; the trace stops there.
    """

    dt: float
    q: np.ndarray
    qd: np.ndarray
    errors: dict[str, np.ndarray]
    positions: dict[str, np.ndarray] = field(default_factory=dict)
    velocities: dict[str, np.ndarray] = field(default_factory=dict)
    distance: np.ndarray | None = None
    weights: dict[str, np.ndarray] = field(default_factory=dict)
    diverged: bool = False

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive, got {self.dt!r}")
        self.q = np.asarray(self.q, dtype=float)
        self.qd = np.asarray(self.qd, dtype=float)
        if self.q.ndim != 2 or self.q.shape != self.qd.shape:
            raise ValueError(
                f"q and qd must have the same (T, n) shape, got {self.q.shape}, {self.qd.shape}"
            )
        T = self.q.shape[0]
        for label, series, width in (
            ("errors", self.errors, 6),
            ("positions", self.positions, 3),
            ("velocities", self.velocities, 6),
        ):
            for name, arr in series.items():
                arr = np.asarray(arr, dtype=float)
                if arr.shape != (T, width):
                    raise ValueError(
                        f"{label}[{name!r}] must have shape ({T}, {width}), got {arr.shape}"
                    )
                series[name] = arr
        if self.distance is None:
            self.distance = np.full(T, np.inf)
        self.distance = np.asarray(self.distance, dtype=float)
        if self.distance.shape != (T,):
            raise ValueError(f"distance must have shape ({T},), got {self.distance.shape}")

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return self.q.shape[0]

    @property
    def time(self) -> np.ndarray:
        """Sample times (s), starting at 0."""
        return np.arange(self.n_samples) * self.dt

    def error(self, task: str) -> np.ndarray:
        """Return the (T, 6) error of ``task``.

        Raises:
            KeyError: unknown task; the message lists the traced ones.
        """
        if task not in self.errors:
            raise KeyError(f"task {task!r} is not in the trace; traced: {', '.join(self.errors)}")
        return self.errors[task]
