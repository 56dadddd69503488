"""Costs of a rollout trace (thesis 5.12–5.16) and user-composed weighted sums.

Every cost is a callable ``cost(trace) -> float`` to be minimized. The thesis's
combinations f1–f4 are provided as constructors; ``WeightedSum`` composes any
others.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .trace import RolloutTrace

__all__ = [
    "Cost",
    "GoalError",
    "KineticEnergy",
    "MaxJerk",
    "TrackingError",
    "WeightedSum",
    "f1",
    "f2",
    "f3",
    "f4",
    "joint_jerk",
]

Cost = Callable[[RolloutTrace], float]


def _window(trace: RolloutTrace, t0: float, te: float | None) -> slice:
    i0 = int(round(t0 / trace.dt))
    ie = trace.n_samples if te is None else int(round(te / trace.dt)) + 1
    if not 0 <= i0 < ie <= trace.n_samples:
        raise ValueError(f"t0={t0}, te={te} do not fit a trace of {trace.n_samples} samples")
    return slice(i0, ie)


def _penalty(trace: RolloutTrace, value: float) -> float:
    # A diverged rollout must never look good, whatever its truncated trace says.
    return float("inf") if trace.diverged or not np.isfinite(value) else float(value)


@dataclass(frozen=True)
class TrackingError:
    """Mean pose-error norm of one task over [t0, te], ``(1/T) Σ ‖e_t‖₂`` (5.12), in m/rad.

    Args:
        task: task name in the trace.
        position_only: use only the translational part of the error.
        t0: start of the window (s).
        te: end of the window (s), default the end of the trace.
    """

    task: str
    position_only: bool = False
    t0: float = 0.0
    te: float | None = None

    def __call__(self, trace: RolloutTrace) -> float:
        """Return the cost of ``trace``."""
        e = trace.error(self.task)[_window(trace, self.t0, self.te)]
        e = e[:, :3] if self.position_only else e
        return _penalty(trace, np.mean(np.linalg.norm(e, axis=1)))


@dataclass(frozen=True)
class GoalError:
    """Pose-error norm of one task at the end time, ``‖e_te‖₂`` (5.12)."""

    task: str
    position_only: bool = False
    te: float | None = None

    def __call__(self, trace: RolloutTrace) -> float:
        """Return the cost of ``trace``."""
        e = trace.error(self.task)
        i = -1 if self.te is None else int(round(self.te / trace.dt))
        v = e[i, :3] if self.position_only else e[i]
        return _penalty(trace, np.linalg.norm(v))


@dataclass(frozen=True)
class KineticEnergy:
    """Mean squared spatial velocity of end effectors, ``(1/T) Σ ‖v_t‖₂²`` (5.12).

    Args:
        tasks: which traced frames count; ``None`` = all of them ("all" in 5.13).
    """

    tasks: tuple[str, ...] | None = None

    def __call__(self, trace: RolloutTrace) -> float:
        """Return the cost of ``trace``."""
        names = tuple(trace.velocities) if self.tasks is None else self.tasks
        if not names:
            raise ValueError("the trace has no end-effector velocities")
        sq = sum(np.sum(trace.velocities[n] ** 2, axis=1) for n in names)
        return _penalty(trace, np.mean(sq))


def joint_jerk(trace: RolloutTrace, from_rest: bool = False) -> np.ndarray:
    """Return the joint jerk ``q⃛`` by second differences of q̇ (rad/s³).

    Args:
        trace: the rollout.
        from_rest: prepend the rest before the first sample (q̇ = 0, as every
            rollout starts), so the jump to the first commanded velocity counts,
            shape (T, n). By default the differences stay inside the trace,
            shape (T − 2, n).
    """
    qd = trace.qd
    if from_rest:
        qd = np.vstack([np.zeros((2, qd.shape[1])), qd])
    return (qd[2:] - 2.0 * qd[1:-1] + qd[:-2]) / trace.dt**2


@dataclass(frozen=True)
class MaxJerk:
    """Maximum joint-space jerk norm over the rollout, ``max_t ‖q⃛_t‖₂`` (5.12), rad/s³.

    The thesis writes ``‖q̈_max‖₂`` and calls it the maximum jerk (change of
    acceleration); the jerk is what is computed here.

    ``from_rest`` (see :func:`joint_jerk`) also counts the jump from rest to the
    first command. It is off by default: that jump is ``q̇₀/Δt²`` (2500 q̇₀ at
    Δt = 20 ms), so under f4 (5.16), which adds rad/s³ to metres unscaled, CMA-ES
    then settles on all priorities 0, a robot that does not move (on *Rotate
    Object* that costs less than the best moving solution).
    """

    from_rest: bool = False

    def __call__(self, trace: RolloutTrace) -> float:
        """Return the cost of ``trace``."""
        if trace.n_samples < 3:
            raise ValueError("jerk needs at least 3 samples")
        return _penalty(trace, np.max(np.linalg.norm(joint_jerk(trace, self.from_rest), axis=1)))


@dataclass(frozen=True)
class WeightedSum:
    """``Σ_k w_k c_k(trace)``: compose costs with weights.

    Args:
        terms: the costs.
        weights: one non-negative weight per term.
    """

    terms: tuple[Cost, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.terms) != len(self.weights) or not self.terms:
            raise ValueError(
                f"weights must have one entry per term ({len(self.terms)}), got {len(self.weights)}"
            )
        if any((not np.isfinite(w)) or w < 0 for w in self.weights):
            raise ValueError(f"weights must be finite and non-negative, got {self.weights}")

    def __call__(self, trace: RolloutTrace) -> float:
        """Return the cost of ``trace``."""
        return float(sum(w * c(trace) for w, c in zip(self.weights, self.terms, strict=True)))

    def parts(self, trace: RolloutTrace) -> list[float]:
        """Return the unweighted value of every term."""
        return [float(c(trace)) for c in self.terms]


def _mean_of(terms: Sequence[Cost]) -> WeightedSum:
    return WeightedSum(tuple(terms), tuple([1.0 / len(terms)] * len(terms)))


def f1(keep: str = "keep") -> WeightedSum:
    """(5.13): ½ (tracking cost of *keep relative pose* + kinetic energy of all frames)."""
    return _mean_of([TrackingError(keep), KineticEnergy()])


def f2(keep: str = "keep", left: str = "left") -> WeightedSum:
    """(5.14): ½ (tracking cost of *keep* + goal cost of *left*)."""
    return _mean_of([TrackingError(keep), GoalError(left)])


def f3(keep: str = "keep", left: str = "left") -> WeightedSum:
    """(5.15): ⅓ (tracking cost of *keep* + goal cost of *left* + kinetic energy of all)."""
    return _mean_of([TrackingError(keep), GoalError(left), KineticEnergy()])


def f4(keep: str = "keep", left: str = "left") -> WeightedSum:
    """(5.16): ⅓ (tracking cost of *keep* + goal cost of *left* + maximum joint jerk)."""
    return _mean_of([TrackingError(keep), GoalError(left), MaxJerk()])
