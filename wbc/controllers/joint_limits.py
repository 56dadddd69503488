"""Joint position limit avoidance as a bounded repulsive field (2.20, 5.2, 5.3)."""

from __future__ import annotations

import numpy as np

from .base import RepulsiveController, check_gain
from .potential_field import sigmoid

__all__ = ["JointLimitAvoidance"]


class JointLimitAvoidance(RepulsiveController):
    """Repulsive joint velocities near position limits, with distance-based activation.

    For each joint, ``d`` is the distance to its nearest limit ``q_0`` (negative once
    the limit is passed). Inside the influence distance ``d_0`` the output is
    ``q̇_d = k_p · s · S(d)`` (2.20), ``s = +1`` at a lower and ``−1`` at an upper
    limit (inside the range ``s = (q − q_0)/|q − q_0|``), ``S`` the sigmoid 5.2, so
    the push is bounded by ``k_p`` and keeps pointing into the range beyond the
    limit; outside ``d_0`` it is 0. The activation per joint (5.3, as for the
    potential fields) is ``clip((d_0 − d)/d_0, 0, 1)``: 0 far from the limits, 1 at
    the limit; the loop uses it as the task weights, so the task only constrains
    joints that approach a limit.

    Args:
        lower: lower position limits (rad or m).
        upper: upper position limits, ``> lower``.
        kp: gains (scalar or per joint, ≥ 0; rad/s).
        influence_distance: ``d_0`` (scalar or per joint, > 0).
        alpha: sigmoid steepness α of 5.2 (> 0; the thesis uses 6).
        max_output: saturation (scalar or per joint, > 0) or ``None``.

    Raises:
        ValueError: bad limits, gains, distances or ``alpha`` (naming the field).
    """

    def __init__(self, lower, upper, kp=1.0, influence_distance=0.1, alpha=6.0, max_output=None):
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        if lower.ndim != 1 or lower.shape != upper.shape or lower.size == 0:
            raise ValueError("lower and upper must be vectors of the same length")
        if not (np.isfinite(lower).all() and np.isfinite(upper).all()):
            raise ValueError("lower and upper must be finite")
        if (upper <= lower).any():
            raise ValueError(f"upper must exceed lower for every joint, got {lower} / {upper}")
        n = lower.size
        super().__init__(n, max_output)
        self.lower, self.upper = lower.copy(), upper.copy()
        self.kp = check_gain("kp", kp, n)
        self.influence_distance = check_gain(
            "influence_distance", influence_distance, n, positive=True
        )
        if not np.isfinite(self.influence_distance).all():
            raise ValueError("influence_distance must be finite")
        if not np.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"alpha must be positive, got {alpha!r}")
        self.alpha = float(alpha)
        #: activation per joint in [0, 1] of the last call (5.3)
        self.activation = np.zeros(n)
        #: signed distance to the nearest limit of the last call
        self.distance = np.zeros(n)

    def compute(self, q: np.ndarray) -> np.ndarray:
        """Repulsive joint velocities for positions ``q``; returns :attr:`output`."""
        d_low = q - self.lower
        d_up = self.upper - q
        lower_nearer = d_low < d_up
        d = np.where(lower_nearer, d_low, d_up)
        d0 = self.influence_distance
        inside = d < d0
        direction = np.where(lower_nearer, 1.0, -1.0)
        u = np.multiply(self.kp * direction * sigmoid(d, d0, self.alpha), inside, out=self.output)
        np.clip((d0 - d) / d0, 0.0, 1.0, out=self.activation)
        self.distance[:] = d
        return self.saturate(u)
