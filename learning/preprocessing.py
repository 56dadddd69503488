"""Preprocessing of demonstrations (sections 4.4.2 and 6.2.3).

Steps: trim still periods at both ends (joint-speed threshold), make the so(3)
rotation vectors continuous, resample to ``S`` samples on normalized time
``t ∈ [0, 1]``, stack the context vectors κ (4.4.1). z-scoring is done by
:class:`Normalizer`, which the models fit and store.

The velocity the models learn is ``dx/dt`` of the resampled pose vector with
respect to normalized time (units of x per unit of t), so that the Euler step of
(4.8) with ``Δt = 1/(S−1)`` integrates it consistently; the recorded twists are
resampled too and kept for the controller's feed-forward.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from wbc.so3 import make_continuous

from .context import ContextSchema
from .demonstration import Demonstration, constraint_names


def continuous_poses(poses: np.ndarray) -> np.ndarray:
    """Return pose rows ``[p, r]*P`` with every rotation block made continuous (4.4.2)."""
    poses = np.array(poses, dtype=float, copy=True)
    if poses.ndim != 2 or poses.shape[1] % 6:
        raise ValueError(f"poses: expected shape (S, 6P), got {poses.shape}")
    for k in range(poses.shape[1] // 6):
        poses[:, 6 * k + 3 : 6 * k + 6] = make_continuous(poses[:, 6 * k + 3 : 6 * k + 6])
    return poses


def active_span(v: np.ndarray, speed_threshold: float) -> tuple[int, int]:
    """Return ``(first, last)`` sample indices between the still periods at both ends.

    A sample is still when the largest absolute joint speed is below
    ``speed_threshold`` (rad/s or m/s). The span keeps one still sample on each side
    so the motion starts and ends at rest. A demonstration without motion keeps all.
    """
    speed = np.max(np.abs(v), axis=1) if v.shape[1] else np.zeros(len(v))
    moving = np.flatnonzero(speed > speed_threshold)
    if len(moving) == 0:
        return 0, len(v) - 1
    return max(int(moving[0]) - 1, 0), min(int(moving[-1]) + 1, len(v) - 1)


def trim_still(demo: Demonstration, speed_threshold: float = 1e-2) -> Demonstration:
    """Return the demonstration without still periods at its start and end."""
    if speed_threshold < 0 or not np.isfinite(speed_threshold):
        raise ValueError(f"speed_threshold must be finite and >= 0, got {speed_threshold}")
    a, b = active_span(demo.v, speed_threshold)
    if b - a < 1:
        return demo
    sl = slice(a, b + 1)
    per_sample = ("t", "q", "v", "poses", "twists")
    return replace(demo, **{k: getattr(demo, k)[sl] for k in per_sample})


def resample(t: np.ndarray, values: np.ndarray, n_samples: int) -> np.ndarray:
    """Linearly interpolate ``values`` (S, n) at ``n_samples`` equally spaced times."""
    grid = np.linspace(t[0], t[-1], n_samples)
    return np.stack([np.interp(grid, t, values[:, j]) for j in range(values.shape[1])], axis=1)


@dataclass
class TrajectorySet:
    """Preprocessed demonstrations on a common normalized time grid.

    Attributes:
        t: normalized time, shape (S,), from 0 to 1.
        x: candidate constraint poses, shape (D, S, M) (m, rad; rotations continuous).
        v: ``dx/dt`` in normalized time, shape (D, S, M).
        twists: recorded twists resampled, shape (D, S, M) (m/s, rad/s).
        kappa: encoded contexts, shape (D, C).
        contexts: context values per demonstration.
        labels: labels per demonstration.
        durations: trimmed durations (s), shape (D,).
        names: names of the M constraint variables.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    twists: np.ndarray
    kappa: np.ndarray
    contexts: list[dict[str, Any]] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    durations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    names: list[str] = field(default_factory=list)

    @property
    def n_demos(self) -> int:
        """Number of demonstrations D."""
        return self.x.shape[0]

    def context_groups(self) -> list[np.ndarray]:
        """Return demonstration indices grouped by identical encoded context."""
        keys: dict[tuple, list[int]] = {}
        for i, k in enumerate(self.kappa):
            keys.setdefault(tuple(np.round(k, 12)), []).append(i)
        return [np.array(v) for v in keys.values()]

    def subset(self, index: Sequence[int]) -> TrajectorySet:
        """Return the demonstrations ``index`` only."""
        idx = np.asarray(index, dtype=int)
        return TrajectorySet(
            t=self.t,
            x=self.x[idx],
            v=self.v[idx],
            twists=self.twists[idx],
            kappa=self.kappa[idx],
            contexts=[self.contexts[i] for i in idx] if self.contexts else [],
            labels=[self.labels[i] for i in idx] if self.labels else [],
            durations=self.durations[idx] if len(self.durations) else self.durations,
            names=self.names,
        )


