"""Bindings connect a controller to a task.

A binding reads the feedback a controller needs from the robot model (the
relative pose of the task's chain, joint positions), keeps the setpoint, runs
the controller and writes the result into the task: its reference (in the
task's ``ref_frame``) and, for repulsive controllers, its weights (activation
5.3). Controllers stay robot-agnostic; tasks stay configuration.

Setpoints given at configuration time are validated (``ValueError`` naming the
field). A non-finite controller output at run time leaves the task at its last
valid reference and is reported by :meth:`Binding.update` returning ``False``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
import pinocchio as pin

from . import kernels
from .controllers import (
    CartesianPositionController,
    JointLimitAvoidance,
    JointPositionController,
    PlanarPotentialField,
    RadialPotentialField,
)
from .robot_model import RobotModel
from .tasks import CartesianTask, JointTask, Task

__all__ = [
    "AccelerationFieldBinding",
    "AccelerationLimitBinding",
    "Binding",
    "CartesianBinding",
    "FieldReference",
    "JointBinding",
    "JointLimitBinding",
    "JointReference",
    "LimitReference",
    "PointReference",
    "PoseReference",
    "PotentialFieldBinding",
    "as_pose",
]


def as_pose(value, field: str = "pose") -> pin.SE3:
    """A finite rigid transform from ``pin.SE3``, a 4×4 matrix or ``(xyz, quat xyzw)``.

    Matrices must have an orthonormal rotation with determinant +1. A ``pin.SE3``
    is checked more cheaply (it is set every cycle): finite values and a rotation
    of Frobenius norm √3; it is copied.

    Raises:
        ValueError: not a pose, non-finite, or not a rotation.
    """
    if isinstance(value, pin.SE3):
        M = value.copy()
        p = M.translation
        fro = np.vdot(M.rotation, M.rotation)
        if not (math.isfinite(fro + p @ p) and abs(fro - 3.0) < 1e-6):
            raise ValueError(f"{field} must be finite with a rotation matrix")
        return M
    else:
        try:
            if isinstance(value, tuple | list) and len(value) == 2:
                p = np.asarray(value[0], dtype=float)
                quat = np.asarray(value[1], dtype=float)
                if quat.shape != (4,) or p.shape != (3,):
                    raise ValueError
                nq = np.linalg.norm(quat)
                if not np.isfinite(nq) or nq < 1e-9:
                    raise ValueError(f"{field}: quaternion must be finite and non-zero")
                quat = quat / nq
                R = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
            else:
                T = np.asarray(value, dtype=float)
                if T.shape != (4, 4):
                    raise ValueError
                R, p = T[:3, :3], T[:3, 3]
        except (TypeError, ValueError) as err:
            msg = str(err) or f"{field} must be a pin.SE3, a 4x4 matrix or (xyz, quat_xyzw)"
            raise ValueError(msg) from None
    if not (np.isfinite(R).all() and np.isfinite(p).all()):
        raise ValueError(f"{field} must be finite")
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ValueError(f"{field} rotation must be orthonormal with determinant +1")
    return pin.SE3(np.array(R), np.array(p))


def _finite_vector(value, size: int, field: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{field} must have length {size}, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{field} must be finite")
    return arr.copy()


# -- references: the setpoint of each kind of binding -------------------------------------
# ``None`` leaves a field as it is. Each binding takes one kind (``reference_type``) in
# ``set_reference``, and the same fields as keywords in ``set_target``.


@dataclass(frozen=True)
class PoseReference:
    """Setpoint of a Cartesian task: ``root_M_tip`` and feed-forward (root axes).

    Attributes:
        pose: pose of the tip in the root frame (``pin.SE3``, 4×4 or ``(xyz, quat_xyzw)``).
        twist: twist feed-forward (6; m/s, rad/s).
        acceleration: acceleration feed-forward (6; m/s², rad/s²; acceleration level).
    """

    pose: Any = None
    twist: Any = None
    acceleration: Any = None


@dataclass(frozen=True)
class JointReference:
    """Setpoint of a joint task: positions, velocities and accelerations of its joints."""

    q: Any = None
    qd: Any = None
    qdd: Any = None


@dataclass(frozen=True)
class PointReference:
    """Setpoint of a point task (the CoM): position (m), velocity, acceleration (world)."""

    position: Any = None
    velocity: Any = None
    acceleration: Any = None


@dataclass(frozen=True)
class FieldReference:
    """Where a potential field is: centre (and plane normal), root coordinates (m)."""

    center: Any = None
    normal: Any = None


@dataclass(frozen=True)
class LimitReference:
    """The base weights of a limit task (its setpoint, the limits, is fixed)."""

    base_weights: Any = None


R = TypeVar("R")


class Binding(ABC, Generic[R]):
    """Base: one controller driving one task.

    The contract: :meth:`set_reference` takes the binding's :attr:`reference_type`
    (or :meth:`set_target` the same fields as keywords) and validates it;
    :meth:`update` runs the controller on the model's current state and writes the
    task's reference (and, for repulsive controllers, its weights).

    Attributes:
        task: the driven task.
        controller: the controller.
        error: task-space error of the last update (for reporting).
    """

    #: the setpoint type of this binding
    reference_type: ClassVar[type]

    def __init__(self, task: Task, controller) -> None:
        self.task = task
        self.controller = controller
        self.error = np.zeros(task.dim)

    def set_reference(self, reference: R) -> None:
        """Set the setpoint from a :attr:`reference_type` object.

        Raises:
            ValueError: a reference of another kind, or a bad field (named).
        """
        if not isinstance(reference, self.reference_type):
            raise ValueError(
                f"task {self.task.name!r} takes a {self.reference_type.__name__}, "
                f"got {type(reference).__name__}"
            )
        self.set_target(**vars(reference))

    @abstractmethod
    def set_target(self, **fields) -> None:
        """Set the setpoint from the fields of :attr:`reference_type` (``None``: unchanged).

        Raises:
            ValueError: a bad field, named.
        """

    @abstractmethod
    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        """Controller output in the task's coordinates (dim)."""

    def update(self, model: RobotModel, level: str = "velocity") -> bool:
        """Run the controller and write the task's reference.

        Returns:
            ``False`` when the output was not finite: the task keeps its previous
            reference.
        """
        u = self._compute(model, level)
        if not math.isfinite(u @ u):
            return False
        np.copyto(self.task.reference, u)
        return True


