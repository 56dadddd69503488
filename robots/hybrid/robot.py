"""A closed-loop catalog robot: the spanning tree plus its loops and three coordinate sets."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..robot import Robot
from .description import Mechanism


@dataclass(frozen=True)
class LoopFrames:
    """The two pinocchio frames of one loop closure and the residual rows kept.

    Attributes:
        name: loop name.
        frame_a: frame id of the first point (its axes define the residual frame).
        frame_b: frame id of the second point.
        rows: kept rows of the residual ``R_a^T (p_a - p_b)`` (all three for a
            spatial loop, the two in-plane ones for a planar loop).
    """

    name: str
    frame_a: int
    frame_b: int
    rows: tuple[int, ...]


@dataclass(eq=False)
class HybridRobot(Robot):
    """A series-parallel hybrid robot (thesis 6.3.2).

    ``model`` is the spanning tree (coordinates ``q``, ``N_n`` dofs); the loops are
    ``constraint_models`` (pinocchio) and MuJoCo equality constraints of ``mj_model``.
    ``actuated_joints`` are the actuators ``u`` (what the servos drive),
    ``independent_joints`` the coordinates ``y`` of the serial abstraction
    ``serial`` (a tree-type robot with conservative independent-joint limits).

    Attributes:
        mechanism: the description both models were built from.
        constraint_models: one ``pin.RigidConstraintModel`` (3D) per loop.
        loops: the loop frames and kept residual rows.
        independent_joints: names of the joints of ``y`` (without the floating base).
        serial: the serial abstraction (``q = y = u``), limits from
            ``mechanism.serial_limits`` / ``serial_velocity``.
    """

    mechanism: Mechanism | None = None
    constraint_models: list = field(default_factory=list)
    loops: list[LoopFrames] = field(default_factory=list)
    independent_joints: list[str] = field(default_factory=list)
    serial: Robot | None = None

    def _v_index(self, joint: str) -> int:
        return self.model.joints[self.model.getJointId(joint)].idx_v

    @functools.cached_property
    def base_v(self) -> np.ndarray:
        """Dof indices of the floating base (empty for fixed bases)."""
        return np.arange(6) if self.floating_base else np.arange(0)

    @functools.cached_property
    def u_index(self) -> np.ndarray:
        """Dof indices of ``ũ``: the floating base (if any), then the actuators (6.3.3)."""
        return np.concatenate([self.base_v, self.actuated_v]).astype(int)

    @functools.cached_property
    def y_index(self) -> np.ndarray:
        """Dof indices of ``y``: the floating base (if any), then the independent joints."""
        idx = [self._v_index(j) for j in self.independent_joints]
        return np.concatenate([self.base_v, np.array(idx, dtype=int)]).astype(int)

    @property
    def n_tree(self) -> int:
        """``N_n``: number of spanning-tree dofs (the floating base counts 6)."""
        return self.model.nv

    @property
    def n_independent(self) -> int:
        """``N_m``: number of independent dofs (the floating base counts 6)."""
        return len(self.y_index)

    @property
    def n_actuators(self) -> int:
        """``N_p``: number of actuators."""
        return len(self.actuated_joints)

    @property
    def n_constraints(self) -> int:
        """Number of independent loop-closure equations."""
        return sum(len(lp.rows) for lp in self.loops)

    def q_index(self, v_index: np.ndarray) -> np.ndarray:
        """Return the configuration indices of 1-dof joints given by dof indices.

        Raises:
            ValueError: an index belongs to the floating base (no 1-to-1 q index).
        """
        v_index = np.asarray(v_index, dtype=int)
        if self.floating_base:
            if np.any(v_index < 6):
                raise ValueError("v_index: floating-base dofs have no single q index")
            return v_index + 1
        return v_index.copy()

    @functools.cached_property
    def actuator_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper actuator positions (m or rad), the box of actuation space."""
        return self.position_limits

    def base_pose(self, q: np.ndarray) -> pin.SE3:
        """Return the floating-base pose of ``q`` (identity for fixed bases)."""
        if not self.floating_base:
            return pin.SE3.Identity()
        return pin.XYZQUATToSE3(np.asarray(q)[:7])
