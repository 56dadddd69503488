"""Task configurations: what the scene constrains, with per-cycle weights and activation.

A task (thesis 4.3, 6.2.1 "Scene") is configuration only: a name, the variables it
constrains (a virtual chain ``root → tip`` expressed in ``ref_frame``, or a list of
joints), one weight per task variable (soft priorities, 2.7/2.15), a strict
priority level (0 is the highest) and an activation in [0, 1] that scales all
weights. Weights, activation and the reference (desired velocity or acceleration
of the task variables, written by a controller) may change every cycle; nothing
is rebuilt.

A task is *bound* to a :class:`~wbc.robot_model.RobotModel` by the scene that uses
it; binding resolves frame and joint names once and raises ``KeyError`` naming
the bad field.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from .limits import MAX_WEIGHT, check_bounded
from .robot_model import RobotModel, point_jacobian

__all__ = ["AvoidanceTask", "CartesianTask", "JointTask", "Task"]


class Task(ABC):
    """Base of all tasks.

    Args:
        name: unique name within a scene.
        weights: one weight per task variable (or a scalar for all), in
            ``[0, wbc.limits.MAX_WEIGHT]``.
        priority: strict priority level, 0 the highest; tasks with the same priority
            share a level and are traded off by their weights.
        activation: factor in [0, 1] on all weights (0 switches the task off).

    Raises:
        ValueError: bad ``name``, ``weights``, ``priority`` or ``activation``.
    """

    #: task type as in docs/DESIGN.md (``cartesian`` | ``joint`` | ``com``)
    kind: ClassVar[str] = ""

    def __init__(self, name: str, dim: int, weights=1.0, priority: int = 0, activation=1.0):
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string, got {name!r}")
        self.name = name
        self.dim = int(dim)
        self._weights = check_bounded("weights", weights, self.dim, 0.0, MAX_WEIGHT)
        #: bumped whenever weights or activation change (scenes copy them only then)
        self.weights_version = 0
        if isinstance(priority, bool) or not isinstance(priority, int | np.integer) or priority < 0:
            raise ValueError(f"priority must be a non-negative integer, got {priority!r}")
        self.priority = int(priority)
        self._activation = 1.0
        self.activation = activation
        #: desired task velocity (velocity scenes) or acceleration, in ``ref_frame``.
        #: A scene may make this a view of its problem's right-hand side, so write into
        #: it (``set_reference`` or ``task.reference[:] = ...``), never rebind it.
        self.reference = np.zeros(self.dim)
        #: weak reference to the scene whose problem buffer :attr:`reference` is, if any
        self.reference_owner = None
        self._model: RobotModel | None = None

    # -- per-cycle configuration ------------------------------------------------------
    @property
    def weights(self) -> np.ndarray:
        """Per-variable weights (a copy; assign to change them)."""
        return self._weights.copy()

    @weights.setter
    def weights(self, value) -> None:
        self._weights[:] = check_bounded("weights", value, self.dim, 0.0, MAX_WEIGHT)
        self.weights_version += 1

    def write_weights(self, values: np.ndarray) -> None:
        """Set weights known to be valid (a binding's activation-scaled weights, 5.3).

        No checks: the per-cycle path of repulsive controllers, whose weights are
        products of validated base weights and activations in [0, 1].
        """
        np.copyto(self._weights, values)
        self.weights_version += 1

    @property
    def activation(self) -> float:
        """Activation in [0, 1], a factor on all weights."""
        return self._activation

    @activation.setter
    def activation(self, value) -> None:
        a = float(value)
        if not 0.0 <= a <= 1.0:
            raise ValueError(f"activation must be in [0, 1], got {value!r}")
        self._activation = a
        self.weights_version = getattr(self, "weights_version", 0) + 1

    def effective_weights(self, out: np.ndarray | None = None) -> np.ndarray:
        """``activation · weights``, the row weights the scene uses."""
        return np.multiply(self._weights, self._activation, out=out)

    def set_reference(self, value) -> None:
        """Set the desired task velocity/acceleration (size ``dim``, finite).

        Raises:
            ValueError: wrong length or non-finite values.
        """
        self.reference[:] = check_bounded(f"reference of task {self.name!r}", value, self.dim)

    # -- robot binding -------------------------------------------------------------
    def bind(self, model: RobotModel) -> None:
        """Resolve names against ``model`` (called by the scene).

        Raises:
            KeyError: unknown frame or joint, naming the field.
        """
        self._model = model

    @property
    def bound(self) -> bool:
        """Whether the task is bound to a robot model."""
        return self._model is not None

    @abstractmethod
    def compute_jacobian(self, model: RobotModel, out: np.ndarray) -> np.ndarray:
        """Write the task Jacobian (dim×nv) into ``out`` and return it."""

    @abstractmethod
    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """Return the drift ``J̇ q̇`` of the task variables (dim)."""

    @abstractmethod
    def compute_value(self, model: RobotModel) -> np.ndarray:
        """Return the current task velocity ``J q̇`` (dim)."""

    #: whether the Jacobian is constant (selection matrices): scenes copy it once.
    constant_jacobian: ClassVar[bool] = False

    def describe(self) -> dict:
        """Configuration as plain data (for the studio and the API)."""
        return {
            "name": self.name,
            "type": self.kind,
            "weights": self._weights.tolist(),
            "priority": self.priority,
            "activation": self._activation,
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, priority={self.priority})"


class CartesianTask(Task):
    """Relative twist of ``tip`` with respect to ``root``, expressed in ``ref_frame``.

    The six task variables are ``(v_x, v_y, v_z, ω_x, ω_y, ω_z)`` in the axes of
    ``ref_frame`` (see :mod:`wbc.robot_model` for the exact definition), eq. 4.1.

    Args:
        name: unique task name.
        root: root frame of the virtual chain (``"world"`` for absolute motion).
        tip: tip frame.
        ref_frame: frame expressing the task variables; default ``root``.
        weights: six weights (or a scalar).
        priority: strict priority level (0 highest).
        activation: factor in [0, 1] on all weights.

    Attributes:
        frame_ids: pinocchio ids of ``(root, tip, ref_frame)``, set by :meth:`bind`.
    """

    kind = "cartesian"

    def __init__(
        self,
        name: str,
        root: str,
        tip: str,
        ref_frame: str | None = None,
        weights=1.0,
        priority: int = 0,
        activation=1.0,
    ):
        super().__init__(name, 6, weights, priority, activation)
        for field, value in (("root", root), ("tip", tip)):
            if not isinstance(value, str) or not value:
                raise ValueError(f"{field} of task {name!r} must be a frame name, got {value!r}")
        if ref_frame is not None and (not isinstance(ref_frame, str) or not ref_frame):
            raise ValueError(f"ref_frame of task {name!r} must be a frame name, got {ref_frame!r}")
        if root == tip:
            raise ValueError(f"root and tip of task {name!r} are the same frame {root!r}")
        self.root, self.tip = root, tip
        self.ref_frame = root if ref_frame is None else ref_frame
        self.frame_ids = (0, 0, 0)

    def bind(self, model: RobotModel) -> None:
        """Resolve ``root``, ``tip`` and ``ref_frame`` (``KeyError`` naming the field)."""
        ids = []
        for field in ("root", "tip", "ref_frame"):
            try:
                ids.append(model.frame_index(getattr(self, field)))
            except KeyError as err:
                raise KeyError(f"task {self.name!r}: {field}: {err.args[0]}") from None
        self.frame_ids = tuple(ids)
        super().bind(model)

    def compute_jacobian(self, model: RobotModel, out: np.ndarray) -> np.ndarray:
        """Relative Jacobian ``J_tip − J_root`` expressed in ``ref_frame`` (6×nv)."""
        rid, tid, fid = self.frame_ids
        return model.relative_jacobian_by_id(rid, tid, fid, out)

    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """Relative drift ``J̇ q̇`` in ``ref_frame`` (6)."""
        rid, tid, fid = self.frame_ids
        return model.jdot_qdot_by_id(rid, tid, fid)

    def compute_value(self, model: RobotModel) -> np.ndarray:
        """Current relative twist in ``ref_frame`` (6)."""
        rid, tid, fid = self.frame_ids
        return model.relative_jacobian_by_id(rid, tid, fid) @ model.qd

    def describe(self) -> dict:
        """Configuration as plain data."""
        d = super().describe()
        d.update(root=self.root, tip=self.tip, ref_frame=self.ref_frame)
        return d


class JointTask(Task):
    """Velocities (or accelerations) of a list of one-dof joints; Jacobian is a selection.

    Args:
        name: unique task name.
        joints: joint names (pinocchio names, e.g. ``robot.actuated_joints``).
        weights: one weight per joint (or a scalar).
        priority: strict priority level (0 highest).
        activation: factor in [0, 1] on all weights.
    """

    kind = "joint"
    constant_jacobian = True

    def __init__(
        self,
        name: str,
        joints: Sequence[str],
        weights=1.0,
        priority: int = 0,
        activation=1.0,
    ):
        if isinstance(joints, str) or not isinstance(joints, Sequence) or len(joints) == 0:
            raise ValueError(f"joints of task {name!r} must be a non-empty list of joint names")
        if len(set(joints)) != len(joints):
            raise ValueError(f"joints of task {name!r} contain duplicates")
        self.joints = tuple(joints)
        super().__init__(name, len(self.joints), weights, priority, activation)
        self.v_indices = np.zeros(0, dtype=int)
        self.q_indices = np.zeros(0, dtype=int)
        self._S: np.ndarray | None = None

    def bind(self, model: RobotModel) -> None:
        """Resolve joint names (``KeyError`` naming the joint)."""
        try:
            self.v_indices = model.joint_v_indices(self.joints)
        except KeyError as err:
            raise KeyError(f"task {self.name!r}: joints: {err.args[0]}") from None
        self.q_indices = model.joint_q_indices(self.joints)
        S = np.zeros((self.dim, model.nv))
        S[np.arange(self.dim), self.v_indices] = 1.0
        self._S = S
        super().bind(model)

    def compute_jacobian(self, model: RobotModel, out: np.ndarray) -> np.ndarray:
        """Selection matrix of the task's joints (dim×nv)."""
        out[:] = self._S
        return out

    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """Zero: the selection matrix is constant."""
        return np.zeros(self.dim)

    def compute_value(self, model: RobotModel) -> np.ndarray:
        """Current joint velocities of the task's joints."""
        return model.qd[self.v_indices]

    def describe(self) -> dict:
        """Configuration as plain data."""
        d = super().describe()
        d.update(joints=list(self.joints))
        return d


class AvoidanceTask(Task):
    """Linear velocity of the closest point of one link to an obstacle, ``J_p q̇ = v_t`` (5.1).

    The point and its joint are set every cycle from the distance query
    (:class:`wbc.collision.RobotObstacleDistance`); the reference is the repulsive
    velocity of a potential field and the activation its 5.3 activation.

    Args:
        name: unique task name.
        link: the link (pinocchio frame) whose closest point is controlled.

    Attributes:
        joint_id: pinocchio joint the point moves with.
        point: the point (world, m).
    """

    kind = "cartesian"

    def __init__(self, name: str, link: str) -> None:
        super().__init__(name, 3, 1.0, 0, 0.0)
        self.link = link
        self.joint_id = 0
        self.point = np.zeros(3)

    def compute_jacobian(self, model: RobotModel, out: np.ndarray) -> np.ndarray:
        """Jacobian of the world velocity of :attr:`point` (3×nv)."""
        out[:] = point_jacobian(model.model, model.data, self.joint_id, self.point)
        return out

    def compute_jdot_qdot(self, model: RobotModel) -> np.ndarray:
        """Not used on velocity level; the point moves with the query, so it is zero."""
        return np.zeros(3)

    def compute_value(self, model: RobotModel) -> np.ndarray:
        """Current velocity of the control point."""
        return point_jacobian(model.model, model.data, self.joint_id, self.point) @ model.qd