class _Rotator:
    """Rotates 6-vectors from a task's root axes into its ``ref_frame`` axes."""

    def __init__(self, task: CartesianTask, model: RobotModel):
        self.rid = model.frame_index(task.root)
        self.fid = model.frame_index(task.ref_frame)
        self.same = self.rid == self.fid
        self.out = np.zeros(6)

    def matrix(self, model: RobotModel) -> np.ndarray:
        oMf = model.frame_placements
        return oMf[self.fid].rotation.T @ oMf[self.rid].rotation

    def apply(self, model: RobotModel, u: np.ndarray) -> np.ndarray:
        if self.same:
            return u
        R = self.matrix(model)
        self.out[:3] = R @ u[:3]
        self.out[3:] = R @ u[3:]
        return self.out


class CartesianBinding(Binding):
    """A :class:`CartesianPositionController` on a :class:`CartesianTask`.

    The setpoint is the pose ``root_M_tip`` (and twist/acceleration feed-forward in
    root axes); the output is rotated into ``ref_frame``.

    Args:
        task: the Cartesian task (bound to ``model``).
        controller: the controller.
        model: the robot model (for the initial pose and frame ids).
        target: initial setpoint pose; default the current relative pose.
        feedforward: reference twist (6, root axes), default 0.
    """

    reference_type = PoseReference

    def __init__(
        self,
        task: CartesianTask,
        controller: CartesianPositionController,
        model: RobotModel,
        target=None,
        feedforward=None,
    ):
        if not isinstance(task, CartesianTask):
            raise ValueError(f"task {task.name!r} must be a CartesianTask")
        if not isinstance(controller, CartesianPositionController):
            raise ValueError("controller must be a CartesianPositionController")
        super().__init__(task, controller)
        if not task.bound:
            task.bind(model)
        self._rot = _Rotator(task, model)
        rid, tid, _ = task.frame_ids
        self._pair = (rid, tid)
        self._world_root = rid == 0
        if self._world_root:
            # the world pose of the tip: views into pinocchio's data, valid every cycle
            M = model.frame_placements[tid]
            self._R, self._p = M.rotation, M.translation
        self.target = model.relative_pose(task.root, task.tip)
        self._R_ref, self._p_ref = self.target.rotation, self.target.translation
        self.feedforward = np.zeros(6)
        self.acceleration = np.zeros(6)
        self._ff = None
        self._J = np.zeros((6, model.nv))
        self._twist = np.zeros(6)
        self.set_target(pose=target, twist=feedforward)
        self.error = controller.error

    def set_target(self, pose=None, twist=None, acceleration=None) -> None:
        """Set the reference pose (``root_M_tip``), twist and acceleration feed-forward.

        Raises:
            ValueError: bad pose or non-finite/wrong-length twist or acceleration.
        """
        if twist is None and acceleration is None and type(pose) is pin.SE3:
            # the per-cycle case: a pin.SE3 only (checks of as_pose, inlined)
            M = pose.copy()
            R, p = M.rotation, M.translation
            if not kernels.finite_pose(R, p):
                raise ValueError("target pose must be finite with a rotation matrix")
            # views into the target's memory, read every cycle without attribute lookups
            self.target, self._R_ref, self._p_ref = M, R, p
            return
        new_pose = None if pose is None else as_pose(pose, "target pose")
        new_twist = None if twist is None else _finite_vector(twist, 6, "target twist")
        new_acc = None if acceleration is None else _finite_vector(acceleration, 6, "acceleration")
        if new_pose is not None:
            self.target = new_pose
            self._R_ref, self._p_ref = new_pose.rotation, new_pose.translation
        if new_twist is not None:
            self.feedforward[:] = new_twist
            self._ff = self.feedforward if self.feedforward.any() else None
        if new_acc is not None:
            self.acceleration[:] = new_acc

    def update(self, model: RobotModel, level: str = "velocity") -> bool:
        """Run the controller and write the task's reference (see :meth:`Binding.update`)."""
        if not self._rot.same or level not in ("velocity", "acceleration"):
            return super().update(model, level)
        c = self.controller
        if self._world_root:
            R, p = self._R, self._p
        else:
            M = model.relative_pose_by_id(*self._pair)
            R, p = M.rotation, M.translation
        if level == "acceleration":
            # the twist in root axes: the relative Jacobian (ref_frame = root) times q̇
            rid, tid = self._pair
            J = model.relative_jacobian_by_id(rid, tid, rid, out=self._J)
            np.matmul(J, model.qd, out=self._twist)
            c.compute_acceleration_arrays(
                self._R_ref,
                self._p_ref,
                R,
                p,
                self._twist,
                self.feedforward,
                self.acceleration,
                out=self.task.reference,
            )
            return True
        # Targets are checked when set and the model only accepts finite q, so the error
        # and the output are finite: the compiled controller writes straight in place.
        ff = c.zero_feedforward if self._ff is None else self._ff
        kernels.cartesian_velocity(
            self._R_ref,
            self._p_ref,
            R,
            p,
            c.kp,
            ff,
            c.inverse_max_output,
            c.error,
            c.rotation_buffer,
            self.task.reference,
        )
        return True

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        rid, tid, _ = self.task.frame_ids
        pose = model.relative_pose_by_id(rid, tid)
        c = self.controller
        if level == "velocity":
            u = c.compute(self.target, pose, self._ff)
        else:
            twist = model.relative_jacobian_by_id(rid, tid, rid) @ model.qd
            u = c.compute_acceleration(
                self.target, pose, twist, self.feedforward, self.acceleration
            )
        return self._rot.apply(model, u)


