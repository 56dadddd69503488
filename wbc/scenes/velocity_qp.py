"""``velocity_qp`` scene: weighted tasks in the cost, limits and contacts as constraints.

Per level, ``min Σ_i ‖W_i (J_i q̇ − v_i)‖² + ε‖q̇‖²`` (2.15) subject to

* rigid contacts ``J_c q̇ = 0`` (6 rows per contact frame, world-fixed),
* joint velocity limits ``|q̇_j| ≤ q̇_max,j``,
* joint position limits as velocity bounds for one control period ``dt``:
  ``γ (q_min − q)/dt ≤ q̇ ≤ γ (q_max − q)/dt`` with gain ``γ ∈ (0, 1]``
  (table 6.3, "VelocitySceneQP").

Strict levels are solved by the ``qp`` solver as a sequence of QPs with slacks
(2.13, 2.14).
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from ..problem import Problem
from ..robot_model import RobotModel
from .base import ContactVelocityScene

__all__ = ["VelocityQPScene"]


class VelocityQPScene(ContactVelocityScene):
    """Weighted tasks in the cost; contacts, velocity and position limits as constraints.

    Args:
        model: robot model (update it each cycle before :meth:`build_problem`).
        tasks: tasks; their references are desired task velocities.
        dt: control period (s) used to turn position limits into velocity bounds.
        position_limits: bound q̇ so that ``q + q̇ dt`` stays inside the joint limits.
        velocity_limits: bound ``|q̇|`` by the robot's velocity limits.
        limit_gain: fraction γ of the distance to a position limit allowed per period.
        contacts: frames held fixed in the world (rigid contacts, ``J_c q̇ = 0``).
        regularization: ε of the ``ε‖q̇‖²`` term on every level.
        joint_weights: least-squares joint weights (used by the fallback solver).

    Raises:
        ValueError: non-positive ``dt``, ``limit_gain`` outside (0, 1], negative
            ``regularization``.
        KeyError: unknown contact frame or task frame/joint.
    """

    def _init_bounds(self, model: RobotModel) -> None:
        robot = model.robot
        self._act_v = np.asarray(robot.actuated_v, dtype=int)
        self._act_q = np.asarray(robot.actuated_q, dtype=int)
        self._qmin, self._qmax = robot.position_limits
        self._vmax = robot.velocity_limit
        self._vmin = -self._vmax
        k = self.limit_gain / self.dt
        self._kqmin, self._kqmax = k * self._qmin, k * self._qmax
        self._kgain = k
        self._vlim = self._vmax if self.velocity_limits else np.full(len(self._vmax), np.inf)

    def _build_bounds(self, problem: Problem) -> None:
        kernels.velocity_bounds(
            self.model.q,
            self._act_q,
            self._act_v,
            self._kqmin,
            self._kqmax,
            self._kgain,
            self._vlim,
            self.position_limits,
            problem.lb,
            problem.ub,
        )
