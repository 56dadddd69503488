"""Acceleration-level controllers: Cartesian PD (2.21), joint PD (2.22), CoM PD.

The Cartesian and joint controllers are the PD laws of
:mod:`wbc.controllers.cartesian` / :mod:`wbc.controllers.joint` with the
derivative gain defaulting to critical damping ``K_d = 2 √K_p`` (a unit-mass
second-order error system without overshoot). As every
:class:`~wbc.controllers.base.TrackingController`, ``compute`` is the velocity form
and ``compute_acceleration`` the acceleration form; the bindings call the latter on
acceleration scenes, so they drive any acceleration task.

:class:`CoMPositionController` is the PD law for the centre of mass (3 variables,
world coordinates): ``v_d = v_r + K_p (c_r − c)`` on velocity level (as 2.17) and
``a_d = a_r + K_d (v_r − v) + K_p (c_r − c)`` on acceleration level (as 2.21).
"""

from __future__ import annotations

import numpy as np

from .base import TrackingController, check_gain
from .cartesian import CartesianPositionController
from .joint import JointPositionController, pd_acceleration

__all__ = [
    "CartesianAccelerationController",
    "CoMPositionController",
    "JointAccelerationController",
    "critical_damping",
]


def critical_damping(kp) -> np.ndarray:
    """``2 √K_p``, the derivative gain of a critically damped unit-mass PD (1/s)."""
    return 2.0 * np.sqrt(np.asarray(kp, dtype=float))


class CartesianAccelerationController(CartesianPositionController):
    """Cartesian PD with acceleration feed-forward, ``v̇_d = v̇_r + K_d (v_r − v) + K_p e`` (2.21).

    Args:
        kp: proportional gains (scalar or 6, ≥ 0; 1/s²).
        kd: derivative gains (scalar or 6, ≥ 0; 1/s); default ``2 √K_p``.
        max_output: saturation (scalar or 6, > 0; m/s², rad/s²) or ``None``.

    Raises:
        ValueError: negative or non-finite gains, bad lengths (naming the field).
    """

    def __init__(self, kp=100.0, kd=None, max_output=None):
        kp_arr = check_gain("kp", kp, 6)
        super().__init__(kp_arr, critical_damping(kp_arr) if kd is None else kd, max_output)


class JointAccelerationController(JointPositionController):
    """Joint PD with acceleration feed-forward (2.22).

    ``q̈_d = q̈_r + K_d (q̇_r − q̇) + K_p (q_r − q)``.

    Args:
        dim: number of joints.
        kp: proportional gains (scalar or ``dim``, ≥ 0; 1/s²).
        kd: derivative gains (scalar or ``dim``, ≥ 0; 1/s); default ``2 √K_p``.
        max_output: saturation (scalar or ``dim``, > 0; rad/s²) or ``None``.

    Raises:
        ValueError: non-positive ``dim``, negative or non-finite gains.
    """

    def __init__(self, dim: int, kp=100.0, kd=None, max_output=None):
        if int(dim) <= 0:
            raise ValueError(f"dim must be positive, got {dim!r}")
        kp_arr = check_gain("kp", kp, int(dim))
        super().__init__(dim, kp_arr, critical_damping(kp_arr) if kd is None else kd, max_output)


class CoMPositionController(TrackingController):
    """PD control of the centre of mass (world coordinates, 3 variables).

    Args:
        kp: proportional gains (scalar or 3, ≥ 0; 1/s on velocity, 1/s² on
            acceleration level).
        kd: derivative gains of the acceleration form (scalar or 3, ≥ 0; 1/s);
            default ``2 √K_p``.
        max_output: saturation (scalar or 3, > 0; m/s or m/s²) or ``None``.

    Raises:
        ValueError: negative or non-finite gains, bad lengths (naming the field).
    """

    def __init__(self, kp=50.0, kd=None, max_output=None):
        super().__init__(3, max_output)
        self.kp = check_gain("kp", kp, 3)
        self.kd = critical_damping(self.kp) if kd is None else check_gain("kd", kd, 3)
        self.error = np.zeros(3)
        self._index = np.arange(3)

    def compute_error(self, reference: np.ndarray, com: np.ndarray) -> np.ndarray:
        """``c_r − c`` (m), stored in :attr:`error`."""
        return np.subtract(reference, com, out=self.error)

    def compute(
        self, reference: np.ndarray, com: np.ndarray, feedforward: np.ndarray | None = None
    ) -> np.ndarray:
        """Desired CoM velocity ``v_r + K_p (c_r − c)`` (m/s), saturated."""
        u = np.multiply(self.kp, self.compute_error(reference, com), out=self.output)
        if feedforward is not None:
            u += feedforward
        return self.saturate(u)

    def compute_acceleration(
        self,
        reference: np.ndarray,
        com: np.ndarray,
        velocity: np.ndarray,
        reference_velocity: np.ndarray | None = None,
        reference_acceleration: np.ndarray | None = None,
    ) -> np.ndarray:
        """Desired CoM acceleration ``a_r + K_d (v_r − v) + K_p (c_r − c)`` (m/s²), saturated."""
        # the same PD law on the 3 CoM coordinates as on joints
        return pd_acceleration(
            self, self._index, reference, com, velocity, reference_velocity, reference_acceleration
        )