class JointBinding(Binding):
    """A :class:`JointPositionController` on a :class:`JointTask`.

    Args:
        task: the joint task (bound to ``model``).
        controller: a controller of the same dimension.
        model: the robot model.
        target: reference joint positions; default the current ones.
        feedforward: reference joint velocities, default 0.
    """

    reference_type = JointReference

    def __init__(
        self,
        task: JointTask,
        controller: JointPositionController,
        model: RobotModel,
        target=None,
        feedforward=None,
    ):
        if not isinstance(task, JointTask):
            raise ValueError(f"task {task.name!r} must be a JointTask")
        if not isinstance(controller, JointPositionController) or controller.dim != task.dim:
            raise ValueError(f"controller must be a JointPositionController of dim {task.dim}")
        super().__init__(task, controller)
        if not task.bound:
            task.bind(model)
        self._qi = task.q_indices
        self._vi = task.v_indices
        self.target = model.q[self._qi].copy()
        self.feedforward = np.zeros(task.dim)
        self.acceleration = np.zeros(task.dim)
        self._ff = None
        self.set_target(q=target, qd=feedforward)
        self.error = controller.error

    def set_target(self, q=None, qd=None, qdd=None) -> None:
        """Set reference positions, velocities and accelerations of the task's joints.

        Raises:
            ValueError: wrong length or non-finite values.
        """
        n = self.task.dim
        new_q = None if q is None else _finite_vector(q, n, "target q")
        new_qd = None if qd is None else _finite_vector(qd, n, "target qd")
        new_qdd = None if qdd is None else _finite_vector(qdd, n, "target qdd")
        if new_q is not None:
            self.target[:] = new_q
        if new_qd is not None:
            self.feedforward[:] = new_qd
            self._ff = self.feedforward if self.feedforward.any() else None
        if new_qdd is not None:
            self.acceleration[:] = new_qdd

    def update(self, model: RobotModel, level: str = "velocity") -> bool:
        """Run the controller and write the task's reference (see :meth:`Binding.update`)."""
        c = self.controller
        if level == "acceleration":
            # finite by construction (checked targets, finite q, q̇): written in place
            kernels.joint_acceleration(
                self.target,
                model.q,
                self._qi,
                model.qd,
                self._vi,
                c.kp,
                c.kd,
                self.feedforward,
                self.acceleration,
                c.inverse_max_output,
                c.error,
                self.task.reference,
            )
            return True
        if level != "velocity":
            return super().update(model, level)
        # finite by construction (checked targets, finite q): written straight in place
        ff = c.zero_feedforward if self._ff is None else self._ff
        kernels.joint_velocity(
            self.target,
            model.q,
            self._qi,
            c.kp,
            ff,
            c.inverse_max_output,
            c.error,
            self.task.reference,
        )
        return True

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        q = model.q[self._qi]
        if level == "velocity":
            return self.controller.compute(self.target, q, self.feedforward)
        return self.controller.compute_acceleration(
            self.target, q, model.qd[self._vi], self.feedforward, self.acceleration
        )


