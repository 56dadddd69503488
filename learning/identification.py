"""Which context this is: identify the context of a partial demonstration (thesis 7.2).

Each demonstrated context is described by the mean and the variance, over its
demonstrations, of the constraint poses on normalized time (4.4.2), with a floor
for the sensor and hand noise. A partial motion (the first part of a
demonstration, or the live motion while the user drags) is compared with every
context at every phase it may have reached: it is resampled onto the phases
``[0, φ]`` of the reference, and the mean squared standardized residual

    D_k(φ) = mean_{t, j} (x_j(t) − μ_kj(t))² / σ²_kj(t)

is computed for every phase ``φ`` the partial motion may have reached; its
duration, divided by the context's mean demonstrated duration, gives the phase
expected (a Gaussian prior with the relative spread of a teacher's timing), and
the best phase counts. The context log-likelihood is ``−½ n_eff M D_k``: the
samples of a smooth motion are strongly correlated, so they count as ``n_eff``
independent observations rather than as all of them, which would make every
posterior a certainty. With a uniform prior over the demonstrated contexts this
gives

- a posterior over each categorical variable (the sum over the contexts with each
  category; a category never demonstrated has probability 0);
- for each real variable the posterior mean and standard deviation over the
  contexts' values;
- a novelty score, ``D_k`` of the most probable context: about 1 for a motion
  like the demonstrations, large when it fits no demonstrated context.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .context import ContextSchema
from .demonstration import Demonstration
from .models.base import pose_quantities
from .preprocessing import TrajectorySet, active_span, continuous_poses

__all__ = ["ContextIdentifier", "Identification", "RealEstimate"]


@dataclass(frozen=True)
class RealEstimate:
    """Estimate of a real context variable.

    Attributes:
        mean: posterior mean (units of the variable).
        std: posterior standard deviation.
    """

    mean: float
    std: float


@dataclass
class Identification:
    """The identified context of a partial motion.

    Attributes:
        categorical: posterior per categorical variable, ``{name: {category: p}}``.
        real: estimate per real variable.
        context: the most probable context values (argmax per category, means of reals).
        novelty: ``D_k`` (mean squared standardized residual) of the most probable context.
        novel: novelty above the identifier's threshold.
        phase: the estimated progress of the motion in the best context, in [0, 1].
        posterior: probability of each demonstrated context, by label.
    """

    categorical: dict[str, dict[str, float]]
    real: dict[str, RealEstimate]
    context: dict[str, Any]
    novelty: float
    novel: bool
    phase: float
    posterior: dict[str, float] = field(default_factory=dict)


class ContextIdentifier:
    """Identify the context of a partial motion from the demonstrated contexts.

    Args:
        noise_position: floor of the position standard deviation (m).
        noise_rotation: floor of the rotation standard deviation (rad).
        n_eff: effective number of independent observations in a motion.
        n_phase: phases ``φ`` tried between ``min_phase`` and 1.
        min_phase: smallest progress considered.
        n_points: samples of the partial motion that are compared.
        novelty_threshold: ``D`` above which a motion is called novel.
        speed_threshold: joint speed (rad/s) below which the start is still (trimmed
            as in :func:`learning.preprocessing.prepare`).
        timing_spread: relative spread of a demonstration's duration (the phase prior
            of :meth:`identify`).
    """

    def __init__(
        self,
        noise_position: float = 0.005,
        noise_rotation: float = 0.03,
        n_eff: float = 8.0,
        n_phase: int = 40,
        min_phase: float = 0.05,
        n_points: int = 30,
        novelty_threshold: float = 4.0,
        speed_threshold: float = 1e-2,
        timing_spread: float = 0.25,
    ):
        self.noise_position = noise_position
        self.noise_rotation = noise_rotation
        self.n_eff = n_eff
        self.n_phase = n_phase
        self.min_phase = min_phase
        self.n_points = n_points
        self.novelty_threshold = novelty_threshold
        self.speed_threshold = speed_threshold
        self.timing_spread = timing_spread

    def fit(self, data: TrajectorySet, schema: ContextSchema) -> ContextIdentifier:
        """Store the mean and variance of every demonstrated context; return self.

        Raises:
            ValueError: no demonstration, or contexts that do not fit the schema.
        """
        if data.n_demos == 0:
            raise ValueError("data: need at least one demonstration")
        groups = data.context_groups()
        m = data.x.shape[2]
        q = pose_quantities(m)
        floor = np.full(m, self.noise_position**2)
        if q is not None:
            floor[q == 1] = self.noise_rotation**2
        self.schema_ = schema
        self.t_ = data.t.copy()
        self.means_ = np.array([data.x[g].mean(axis=0) for g in groups])
        self.vars_ = np.array([data.x[g].var(axis=0) for g in groups]) + floor
        self.contexts_ = [
            schema.validate(data.contexts[g[0]]) if data.contexts else {} for g in groups
        ]
        self.labels_ = [
            (data.labels[g[0]] if data.labels and data.labels[g[0]] else f"context {i}")
            for i, g in enumerate(groups)
        ]
        self.n_dims_ = m
        durations = np.asarray(data.durations, dtype=float)
        self.durations_ = (
            np.array([durations[g].mean() for g in groups])
            if len(durations) == data.n_demos
            else np.zeros(len(groups))
        )
        return self

    # -- identification ---------------------------------------------------------------
    def distances(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return ``D_k(φ)`` for every context and tried phase (partial poses, in time).

        Args:
            poses: the partial motion's poses sampled uniformly in time, shape (n, M),
                rotations as so(3) vectors (made continuous here), n >= 2.

        Returns:
            ``(D (K, n_phase), phases (n_phase,))``.
        """
        self._check_fitted()
        poses = np.asarray(poses, dtype=float)
        if poses.ndim != 2 or poses.shape[1] != self.n_dims_ or len(poses) < 2:
            raise ValueError(f"poses: expected shape (n >= 2, {self.n_dims_}), got {poses.shape}")
        if not np.all(np.isfinite(poses)):
            raise ValueError("poses: contains NaN or inf")
        poses = continuous_poses(poses) if self.n_dims_ % 6 == 0 else poses
        u = np.linspace(0.0, 1.0, len(poses))
        s = np.linspace(0.0, 1.0, self.n_points)
        obs = np.stack([np.interp(s, u, poses[:, j]) for j in range(self.n_dims_)], axis=1)
        phases = np.linspace(self.min_phase, 1.0, self.n_phase)
        out = np.empty((len(self.means_), len(phases)))
        for i, phi in enumerate(phases):
            tq = s * phi
            # Reference mean and variance at the phases tq, every context and variable.
            mu = _interp_rows(self.t_, self.means_, tq)
            var = _interp_rows(self.t_, self.vars_, tq)
            out[:, i] = np.mean((obs[None] - mu) ** 2 / var, axis=(1, 2))
        return out, phases

    def identify(self, poses: np.ndarray, elapsed: float | None = None) -> Identification:
        """Return the identified context of a partial motion (poses sampled uniformly in time).

        Args:
            poses: shape (n, M), from the start of the motion.
            elapsed: duration of the partial motion (s). With it, the phase a context
                has reached is expected near ``elapsed / T_k`` (``T_k`` its mean
                demonstrated duration), with the relative spread ``timing_spread``
                of a teacher's timing; without it every phase is equally likely.
        """
        d, phases = self.distances(poses)
        score = -0.5 * self.n_eff * self.n_dims_ * d
        if elapsed is not None and np.all(self.durations_ > 0):
            if not np.isfinite(elapsed) or elapsed <= 0:
                raise ValueError(f"elapsed: must be a positive duration, got {elapsed}")
            expect = np.minimum(float(elapsed) / self.durations_, 1.0)[:, None]
            score = score - 0.5 * ((phases[None] - expect) / (self.timing_spread * expect)) ** 2
        best_phase = np.argmax(score, axis=1)
        rows = np.arange(len(d))
        loglik = score[rows, best_phase]
        d_best = d[rows, best_phase]
        post = np.exp(loglik - loglik.max())
        post /= post.sum()
        categorical: dict[str, dict[str, float]] = {}
        real: dict[str, RealEstimate] = {}
        context: dict[str, Any] = {}
        for v in self.schema_.variables:
            if v.kind == "categorical":
                probs = {c: 0.0 for c in v.categories}
                for p, ctx in zip(post, self.contexts_, strict=True):
                    probs[ctx[v.name]] += float(p)
                categorical[v.name] = probs
                context[v.name] = max(probs, key=probs.get)
            else:
                vals = np.array([float(ctx[v.name]) for ctx in self.contexts_])
                mean = float(post @ vals)
                std = float(np.sqrt(max(post @ (vals - mean) ** 2, 0.0)))
                real[v.name] = RealEstimate(mean, std)
                context[v.name] = mean
        k = int(np.argmax(post))
        return Identification(
            categorical=categorical,
            real=real,
            context=context,
            novelty=float(d_best[k]),
            novel=bool(d_best[k] > self.novelty_threshold),
            phase=float(phases[best_phase[k]]),
            posterior={lab: float(p) for lab, p in zip(self.labels_, post, strict=True)},
        )

    def identify_demonstration(self, demo: Demonstration, fraction: float = 1.0) -> Identification:
        """Identify a demonstration from the first ``fraction`` of its motion.

        The still period at its start is trimmed as in preprocessing (and, for a
        complete demonstration, the one at its end); then the first ``fraction`` of
        the motion's duration is resampled uniformly in time and identified.

        Raises:
            ValueError: ``fraction`` outside (0, 1], or a demonstration of other frames.
        """
        if not 0.0 < float(fraction) <= 1.0:
            raise ValueError(f"fraction: must lie in (0, 1], got {fraction}")
        a, b = active_span(demo.v, self.speed_threshold)
        t, poses = demo.t[a : b + 1], np.asarray(demo.poses)[a : b + 1]
        if len(t) < 2:
            t, poses = demo.t, np.asarray(demo.poses)
        end = t[0] + float(fraction) * (t[-1] - t[0])
        keep = t <= end + 1e-12
        t, poses = t[keep], poses[keep]
        if len(t) < 2:
            raise ValueError("fraction: too short a part of the motion (fewer than 2 samples)")
        grid = np.linspace(t[0], t[-1], max(len(t), 2))
        uniform = np.stack([np.interp(grid, t, poses[:, j]) for j in range(poses.shape[1])], 1)
        return self.identify(uniform, elapsed=float(t[-1] - t[0]))

    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise RuntimeError("ContextIdentifier is not fitted; call fit first")


def _interp_rows(t: np.ndarray, values: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """Interpolate ``values`` (K, S, M) on time ``t`` at ``tq``; shape (K, len(tq), M)."""
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    w = ((tq - t[i]) / (t[i + 1] - t[i]))[None, :, None]
    return values[:, i] * (1.0 - w) + values[:, i + 1] * w


def identification_accuracy(
    ident: ContextIdentifier, demos: Sequence[Demonstration], fraction: float
) -> dict[str, float]:
    """Return the accuracy of each categorical variable on ``demos`` at ``fraction``."""
    hits: dict[str, list[bool]] = {}
    for demo in demos:
        res = ident.identify_demonstration(demo, fraction)
        for name in res.categorical:
            hits.setdefault(name, []).append(res.context[name] == demo.context[name])
    return {k: float(np.mean(v)) for k, v in hits.items()}
