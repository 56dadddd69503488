"""Controller interface and shared validation.

A controller (thesis 6.2.1, "Controller") turns a setpoint and the current
feedback into a desired task velocity or acceleration. It knows nothing of the
robot, the tasks or the solver: inputs and outputs are plain vectors and poses,
so the same controller serves any task and any scene.

Saturation (4.2, ``v_d ≤ v̄``) scales the whole output vector down until every
element is within its bound, which keeps the direction of the command.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..limits import MAX_GAIN

__all__ = ["Controller", "RepulsiveController", "TrackingController", "check_gain"]


def check_gain(field: str, value, size: int, allow_none: bool = False, positive: bool = False):
    """Validate a gain/saturation vector (scalar broadcast to ``size``).

    Gains (``positive`` false) lie in ``[0, wbc.limits.MAX_GAIN]``; saturations and
    distances (``positive`` true) are positive and may be infinite (no bound).

    Raises:
        ValueError: wrong length, non-finite, negative (or non-positive when
            ``positive``) values, or gains above ``MAX_GAIN``, naming ``field``.
    """
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{field} is required")
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ValueError(f"{field} must have length {size}, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"{field} must not be NaN, got {arr.tolist()}")
    if positive and (arr <= 0).any():
        raise ValueError(f"{field} must be positive, got {arr.tolist()}")
    if (arr < 0).any():
        raise ValueError(f"{field} must be non-negative, got {arr.tolist()}")
    if not positive and not np.isfinite(arr).all():
        raise ValueError(f"{field} must be finite, got {arr.tolist()}")
    if not positive and (arr > MAX_GAIN).any():
        raise ValueError(f"{field} must be at most {MAX_GAIN:g}, got {arr.tolist()}")
    return arr


class Controller:
    """Base of all controllers.

    Args:
        dim: size of the control output.
        max_output: saturation per output element (scalar or ``dim`` values, > 0);
            ``None`` for none.

    Attributes:
        output: the last control output (a buffer reused every call).
        zero_feedforward: zeros of the output size (the feed-forward when none is given).
        inverse_max_output: ``1/v̄`` per element, 0 where unbounded (for the compiled
            kernels; kept in step with :attr:`max_output`).
    """

    def __init__(self, dim: int, max_output=None):
        self.dim = int(dim)
        self.zero_feedforward = np.zeros(self.dim)
        self.max_output = max_output
        self._sat = np.zeros(self.dim)
        self.output = np.zeros(self.dim)

    @property
    def max_output(self) -> np.ndarray | None:
        """Saturation per output element, or ``None`` (assignable at any time)."""
        return self._max_output

    @max_output.setter
    def max_output(self, value) -> None:
        # The derived reciprocals feed the compiled kernels; keep them in step.
        arr = check_gain("max_output", value, self.dim, allow_none=True, positive=True)
        if arr is not None and np.isinf(arr).all():
            arr = None
        self._max_output = arr
        self._inv_max = None if arr is None else 1.0 / arr
        self.inverse_max_output = np.zeros(self.dim) if arr is None else self._inv_max.copy()
        # A uniform bound needs no per-element division.
        self._uniform = None
        if arr is not None and np.all(arr == arr[0]):
            self._uniform = 1.0 / float(arr[0])

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Scale ``u`` in place so that ``|u_i| ≤ max_output_i`` for all i; returns ``u``."""
        if self._uniform is not None:
            scale = np.abs(u, out=self._sat).max() * self._uniform
            if scale > 1.0:
                u /= scale
        elif self._inv_max is not None:
            a = np.abs(u, out=self._sat)
            a *= self._inv_max
            scale = a.max()
            if scale > 1.0:
                u /= scale
        return u


class TrackingController(Controller, ABC):
    """A PD law tracking a setpoint: Cartesian pose, joint positions or the CoM.

    The contract the bindings rely on: :meth:`compute` is the velocity form
    (2.17, 2.18), :meth:`compute_acceleration` the acceleration form (2.21, 2.22);
    a binding calls the one of its scene's level. ``reference`` and ``measured`` are
    of the controller's kind (``pin.SE3`` poses, or position vectors); velocities and
    accelerations are vectors of :attr:`dim` values in the same frame.

    Attributes:
        error: the tracking error of the last call (dim).
    """

    @abstractmethod
    def compute(self, reference, measured, feedforward: np.ndarray | None = None) -> np.ndarray:
        """Desired velocity ``v_r + K_p e`` (saturated); ``feedforward`` is ``v_r``."""

    @abstractmethod
    def compute_acceleration(
        self,
        reference,
        measured,
        velocity: np.ndarray,
        reference_velocity: np.ndarray | None = None,
        reference_acceleration: np.ndarray | None = None,
    ) -> np.ndarray:
        """Desired acceleration ``a_r + K_d (v_r − v) + K_p e`` (saturated)."""


class RepulsiveController(Controller, ABC):
    """A law that pushes away from a limit or an obstacle, active only near it (5.1–5.3).

    Its :attr:`activation` (in [0, 1], per output or one for all) scales the weights of
    the task it drives, so the task constrains the robot only inside the influence
    distance. ``compute`` takes the measured position first, then the geometry of
    what is avoided (none for joint limits, a centre, a point and a normal).

    Attributes:
        activation: activation (5.3) of the last call.
        influence_distance: ``d_0``, beyond which the output and the activation are 0.
    """

    @abstractmethod
    def compute(self, measured: np.ndarray, *geometry: np.ndarray) -> np.ndarray:
        """Repulsive velocity at ``measured`` (saturated), and :attr:`activation` set."""
