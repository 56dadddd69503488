"""GA fitness of a rollout trace (thesis 5.4–5.6, 5.8), to be maximized.

Each measure is normalized to [0, 1] by a sigmoid ``S``; for the error-like
measures (steady-state error, overshoot, settling time) the slope is inverted
so that smaller is better. The sigmoid of a measure is
``S(x) = 1 / (1 + exp(α (x − x_half) / x_half))`` with ``x_half`` the value that
scores 0.5 (the thesis leaves the scales open; they are constructor arguments).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .trace import RolloutTrace

__all__ = [
    "FitnessParts",
    "GAFitness",
    "PositionMeasures",
    "position_measures",
    "regularizer",
    "sigmoid_decreasing",
    "sigmoid_increasing",
]


def sigmoid_decreasing(x: float | np.ndarray, x_half: float, alpha: float = 6.0) -> np.ndarray:
    """Return ``1 / (1 + exp(α (x − x_half) / x_half))``: 1 at x ≪ x_half, 0.5 at x_half."""
    z = np.clip(alpha * (np.asarray(x, dtype=float) - x_half) / x_half, -500.0, 500.0)
    return 1.0 / (1.0 + np.exp(z))


def sigmoid_increasing(x: float | np.ndarray, x_half: float, alpha: float = 6.0) -> np.ndarray:
    """Return ``1 − sigmoid_decreasing(x)``: 0 at x ≪ x_half, 0.5 at x_half, 1 above."""
    return 1.0 - sigmoid_decreasing(x, x_half, alpha)


def regularizer(task_fitness: np.ndarray) -> float:
    """(5.6): ``λ = exp(−(1 − min f^i) / min f^i)``; 0 when any task fitness is 0."""
    m = float(np.min(task_fitness))
    if m <= 0.0:
        return 0.0
    return float(np.exp(-(1.0 - m) / m))


@dataclass(frozen=True)
class PositionMeasures:
    """Step-response measures of one position task (5.5), before normalization.

    Attributes:
        steady_state_error: position error at the end of the rollout, e(t_ss) (m).
        overshoot: ‖p_max − p_min‖ of the error vector after it first entered the
            settling band, i.e. the amplitude of over- and undershoots (m).
        settling_time: t_ss − t0, when the error enters the band for good (s);
            the rollout duration if it never does.
    """

    steady_state_error: float
    overshoot: float
    settling_time: float


def position_measures(
    trace: RolloutTrace, task: str, band: float = 0.01, t0: float = 0.0
) -> PositionMeasures:
    """Compute the measures of (5.5) for the translational error of ``task``.

    Args:
        trace: the rollout.
        task: task name in the trace.
        band: settling band on the position-error norm (m).
        t0: start time of the motion (s).
    """
    i0 = int(round(t0 / trace.dt))
    e = trace.error(task)[i0:, :3]
    norm = np.linalg.norm(e, axis=1)
    outside = np.flatnonzero(norm > band)
    if outside.size == 0:
        i_ss = 0
    elif outside[-1] == norm.size - 1:
        i_ss = norm.size - 1
    else:
        i_ss = int(outside[-1] + 1)
    settled = outside.size == 0 or outside[-1] != norm.size - 1
    inside = np.flatnonzero(norm <= band)
    i_first = int(inside[0]) if inside.size else norm.size - 1
    tail = e[i_first:]
    overshoot = float(np.linalg.norm(tail.max(axis=0) - tail.min(axis=0)))
    t_ss = i_ss * trace.dt if settled else norm.size * trace.dt
    return PositionMeasures(float(norm[-1]), overshoot, float(t_ss))


@dataclass(frozen=True)
class FitnessParts:
    """The pieces of (5.8) for one rollout.

    Attributes:
        task_fitness: task name -> f^i in [0, 1] (unweighted, as in table 5.1).
        regularizer: λ of (5.6) (1 when disabled).
        fitness: the global fitness f.
    """

    task_fitness: dict[str, float]
    regularizer: float
    fitness: float


@dataclass(frozen=True)
class GAFitness:
    """Fitness (5.4)/(5.8): ``λ (Σ α_i f_cd^i + Σ α_j/3 (f_ss^j + f_po^j + f_st^j))``.

    Args:
        position_tasks: task name -> α_j for the position tasks.
        avoidance_weight: α_A of the collision fitness (0 disables it).
        use_regularizer: multiply by λ of (5.6); ``False`` sets λ = 1.
        error_half: steady-state error scoring 0.5 (m).
        overshoot_half: overshoot scoring 0.5 (m).
        settling_half: settling time scoring 0.5 (s).
        distance_half: minimum collision distance scoring 0.5 (m).
        band: settling band (m).
        alpha: sigmoid steepness (5.2 uses 6).
    """

    position_tasks: dict[str, float] = field(default_factory=lambda: {"left": 0.2, "keep": 0.3})
    avoidance_weight: float = 0.5
    use_regularizer: bool = True
    error_half: float = 0.02
    overshoot_half: float = 0.05
    settling_half: float = 1.5
    distance_half: float = 0.05
    band: float = 0.01
    alpha: float = 6.0

    def parts(self, trace: RolloutTrace) -> FitnessParts:
        """Return the per-task fitness, λ and the global fitness of ``trace``."""
        task_f: dict[str, float] = {}
        total = 0.0
        for task, a in self.position_tasks.items():
            m = position_measures(trace, task, self.band)
            f = (
                sigmoid_decreasing(m.steady_state_error, self.error_half, self.alpha)
                + sigmoid_decreasing(m.overshoot, self.overshoot_half, self.alpha)
                + sigmoid_decreasing(m.settling_time, self.settling_half, self.alpha)
            ) / 3.0
            task_f[task] = float(f)
            total += a * float(f)
        if self.avoidance_weight > 0:
            d_min = float(np.min(trace.distance))
            f = float(sigmoid_increasing(d_min, self.distance_half, self.alpha))
            task_f["avoid"] = f
            total += self.avoidance_weight * f
        lam = regularizer(np.array(list(task_f.values()))) if self.use_regularizer else 1.0
        fitness = 0.0 if trace.diverged else lam * total
        return FitnessParts(task_f, lam, float(fitness))

    def __call__(self, trace: RolloutTrace) -> float:
        """Return the global fitness (to be maximized)."""
        return self.parts(trace).fitness