class JointLimitBinding(Binding):
    """A :class:`JointLimitAvoidance` on a :class:`JointTask`; weights follow activation.

    Each cycle the task's weights become ``base_weights · activation`` (5.3), so a
    joint is constrained only near its limits.

    Args:
        task: the joint task (its weights at construction are the base weights).
        controller: a controller of the same dimension.
        model: the robot model.
    """

    reference_type = LimitReference

    def __init__(self, task: JointTask, controller: JointLimitAvoidance, model: RobotModel):
        if not isinstance(task, JointTask):
            raise ValueError(f"task {task.name!r} must be a JointTask")
        if not isinstance(controller, JointLimitAvoidance) or controller.dim != task.dim:
            raise ValueError(f"controller must be a JointLimitAvoidance of dim {task.dim}")
        super().__init__(task, controller)
        if not task.bound:
            task.bind(model)
        self._qi = task.q_indices
        self.base_weights = task.weights

    def set_target(self, base_weights=None) -> None:
        """Change the base weights (the setpoint of a limit task is the limits)."""
        if base_weights is not None:
            w = _finite_vector(base_weights, self.task.dim, "base_weights")
            if (w < 0).any():
                raise ValueError("base_weights must be non-negative")
            self.base_weights = w

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        u = self.controller.compute(model.q[self._qi])
        self.error = self.controller.distance
        return u

    def update(self, model: RobotModel, level: str = "velocity") -> bool:
        """Write the repulsive reference and the activation-scaled weights."""
        ok = super().update(model, level)
        if ok:
            self.task.write_weights(self.base_weights * self.controller.activation)
        return ok


