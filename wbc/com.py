"""Centre-of-mass task and its binding to a CoM PD controller.

The task variables are the CoM velocity ``ċ = J_com q̇`` in world coordinates
(m/s); on acceleration level ``c̈ = J_com q̈ + J̇_com q̇``, where the drift
``J̇_com q̇`` is the CoM acceleration at ``q̈ = 0`` (pinocchio's ``centerOfMass``
at acceleration level). It works on velocity and acceleration scenes alike, for
any model that provides ``com()``, ``com_jacobian()`` and pinocchio's
``model``/``q``/``qd``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .bindings import Binding
from .controllers.acceleration import CoMPositionController
from .robot_model import RobotModel
from .tasks import Task

__all__ = ["CoMBinding", "CoMTask"]


class CoMTask(Task):
    """Velocity (or acceleration) of the centre of mass, world coordinates (dim 3).

    Args:
        name: unique task name.
        weights: three weights (or a scalar).
        priority: strict priority level (0 highest).
        activation: factor in [0, 1] on all weights.
    """

    kind = "com"

    def __init__(self, name: str, weights=1.0, priority: int = 0, activation=1.0):
        super().__init__(name, 3, weights, priority, activation)
        self._data: pin.Data | None = None
        self._zero: np.ndarray | None = None

    def bind(self, model: RobotModel) -> None:
        """Bind to ``model`` (allocates the pinocchio data of the drift)."""
        # Own data: the drift's forward pass must not disturb the model's kinematics.
        self._data = model.model.createData()
        self._zero = np.zeros(model.nv)
        super().bind(model)

    def compute_jacobian(self, model: RobotModel, out: np.ndarray) -> np.ndarray:
        """CoM Jacobian ``J_com`` (3×nv, world coordinates)."""
        out[:] = model.com_jacobian()
        return out

    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """``J̇_com q̇``: the CoM acceleration at ``q̈ = 0`` (m/s², world)."""
        drift = getattr(model, "com_drift", None)
        if drift is not None:  # computed once per cycle by the model
            return drift()
        if self._data is None:
            self.bind(model)
        pin.centerOfMass(model.model, self._data, model.q, model.qd, self._zero)
        return self._data.acom[0].copy()

    def compute_value(self, model: RobotModel) -> np.ndarray:
        """Current CoM velocity ``J_com q̇`` (m/s)."""
        return model.com_jacobian() @ model.qd


class CoMBinding(Binding):
    """A :class:`CoMPositionController` on a :class:`CoMTask`.

    Args:
        task: the CoM task.
        controller: the controller.
        model: the robot model (initial CoM).
        target: initial CoM setpoint (m, world); default the current CoM.

    Raises:
        ValueError: wrong task or controller type, bad target.
    """

    def __init__(
        self, task: CoMTask, controller: CoMPositionController, model: RobotModel, target=None
    ):
        if not isinstance(task, CoMTask):
            raise ValueError(f"task {getattr(task, 'name', task)!r} must be a CoMTask")
        if not isinstance(controller, CoMPositionController):
            raise ValueError("controller must be a CoMPositionController")
        super().__init__(task, controller)
        if not task.bound:
            task.bind(model)
        self.target = model.com().copy()
        self.velocity = np.zeros(3)
        self.acceleration = np.zeros(3)
        self.set_target(position=target)
        self.error = controller.error

    def set_target(self, position=None, velocity=None, acceleration=None) -> None:
        """Set the CoM setpoint (m), velocity (m/s) and acceleration (m/s²) feed-forward.

        Raises:
            ValueError: wrong length or non-finite values, naming the field.
        """
        new = {}
        for field, value in (
            ("position", position),
            ("velocity", velocity),
            ("acceleration", acceleration),
        ):
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != (3,):
                raise ValueError(f"CoM target {field} must have length 3, got shape {arr.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"CoM target {field} must be finite")
            new[field] = arr
        if "position" in new:
            self.target[:] = new["position"]
        if "velocity" in new:
            self.velocity[:] = new["velocity"]
        if "acceleration" in new:
            self.acceleration[:] = new["acceleration"]

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        c = self.controller
        com = model.com()
        if level == "velocity":
            return c.compute(self.target, com, self.velocity)
        vcom = model.com_jacobian() @ model.qd
        return c.compute_acceleration(self.target, com, vcom, self.velocity, self.acceleration)
