"""Repulsive potential fields: radial (2.19, 5.1) and planar, with the sigmoid 5.2."""

from __future__ import annotations

import numpy as np

from .base import RepulsiveController, check_gain

__all__ = ["PlanarPotentialField", "RadialPotentialField", "sigmoid"]


def sigmoid(d, d0, alpha: float = 6.0):
    """``S(d) = (1 + exp(α (1 − 2 (d_0 − d)/d_0)))⁻¹`` (5.2).

    ≈ 1 at ``d = 0``, ≈ 0 at ``d = d_0``, smooth and bounded for all ``d``.
    """
    return 1.0 / (1.0 + np.exp(alpha * (1.0 - 2.0 * (d0 - d) / d0)))


def distance_activation(d: float, d0: float) -> float:
    """Task weight of 5.3: ``(d_0 − d)/d_0`` inside the influence distance, else 0."""
    if d >= d0:
        return 0.0
    return min(1.0, (d0 - d) / d0)


class _Field(RepulsiveController):
    def __init__(self, kp, influence_distance, alpha, max_output):
        super().__init__(6, None)
        self.kp = check_gain("kp", kp, 3)
        if not np.isfinite(influence_distance) or influence_distance <= 0:
            raise ValueError(f"influence_distance must be positive, got {influence_distance!r}")
        if not np.isfinite(alpha) or alpha <= 0:
            raise ValueError(f"alpha must be positive, got {alpha!r}")
        self.influence_distance = float(influence_distance)
        self.alpha = float(alpha)
        self.max_output_linear = check_gain(
            "max_output", max_output, 3, allow_none=True, positive=True
        )
        #: activation (5.3) of the last call, in [0, 1]
        self.activation = 0.0
        #: distance of the last call (m)
        self.distance = np.inf

    def _emit(self, direction: np.ndarray, d: float) -> np.ndarray:
        u = self.output
        u[3:] = 0.0
        d0 = self.influence_distance
        self.distance = d
        if d >= d0:
            u[:3] = 0.0
            self.activation = 0.0
            return u
        v = self.kp * direction * sigmoid(d, d0, self.alpha)
        if self.max_output_linear is not None:
            scale = float(np.max(np.abs(v) / self.max_output_linear))
            if scale > 1.0:
                v /= scale
        u[:3] = v
        self.activation = distance_activation(d, d0)
        return u


class RadialPotentialField(_Field):
    """Radial repulsive field around a centre ``p_0`` (2.19, 5.1).

    Output ``v_d = (K_p (p − p_0)/d S(d), 0)`` for ``d = ‖p − p_0‖ < d_0`` (else 0),
    linear part saturated at ``v̄_t``; :attr:`activation` is the weight of 5.3.
    At ``d = 0`` the direction is undefined and the output is zero.

    Args:
        kp: gains (scalar or 3, ≥ 0; m/s).
        influence_distance: ``d_0`` (m, > 0).
        alpha: sigmoid steepness α (> 0; thesis: 6).
        max_output: saturation ``v̄_t`` of the linear part (scalar or 3, > 0) or ``None``.
    """

    def __init__(self, kp=1.0, influence_distance=0.5, alpha=6.0, max_output=None):
        super().__init__(kp, influence_distance, alpha, max_output)

    def compute(self, p: np.ndarray, center: np.ndarray) -> np.ndarray:
        """Repulsive twist at point ``p`` from ``center`` (same frame); returns :attr:`output`."""
        diff = np.asarray(p, dtype=float) - center
        d = float(np.sqrt(diff @ diff))
        if d == 0.0:
            self.output[:] = 0.0
            self.distance, self.activation = 0.0, 1.0
            return self.output
        return self._emit(diff / d, d)

    def compute_closest(self, p: np.ndarray, center: np.ndarray, distance: float) -> np.ndarray:
        """Repulsive twist from a distance query: closest points and signed distance (5.1).

        ``p`` is the closest point on the robot link, ``center`` the one on the
        obstacle and ``distance`` their signed distance (negative when the two
        penetrate, as :class:`wbc.collision.RobotObstacleDistance` reports it).
        The direction is ``(p − p_0)/d`` of 5.1 with the signed ``d``: when
        penetrating, the witness points are crossed over and the sign turns the
        direction out of the obstacle again. The sigmoid and the weight (5.3) take
        the signed distance too, so a penetration gets the strongest push.

        Returns:
            :attr:`output`; at coincident points the direction is undefined and
            the output is zero (activation 1).
        """
        diff = np.asarray(p, dtype=float) - center
        n = float(np.sqrt(diff @ diff))
        d = float(distance)
        if not np.isfinite(d):
            raise ValueError(f"distance must be finite, got {distance!r}")
        if n == 0.0:
            self.output[:] = 0.0
            self.distance = d
            self.activation = distance_activation(d, self.influence_distance)
            return self.output
        return self._emit(diff / (n if d >= 0.0 else -n), d)


class PlanarPotentialField(_Field):
    """Repulsive field of a plane through ``p_0`` with unit normal ``n``.

    ``d = n · (p − p_0)`` (negative behind the plane); for ``d < d_0`` the output is
    ``(K_p n S(d), 0)``, pushing along the normal, bounded by ``K_p``; else 0.

    Args:
        kp: gains (scalar or 3, ≥ 0; m/s).
        influence_distance: ``d_0`` (m, > 0).
        alpha: sigmoid steepness α (> 0).
        max_output: saturation of the linear part (scalar or 3, > 0) or ``None``.
    """

    def __init__(self, kp=1.0, influence_distance=0.5, alpha=6.0, max_output=None):
        super().__init__(kp, influence_distance, alpha, max_output)

    def compute(self, p: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Repulsive twist at ``p`` from the plane (``normal`` need not be unit)."""
        n = np.asarray(normal, dtype=float)
        norm = float(np.sqrt(n @ n))
        if norm == 0.0 or not np.isfinite(norm):
            raise ValueError(f"normal must be a non-zero finite vector, got {n.tolist()}")
        n = n / norm
        d = float(n @ (np.asarray(p, dtype=float) - point))
        return self._emit(n, d)