class PotentialFieldBinding(Binding):
    """A radial or planar potential field on the position of a :class:`CartesianTask`.

    The control point is the tip origin in root coordinates; the field's centre
    (and normal) are given in root coordinates too. Each cycle the weights become
    ``(base · a, base · a, base · a, 0, 0, 0)`` with the activation ``a`` of 5.3.

    Args:
        task: the Cartesian task.
        controller: a :class:`RadialPotentialField` or :class:`PlanarPotentialField`.
        model: the robot model.
        center: field centre ``p_0`` (a point of the plane for planar fields).
        normal: plane normal (planar fields only).
    """

    reference_type = FieldReference

    def __init__(self, task: CartesianTask, controller, model: RobotModel, center, normal=None):
        if not isinstance(task, CartesianTask):
            raise ValueError(f"task {task.name!r} must be a CartesianTask")
        if not isinstance(controller, RadialPotentialField | PlanarPotentialField):
            raise ValueError("controller must be a RadialPotentialField or PlanarPotentialField")
        super().__init__(task, controller)
        if not task.bound:
            task.bind(model)
        self._rot = _Rotator(task, model)
        self.base_weights = task.weights
        self.center = np.zeros(3)
        self.normal = np.array([0.0, 0.0, 1.0])
        if isinstance(controller, PlanarPotentialField) and normal is None:
            raise ValueError("normal is required for a planar field")
        self.set_target(center=center, normal=normal)

    def set_target(self, center=None, normal=None) -> None:
        """Move the field (centre and, for planes, normal; root coordinates)."""
        c = None if center is None else _finite_vector(center, 3, "center")
        n = None if normal is None else _finite_vector(normal, 3, "normal")
        if n is not None and not np.linalg.norm(n) > 0:
            raise ValueError("normal must be non-zero")
        if c is not None:
            self.center[:] = c
        if n is not None:
            self.normal[:] = n

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        rid, tid, _ = self.task.frame_ids
        p = model.relative_pose_by_id(rid, tid).translation
        c = self.controller
        if isinstance(c, PlanarPotentialField):
            u = c.compute(p, self.center, self.normal)
        else:
            u = c.compute(p, self.center)
        self.error[:3] = p - self.center
        return self._rot.apply(model, u)

    def update(self, model: RobotModel, level: str = "velocity") -> bool:
        """Write the repulsive reference and the activation weights (5.3)."""
        ok = super().update(model, level)
        if ok:
            w = np.zeros(6)
            w[:3] = self.base_weights[:3] * self.controller.activation
            self.task.write_weights(w)
        return ok


class AccelerationLimitBinding(JointLimitBinding):
    """Joint-limit avoidance (2.20) on acceleration level, for scenes without limits.

    The repulsive joint velocity ``q̇_d`` of the controller becomes the desired
    acceleration ``q̈_d = K_v (q̇_d − q̇)``; the weights follow the activation (5.3),
    so the task acts only near a limit. The TSID scene bounds torques, not joint
    positions: without it a hand whose target lies past a wrist limit presses the
    joint against its stop, and the QP, unaware, bends the legs to get there.

    Args:
        task: the joint task.
        controller: the limit avoidance of the same joints.
        model: the robot model.
        kv: velocity gain ``K_v`` (1/s).
    """

    def __init__(
        self, task: JointTask, controller: JointLimitAvoidance, model: RobotModel, kv: float = 20.0
    ):
        super().__init__(task, controller, model)
        self.kv = float(kv)
        self._vi = task.v_indices

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        u = super()._compute(model, level)
        if level == "velocity":
            return u
        return self.kv * (u - model.qd[self._vi])


class AccelerationFieldBinding(PotentialFieldBinding):
    """A potential field on acceleration level: the repulsive velocity of 5.1–5.2 tracked.

    The field gives a task velocity ``v_f``; the task acceleration is
    ``K_d (v_f − v)`` with ``v`` the tip's velocity (root axes), so the hand moves
    away as on velocity level, at the rate ``K_d``.

    Args (as :class:`PotentialFieldBinding`, and):
        damping: ``K_d`` (1/s).
    """

    def __init__(
        self,
        task: CartesianTask,
        controller,
        model: RobotModel,
        center,
        normal=None,
        damping: float = 8.0,
    ):
        super().__init__(task, controller, model, center, normal)
        if not np.isfinite(damping) or damping < 0:
            raise ValueError(f"damping must be non-negative, got {damping!r}")
        self.damping = float(damping)

    def _compute(self, model: RobotModel, level: str) -> np.ndarray:
        u = super()._compute(model, "velocity").copy()
        if level == "velocity":
            return u
        rid, tid, _ = self.task.frame_ids
        twist = self._rot.apply(model, model.relative_jacobian_by_id(rid, tid, rid) @ model.qd)
        u[:3] = self.damping * (u[:3] - twist[:3])
        u[3:] = 0.0
        return u
