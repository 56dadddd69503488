"""Cartesian PD controller with feed-forward and saturation (2.17, 2.21, 4.2)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .. import kernels
from .base import TrackingController, check_gain

__all__ = ["CartesianPositionController", "pose_error"]


def pose_error(reference: pin.SE3, pose: pin.SE3, out: np.ndarray | None = None) -> np.ndarray:
    """Pose error ``(p_r − p, θ ω̂)`` of ``pose`` towards ``reference`` (both in one frame).

    The rotation part is the rotation vector of ``R_r Rᵀ`` (``log3``), expressed in
    the common frame: the angular velocity ``θ ω̂`` applied for one second turns
    ``R`` into ``R_r``. Singularity-free except for the axis ambiguity at θ = π.
    """
    if out is None:
        out = np.empty(6)
    out[:3] = reference.translation - pose.translation
    out[3:] = pin.log3(reference.rotation @ pose.rotation.T)
    return out


class CartesianPositionController(TrackingController):
    """PD position/orientation control in Cartesian space.

    Velocity level (2.17, 4.2): ``v_d = v_r + K_p e``, saturated at ``v̄``.
    Acceleration level (2.21): ``v̇_d = v̇_r + K_d (v_r − v) + K_p e``, saturated.
    ``e`` is :func:`pose_error`; poses and twists are all expressed in the same frame
    (the task's root frame), outputs too.

    Args:
        kp: proportional gains (scalar or 6, ≥ 0; 1/s or 1/s²).
        kd: derivative gains for the acceleration form (scalar or 6, ≥ 0; 1/s).
        max_output: saturation v̄ (scalar or 6, > 0) or ``None``.

    Raises:
        ValueError: negative or non-finite gains, bad lengths (naming the field).

    Attributes:
        error: the pose error ``e`` of the last call (6).
        rotation_buffer: 3×3 work buffer of the orientation error (compiled kernels).
    """

    def __init__(self, kp=1.0, kd=0.0, max_output=None):
        super().__init__(6, max_output)
        self.kp = check_gain("kp", kp, 6)
        self.kd = check_gain("kd", kd, 6)
        self.error = np.zeros(6)
        self._lin, self._ang = self.error[:3], self.error[3:]
        self.rotation_buffer = np.zeros((3, 3))

    def compute_error(self, reference: pin.SE3, pose: pin.SE3) -> np.ndarray:
        """Pose error (6), stored in :attr:`error`."""
        return pose_error(reference, pose, self.error)

    def compute(
        self, reference: pin.SE3, pose: pin.SE3, feedforward: np.ndarray | None = None
    ) -> np.ndarray:
        """Desired twist ``v_r + K_p e`` (2.17), saturated (4.2); returns :attr:`output`."""
        return self.compute_arrays(
            reference.rotation, reference.translation, pose.rotation, pose.translation, feedforward
        )

    def compute_arrays(
        self,
        R_ref: np.ndarray,
        p_ref: np.ndarray,
        R: np.ndarray,
        p: np.ndarray,
        feedforward: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`compute` on rotation matrices and positions (no SE3 objects)."""
        ff = self.zero_feedforward if feedforward is None else np.asarray(feedforward, dtype=float)
        kernels.cartesian_velocity(
            R_ref,
            p_ref,
            R,
            p,
            self.kp,
            ff,
            self.inverse_max_output,
            self.error,
            self.rotation_buffer,
            self.output,
        )
        return self.output

    def compute_error_arrays(
        self, R_ref: np.ndarray, p_ref: np.ndarray, R: np.ndarray, p: np.ndarray
    ) -> np.ndarray:
        """:func:`pose_error` on rotation matrices and positions, into :attr:`error`."""
        np.subtract(p_ref, p, out=self._lin)
        self._ang[:] = pin.log3(np.matmul(R_ref, R.T, out=self.rotation_buffer))
        return self.error

    def compute_acceleration(
        self,
        reference: pin.SE3,
        pose: pin.SE3,
        twist: np.ndarray,
        reference_twist: np.ndarray | None = None,
        reference_acceleration: np.ndarray | None = None,
    ) -> np.ndarray:
        """Desired spatial acceleration of 2.21, saturated; returns :attr:`output`.

        Args:
            reference: reference pose.
            pose: actual pose.
            twist: actual twist (6).
            reference_twist: reference twist ``v_r`` (default 0).
            reference_acceleration: feed-forward acceleration ``v̇_r`` (default 0).
        """
        zero = self.zero_feedforward
        return self.compute_acceleration_arrays(
            reference.rotation,
            reference.translation,
            pose.rotation,
            pose.translation,
            np.asarray(twist, dtype=float),
            zero if reference_twist is None else np.asarray(reference_twist, dtype=float),
            zero if reference_acceleration is None else np.asarray(reference_acceleration, float),
        )

    def compute_acceleration_arrays(
        self,
        R_ref: np.ndarray,
        p_ref: np.ndarray,
        R: np.ndarray,
        p: np.ndarray,
        twist: np.ndarray,
        reference_twist: np.ndarray,
        reference_acceleration: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`compute_acceleration` on rotation matrices, positions and 6-vectors.

        Writes into ``out`` (default :attr:`output`) and returns it.
        """
        out = self.output if out is None else out
        kernels.cartesian_acceleration(
            R_ref,
            p_ref,
            R,
            p,
            self.kp,
            self.kd,
            twist,
            reference_twist,
            reference_acceleration,
            self.inverse_max_output,
            self.error,
            self.rotation_buffer,
            out,
        )
        return out
