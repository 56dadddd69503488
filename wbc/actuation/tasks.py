"""Centre-of-mass task for any :class:`~wbc.robot_model.RobotModel` (tree or actuation space)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..robot_model import RobotModel
from ..tasks import Task

__all__ = ["CoMTask"]


class CoMTask(Task):
    """Velocity (or acceleration) of the centre of mass in world coordinates (dim 3).

    Its Jacobian is ``model.com_jacobian()``: the tree's on a
    :class:`~wbc.robot_model.RobotModel`, ``J_com G G_u⁻¹`` on an
    :class:`~wbc.actuation.ActuationModel` (6.2).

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

    def bind(self, model: RobotModel) -> None:
        """Bind to ``model`` (nothing to resolve)."""
        self._data = model.model.createData()
        super().bind(model)

    def compute_jacobian(self, model: RobotModel, out: np.ndarray) -> np.ndarray:
        """CoM Jacobian (3×nv of the model)."""
        out[:] = model.com_jacobian()
        return out

    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """CoM acceleration at zero (actuation or joint) acceleration (m/s²)."""
        drift = getattr(model, "com_drift", None)
        if drift is not None:
            return drift()
        pin.centerOfMass(model.model, self._data, model.q, model.qd, np.zeros(model.nv))
        return self._data.acom[0].copy()

    def compute_value(self, model: RobotModel) -> np.ndarray:
        """Current CoM velocity (m/s)."""
        return model.com_jacobian() @ model.qd
