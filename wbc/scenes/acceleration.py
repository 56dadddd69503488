"""``acceleration`` scene: weighted tasks on joint accelerations (table 6.3).

Per level, ``min Σ_i ‖W_i (J_i q̈ + J̇_i q̇ − v̇_d,i)‖² + ε‖q̈‖²``: a task row asks
for ``J q̈ = v̇_d − J̇ q̇``, with ``v̇_d`` the desired task acceleration written by an
acceleration controller (2.21, 2.22). Without hard constraints it is a linear
least-squares problem, solved by ``hls`` (strict levels by null-space recursion)
or ``qp``. The torques follow from inverse dynamics, ``τ = H q̈ + h`` (B.1), on a
fixed-base robot (:meth:`AccelerationScene.joint_torques`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..problem import Level, Problem
from ..robot_model import RobotModel
from ..tasks import Task
from .base import Scene

__all__ = ["AccelerationScene"]


class AccelerationScene(Scene):
    """Weighted task accelerations, no constraints (table 6.3, "AccelerationScene").

    Args:
        model: robot model (update it each cycle before :meth:`build_problem`).
        tasks: tasks; their references are desired task accelerations.
        regularization: ε of the ``ε‖q̈‖²`` term on every level (≥ 0).
        joint_weights: least-squares joint weights (nv), 0 locks a dof.

    Raises:
        ValueError: negative ``regularization``, bad tasks or joint weights.
        KeyError: a task names an unknown frame or joint.
    """

    level = "acceleration"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        regularization: float = 1e-12,
        joint_weights=None,
    ):
        if not np.isfinite(regularization) or regularization < 0:
            raise ValueError(f"regularization must be non-negative, got {regularization!r}")
        self._reg = float(regularization)
        self._tau_data = model.model.createData()
        super().__init__(model, tasks, joint_weights)

    def _variables(self) -> tuple[tuple[str, slice], ...]:
        return (("qdd", slice(0, self.nv)),)

    def _make_problem(self, levels: list[Level]) -> Problem:
        p = Problem.empty(self.n, levels)
        p.regularization[:] = self._reg
        return p

    def _task_rhs(self, task: Task, out: np.ndarray) -> None:
        np.subtract(task.reference, task.compute_jdot_qdot(self.model), out=out)

    def _build_constraints(self, problem: Problem) -> None:
        return None

    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """Joint accelerations q̈ of a solution (a view)."""
        return x[: self.nv]

    def joint_torques(self, x: np.ndarray) -> np.ndarray:
        """Torques of the actuated joints for the solution, ``τ = H q̈ + h`` (B.1).

        Raises:
            ValueError: the robot has a floating base (its torques need contact
                wrenches: use ``acceleration_tsid``).
        """
        robot = self.model.robot
        if robot.floating_base:
            raise ValueError(
                f"robot {robot.name!r} has a floating base: the acceleration scene gives no "
                "torques; use the acceleration_tsid scene"
            )
        m = self.model
        tau = pin.rnea(m.model, self._tau_data, m.q, m.qd, x[: self.nv])
        return tau[robot.actuated_v]
