"""Centre-of-mass task for actuation-space models: the library's with the loop drift.

:class:`wbc.com.CoMTask` (issue 4) takes its drift from pinocchio's ``centerOfMass``
at ``(model.q, model.qd, 0)``. On an :class:`~wbc.actuation.ActuationModel`,
``model.qd`` holds the actuation velocities ``ũ̇`` (size ``N_p`` + 6), not the tree
velocities ``q̇ = Ĝ ũ̇`` (size ``N_n``): pinocchio rejects the size, and with the
right ``q̇`` the drift would still miss the loops' acceleration at ``ũ̈ = 0``
(``q̈ = c`` with ``K c = −K̇ q̇``). This subclass takes the model's ``com_drift()``
(``J̇_com q̇ + J_com c``) where the model has one and is the library's task otherwise,
so it works with :class:`wbc.com.CoMBinding` and on tree models unchanged.
"""

from __future__ import annotations

import numpy as np

from .. import com
from ..robot_model import RobotModel

__all__ = ["CoMTask"]


class CoMTask(com.CoMTask):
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

    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """CoM acceleration at zero actuation (or joint) acceleration (m/s², world).

        On an actuation-space model this is ``J̇_com q̇ + J_com c`` with ``q̇ = Ĝ ũ̇``
        and the loop-closure acceleration ``c`` (``ActuationModel.com_drift``).
        """
        drift = getattr(model, "com_drift", None)
        if drift is not None:
            return drift()
        return super().compute_jdot_qdot(model)
