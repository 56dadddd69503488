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

from collections.abc import Sequence

import numpy as np

from .. import kernels
from ..problem import Level, Problem
from ..robot_model import RobotModel
from ..tasks import Task
from .base import Scene

__all__ = ["VelocityQPScene"]


class VelocityQPScene(Scene):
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

    level = "velocity"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        dt: float = 0.002,
        position_limits: bool = True,
        velocity_limits: bool = True,
        limit_gain: float = 0.5,
        contacts: Sequence[str] = (),
        regularization: float = 1e-12,
        joint_weights=None,
    ):
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be positive, got {dt!r}")
        if not 0.0 < limit_gain <= 1.0:
            raise ValueError(f"limit_gain must be in (0, 1], got {limit_gain!r}")
        if not np.isfinite(regularization) or regularization < 0:
            raise ValueError(f"regularization must be non-negative, got {regularization!r}")
        self.dt = float(dt)
        self.position_limits = bool(position_limits)
        self.velocity_limits = bool(velocity_limits)
        self.limit_gain = float(limit_gain)
        self._reg = float(regularization)
        self.contacts = tuple(contacts)
        self._contact_ids = []
        for c in self.contacts:
            try:
                self._contact_ids.append(model.frame_index(c))
            except KeyError as err:
                raise KeyError(f"contacts: {err.args[0]}") from None
        robot = model.robot
        self._act_v = np.asarray(robot.actuated_v, dtype=int)
        self._act_q = np.asarray(robot.actuated_q, dtype=int)
        self._qmin, self._qmax = robot.position_limits
        self._vmax = robot.velocity_limit
        self._vmin = -self._vmax
        k = self.limit_gain / self.dt
        self._kqmin, self._kqmax = k * self._qmin, k * self._qmax
        super().__init__(model, tasks, joint_weights)
        self._kgain = self.limit_gain / self.dt
        self._vlim = self._vmax if self.velocity_limits else np.full(len(self._vmax), np.inf)

    def _make_problem(self, levels: list[Level]) -> Problem:
        p = Problem.empty(self.n, levels, bounds=True)
        p.A = np.zeros((6 * len(self._contact_ids), self.n))
        p.b = np.zeros(6 * len(self._contact_ids))
        p.regularization[:] = self._reg
        return p

    def _build_constraints(self, problem: Problem) -> None:
        model = self.model
        for i, fid in enumerate(self._contact_ids):
            model._relative_jacobian(0, fid, 0, problem.A[6 * i : 6 * i + 6, : self.nv])
        kernels.velocity_bounds(model.q, self._act_q, self._act_v, self._kqmin, self._kqmax,
                                self._kgain, self._vlim, self.position_limits,
                                problem.lb, problem.ub)  # fmt: skip
