"""Joint-space PD controller (2.18, 2.22)."""

from __future__ import annotations

import numpy as np

from .. import kernels
from .base import TrackingController, check_gain

__all__ = ["JointPositionController"]


class JointPositionController(TrackingController):
    """PD position control in joint space.

    Velocity level (2.18): ``q̇_d = q̇_r + K_p (q_r − q)``; acceleration level (2.22):
    ``q̈_d = q̈_r + K_d (q̇_r − q̇) + K_p (q_r − q)``; both saturated.

    Args:
        dim: number of joints.
        kp: proportional gains (scalar or ``dim``, ≥ 0).
        kd: derivative gains (scalar or ``dim``, ≥ 0), acceleration form only.
        max_output: saturation (scalar or ``dim``, > 0) or ``None``.

    Raises:
        ValueError: non-positive ``dim``, negative or non-finite gains (naming the field).
    """

    def __init__(self, dim: int, kp=1.0, kd=0.0, max_output=None):
        if int(dim) <= 0:
            raise ValueError(f"dim must be positive, got {dim!r}")
        super().__init__(dim, max_output)
        self.kp = check_gain("kp", kp, self.dim)
        self.kd = check_gain("kd", kd, self.dim)
        self.error = np.zeros(self.dim)
        self._index = np.arange(self.dim)

    def compute_error(self, reference: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``q_r − q``, stored in :attr:`error`."""
        return np.subtract(reference, q, out=self.error)

    def compute(
        self, reference: np.ndarray, q: np.ndarray, feedforward: np.ndarray | None = None
    ) -> np.ndarray:
        """Desired joint velocity (2.18), saturated; returns :attr:`output`."""
        ff = self.zero_feedforward if feedforward is None else np.asarray(feedforward, dtype=float)
        q = np.asarray(q, dtype=float)
        kernels.joint_velocity(
            np.asarray(reference, dtype=float),
            q,
            self._index,
            self.kp,
            ff,
            self.inverse_max_output,
            self.error,
            self.output,
        )
        return self.output

    def compute_acceleration(
        self,
        reference: np.ndarray,
        q: np.ndarray,
        qd: np.ndarray,
        reference_velocity: np.ndarray | None = None,
        reference_acceleration: np.ndarray | None = None,
    ) -> np.ndarray:
        """Desired joint acceleration (2.22), saturated; returns :attr:`output`."""
        zero = self.zero_feedforward
        kernels.joint_acceleration(
            np.asarray(reference, dtype=float),
            np.asarray(q, dtype=float),
            self._index,
            np.asarray(qd, dtype=float),
            self._index,
            self.kp,
            self.kd,
            zero if reference_velocity is None else np.asarray(reference_velocity, dtype=float),
            zero if reference_acceleration is None else np.asarray(reference_acceleration, float),
            self.inverse_max_output,
            self.error,
            self.output,
        )
        return self.output