def prepare(
    demos: Sequence[Demonstration],
    schema: ContextSchema | None = None,
    n_samples: int = 200,
    speed_threshold: float | None = 1e-2,
) -> TrajectorySet:
    """Trim, make continuous, resample and stack demonstrations (4.4.2, 6.2.3).

    Args:
        demos: demonstrations with the same task frames.
        schema: context schema; ``None`` means no context (C = 0).
        n_samples: samples S per demonstration.
        speed_threshold: joint-speed threshold (rad/s) of the still-period trim;
            ``None`` disables trimming.

    Raises:
        ValueError: empty input, mismatched frames, or an invalid demonstration.
    """
    if len(demos) == 0:
        raise ValueError("demos: need at least one demonstration")
    if int(n_samples) < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples}")
    n_samples = int(n_samples)
    frames = list(demos[0].frames)
    schema = schema or ContextSchema()
    xs, vs, tws, durations = [], [], [], []
    for i, demo in enumerate(demos):
        if list(demo.frames) != frames:
            raise ValueError(f"demos[{i}].frames: {demo.frames} differ from {frames}")
        try:
            demo.validate(schema)
        except ValueError as err:
            raise ValueError(f"demos[{i}].{err}") from err
        if speed_threshold is not None:
            demo = trim_still(demo, speed_threshold)
        poses = continuous_poses(demo.poses)
        x = resample(demo.t, poses, n_samples)
        xs.append(x)
        vs.append(np.gradient(x, 1.0 / (n_samples - 1), axis=0))
        tws.append(resample(demo.t, demo.twists, n_samples))
        durations.append(demo.duration)
    kappa = (
        schema.encode_many([d.context for d in demos]) if schema.dim else np.zeros((len(demos), 0))
    )
    return TrajectorySet(
        t=np.linspace(0.0, 1.0, n_samples),
        x=np.array(xs),
        v=np.array(vs),
        twists=np.array(tws),
        kappa=kappa,
        contexts=[schema.validate(d.context) for d in demos] if schema.dim else [{} for _ in demos],
        labels=[d.label for d in demos],
        durations=np.array(durations),
        names=constraint_names(frames),
    )


class Normalizer:
    """z-score normalization ``z = (y − mean) / scale`` stored with a model (6.2.3).

    Columns whose standard deviation is below ``min_scale`` keep the scale
    ``min_scale`` so that constant variables (a rigidly held object, a one-hot
    entry that never changes) stay finite; the models regularize them explicitly.

    Args:
        min_scale: smallest admissible scale, in the units of the data.
    """

    def __init__(self, min_scale: float = 1e-6):
        self.min_scale = min_scale

    def fit(self, y: np.ndarray) -> Normalizer:
        """Fit mean and scale on rows of ``y`` (N, n); return self."""
        y = np.asarray(y, dtype=float)
        self.mean_ = y.mean(axis=0)
        self.scale_ = np.maximum(y.std(axis=0), self.min_scale)
        return self

    def transform(self, y: np.ndarray) -> np.ndarray:
        """Return normalized rows."""
        return (np.asarray(y, dtype=float) - self.mean_) / self.scale_

    def inverse_transform(self, z: np.ndarray) -> np.ndarray:
        """Return rows in the original units."""
        return np.asarray(z, dtype=float) * self.scale_ + self.mean_
