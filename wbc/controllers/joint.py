"""Joint-space PD controller (2.18, 2.22)."""

from __future__ import annotations

import numpy as np

from .. import kernels
from .base import TrackingController, check_gain


def pd_acceleration(
    controller,
    index: np.ndarray,
    reference: np.ndarray,
    position: np.ndarray,
    velocity: np.ndarray,
    reference_velocity: np.ndarray | None,
    reference_acceleration: np.ndarray | None,
) -> np.ndarray:
    """``a_r + K_d (v_r − v) + K_p (x_r − x)``, saturated, into ``controller.output`` (2.22).

    The one PD law on acceleration level of the joint and CoM controllers; a missing
    feedforward is zero. ``controller`` provides ``kp``, ``kd``, ``zero_feedforward``,
    ``inverse_max_output``, ``error`` and ``output``; ``index`` selects the coordinates
    of ``position`` and ``velocity`` (all of them for both controllers).
    """
    zero = controller.zero_feedforward
    kernels.joint_acceleration(
        np.asarray(reference, dtype=float),
        np.asarray(position, dtype=float),
        index,
        np.asarray(velocity, dtype=float),
        index,
        controller.kp,
        controller.kd,
        zero if reference_velocity is None else np.asarray(reference_velocity, dtype=float),
        zero if reference_acceleration is None else np.asarray(reference_acceleration, float),
        controller.inverse_max_output,
        controller.error,
        controller.output,
    )
    return controller.output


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
        return pd_acceleration(
            self, self._index, reference, q, qd, reference_velocity, reference_acceleration
        )
